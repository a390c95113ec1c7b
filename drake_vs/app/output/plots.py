"""The classic visual-servoing plots, as PNG files (matplotlib, Agg backend: no display).

Each ``plot_*`` function writes one PNG; the ``figure_*`` function of the same name builds
the matplotlib ``Figure`` it saves (what the tests inspect).  Every plot copes with samples
that are not finite (a dropped frame's NaN: a gap in the line, never a limit) and with
one-row logs.
"""
from __future__ import annotations

import math
import os

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.lines import Line2D  # noqa: E402
import numpy as np  # noqa: E402

from drake_vs.app.output import formatting  # noqa: E402
from drake_vs.core import se3  # noqa: E402
from drake_vs.core.camera import CameraIntrinsics  # noqa: E402

PLOT_FILES = ("image_trajectories.png", "error.png", "twist.png", "camera_trajectory.png")
COMPARE_FILES = ("compare_image.png", "compare_camera.png", "compare_error.png")

#: z-order of the image-plot markers: the end marker is drawn over the goal's cross
Z_PATH, Z_START, Z_GOAL, Z_END, Z_LABEL = 2, 3, 4, 5, 6
#: colours of a camera frame's x, y, z axes
AXIS_COLORS = ("tab:red", "tab:green", "tab:blue")
#: the camera path's colour (not one of the axes')
PATH_COLOR = "tab:purple"
#: how many camera frames are drawn along the path
FRAME_SAMPLES = 5
#: the log-scale floor (an exact zero has no logarithm)
LOG_FLOOR = 1e-12
#: the line styles of the compared schemes' curves (with the colour cycle's colours)
COMPARE_STYLES = ("-", "--", "-.", ":")
#: the pixel threshold in ``compare_error.png``: black (no colour of the cycle), dash-dot-dot
#: (none of :data:`COMPARE_STYLES`)
COMPARE_THRESHOLD_STYLE = {"color": "black", "ls": (0, (7, 2, 1.5, 2, 1.5, 2)), "lw": 1.2}


def _save(fig, path: str) -> None:
    fig.savefig(path, dpi=100)
    plt.close(fig)


def _col(log: dict, key: str) -> np.ndarray:
    """A column as floats, with every non-finite entry NaN (a gap when plotted)."""
    a = np.asarray(log[key], dtype=float).reshape(-1)
    return np.where(np.isfinite(a), a, np.nan)


def _count(log: dict, prefix: str) -> int:
    n = 0
    while f"{prefix}{n}" in log:
        n += 1
    return n


def _point_count(log: dict) -> int:
    return _count(log, "u")


def _hold_empty_log_panel(ax, data, level=None) -> None:
    """A log panel with no finite positive sample gets fixed limits around ``level`` (or
    0.1 .. 10): autoscaling a lone threshold line on no data is singular."""
    data = np.concatenate([np.asarray(d, dtype=float).reshape(-1) for d in data]) \
        if isinstance(data, (list, tuple)) else np.asarray(data, dtype=float)
    if np.any(np.isfinite(data) & (data > 0)):
        return
    c = level if level is not None and np.isfinite(level) and level > 0 else 1.0
    ax.set_ylim(c / 10.0, c * 10.0)


def _finite_index(a: np.ndarray, last: bool = False):
    """Index of the first (last) row where every column of ``a`` is finite, or None."""
    a = np.asarray(a, dtype=float)
    if not a.size:
        return None
    ok = np.flatnonzero(np.all(np.isfinite(a.reshape(len(a), -1)), axis=1))
    if not ok.size:
        return None
    return int(ok[-1] if last else ok[0])


def _positive(a: np.ndarray) -> np.ndarray:
    """``a`` floored for a log axis (NaN stays NaN: a gap)."""
    return np.where(np.isfinite(a), np.maximum(a, LOG_FLOOR), np.nan)


# ---------------------------------------------------------------- image trajectories

def _draw_image_paths(ax, log: dict, goal_uv: np.ndarray, *, numbers: bool = True) -> None:
    """Each point's path: start (o), goal (x), end (filled dot over the goal), number at the start."""
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    goal_uv = np.asarray(goal_uv, dtype=float).reshape(-1, 2)
    for i in range(_point_count(log)):
        c = colors[i % len(colors)]
        uv = np.column_stack([_col(log, f"u{i}"), _col(log, f"v{i}")])
        ax.plot(uv[:, 0], uv[:, 1], "-", color=c, lw=1.2, zorder=Z_PATH, gid=f"path{i}")
        if i < len(goal_uv) and np.all(np.isfinite(goal_uv[i])):
            ax.plot(*goal_uv[i], "x", color=c, ms=12, mew=2.5, zorder=Z_GOAL, gid=f"goal{i}")
        first, last = _finite_index(uv), _finite_index(uv, last=True)
        if first is None:
            continue                       # never seen
        ax.plot(*uv[first], "o", color=c, mfc="white", ms=7, mew=1.5, zorder=Z_START, gid=f"start{i}")
        ax.plot(*uv[last], "o", color=c, ms=5.5, mec="black", mew=1.0, zorder=Z_END, gid=f"end{i}")
        if numbers:
            ax.annotate(formatting.point_label(i), uv[first], xytext=(6, 6), textcoords="offset points", color=c,
                        fontsize=10, fontweight="bold", zorder=Z_LABEL, gid=f"number{i}",
                        bbox=dict(boxstyle="round,pad=0.1", fc="white", ec="none", alpha=0.7))


def _image_legend_handles():
    return [Line2D([], [], ls="none", marker="o", color="0.3", mfc="white", ms=7, mew=1.5, label="start"),
            Line2D([], [], ls="none", marker="x", color="0.3", ms=10, mew=2.5, label="goal"),
            Line2D([], [], ls="none", marker="o", color="0.3", mec="black", ms=5.5, label="end"),
            Line2D([], [], color="0.3", lw=1.2, label="path (1..n: point number)")]


def _image_axes(ax, camera: CameraIntrinsics) -> None:
    ax.set_xlim(-0.5, camera.width - 0.5)
    ax.set_ylim(camera.height - 0.5, -0.5)
    ax.set_aspect("equal")
    ax.set_xlabel("u (px)")
    ax.set_ylabel("v (px)")
    ax.grid(alpha=0.3)


def figure_image_trajectories(log: dict, camera: CameraIntrinsics, goal_uv: np.ndarray):
    fig, ax = plt.subplots(figsize=(6.4, 6.4 * camera.height / camera.width + 1.0), layout="constrained")
    _draw_image_paths(ax, log, goal_uv)
    _image_axes(ax, camera)
    ax.set_title("Feature trajectories in the image")
    fig.legend(handles=_image_legend_handles(), loc="outside lower center", ncol=4, fontsize=8)
    return fig


def plot_image_trajectories(log: dict, camera: CameraIntrinsics, goal_uv: np.ndarray, path: str) -> None:
    _save(figure_image_trajectories(log, camera, goal_uv), path)


# ---------------------------------------------------------------- error

def pixel_threshold_label(threshold_px: float, n_points: int, *, rms: bool = False,
                          true_image: bool = False) -> str:
    """What the stop rule's pixel threshold means, for the plot's legend.

    The stop rule (:mod:`drake_vs.diagrams.stop_rule`) compares ``threshold_px`` with
    the norm ||uv - uv*|| of all ``n_points`` points' pixel errors stacked (the log's
    ``pixel_error_norm``; ``true_pixel_error_norm``, the true image, when the log has it);
    ``rms``: the threshold is an RMS error per point, i.e. a norm of threshold * sqrt(n).
    """
    root_n = math.sqrt(max(n_points, 1))
    where = " on the true image" if true_image else ""
    if rms:
        return (f"pixel threshold {threshold_px:g} px RMS per point{where} "
                f"(= {formatting.measured(threshold_px * root_n)} px norm, {n_points} points)")
    return (f"pixel threshold {threshold_px:g} px{where} (norm over {n_points} points "
            f"= {formatting.measured(threshold_px / root_n)} px RMS)")


def figure_error(log: dict, threshold_px=None, time_to_threshold=None, *, error_threshold=None,
                 threshold_rms: bool = False, error_rows=None):
    """Pixel error norm (px, log scale) with the pixel threshold, task error norm (log scale)
    with the task threshold, error components; the time the threshold was reached marked
    on every panel.  ``time_to_threshold`` is the summary's (s after the first sample,
    ``steps_to_threshold * period``): it is drawn at ``t[0] + time_to_threshold``;
    ``error_rows``: the names of the error rows (the summary's ``error_rows``), in the legend."""
    t = _col(log, "t")
    n = _point_count(log)
    m = _count(log, "e")
    fig, (a_px, a_task, a_comp) = plt.subplots(3, 1, figsize=(7.5, 8.5), sharex=True, layout="constrained")
    px = _col(log, "pixel_error_norm")
    has_true = "true_pixel_error_norm" in log
    true_px = _col(log, "true_pixel_error_norm") if has_true else None
    if has_true and np.allclose(px, true_px, equal_nan=True, rtol=1e-9, atol=1e-9):
        has_true = False                 # the same curve twice: draw it once
    marker = "o" if len(t) < 2 else None
    a_px.semilogy(t, _positive(px), marker=marker, lw=1.3, gid="pixel_error_norm",
                  label="detected features" if has_true else "||uv - uv*||")
    if has_true:
        a_px.semilogy(t, _positive(true_px), marker=marker, lw=1.3, ls="--", gid="true_pixel_error_norm",
                      label="true image (analytic projection)")
    level = None
    if threshold_px is not None:
        level = threshold_px * math.sqrt(max(n, 1)) if threshold_rms else threshold_px
    _hold_empty_log_panel(a_px, [px] + ([true_px] if true_px is not None else []), level)
    if threshold_px is not None:
        a_px.axhline(level, color="tab:red", ls=":", lw=1.5, gid="pixel_threshold",
                     label=pixel_threshold_label(threshold_px, n, rms=threshold_rms,
                                                 true_image="true_pixel_error_norm" in log))
    a_px.set_ylabel("||uv - uv*|| (px)")
    a_px.set_title(f"Pixel error norm ({n} points stacked)")

    a_task.semilogy(t, _positive(_col(log, "error_norm")), marker=marker, lw=1.3, color="tab:purple",
                    gid="error_norm", label="||e||")
    _hold_empty_log_panel(a_task, _col(log, "error_norm"), error_threshold)
    if error_threshold is not None:
        a_task.axhline(error_threshold, color="tab:red", ls=":", lw=1.5, gid="error_threshold",
                       label=f"task threshold {error_threshold:g}")
    a_task.set_ylabel("||e|| (task)")
    a_task.set_title("Task error norm (task units)")

    for i in range(m):
        name = f" {error_rows[i]}" if error_rows is not None and i < len(error_rows) else ""
        a_comp.plot(t, _col(log, f"e{i}"), marker=marker, lw=1, label=f"e{i}{name}")
    a_comp.set_ylabel("e_i (task)")
    a_comp.set_xlabel("t (s)")
    a_comp.set_title("Task error components")

    if time_to_threshold is not None:
        t0 = t[_finite_index(t)] if _finite_index(t) is not None else 0.0
        t_hit = t0 + float(time_to_threshold)
        after = f"{formatting.measured(time_to_threshold)} s"      # the summary's time to threshold
        for k, ax in enumerate((a_px, a_task, a_comp)):
            ax.axvline(t_hit, color="tab:green", ls="--", lw=1.2, gid="time_to_threshold",
                       label=f"threshold reached after {after}" if k < 2 else None)
        for ax in (a_px, a_task):
            ax.annotate(f"after {after}", (t_hit, 0.0), xycoords=("data", "axes fraction"),
                        xytext=(-4, 5), textcoords="offset points", ha="right", color="tab:green",
                        fontsize=8, gid="time_to_threshold_label")
    for ax in (a_px, a_task):
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=7, loc="upper right")
    a_comp.grid(alpha=0.3)
    if m:                              # named rows are longer: fewer columns
        a_comp.legend(ncol=min(m, 3 if error_rows is not None else 6), fontsize=7, loc="upper right")
    return fig


def plot_error(log: dict, path: str, threshold_px=None, time_to_threshold=None, *, error_threshold=None,
               threshold_rms: bool = False, error_rows=None) -> None:
    """``error.png``: see :func:`figure_error` (None: that threshold or marker is not drawn)."""
    _save(figure_error(log, threshold_px, time_to_threshold, error_threshold=error_threshold,
                       threshold_rms=threshold_rms, error_rows=error_rows), path)


# ---------------------------------------------------------------- twist and joints

def _pair_of_axes(log: dict, key_groups, titles, ylabels, legend_kw=None):
    """Two stacked panels over t, one line per key."""
    t = _col(log, "t")
    fig, axes = plt.subplots(2, 1, figsize=(7.5, 6), sharex=True, layout="constrained")
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    marker = "o" if len(t) < 2 else None
    for ax, keys, title, ylabel in zip(axes, key_groups, titles, ylabels):
        for j, k in enumerate(keys):
            ax.plot(t, _col(log, k), lw=1, marker=marker, color=colors[j % len(colors)], label=k)
        ax.set_title(title)
        ax.set_ylabel(ylabel)
        ax.grid(alpha=0.3)
    axes[-1].set_xlabel("t (s)")
    return fig, axes


def figure_twist(log: dict):
    fig, axes = _pair_of_axes(log, [("vx", "vy", "vz"), ("wx", "wy", "wz")],
                              ["Commanded camera twist (camera frame)", ""], ["v (m/s)", "ω (rad/s)"])
    for ax in axes:
        ax.legend(fontsize=8, loc="upper right")
    return fig


def plot_twist(log: dict, path: str) -> None:
    """Commanded translational (top) and rotational (bottom) camera velocity."""
    _save(figure_twist(log), path)


def figure_joints(log: dict, limits=None):
    """Joint positions (top) and velocities (bottom); with ``limits`` (an object with
    ``position_lower`` and ``position_upper`` arrays, rad, and optionally ``velocity_upper``
    and ``velocity_lower``, rad/s; e.g. :class:`drake_vs.diagrams.station.JointLimits`)
    each joint's finite limits as dashed lines of its colour."""
    nq = _count(log, "q")
    fig, (a_q, a_v) = _pair_of_axes(log, [[f"q{i}" for i in range(nq)], [f"qdot{i}" for i in range(nq)]],
                                    ["Joint positions", "Joint velocities"], ["q (rad)", "q̇ (rad/s)"])
    if limits is not None:
        colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
        v_up = getattr(limits, "velocity_upper", None)
        v_lo = getattr(limits, "velocity_lower", None)
        if v_lo is None and v_up is not None:
            v_lo = -np.asarray(v_up, dtype=float)
        for ax, lo, hi, what in ((a_q, limits.position_lower, limits.position_upper, "position"),
                                 (a_v, v_lo, v_up, "velocity")):
            if hi is None:
                continue
            lo = np.asarray(lo, dtype=float).reshape(-1)
            hi = np.asarray(hi, dtype=float).reshape(-1)
            for i in range(min(nq, len(hi))):
                for bound, value in (("lower", lo[i] if i < len(lo) else np.nan), ("upper", hi[i])):
                    if np.isfinite(value):
                        ax.axhline(value, color=colors[i % len(colors)], ls="--", lw=0.9, alpha=0.8,
                                   gid=f"{what}_{bound}{i}")
            ax.plot([], [], "k--", lw=0.9, label="limits")
    for ax in (a_q, a_v):
        ax.legend(fontsize=7, loc="center left", bbox_to_anchor=(1.01, 0.5))
    return fig


def plot_joints(log: dict, path: str, limits=None) -> str:
    """``joints.png``: see :func:`figure_joints`."""
    _save(figure_joints(log, limits), path)
    return path


# ---------------------------------------------------------------- camera paths

def _xyz(log: dict, prefix: str) -> np.ndarray:
    return np.column_stack([_col(log, f"{prefix}_{c}") for c in "xyz"])


def has_target_path(log: dict) -> bool:
    return all(f"X_WO_{c}" in log for c in "xyz")


def cube_limits(points, margin: float = 0.05) -> tuple[np.ndarray, float]:
    """(centre, half-width) of a cube around the finite rows of ``points`` (any number of
    (N, 3) arrays): one scale on all three axes.  ``margin``: a fraction of the half-width."""
    arrays = [np.asarray(p, dtype=float).reshape(-1, 3) for p in points]
    allp = np.vstack(arrays) if arrays else np.zeros((0, 3))
    allp = allp[np.all(np.isfinite(allp), axis=1)]
    if not len(allp):
        return np.zeros(3), 1.0
    lo, hi = allp.min(axis=0), allp.max(axis=0)
    centre = 0.5 * (lo + hi)
    half = 0.5 * float(np.max(hi - lo))
    half = max(half, 1e-3) * (1.0 + margin)
    return centre, half


def _equal_3d(ax, centre, half) -> None:
    ax.set_xlim(centre[0] - half, centre[0] + half)
    ax.set_ylim(centre[1] - half, centre[1] + half)
    ax.set_zlim(centre[2] - half, centre[2] + half)
    ax.set_box_aspect((1.0, 1.0, 1.0))     # the three ranges are equal: one scale


def _equal_2d(ax, centre, half, i: int, j: int) -> None:
    ax.set_xlim(centre[i] - half, centre[i] + half)
    ax.set_ylim(centre[j] - half, centre[j] + half)
    ax.set_aspect("equal", adjustable="box")


def _frame_samples(p: np.ndarray, r: np.ndarray, count: int = FRAME_SAMPLES) -> list[int]:
    ok = np.flatnonzero(np.all(np.isfinite(p), axis=1) & np.all(np.isfinite(r), axis=1))
    if not ok.size:
        return []
    # evenly spaced along the path's length (a converging path lingers near its end)
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(p[ok], axis=0), axis=1))])
    if s[-1] <= 0.0:
        return [int(ok[0])]
    picks = np.unique(np.searchsorted(s, np.linspace(0.0, s[-1], count), side="left").clip(0, ok.size - 1))
    return [int(ok[k]) for k in picks]


def _camera_axes_W(r_row) -> np.ndarray:
    """The camera's x, y, z axes in the world (rows), from the log's theta-u columns
    ``X_WC_rx, X_WC_ry, X_WC_rz`` (:func:`drake_vs.core.se3.theta_u`, rad)."""
    return se3.rotation_from_theta_u(r_row).matrix().T


class _Views:
    """The 3D view and the top (x-y) and side (x-z) views of one figure."""

    def __init__(self, fig, title: str):
        gs = fig.add_gridspec(2, 2, width_ratios=(1.45, 1.0))
        self.ax3 = fig.add_subplot(gs[:, 0], projection="3d")
        self.top = fig.add_subplot(gs[0, 1])
        self.side = fig.add_subplot(gs[1, 1])
        self.ax3.set_title(title)
        self.top.set_title("top view (x-y)", fontsize=10)
        self.side.set_title("side view (x-z)", fontsize=10)

    def plot(self, P, *args, label=None, gid=None, **kw):
        P = np.asarray(P, dtype=float).reshape(-1, 3)
        P = np.where(np.isfinite(P), P, np.nan)
        line, = self.ax3.plot(P[:, 0], P[:, 1], P[:, 2], *args, label=label, gid=gid, **kw)
        self.top.plot(P[:, 0], P[:, 1], *args, gid=gid, **kw)
        self.side.plot(P[:, 0], P[:, 2], *args, gid=gid, **kw)
        return line

    def point(self, p, marker, label=None, gid=None, **kw):
        p = np.asarray(p, dtype=float).reshape(3)
        if not np.all(np.isfinite(p)):
            return
        kw = dict(ls="none", marker=marker, **kw)
        self.ax3.plot([p[0]], [p[1]], [p[2]], label=label, gid=gid, **kw)
        self.top.plot([p[0]], [p[1]], gid=gid, **kw)
        self.side.plot([p[0]], [p[2]], gid=gid, **kw)

    def frames(self, p: np.ndarray, r: np.ndarray, length: float, label: bool = True) -> None:
        """Camera x, y, z axes (red, green, blue) at a few samples along the path."""
        for n_drawn, k in enumerate(_frame_samples(p, r)):
            axes = _camera_axes_W(r[k])
            for a, (axis, color) in enumerate(zip(axes, AXIS_COLORS)):
                seg = np.vstack([p[k], p[k] + length * axis])
                lab = f"camera {'xyz'[a]} axis" if (label and n_drawn == 0) else None
                self.ax3.plot(seg[:, 0], seg[:, 1], seg[:, 2], color=color, lw=1.6, label=lab,
                              gid=f"frame_{'xyz'[a]}")
                self.top.plot(seg[:, 0], seg[:, 1], color=color, lw=1.4, gid=f"frame_{'xyz'[a]}")
                self.side.plot(seg[:, 0], seg[:, 2], color=color, lw=1.4, gid=f"frame_{'xyz'[a]}")

    def target(self, target_W) -> None:
        T = np.asarray(target_W, dtype=float).reshape(-1, 3)
        if not len(T):
            return
        closed = np.vstack([T, T[:1]])
        self.plot(closed, "k-", lw=1, gid="target_outline")
        self.ax3.scatter(T[:, 0], T[:, 1], T[:, 2], c="k", s=15, label="target points (t = 0)", gid="target")
        self.top.scatter(T[:, 0], T[:, 1], c="k", s=10)
        self.side.scatter(T[:, 0], T[:, 2], c="k", s=10)

    def finish(self, centre, half) -> None:
        _equal_3d(self.ax3, centre, half)
        self.ax3.set_xlabel("x (m)")
        self.ax3.set_ylabel("y (m)")
        self.ax3.set_zlabel("z (m)")
        _equal_2d(self.top, centre, half, 0, 1)
        _equal_2d(self.side, centre, half, 0, 2)
        self.top.set_xlabel("x (m)")
        self.top.set_ylabel("y (m)")
        self.side.set_xlabel("x (m)")
        self.side.set_ylabel("z (m)")
        for ax in (self.top, self.side):
            ax.grid(alpha=0.3)


def figure_camera_trajectory(log: dict, target_W: np.ndarray, goal_position=None):
    """3D camera path (equal scale) with the camera's frame at a few samples, the target
    (and its origin's path when the log has ``X_WO_x, X_WO_y, X_WO_z``), top and side views."""
    p = _xyz(log, "X_WC")
    r = np.column_stack([_col(log, f"X_WC_r{c}") for c in "xyz"]) if all(f"X_WC_r{c}" in log for c in "xyz") else np.full_like(p, np.nan)
    target_W = np.asarray(target_W, dtype=float).reshape(-1, 3)
    fig = plt.figure(figsize=(12, 7), layout="constrained")
    v = _Views(fig, "Camera trajectory (world frame)")
    v.plot(p, "-", color=PATH_COLOR, lw=1.6, label="camera path", gid="camera_path")
    first, last = _finite_index(p), _finite_index(p, last=True)
    if first is not None:
        v.point(p[first], "o", color=PATH_COLOR, mfc="white", ms=7, label="start", gid="camera_start")
        v.point(p[last], "o", color=PATH_COLOR, ms=5, mec="black", label="end", gid="camera_end")
    extent = [p, target_W]
    if goal_position is not None:
        g = np.asarray(goal_position, dtype=float).reshape(3)
        v.point(g, "x", color="tab:orange", ms=9, mew=2, label="goal", gid="camera_goal")
        extent.append(g)
    v.target(target_W)
    if has_target_path(log):
        o = _xyz(log, "X_WO")
        v.plot(o, "-", color="0.35", lw=1.4, label="target origin path", gid="target_path")
        k = _finite_index(o)
        if k is not None:
            v.point(o[k], "o", color="0.35", mfc="white", ms=6, gid="target_start")
            v.point(o[_finite_index(o, last=True)], "o", color="0.35", ms=5, gid="target_end")
        extent.append(o)
    centre, half = cube_limits(extent)
    v.frames(p, r, length=0.18 * half)
    v.finish(centre, half)
    fig.legend(*v.ax3.get_legend_handles_labels(), loc="outside lower center", ncol=5, fontsize=8)
    return fig


def plot_camera_trajectory(log: dict, target_W: np.ndarray, path: str, goal_position=None) -> None:
    _save(figure_camera_trajectory(log, target_W, goal_position), path)


def write_plots(out_dir: str, log: dict, camera: CameraIntrinsics, goal_uv: np.ndarray,
                target_W: np.ndarray, goal_position=None, *, threshold_px=None, time_to_threshold=None,
                error_threshold=None, threshold_rms: bool = False, error_rows=None) -> list[str]:
    """The PNGs of :data:`PLOT_FILES` in ``out_dir``; the thresholds, ``time_to_threshold``
    (None: not drawn) and the error rows' names go to ``error.png`` (:func:`figure_error`)."""
    paths = [os.path.join(out_dir, f) for f in PLOT_FILES]
    plot_image_trajectories(log, camera, goal_uv, paths[0])
    plot_error(log, paths[1], threshold_px, time_to_threshold, error_threshold=error_threshold,
               threshold_rms=threshold_rms, error_rows=error_rows)
    plot_twist(log, paths[2])
    plot_camera_trajectory(log, target_W, paths[3], goal_position)
    return paths


# ---------------------------------------------------------------- comparison

def figures_comparison(runs, camera: CameraIntrinsics, target_W: np.ndarray, goal_uv: np.ndarray,
                       threshold_px=None, threshold_rms: bool = False) -> dict:
    """{file name: Figure} of :data:`COMPARE_FILES` for ``runs``, a list of (name, result)
    with ``result.log`` and ``result.summary``."""
    figs = {}
    k = max(len(runs), 1)
    ncol = min(k, 4)
    nrow = math.ceil(k / ncol)
    fig, axes = plt.subplots(nrow, ncol, figsize=(4.4 * ncol, 3.7 * nrow + 0.5), squeeze=False,
                             layout="constrained")
    for ax in axes.flat[len(runs):]:
        ax.set_axis_off()
    for ax, (name, r) in zip(axes.flat, runs):
        _draw_image_paths(ax, r.log, goal_uv)
        _image_axes(ax, camera)
        ax.set_title(f"{name} ({r.summary.get('status', '?')})", fontsize=9)
    fig.legend(handles=_image_legend_handles(), loc="outside lower center", ncol=4, fontsize=8)
    figs[COMPARE_FILES[0]] = fig

    fig = plt.figure(figsize=(12, 7), layout="constrained")
    v = _Views(fig, "Camera paths (world frame)")
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    styles = COMPARE_STYLES
    target_W = np.asarray(target_W, dtype=float).reshape(-1, 3)
    extent = [target_W]
    for j, (name, r) in enumerate(runs):
        c = colors[j % len(colors)]
        p = _xyz(r.log, "X_WC")
        v.plot(p, styles[j % len(styles)], color=c, lw=1.6, label=name, gid=f"camera_path_{name}")
        first, last = _finite_index(p), _finite_index(p, last=True)
        if first is not None:
            v.point(p[first], "o", color=c, mfc="white", ms=8 + 2 * (len(runs) - j), gid=f"start_{name}")
            v.point(p[last], "o", color=c, ms=5, mec="black", gid=f"end_{name}")
        extent.append(p)
        if has_target_path(r.log) and j == 0:
            o = _xyz(r.log, "X_WO")
            v.plot(o, "-", color="0.35", lw=1.4, label="target origin path", gid="target_path")
            extent.append(o)
    v.target(target_W)
    centre, half = cube_limits(extent)
    v.finish(centre, half)
    handles, labels = v.ax3.get_legend_handles_labels()
    handles += [Line2D([], [], ls="none", marker="o", color="0.3", mfc="white", ms=7),
                Line2D([], [], ls="none", marker="o", color="0.3", mec="black", ms=5)]
    labels += ["start", "end"]
    fig.legend(handles, labels, loc="outside lower center", ncol=min(len(labels), 6), fontsize=8)
    figs[COMPARE_FILES[1]] = fig

    fig, ax = plt.subplots(figsize=(7.5, 4.2), layout="constrained")
    n = 0
    for j, (name, r) in enumerate(runs):
        t = _col(r.log, "t")
        n = max(n, _point_count(r.log))
        ax.semilogy(t, _positive(_col(r.log, "pixel_error_norm")), styles[j % len(styles)],
                    color=colors[j % len(colors)], marker="o" if len(t) < 2 else None, label=name)
    level = None
    if threshold_px is not None:
        level = threshold_px * math.sqrt(max(n, 1)) if threshold_rms else threshold_px
    _hold_empty_log_panel(ax, [_col(r.log, "pixel_error_norm") for _, r in runs] or [np.nan], level)
    if threshold_px is not None:
        ax.axhline(level, **COMPARE_THRESHOLD_STYLE, gid="pixel_threshold",
                   label=pixel_threshold_label(threshold_px, n, rms=threshold_rms))
    ax.set_xlabel("t (s)")
    ax.set_ylabel("||uv - uv*|| (px)")
    ax.set_title("Pixel error norm")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8, loc="upper right")
    figs[COMPARE_FILES[2]] = fig
    return figs


def plot_comparison(out_dir: str, runs, camera: CameraIntrinsics, target_W: np.ndarray,
                    goal_uv: np.ndarray, threshold_px=None, threshold_rms: bool = False) -> list[str]:
    """Overlaid plots of several runs: image paths side by side, camera paths (3D, top and
    side views, one scale), pixel error norms (with the pixel threshold when given)."""
    paths = []
    for name, fig in figures_comparison(runs, camera, target_W, goal_uv, threshold_px, threshold_rms).items():
        paths.append(os.path.join(out_dir, name))
        _save(fig, paths[-1])
    return paths
