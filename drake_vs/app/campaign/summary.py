"""A campaign's summary: the success rate overall and per grid cell, with its 95 %
Clopper-Pearson interval (SciPy's ``binomtest``), of the runs that ran: a draw the scenario
refused (status ``bad_parameters``) is counted as ``refused``, not as a failure.  A run
succeeds when its status is ``converged``, or, with the campaign's ``success:`` criterion,
when each named metric is at most its bound.  Per cell also the medians a protocol's table
reports: final pose errors and steps of the runs that succeeded, and milliseconds per step
(the cell's wall time over its steps, of all that ran); :func:`results_table` writes them as Markdown."""
from __future__ import annotations

import numpy as np

from drake_vs.app.campaign.schema import Campaign


def _plain(v):
    """A JSON value of a grid cell's parameter (numpy scalars from Parquet as Python numbers)."""
    if isinstance(v, np.generic):
        v = v.item()
    return v if isinstance(v, (int, float, str)) and not isinstance(v, bool) else str(v)


def success_interval(k: int, n: int, level: float = 0.95) -> tuple[float, float]:
    """Clopper-Pearson interval of a success rate k / n (SciPy's binomtest)."""
    from scipy.stats import binomtest
    ci = binomtest(k, n).proportion_ci(confidence_level=level, method="exact")
    return float(ci.low), float(ci.high)


#: the status of a run the scenario refused (not simulated)
REFUSED = "bad_parameters"


def succeeded(c: Campaign, rows):
    """The boolean Series: which rows succeeded (see the module docstring)."""
    ran = rows["status"] != REFUSED
    if not c.success:
        return ran & (rows["status"] == "converged")
    ok = ran.copy()
    for m, bound in c.success:
        v = rows[m].astype(float) if m in rows else np.nan
        ok &= np.isfinite(v) & (v <= bound)
    return ok


def _median(rows, key: str):
    if key not in rows or not len(rows):
        return None
    v = rows[key].astype(float)
    v = v[np.isfinite(v)]
    return float(np.median(v)) if len(v) else None


#: the medians of a cell (key in the summary, metric), over the runs that succeeded
MEDIANS = (("median_final_position_error", "final_position_error"),
           ("median_final_rotation_error_deg", "final_rotation_error_deg"),
           ("median_final_error_norm", "final_error_norm"), ("median_steps", "steps"))


def summarize(c: Campaign, df) -> dict:
    """Success rate overall and per grid cell, with 95 % intervals: ``succeeded`` of ``ran``
    (``runs`` rows less the ``refused`` ones; rate None when none ran); ``converged``: the
    runs whose status is converged; ``criterion``: the ``success:`` bounds (null: status)."""
    def rate(rows) -> dict:
        refused = int((rows["status"] == REFUSED).sum()) if len(rows) else 0
        n = len(rows) - refused
        ok = succeeded(c, rows) if n else None
        k = int(ok.sum()) if n else 0
        lo, hi = success_interval(k, n) if n else (0.0, 1.0)
        out = {"runs": len(rows), "ran": n, "refused": refused,
               "converged": int((rows["status"] == "converged").sum()) if n else 0, "succeeded": k,
               "success_rate": k / n if n else None, "ci95": [lo, hi]}
        good = rows[ok] if n else rows.iloc[:0]
        out.update({name: _median(good, m) for name, m in MEDIANS})
        ran = rows[rows["status"] != REFUSED]
        if n and "wall_time_s" in ran and "steps" in ran:    # the cell's wall time over its steps
            wall, steps = ran["wall_time_s"].astype(float), ran["steps"].astype(float)
            ok = np.isfinite(wall) & np.isfinite(steps)
            out["ms_per_step"] = float(1e3 * wall[ok].sum() / steps[ok].sum()) if steps[ok].sum() > 0 else None
        else:
            out["ms_per_step"] = None
        return out
    grid_keys = [f"param:{k}" for k, _ in c.grids]
    cells = []
    if len(df) and grid_keys:
        for cell, rows in df.groupby("cell", sort=True):
            entry = {k.removeprefix("param:"): _plain(rows[k].iloc[0]) for k in grid_keys}
            entry.update(rate(rows))
            cells.append(entry)
    statuses = {str(k): int(v) for k, v in df["status"].value_counts().items()} if len(df) else {}
    return {"campaign": c.name, "runs": c.n_selected, "rows": int(len(df)), "statuses": statuses,
            "criterion": dict(c.success) or None, "paired": c.paired, "only": list(c.only) or None,
            "overall": rate(df) if len(df) else None, "cells": cells}


def _fmt(v, scale: float = 1.0, digits: int = 2) -> str:
    return "n/a" if v is None else f"{v * scale:.{digits}f}"


def success_rule(summary: dict) -> str:
    """The campaign's success rule in words: ``status converged`` or the ``success:`` bounds."""
    crit = summary["criterion"]
    return "status converged" if not crit else " and ".join(f"{m} <= {b:g}" for m, b in crit.items())


def table_rows(c: Campaign, summary: dict) -> tuple[list[str], list[list[str]]]:
    """(header, rows) of the success table, as text: one row per grid cell (else one overall
    row): the cell's grid values, ``succeeded/ran (rate %)``, the 95 % Clopper-Pearson
    interval in %, the refused draws and the medians (table.md and the campaign's page)."""
    grid_keys = [k for k, _ in c.grids]
    head = (grid_keys or ["runs"]) + ["success", "95 % CI", "refused", "median final error (mm)",
                                      "median final error (deg)", "median steps", "ms per step"]
    entries = summary["cells"] if grid_keys else ([dict(summary["overall"], runs="all")] if summary["overall"] else [])
    rows = []
    for e in entries:
        rate = "n/a" if e["success_rate"] is None else f"{e['succeeded']}/{e['ran']} ({100 * e['success_rate']:.1f} %)"
        ci = f"{100 * e['ci95'][0]:.1f}-{100 * e['ci95'][1]:.1f} %"
        rows.append([str(e[k]) for k in grid_keys or ["runs"]]
                    + [rate, ci, str(e["refused"]), _fmt(e["median_final_position_error"], 1e3),
                       _fmt(e["median_final_rotation_error_deg"], 1, 3), _fmt(e["median_steps"], 1, 0),
                       _fmt(e["ms_per_step"])])
    return head, rows


def results_table(c: Campaign, summary: dict) -> str:
    """The summary as a Markdown table: one row per grid cell (else one overall row)."""
    head, rows = table_rows(c, summary)
    lines = [f"# {c.name}", "", f"{summary['rows']} rows of {summary['runs']} runs; success: {success_rule(summary)}; "
             + ("paired starts (every cell the same draws)" if c.paired else "independent draws per run"), "",
             "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(lines) + "\n"


__all__ = ["success_interval", "summarize", "succeeded", "success_rule", "table_rows", "results_table", "REFUSED"]
