"""A campaign's ``report.html`` and its worst runs, re-run with their own reports.

A campaign keeps one row of numbers per run, not the run's folder.  So that the page can link
to real runs, the K worst runs (``drake-vs campaign --worst K``; :func:`worst_runs` says which)
are simulated again after the campaign, one after the other in the client process, as the
campaign's workers run them (``drake_vs.app.campaign.command.run_one``) but through the
ordinary run path writing a results folder (``drake-vs run``'s: the full diagram, its log,
summary, plots and ``report.html``) into ``worst/<label>-<run>/``.  A run's parameters
and seed follow from the campaign's master seed and the run's index alone, so the re-run is
that run; its own summary is shown beside the campaign's row (a fast path's row is the
batched stepper's, which agrees with the diagram to 1e-6, ``tests/app/campaign/``).

The page (built as compare's is, :mod:`drake_vs.app.output.multi_report`): the overall
success with its 95 % Clopper-Pearson interval, the success table per grid cell
(:func:`drake_vs.app.campaign.summary.table_rows`, table.md's rows), the plots
(``domain.png``, ``convergence_time.png``, ``sensitivity.png``) and the worst runs.
"""
from __future__ import annotations

import math
import os
import re
import shlex
import shutil

import numpy as np

from drake_vs.app.campaign.schema import Campaign
from drake_vs.app.campaign.summary import REFUSED, succeeded, success_rule, table_rows
from drake_vs.app.output import multi_report as page
from drake_vs.app.output.report import REPORT_NAME

#: the worst runs re-run by default (``--worst``)
WORST_DEFAULT = 3
#: the most ``--worst`` accepts (each is a whole diagram run, one after the other)
WORST_MAX = 50
#: the folder of the re-runs, in the campaign's ``--out``
WORST_DIR = "worst"
#: the final errors a run is ranked by when the campaign has no ``success:`` bounds: the first
#: the rows hold (the true image's first: what a robot's stop rule judges)
RANK_METRICS = ("final_true_pixel_error_norm", "final_pixel_error_norm", "final_image_error_rms",
                "final_error_norm", "final_position_error")
#: the campaign's files the page links, when present
FILES = ("summary.json", "table.md", "results.parquet", "campaign.yaml", "scenario.yaml")
#: the campaign's plots (:data:`drake_vs.app.campaign.plots.PLOT_FILES`) with their captions
CAPTIONS = {"domain.png": "convergence domain: the success rate over the first two numeric grids",
            "convergence_time.png": "time to the threshold of the converged runs",
            "sensitivity.png": "success rate against each numeric parameter (95 % Clopper-Pearson intervals)"}


def rank_by(c: Campaign, df) -> tuple[str, object]:
    """(words, score Series: larger is worse, NaN ranked worst) ranking the runs within the
    failed and the succeeded ones: the largest ratio of a ``success:`` metric to its bound,
    else the first of :data:`RANK_METRICS` the rows hold, else none (run order)."""
    if c.success:
        ratios = [df[m].astype(float) / bound if m in df else np.nan * df["run"] for m, bound in c.success]
        score = np.fmax.reduce([r.where(np.isfinite(r), np.inf) for r in ratios])
        return "the largest ratio of a success metric to its bound", score
    for m in RANK_METRICS:
        if m in df:
            v = df[m].astype(float)
            return m, v.where(np.isfinite(v), np.inf)
    return "run index (the campaign keeps no final error)", 0.0 * df["run"]


def worst_rule(c: Campaign, df) -> str:
    """What "worst" means for ``c``, in words (the page says it)."""
    by, _ = rank_by(c, df)
    return (f"the runs that ran (refused draws are not runs), those that did not succeed "
            f"({success_rule({'criterion': dict(c.success) or None})}) first, then by {by}, largest first "
            "(a missing or non-finite value counts as the largest), then by run index")


def worst_runs(c: Campaign, df, k: int) -> list[int]:
    """The indices of the ``k`` worst runs of the rows ``df`` (:func:`worst_rule`)."""
    if k <= 0 or not len(df):
        return []
    ran = df[df["status"] != REFUSED]
    if not len(ran):
        return []
    _, score = rank_by(c, ran)
    order = ran.assign(_ok=succeeded(c, ran).astype(bool), _score=score).sort_values(
        ["_ok", "_score", "run"], ascending=[True, False, True], kind="stable")
    return [int(i) for i in order["run"][:k]]


def folder_name(c: Campaign, run: int) -> str:
    """``<label>-<run>``: the run's grid cell labels made file-name safe, and its index."""
    labels = c.cell_labels(c.run_parameters(run)[0])
    text = "_".join(f"{v:g}" if isinstance(v, float) else str(v) for v in labels) or "run"
    slug = re.sub(r"[^A-Za-z0-9.+-]+", "_", text).strip("_")[:60] or "run"
    return f"{slug}-{run}"


def reproduce_command(c: Campaign, run: int) -> list[str]:
    """The ``drake-vs run`` command line of run ``run`` (its ``--set`` items)."""
    _, values, seed = c.run_parameters(run)
    cmd = ["drake-vs", "run", c.scenario_path]
    for item in c.overrides(values, seed):
        cmd += ["--set", item]
    return cmd


def rerun_worst(c: Campaign, df, out_dir: str, k: int, run) -> list[dict]:
    """Re-run the ``k`` worst runs into ``out_dir``/worst/ (the previous ``worst/`` removed
    first) with ``run(overrides, folder, command)``, which returns the run's row as the
    campaign's workers do (``drake_vs.app.campaign.command.run_one`` writing ``folder``).
    One plain entry per run: ``run``, ``cell``, the campaign row's ``status``, the re-run's
    ``rerun_status`` and ``rerun`` (its values of :func:`shown_metrics`), ``folder`` (relative;
    None when the re-run wrote no report: ``error`` says why) and ``command`` (to run it alone)."""
    shutil.rmtree(os.path.join(out_dir, WORST_DIR), ignore_errors=True)
    rows = df.set_index("run")
    out = []
    for i in worst_runs(c, df, k):
        _, values, seed = c.run_parameters(i)
        name = os.path.join(WORST_DIR, folder_name(c, i))
        argv = reproduce_command(c, i)
        row = run(c.overrides(values, seed), os.path.join(out_dir, name), argv[1:])   # provenance adds "drake-vs"
        wrote = os.path.isfile(os.path.join(out_dir, name, REPORT_NAME))
        out.append({"run": i, "cell": int(rows.at[i, "cell"]), "status": str(rows.at[i, "status"]),
                    "rerun_status": row.get("status"),
                    "rerun": {m: _plain_value(row.get(m)) for m in shown_metrics(c, df)},
                    "folder": name if wrote else None,
                    "error": None if wrote else str(row.get("message") or row.get("status")),
                    "command": shlex.join(argv)})
    return out


def shown_metrics(c: Campaign, df) -> list[str]:
    """The metrics the worst runs' table shows (campaign row and re-run): the first of
    :data:`RANK_METRICS` the rows hold and the ``success:`` metrics."""
    first = [m for m in RANK_METRICS if m in df][:1]
    return first + [m for m, _ in c.success if m not in first]


def _plain_value(v):
    """A JSON value: numpy scalars as Python's, non-finite numbers as None."""
    if isinstance(v, np.generic):
        v = v.item()
    return None if isinstance(v, float) and not math.isfinite(v) else v


def _worst_section(c: Campaign, df, worst: list[dict] | None) -> list[str]:
    out = ["<h2>Worst runs</h2>"]
    if not worst:
        out.append("<p>No run was re-run (<code>--worst 0</code>, or no run ran): a campaign keeps one row "
                   "of numbers per run, not its folder; <code>--worst K</code> re-runs the K worst.</p>")
        return out
    out.append(f"<p>Worst: {page.esc(worst_rule(c, df))}. Each was simulated again after the campaign "
               "through the ordinary run path (the full diagram, as <code>drake-vs run</code> with the "
               "command shown) from the campaign's seed and draws of that run; the link opens its own "
               "report. The campaign's row and the re-run's (the same metrics) are shown side by side.</p>")
    rows = df.set_index("run")
    keys = [k for k, _ in c.grids]
    drawn = [k for k in c.parameters if k not in keys]
    shown = shown_metrics(c, df)
    head = (["run"] + keys + drawn + ["status (campaign)"] + [f"{m} (campaign)" for m in shown]
            + ["status (re-run)"] + [f"{m} (re-run)" for m in shown] + ["report"])
    body = []
    for e in worst:
        i = e["run"]
        row = rows.loc[i]
        cells = [page.text_cell(i)]
        cells += [page.value_cell(_plain_value(row[f"param:{k}"])) for k in keys + drawn]
        cells += [page.status_cell(e["status"])] + [page.value_cell(_plain_value(row[m])) for m in shown]
        cells += [page.status_cell(e["rerun_status"]) if e["folder"] else page.text_cell(e["error"] or "—")]
        cells += [page.value_cell(e["rerun"].get(m)) for m in shown]
        cells += [page.link_cell(f"{e['folder']}/{REPORT_NAME}" if e["folder"] else None,
                                 e["folder"] or "not written")]
        body.append(cells)
    commands = [f"<li>run {e['run']}: <code>{page.esc(e['command'])}</code></li>" for e in worst]
    return out + page.table(head, body) + ["<p>Each of them alone:</p>", "<ul>", *commands, "</ul>"]


def render_body(c: Campaign, summary: dict, df, out_dir: str, plan_label: str = "") -> list[str]:
    """The campaign page's HTML lines (its summary ``summary``, its rows ``df``, the worst
    runs ``summary["worst"]`` re-run into ``out_dir``)."""
    o = summary["overall"]
    out = [f"<p>{summary['rows']} rows of {summary['runs']} runs"
           + (f", run on {page.esc(plan_label)}" if plan_label else "") + "; success: "
           + page.esc(success_rule(summary)) + "; "
           + ("paired starts (every cell the same draws)" if c.paired else "independent draws per run") + ".</p>"]
    if o:
        rate = "n/a" if o["success_rate"] is None else f"{100 * o['success_rate']:.1f} %"
        out.append(f"<p>Succeeded: <b>{o['succeeded']} of {o['ran']}</b> runs that ran ({rate}; 95 % "
                   f"Clopper-Pearson interval {100 * o['ci95'][0]:.1f}–{100 * o['ci95'][1]:.1f} %); "
                   f"{o['refused']} refused (bad_parameters, not run). Statuses: "
                   + page.esc(", ".join(f"{k} {v}" for k, v in summary["statuses"].items())) + ".</p>")
    files = page.existing(out_dir, FILES)
    if files:
        out.append(page.file_links(files))
    head, rows = table_rows(c, summary)
    out += ["<h2>Success by grid cell</h2>",
            "<p>Success with its exact 95 % Clopper-Pearson interval (table.md); medians over the runs "
            "that succeeded.</p>",
            *page.table(head, [[page.text_cell(v) for v in r] for r in rows])]
    figures = page.figures(out_dir, list(CAPTIONS.items()))
    if figures:
        out += ["<h2>Plots</h2>", *figures]
    return out + _worst_section(c, df, summary.get("worst"))


def render_report(c: Campaign, summary: dict, df, out_dir: str, plan_label: str = "") -> str:
    """The campaign's ``report.html``, as text (see :func:`render_body`)."""
    return page.render_page(f"drake-vs campaign: {c.name}", render_body(c, summary, df, out_dir, plan_label))


__all__ = ["WORST_DEFAULT", "WORST_MAX", "WORST_DIR", "rank_by", "worst_rule", "worst_runs", "folder_name",
           "reproduce_command", "rerun_worst", "shown_metrics", "render_body", "render_report"]
