"""``drake-vs compare``: one scenario under several schemes, a table and overlaid plots."""
from __future__ import annotations

import copy
import csv
import json
import math
import os

import numpy as np

from drake_vs.app import output, runner, builders as setup
from drake_vs.app.scenario import SCHEMES, Scenario, ScenarioError, scheme_name, validate

#: Columns of comparison.csv / comparison.md, in order.
METRICS = ("scheme", "status", "steps_to_threshold", "final_pixel_error_norm", "camera_path_length",
           "max_retreat", "min_border_distance_px", "left_image")


def metrics(sc: Scenario, result: runner.RunResult) -> dict:
    """The comparison row of one run (see the README for each column)."""
    log = result.log
    camera = setup.make_camera(sc)
    n = sum(1 for k in log if k.startswith("u") and k[1:].isdigit())
    uv = np.stack([np.column_stack([log[f"u{i}"], log[f"v{i}"]]) for i in range(n)], axis=1)
    border = camera.border_distance(uv)
    depth = np.column_stack([log[f"depth{i}"] for i in range(n)])
    _, Z_star = setup.desired_features(sc)
    ref = max(float(np.mean(depth[0])), float(np.mean(Z_star)) if Z_star is not None else -math.inf)
    visible = np.column_stack([log[f"visible{i}"] for i in range(n)])
    s = result.summary
    return {"scheme": scheme_name(sc.servo.scheme), "status": s["status"], "steps_to_threshold": s["steps_to_threshold"],
            "final_pixel_error_norm": s["final_pixel_error_norm"],
            "camera_path_length": s["camera_path_length"],
            "max_retreat": float(max(0.0, np.nanmax(depth.mean(axis=1)) - ref)),
            "min_border_distance_px": float(np.nanmin(border)) if np.isfinite(border).any() else None,
            "left_image": bool((visible < 0.5).any())}


def compare(sc: Scenario, schemes: list[str], out_dir: str | None = None) -> list[dict]:
    """Run ``sc`` under each scheme; write the table and plots into ``out_dir`` (written
    whole at the end, :mod:`drake_vs.app.output`)."""
    if not schemes:
        raise ScenarioError(f"--schemes: no scheme given (known: {', '.join(SCHEMES)})")
    for name in schemes:
        if name not in SCHEMES:
            raise ScenarioError(f"--schemes: unknown scheme '{name}' (known: {', '.join(SCHEMES)})")
    if len(set(schemes)) != len(schemes):
        raise ScenarioError(f"--schemes: a scheme is named twice ({', '.join(schemes)})")
    if out_dir is None:
        return _compare(sc, schemes, None)
    with output.staged(out_dir) as stage:
        return _compare(sc, schemes, stage)


def _compare(sc: Scenario, schemes: list[str], out_dir: str | None) -> list[dict]:
    rows, runs = [], []
    for name in schemes:
        variant = copy.deepcopy(sc)
        kind = SCHEMES[name]          # the scenario's own settings when it is that scheme
        if not isinstance(sc.servo.scheme, kind):
            variant.servo.scheme = kind()
        validate(variant)
        sub = None if out_dir is None else os.path.join(out_dir, name)
        result = runner.run(scenario=variant, out_dir=sub, make_plots=sub is not None)
        rows.append(metrics(variant, result))
        runs.append((name, result))
    if out_dir is not None:
        _write_table(out_dir, rows)
        from drake_vs.app import plots
        plots.plot_comparison(out_dir, runs, setup.make_camera(sc), setup.target_points_W(sc),
                              setup.make_camera(sc).unnormalize(setup.desired_features(sc)[0]))
    return rows


def _write_table(out_dir: str, rows: list[dict]) -> None:
    with open(os.path.join(out_dir, "comparison.csv"), "w", newline="", encoding="utf-8") as f:
        w = csv.DictWriter(f, fieldnames=METRICS)
        w.writeheader()
        w.writerows(rows)
    with open(os.path.join(out_dir, "comparison.json"), "w", encoding="utf-8") as f:
        json.dump(rows, f, indent=2)
    with open(os.path.join(out_dir, "comparison.md"), "w", encoding="utf-8") as f:
        f.write(format_table(rows) + "\n")


def format_table(rows: list[dict]) -> str:
    def fmt(v):
        if v is None:
            return "—"
        if isinstance(v, bool):
            return "yes" if v else "no"
        if isinstance(v, float):
            return f"{v:.4g}"
        return str(v)
    lines = ["| " + " | ".join(METRICS) + " |", "|" + "---|" * len(METRICS)]
    lines += ["| " + " | ".join(fmt(r[m]) for m in METRICS) + " |" for r in rows]
    return "\n".join(lines)
