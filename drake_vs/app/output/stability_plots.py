"""Plots of the sampled loop's stability (matplotlib, Agg backend: no display).

* :func:`plot_stability`: λT_max versus the delay, and the closed-loop poles at the configured gain;
* :func:`plot_root_locus`: python-control's root locus of the sampled open loop with the unit
  circle, the poles at the configured gain and at the bound;
* :func:`plot_bode`: python-control's Bode plot of the sampled open loop with the gain and
  phase margins marked;
* :func:`write_stability_plots`: the three, as stability.png, root_locus.png and bode.png.

The analysis itself is :mod:`drake_vs.core.stability` (no plotting there).
"""
from __future__ import annotations

import math
import os
import warnings

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from drake_vs.core import stability  # noqa: E402
from drake_vs.core.stability import StabilityReport  # noqa: E402

STABILITY_PLOT_FILES = ("stability.png", "root_locus.png", "bode.png")


def _save(fig, path: str) -> str:
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def _fmt(z: complex) -> str:
    return f"{z.real:.3g}" if z.imag == 0 else f"{z.real:.3g}{z.imag:+.3g}i"


def _loop_formula(d: int, f: float) -> str:
    return f"λTμ·z^-{d}/(z−1)" if f == 0 else f"λTμ·({1 - f:.3g}z+{f:.3g})/(z^{d + 1}(z−1))"


def _real_modes(report: StabilityReport) -> list[tuple[int, float]]:
    """(index, μ) of the modes with a real μ: python-control's systems have real coefficients."""
    return [(j, float(m.mu.real)) for j, m in enumerate(report.modes) if m.mu.imag == 0]


def plot_stability(report: StabilityReport, path: str, d_max: int = 6) -> str:
    """Two panels saved as PNG: λT_max versus delay, and the closed-loop poles at the configured gain."""
    d_max = max(int(d_max), report.d)
    ds = np.arange(d_max + 1)
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(11, 4.8))
    a1.plot(ds, [stability.max_stable_gain_closed_form(int(k)) for k in ds], "-", color="0.3",
            label="2 sin(π/(2(2d+1))), μ=1, τ=0")
    for j, m in enumerate(report.modes):
        mu = m.mu.real if m.mu.imag == 0 else m.mu
        a1.plot(ds, [stability.max_stable_gain(int(k), mu, report.tau_fraction) for k in ds], "o", mfc="none",
                color=f"C{j}", label=f"numeric, μ={_fmt(m.mu)}, τ/T={report.tau_fraction:.2f}")
    a1.plot([report.d + report.tau_fraction], [report.g], "*", ms=14, color="red",
            label=f"configured λT={report.g:.3g} at d={report.d}+{report.tau_fraction:.2f}")
    a1.set_xlabel("delay d (samples)")
    a1.set_ylabel("λT_max")
    a1.set_title("Stability bound on λT versus delay")
    a1.set_yscale("log")
    a1.grid(alpha=0.3, which="both")
    a1.legend(fontsize=7)

    w = np.linspace(0, 2 * np.pi, 400)
    a2.plot(np.cos(w), np.sin(w), "k-", lw=1, label="unit circle")
    for j, m in enumerate(report.modes):
        a2.plot(m.poles.real, m.poles.imag, "x", ms=9, mew=2, color=f"C{j}",
                label=f"μ={_fmt(m.mu)}: ρ={m.radius:.3f}")
    a2.axhline(0, color="0.7", lw=0.5)
    a2.axvline(0, color="0.7", lw=0.5)
    a2.set_aspect("equal")
    lim = max(1.15, 1.1 * max(float(np.max(np.abs(m.poles))) for m in report.modes))
    a2.set_xlim(-lim, lim)
    a2.set_ylim(-lim, lim)
    a2.set_xlabel("Re z")
    a2.set_ylabel("Im z")
    a2.set_title(f"Closed-loop poles, λT={report.g:.3g}, d={report.d}, τ/T={report.tau_fraction:.2f}")
    a2.grid(alpha=0.3)
    a2.legend(fontsize=7, loc="upper left")
    return _save(fig, path)


def plot_root_locus(report: StabilityReport, path: str, gain_range: float = 1.6) -> str:
    """Root locus of the sampled open loop L(z) = k ((1−f) z + f) / (z^(d+1) (z − 1)), k = λTμ,
    by :func:`control.root_locus_map` for k from 0 to ``gain_range`` times the bound; the
    unit circle, the poles at the configured gain of each real mode (k = λTμ) and at the bound.
    Complex-μ modes are not on this (real-gain) locus: their poles are in stability.png."""
    control = stability.python_control()

    d, f = report.d, report.tau_fraction
    L1 = stability.open_loop(1.0, d, 1.0, f, report.T)
    k_max = stability.max_stable_gain(d, 1.0, f)
    gains = np.unique(np.concatenate([np.linspace(0.0, gain_range * k_max, 800), [k_max]]))
    rl = control.root_locus_map(L1, gains=gains)
    fig, ax = plt.subplots(figsize=(6.4, 6.0))
    cplt = rl.plot(ax=ax)
    # python-control's lines per system: open-loop poles, zeros, loci (labelled by the system name)
    for group, name in zip(np.ravel(cplt.lines), ("open-loop poles", "open-loop zeros", "root locus")):
        for k, line in enumerate(group):
            line.set_label(name if k == 0 else "_nolegend_")
    w = np.linspace(0, 2 * np.pi, 400)
    ax.plot(np.cos(w), np.sin(w), "k-", lw=1, label="unit circle")
    bound = stability.control_closed_loop_poles(stability.open_loop(k_max, d, 1.0, f, report.T))
    ax.plot(bound.real, bound.imag, "D", ms=7, mfc="none", mec="k",
            label=f"at the bound λTμ = {k_max:.4g}")
    for j, mu in _real_modes(report):
        p = stability.control_closed_loop_poles(stability.open_loop(report.g, d, mu, f, report.T))
        ax.plot(p.real, p.imag, "*", ms=13, color=f"C{j + 1}",
                label=f"configured λT={report.g:.3g}, μ={mu:.3g}: ρ={float(np.max(np.abs(p))):.3f}")
    ax.axhline(0, color="0.7", lw=0.5)
    ax.axvline(0, color="0.7", lw=0.5)
    lim = max(1.2, 1.05 * float(np.nanmax(np.abs(rl.loci[np.isfinite(rl.loci)]))) if rl.loci.size else 1.2)
    lim = min(lim, 2.5)
    ax.set_xlim(-lim, lim)
    ax.set_ylim(-lim, lim)
    ax.set_aspect("equal")
    ax.set_xlabel("Re z")
    ax.set_ylabel("Im z")
    ax.set_title(f"Root locus of L(z) = {_loop_formula(d, f)}, d={d}, f=τ/T={f:.2f}\n"
                 f"(python-control; gain 0 → {gain_range:g}× the bound)", fontsize=9)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="upper left")
    return _save(fig, path)


def plot_bode(report: StabilityReport, path: str) -> str:
    """Bode plot (:func:`control.bode_plot`) of the sampled open loop at the configured gain, one
    curve per real mode, up to the Nyquist frequency π/T, with python-control's gain and
    phase margins (:func:`drake_vs.core.stability.control_margins`) marked."""
    control = stability.python_control()

    d, f, T = report.d, report.tau_fraction, report.T
    w_nyq = math.pi / T
    omega = np.geomspace(1e-3 * w_nyq, w_nyq * (1 - 1e-9), 800)
    modes = _real_modes(report) or [(0, 1.0)]
    systems = [stability.open_loop(report.g, d, mu, f, T) for _, mu in modes]
    with warnings.catch_warnings():  # the frequency response starts near the pole z = 1
        warnings.simplefilter("ignore", RuntimeWarning)
        cplt = control.bode_plot(systems, omega, display_margins=False,
                                 label=[f"μ={mu:.3g}" for _, mu in modes], title="")
    fig = cplt.figure
    fig.set_size_inches(8.0, 6.4)
    a_mag, a_ph = cplt.axes[0, 0], cplt.axes[1, 0]
    lines = []
    for (j, mu), L in zip(modes, systems):
        cm = stability.control_margins(L)
        k = modes.index((j, mu))
        color, lw = f"C{k}", max(1.0, 3.0 - 1.2 * k)     # shared crossovers: the first one shows
        if math.isfinite(cm.phase_crossover):
            mag = abs(complex(np.asarray(L(np.exp(1j * cm.phase_crossover * T))).ravel()[0]))
            a_mag.vlines(cm.phase_crossover, mag, 1.0, color=color, lw=lw)
            for a in (a_mag, a_ph):
                a.axvline(cm.phase_crossover, color=color, ls=":", lw=1)
        if math.isfinite(cm.gain_crossover):
            a_ph.vlines(cm.gain_crossover, -180.0, -180.0 + cm.phase_margin, color=color, lw=lw)
            for a in (a_mag, a_ph):
                a.axvline(cm.gain_crossover, color=color, ls="--", lw=1)
        ours = stability.max_stable_gain(d, mu, f) / report.g
        lines.append(f"μ={mu:.3g}: Gm {cm.gain_margin:.4g} at {cm.phase_crossover:.4g} rad/s"
                     + (" (Nyquist)" if cm.nyquist_point else "")
                     + f", Pm {cm.phase_margin:.3g}° at {cm.gain_crossover:.4g} rad/s; ours g_max/g = {ours:.4g}")
    a_mag.axhline(1.0, color="0.4", lw=0.8)
    a_ph.axhline(-180.0, color="0.4", lw=0.8)
    for a in (a_mag, a_ph):
        a.axvline(w_nyq, color="k", lw=0.8, ls="-.")
        a.grid(alpha=0.3, which="both")
    a_mag.set_title(f"Bode plot of L(z) = {_loop_formula(d, f)}, λT={report.g:.3g}, d={d}, "
                    f"f={f:.2f}; Nyquist π/T = {w_nyq:.4g} rad/s\n" + "\n".join(lines), fontsize=8)
    return _save(fig, path)


def write_stability_plots(report: StabilityReport, out_dir: str, d_max: int = 6) -> dict[str, str]:
    """stability.png, root_locus.png and bode.png in ``out_dir`` (created if missing); name -> path."""
    os.makedirs(out_dir, exist_ok=True)
    paths = {name: os.path.join(out_dir, name) for name in STABILITY_PLOT_FILES}
    plot_stability(report, paths["stability.png"], d_max=d_max)
    plot_root_locus(report, paths["root_locus.png"])
    plot_bode(report, paths["bode.png"])
    return paths
