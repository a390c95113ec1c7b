"""A campaign's plots: the convergence domain, the convergence time and the sensitivity.

* ``domain.png``: the success rate (:func:`~drake_vs.app.campaign.summary.succeeded`) over the first two numeric grid
  parameters, one panel per value of the other grid parameters (e.g. per scheme);
* ``convergence_time.png``: histograms of the time to the threshold (steps x the servo
  period, s) of the converged runs, one per panel group;
* ``sensitivity.png``: the success rate against each numeric parameter (a grid's values,
  or ten quantile bins of a drawn one), with 95 % Clopper-Pearson intervals, one line per
  panel group.
"""
from __future__ import annotations

import os

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from drake_vs.app.campaign.schema import Campaign, Grid  # noqa: E402
from drake_vs.app.campaign.summary import REFUSED, succeeded, success_interval  # noqa: E402

PLOT_FILES = ("domain.png", "convergence_time.png", "sensitivity.png")


def _numeric(df, key: str) -> bool:
    import pandas as pd
    return pd.api.types.is_numeric_dtype(df[f"param:{key}"])


def _groups(c: Campaign, df, axes: list[str]):
    """[(label, rows)] over the grid parameters that are not plot axes (one group: all)."""
    others = [k for k, _ in c.grids if k not in axes]
    if not others:
        return [("all runs", df)]
    cols = [f"param:{k}" for k in others]
    out = []
    for values, rows in df.groupby(cols, sort=False):
        values = values if isinstance(values, tuple) else (values,)
        out.append((", ".join(f"{v:g}" if isinstance(v, float) else str(v) for v in values), rows))
    return out


def domain_rates(c: Campaign, df):
    """(x key, y key, xs, ys, [(panel label, rate[len(ys), len(xs)])]) over the first two
    numeric grids, NaN where a cell has no row; None with fewer than two numeric grids."""
    axes = [k for k, _ in c.grids if _numeric(df, k)][:2]
    if len(axes) < 2:
        return None
    xk, yk = axes
    xs = np.array(sorted(set(c.parameters[xk].values)), float)
    ys = np.array(sorted(set(c.parameters[yk].values)), float)
    panels = []
    for label, rows in _groups(c, df, axes):
        rate = np.full((len(ys), len(xs)), np.nan)
        for (x, y), cell in rows.groupby([f"param:{xk}", f"param:{yk}"]):
            rate[np.searchsorted(ys, y), np.searchsorted(xs, x)] = succeeded(c, cell).mean()
        panels.append((label, rate))
    return xk, yk, xs, ys, panels


#: a domain axis with at most this many grid values has a tick at each
MAX_TICKS = 9


def cell_edges(v: np.ndarray) -> np.ndarray:
    """The edges of the cells of the sorted grid values ``v`` along one domain axis: halfway
    between neighbours (uneven grids too), and the first and last values themselves, so
    the axis spans the sampled range (each point of it coloured as its nearest sample); a
    lone value gets a cell of 10 % of its magnitude (0.1 at 0) each side."""
    if len(v) == 1:
        half = 0.1 * abs(v[0]) or 0.1
        return np.array([v[0] - half, v[0] + half])
    return np.concatenate([[v[0]], 0.5 * (v[1:] + v[:-1]), [v[-1]]])


def figure_domain(c: Campaign, df):
    """The Figure of ``domain.png``: the success rate over the first two numeric grids, the
    axes spanning the sampled values (:func:`cell_edges`), a dot at each sampled grid point;
    None with fewer than two."""
    domain = domain_rates(c, df)
    if domain is None:
        return None
    xk, yk, xs, ys, panels = domain
    cols = min(3, len(panels))
    rows_n = int(np.ceil(len(panels) / cols))
    fig, ax = plt.subplots(rows_n, cols, figsize=(4.2 * cols, 3.6 * rows_n), squeeze=False,
                           layout="constrained")
    image = None
    for a, (label, rate) in zip(ax.flat, panels):
        image = a.pcolormesh(cell_edges(xs), cell_edges(ys), np.ma.masked_invalid(rate), vmin=0, vmax=1,
                             cmap="RdYlGn")
        gy, gx = np.nonzero(np.isfinite(rate))           # the sampled cells' grid points
        a.scatter(xs[gx], ys[gy], s=6, c="k", clip_on=False, gid="samples")
        for axis, v in ((a.xaxis, xs), (a.yaxis, ys)):
            if len(v) <= MAX_TICKS:
                axis.set_ticks(v, [f"{x:g}" for x in v])
        a.set_title(label, fontsize=10)
        a.set_xlabel(xk)
        a.set_ylabel(yk)
    for a in list(ax.flat)[len(panels):]:
        a.axis("off")
    fig.colorbar(image, ax=ax, shrink=0.8, label="success rate")
    fig.suptitle(f"{c.name}: convergence domain ({len(df)} runs)")
    return fig


def plot_domain(c: Campaign, df, path: str) -> str | None:
    """Write :func:`figure_domain` to ``path`` (None: fewer than two numeric grids)."""
    fig = figure_domain(c, df)
    if fig is None:
        return None
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_convergence_time(c: Campaign, df, path: str, period: float) -> str | None:
    """Histograms of the converged runs' time to the threshold (None: the campaign keeps no
    ``steps_to_threshold``)."""
    if "steps_to_threshold" not in df:
        return None
    axes = [k for k, _ in c.grids if _numeric(df, k)][:2]
    fig, a = plt.subplots(figsize=(7, 4))
    done = df[df["status"] == "converged"]
    t_all = done["steps_to_threshold"].to_numpy(float) * period
    bins = np.linspace(0, np.nanmax(t_all), 30) if np.isfinite(t_all).any() and np.nanmax(t_all) > 0 else 10
    for label, rows in _groups(c, df, axes):
        t = rows.loc[rows["status"] == "converged", "steps_to_threshold"].to_numpy(float) * period
        t = t[np.isfinite(t)]
        if t.size:
            a.hist(t, bins=bins, histtype="step", linewidth=1.5, label=f"{label} ({t.size})")
    a.set_xlabel("time to the threshold (s)")
    a.set_ylabel("runs")
    a.set_title(f"{c.name}: convergence time of the converged runs")
    if a.get_legend_handles_labels()[0]:
        a.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_sensitivity(c: Campaign, df, path: str) -> str | None:
    """Success rate against each numeric parameter (None: no numeric parameter)."""
    keys = [k for k in c.parameters if _numeric(df, k)]
    if not keys:
        return None
    axes = [k for k, _ in c.grids if _numeric(df, k)][:2]
    fig, ax = plt.subplots(1, len(keys), figsize=(4.5 * len(keys), 3.6), squeeze=False)
    for a, key in zip(ax.flat, keys):
        col = f"param:{key}"
        for label, rows in _groups(c, df, axes):
            if isinstance(c.parameters[key], Grid):
                bins = [(v, rows[rows[col] == v]) for v in sorted(set(rows[col]))]
            else:
                edges = np.unique(np.quantile(rows[col], np.linspace(0, 1, 11)))
                idx = np.clip(np.searchsorted(edges, rows[col], side="right") - 1, 0, len(edges) - 2)
                bins = [(0.5 * (edges[i] + edges[i + 1]), rows[idx == i]) for i in range(len(edges) - 1)]
            x, y, lo, hi = [], [], [], []
            for v, b in bins:
                if len(b):
                    k = int(succeeded(c, b).sum())
                    ci = success_interval(k, len(b))
                    x.append(v), y.append(k / len(b)), lo.append(k / len(b) - ci[0]), hi.append(ci[1] - k / len(b))
            a.errorbar(x, y, yerr=[lo, hi], marker="o", markersize=3, capsize=2, label=label)
        a.set_xlabel(key)
        a.set_ylabel("success rate")
        a.set_ylim(-0.05, 1.05)
        a.grid(alpha=0.3)
    ax.flat[0].legend(fontsize=7)
    fig.suptitle(f"{c.name}: sensitivity (95 % Clopper-Pearson intervals)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def write_plots(c: Campaign, df, out_dir: str, period: float) -> list[str]:
    """The figures of the runs that ran (a refused draw, ``bad_parameters``, is no failure)."""
    df = df[df["status"] != REFUSED]
    if not len(df):
        return []
    files = [plot_domain(c, df, os.path.join(out_dir, "domain.png")),
             plot_convergence_time(c, df, os.path.join(out_dir, "convergence_time.png"), period),
             plot_sensitivity(c, df, os.path.join(out_dir, "sensitivity.png"))]
    return [f for f in files if f]


__all__ = ["write_plots", "domain_rates", "cell_edges", "figure_domain", "plot_domain", "plot_convergence_time", "plot_sensitivity", "PLOT_FILES"]
