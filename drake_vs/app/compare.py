"""``drake-vs compare``: one scenario under several schemes, a table and overlaid plots, and
``report.html``, the schemes side by side, each linking to its own run's report
(:mod:`drake_vs.app.output.multi_report`)."""
from __future__ import annotations

import copy
import csv
import json
import math
import os

import numpy as np

from drake_vs.app import runner, builders as setup
from drake_vs.app.output import folder as output, formatting, multi_report, plots
from drake_vs.app.scenario.loader import Scenario, ScenarioError, scheme_kinds, scheme_name, validate
from drake_vs.core.scheme_blocks import CONSTRAINABLE, ConstrainedLaw

#: Columns of comparison.csv / comparison.md, in order.
METRICS = ("scheme", "status", "steps_to_threshold", "final_pixel_error_norm", "camera_path_length",
           "max_retreat", "min_border_distance_px", "left_image", "min_joint_margin_rad", "wall_ms_per_step",
           "solve_ms_median")


def metrics(sc: Scenario, result: runner.RunResult) -> dict:
    """The comparison row of one run (docs/schemes.md describes each column)."""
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
            "left_image": bool((visible < 0.5).any()),
            # the robot's closest approach to a joint position limit (rad)
            "min_joint_margin_rad": s.get("limits", {}).get("min_position_margin_rad"),
            # the run's wall time (build and simulation) per servo step, and a constrained
            # law's median solve time
            "wall_ms_per_step": 1e3 * s["provenance"]["wall_time_s"] / max(s["steps"], 1),
            "solve_ms_median": s.get("constrained", {}).get("solve_ms_median")}


#: the image-space threshold compare judges every scheme by when the scenario names none (px)
DEFAULT_PIXEL_THRESHOLD = 0.5


def pixel_threshold(sc: Scenario, override: float | None = None) -> tuple[float, str]:
    """(threshold, where it came from): the pixel error norm ||uv - uv*|| (px) every
    scheme is judged by: ``override``; else the scenario's ``stop.pixel_error_threshold``;
    else its point-IBVS task threshold ``stop.error_threshold`` in pixels (normalised
    units: times the mean focal length); else :data:`DEFAULT_PIXEL_THRESHOLD`."""
    if override is not None:
        if not (math.isfinite(override) and 0 < override <= 1e4):
            raise ScenarioError(f"--pixel-threshold: must be a number in (0, 1e4] px, got {override}")
        return float(override), "--pixel-threshold"
    if sc.stop.pixel_error_threshold is not None:
        return float(sc.stop.pixel_error_threshold), "stop.pixel_error_threshold"
    if sc.stop.error_threshold is not None:
        if sc.servo.units == "pixels":
            return float(sc.stop.error_threshold), "stop.error_threshold (pixel units)"
        f = 0.5 * (sc.camera.fx + sc.camera.fy)
        return (float(sc.stop.error_threshold) * f,
                f"stop.error_threshold {sc.stop.error_threshold:g} x mean focal length {f:g} px")
    return DEFAULT_PIXEL_THRESHOLD, "the default"


def criterion(sc: Scenario, threshold: float, source: str) -> str:
    """One sentence saying how compare judged the schemes (printed above the table)."""
    image = "the tag's true image" if sc.is_robot else "the image"
    settle = sc.stop.settle_steps
    held = "" if settle == 1 else f" on {settle} consecutive samples"
    return (f"Every scheme is judged by the same image-space criterion: converged when "
            f"||uv - uv*|| <= {threshold:.4g} px in {image}{held} (from {source}; task-unit "
            f"thresholds are not used: their units differ per scheme).")


def compare(sc: Scenario, schemes: list[str], out_dir: str | None = None,
            pixel_threshold_px: float | None = None, command: list[str] | None = None,
            progress=None) -> list[dict]:
    """Run ``sc`` under each scheme, each judged by one pixel threshold
    (:func:`pixel_threshold`); write the table and plots into ``out_dir`` (written whole
    at the end, :mod:`drake_vs.app.output.folder`)."""
    if scheme_name(sc.servo.scheme) == "photometric" or "photometric" in schemes:
        raise ScenarioError("--schemes: compare judges schemes on the target's points in the image; "
                            "photometric VS has none (compare its variants by running them: "
                            "docs/direct_vs.md)")
    threshold, source = pixel_threshold(sc, pixel_threshold_px)
    how = criterion(sc, threshold, source)
    sc = copy.deepcopy(sc)
    sc.stop.error_threshold = None
    sc.stop.pixel_error_threshold = threshold
    if not schemes:
        raise ScenarioError(f"--schemes: no scheme given (known: {', '.join(scheme_kinds())})")
    for name in schemes:
        if name not in scheme_kinds():
            raise ScenarioError(f"--schemes: unknown scheme '{name}' (known: {', '.join(scheme_kinds())})")
    if len(set(schemes)) != len(schemes):
        raise ScenarioError(f"--schemes: a scheme is named twice ({', '.join(schemes)})")
    if out_dir is None:
        return _compare(sc, schemes, None, how, command, progress)
    with output.staged(out_dir) as stage:
        return _compare(sc, schemes, stage, how, command, progress)


def _compare(sc: Scenario, schemes: list[str], out_dir: str | None, how: str,
             command: list[str] | None, progress) -> list[dict]:
    rows, runs = [], []
    for i, name in enumerate(schemes):
        variant = copy.deepcopy(sc)
        kind = scheme_kinds()[name]   # the scenario's own settings when it is that scheme
        own = sc.servo.scheme
        wrapped = getattr(own, "scheme", None) if isinstance(own, ConstrainedLaw) else None
        if isinstance(wrapped, kind):           # the scheme a constrained scenario wraps
            variant.servo.scheme = copy.deepcopy(wrapped)
        elif issubclass(kind, ConstrainedLaw) and not isinstance(own, kind):
            # a constrained law around the scenario's scheme (when it wraps that kind)
            inner = copy.deepcopy(wrapped if wrapped is not None else own)
            variant.servo.scheme = kind(scheme=inner) if isinstance(inner, CONSTRAINABLE) else kind()
        elif not isinstance(own, kind):
            variant.servo.scheme = kind()
            if sc.is_robot and hasattr(variant.servo.scheme, "pose"):
                variant.servo.scheme.pose = "pnp"       # a robot estimates the pose
        validate(variant)
        sub = None if out_dir is None else os.path.join(out_dir, name)
        report = None if progress is None else progress.simulation(f"[{i + 1}/{len(schemes)}] {name}")
        result = runner.run(scenario=variant, out_dir=sub, make_plots=sub is not None, command=command,
                            progress=report)
        rows.append(metrics(variant, result))
        runs.append((name, result))
    if out_dir is not None:
        _write_table(out_dir, rows, how)
        plots.plot_comparison(out_dir, runs, setup.make_camera(sc), setup.target_points_W(sc),
                              setup.goal_pixels(sc),
                              threshold_px=sc.stop.pixel_error_threshold)
        multi_report.write_compare_report(out_dir, sc.name, how, rows,
                                          {name: result.summary for name, result in runs})
    return rows


def _write_table(out_dir: str, rows: list[dict], how: str) -> None:
    with open(os.path.join(out_dir, "comparison.csv"), "w", newline="", encoding="utf-8") as f:
        w = csv.DictWriter(f, fieldnames=METRICS)
        w.writeheader()
        w.writerows(rows)
    with open(os.path.join(out_dir, "comparison.json"), "w", encoding="utf-8") as f:
        json.dump({"criterion": how, "rows": rows}, f, indent=2)
    with open(os.path.join(out_dir, "comparison.md"), "w", encoding="utf-8") as f:
        f.write(how + "\n\n" + format_table(rows) + "\n")


def format_table(rows: list[dict]) -> str:
    """The rows as a Markdown table, figures as :mod:`drake_vs.app.output.formatting` writes them."""
    def fmt(v):
        return formatting.measured(v, missing="—") if v is None or isinstance(v, (bool, int, float)) else str(v)
    lines = ["| " + " | ".join(METRICS) + " |", "|" + "---|" * len(METRICS)]
    lines += ["| " + " | ".join(fmt(r[m]) for m in METRICS) + " |" for r in rows]
    return "\n".join(lines)
