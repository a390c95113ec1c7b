"""Turning a simulation into ``log.csv`` and ``summary.json`` (columns documented in docs/outputs.md)."""
from __future__ import annotations

import csv
import json
import math

import numpy as np

from drake_vs.core import se3
from drake_vs.core.camera import CameraIntrinsics
from drake_vs.systems.servo_controller import DIAGNOSTIC_NAMES


def log_table(records: dict[str, np.ndarray], camera: CameraIntrinsics, desired_xy: np.ndarray,
              diagnostic_names: list[str], *, feature_camera: CameraIntrinsics | None = None,
              law_camera: CameraIntrinsics | None = None,
              goal_uv: np.ndarray | None = None) -> tuple[list[str], np.ndarray]:
    """(column names, rows) of ``log.csv``: one row per servo step.

    ``camera``: the true camera (``true_features`` -> pixels); ``feature_camera``: the one
    that turns the logged ``features`` into the measured pixels (default ``camera``);
    ``desired_xy``: the law's goal features; ``goal_uv``: the true goal pixels (default the
    law's goal through ``camera``).  With ``law_camera`` (the law's model, when it is not
    the true camera) the column ``law_pixel_error_norm`` is the error the law sees: the
    measured pixels against its goal through its model."""
    t = records["t"]
    N = len(t)
    n = records["depths"].shape[1]
    pose = records["pose"]
    X = [se3.pose_from_vector(p) for p in pose]
    position = np.array([x.translation() for x in X]).reshape(N, 3)
    rotvec = np.array([se3.theta_u(x.rotation()) for x in X]).reshape(N, 3)
    diag = records["diagnostics"]
    names = diagnostic_names
    uv = (feature_camera or camera).unnormalize(records["features"].reshape(N, n, 2)).reshape(N, 2 * n)
    uv_star = (camera.unnormalize(desired_xy) if goal_uv is None else np.asarray(goal_uv, float)).reshape(-1)
    pixel_error = np.linalg.norm(uv - uv_star, axis=1)
    cols = {"t": t, "step": np.arange(N), "error_norm": diag[:, names.index("error_norm")]}
    if n:                       # a task with points (not photometric)
        cols["pixel_error_norm"] = pixel_error
    if n and law_camera is not None:
        cols["law_pixel_error_norm"] = np.linalg.norm(uv - law_camera.unnormalize(desired_xy).reshape(-1), axis=1)
    for name in _task_diagnostics(names):   # e.g. image_error_rms (photometric)
        cols[name] = diag[:, names.index(name)]
    if "true_features" in records:
        uv_true_all = camera.unnormalize(records["true_features"].reshape(N, n, 2)).reshape(N, 2 * n)
        cols["true_pixel_error_norm"] = np.linalg.norm(uv_true_all - uv_star, axis=1)
    for i, c in enumerate(("vx", "vy", "vz", "wx", "wy", "wz")):
        cols[c] = records["twist"][:, i]
    for i, c in enumerate("xyz"):
        cols[f"X_WC_{c}"] = position[:, i]
    for i, c in enumerate("xyz"):
        cols[f"X_WC_r{c}"] = rotvec[:, i]
    for name in names:
        if name.startswith("e") and name[1:].isdigit():
            cols[name] = diag[:, names.index(name)]
    for i in range(n):
        cols[f"u{i}"] = uv[:, 2 * i]
        cols[f"v{i}"] = uv[:, 2 * i + 1]
    true_depths = records.get("true_depths", records["depths"])
    for i in range(n):
        cols[f"depth{i}"] = true_depths[:, i]
    if "true_depths" in records:                       # robot: the depth image's reading
        for i in range(n):
            cols[f"depth_measured{i}"] = records["depths"][:, i]
    for i in range(n):                                 # (a custom law may not report it)
        name = f"depth_used{i}"
        cols[name] = diag[:, names.index(name)] if name in names else np.full(N, np.nan)
    if "true_features" in records:                     # robot: analytic projection (ground truth)
        uv_true = camera.unnormalize(records["true_features"].reshape(N, n, 2)).reshape(N, 2 * n)
        for i in range(n):
            cols[f"u_true{i}"] = uv_true[:, 2 * i]
            cols[f"v_true{i}"] = uv_true[:, 2 * i + 1]
    if "capture_time" in records:
        cols["capture_time"] = records["capture_time"][:, 0]
    if "command" in records:                           # robot: the twist the safety layer passes on
        for i, c in enumerate(("vx", "vy", "vz", "wx", "wy", "wz")):
            cols[f"cmd_{c}"] = records["command"][:, i]
    if "q" in records:
        nq = records["q"].shape[1] // 2
        for i in range(nq):
            cols[f"q{i}"] = records["q"][:, i]
        for i in range(nq):
            cols[f"qdot{i}"] = records["q"][:, nq + i]
    for i in range(n):
        cols[f"visible{i}"] = records["visible"][:, i]
    for c in ("condition_number", "gain", "saturation_scale", "valid", "scheme", "rank"):
        if c in names:
            cols[c] = diag[:, names.index(c)]
    header = list(cols)
    return header, np.column_stack([cols[h] for h in header]) if N else np.zeros((0, len(header)))


def _task_diagnostics(names: list[str]) -> list[str]:
    """The entries a task adds to the servo's diagnostics record (its ``extra_diagnostics``)."""
    return [h for h in names if h not in DIAGNOSTIC_NAMES and not h.startswith("depth_used")
            and not (h.startswith("e") and h[1:].isdigit())]


def is_integer_column(name: str) -> bool:
    """Columns holding counts, flags or indices: written as integers (``3``, not ``3.0``)."""
    return (name in ("step", "valid", "scheme", "rank")
            or (name.startswith("visible") and name[7:].isdigit()))


def write_log_csv(path: str, header: list[str], rows: np.ndarray) -> None:
    """``log.csv``: the header, then one line per row; a float cell is the shortest repr
    that reads back to the same number, an integer column's cell an integer (``3``), and a
    NaN or infinite cell empty.  Written column by column (the cells of a column formatted
    in one pass), as csv's rows with its ``\\r\\n`` line ends."""
    rows = np.asarray(rows, dtype=float).reshape(-1, len(header))
    columns = [_column_cells(h, rows[:, j]) for j, h in enumerate(header)]
    with open(path, "w", newline="", encoding="utf-8") as f:
        csv.writer(f).writerow(header)
        f.writelines(",".join(cells) + "\r\n" for cells in zip(*columns))


def _column_cells(name: str, values: np.ndarray) -> list[str]:
    """The cells of one log column (empty where there is no number)."""
    finite = np.isfinite(values)
    if is_integer_column(name):
        if np.any(values[finite] != np.round(values[finite])):
            bad = values[finite][values[finite] != np.round(values[finite])][0]
            raise ValueError(f"an integer log column holds {bad}")
        cells = list(map(str, np.where(finite, values, 0).astype(np.int64).tolist()))
    else:
        cells = list(map(repr, values.tolist()))
    if not finite.all():
        for k in np.flatnonzero(~finite).tolist():
            cells[k] = ""
    return cells


def read_log_csv(path: str) -> dict[str, np.ndarray]:
    """Columns of a ``log.csv`` as float arrays (an empty cell is NaN)."""
    with open(path, newline="", encoding="utf-8") as f:
        reader = csv.reader(f)
        header = next(reader)
        data = np.array([[float(x) if x else math.nan for x in row] for row in reader]).reshape(-1, len(header))
    return {h: data[:, i] for i, h in enumerate(header)}


def summarize(header: list[str], rows: np.ndarray, *, status: str, message: str,
              steps_to_threshold: int | None, period: float, extra: dict | None = None,
              image_size: tuple[int, int] | None = None) -> dict:
    col = {h: rows[:, i] for i, h in enumerate(header)}
    n = sum(1 for h in header if h.startswith("depth") and h[5:].isdigit())
    if "u_true0" in col and len(rows):
        det = np.column_stack([col[f"{a}{i}"] for i in range(n) for a in ("u", "v")]).reshape(-1, n, 2)
        tru = np.column_stack([col[f"{a}_true{i}"] for i in range(n) for a in ("u", "v")]).reshape(-1, n, 2)
        err = np.linalg.norm(det - tru, axis=2)
        ok = np.isfinite(err)
        extra = dict(extra or {})
        extra["detection_error_mean_px"] = _num(err[ok].mean()) if ok.any() else None
        extra["detection_error_max_px"] = _num(err[ok].max()) if ok.any() else None
        extra["detected_steps"] = int(np.all(ok, axis=1).sum())
        # the true image error (the tag's analytic projection from the true camera pose)
        # against the goal pixels: what the robot's verdict is judged on
        extra["final_true_pixel_error_norm"] = _last_finite(col["true_pixel_error_norm"])
        extra["final_true_pixel_error_rms"] = (None if extra["final_true_pixel_error_norm"] is None
                                               else extra["final_true_pixel_error_norm"] / math.sqrt(n))
    depth = np.column_stack([col[f"depth{i}"] for i in range(n)]) if len(rows) and n else np.zeros((0, n))
    position = np.column_stack([col["X_WC_x"], col["X_WC_y"], col["X_WC_z"]])
    cond = col.get("condition_number", np.zeros(0))
    cond = cond[np.isfinite(cond)]
    summary = {
        "status": status,
        "converged": status == "converged",
        "message": message,
        "steps": int(len(rows)),
        "period": period,
        # the last sample that had the features (a dropped last frame has none)
        "final_error_norm": _last_finite(col["error_norm"]),
        "initial_error_norm": _num(col["error_norm"][0]) if len(rows) else None,
        "steps_to_threshold": steps_to_threshold,
        "time_to_threshold": None if steps_to_threshold is None else steps_to_threshold * period,
        "max_condition_number": _num(cond.max()) if cond.size else None,
        "min_depth": _num(depth.min()) if depth.size else None,
        "max_depth": _num(depth.max()) if depth.size else None,
        "camera_path_length": _num(np.sum(np.linalg.norm(np.diff(position, axis=0), axis=1))),
    }
    if n:
        summary.update(final_pixel_error_norm=_last_finite(col["pixel_error_norm"]),
                       final_pixel_error_rms=_last_finite(col["pixel_error_norm"] / math.sqrt(n)),
                       min_border_distance_px=_min_border_distance(col, n, image_size))
    if "law_pixel_error_norm" in col:   # the law's model is not the true camera: its own view
        summary.update(final_law_pixel_error_norm=_last_finite(col["law_pixel_error_norm"]),
                       final_law_pixel_error_rms=_last_finite(col["law_pixel_error_norm"] / math.sqrt(n)))
    if "image_error_rms" in col:    # photometric: the RMS grey-level error I - I* over the region
        summary.update(initial_image_error_rms=_num(col["image_error_rms"][0]) if len(rows) else None,
                       final_image_error_rms=_last_finite(col["image_error_rms"]))
    if "qp_status" in col and len(rows):     # a constrained law: how its problems went
        status_col = col["qp_status"]
        solve = col["qp_time_ms"][np.isfinite(col["qp_time_ms"])]
        slack = col["qp_slack"][np.isfinite(col["qp_slack"])]
        summary["constrained"] = {
            "steps_solved": int(np.sum(status_col == 0)), "steps_softened": int(np.sum(status_col == 1)),
            "steps_failed": int(np.sum(status_col == 2)),
            "steps_active": int(np.sum(np.nan_to_num(col["qp_active"]) > 0)),
            "max_slack": _num(slack.max()) if slack.size else None,
            "solve_ms_median": _num(np.median(solve)) if solve.size else None,
            "solve_ms_max": _num(solve.max()) if solve.size else None}
    rank = col.get("rank", np.zeros(0))
    rank = rank[np.isfinite(rank)]
    if rank.size:          # a features task: the rank of the L it inverted (6: every direction)
        summary.update(task_rank_min=int(rank.min()), task_rank_max=int(rank.max()))
    summary.update(extra or {})
    return summary


def inference_figures(inference_ms, threads: int) -> dict:
    """The summary's ``inference`` block of a learned scheme's run: the torch ``threads`` its
    network ran on, the ``frames`` timed (the finite entries of the ``inference_ms`` log
    column, None when there is none: a custom law) and their median and 95th percentile (ms,
    linear interpolation; None, not NaN, without a timed frame)."""
    ms = np.asarray([] if inference_ms is None else inference_ms, dtype=float)
    ms = ms[np.isfinite(ms)]
    timed = ms.size > 0
    return {"threads": int(threads), "frames": int(ms.size),
            "median_ms": float(np.median(ms)) if timed else None,
            "p95_ms": float(np.percentile(ms, 95)) if timed else None}


def _min_border_distance(col: dict, n: int, image_size) -> float | None:
    """The smallest distance (px) of a target point's true image to the image border over the
    run (negative: outside; :meth:`~drake_vs.core.camera.CameraIntrinsics.border_distance`),
    over the samples that have it; None without the image size or a sample."""
    if image_size is None:
        return None
    which = "_true" if f"u_true0" in col else ""
    u = np.column_stack([col[f"u{which}{i}"] for i in range(n)])
    v = np.column_stack([col[f"v{which}{i}"] for i in range(n)])
    W, H = image_size
    d = np.minimum.reduce([u + 0.5, W - 0.5 - u, v + 0.5, H - 0.5 - v])
    d = d[np.isfinite(d)]
    return _num(d.min()) if d.size else None


def _last_finite(values) -> float | None:
    """The last finite entry of ``values`` (the last sample that had it), or None."""
    values = np.asarray(values, dtype=float)
    ok = np.flatnonzero(np.isfinite(values))
    return float(values[ok[-1]]) if ok.size else None


def _num(v) -> float | None:
    v = float(v)
    return v if math.isfinite(v) else None


def strict(value):
    """``value`` with every non-finite float replaced by None (strict JSON)."""
    if isinstance(value, dict):
        return {k: strict(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [strict(v) for v in value]
    if isinstance(value, (float, np.floating)):
        return float(value) if math.isfinite(value) else None
    if isinstance(value, np.integer):
        return int(value)
    return value


def write_summary(path: str, summary: dict) -> None:
    """Strict JSON: a number that is not finite is written as null."""
    with open(path, "w", encoding="utf-8") as f:
        json.dump(strict(summary), f, indent=2, allow_nan=False)
        f.write("\n")
