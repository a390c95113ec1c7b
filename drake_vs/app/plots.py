"""The classic visual-servoing plots, as PNG files (matplotlib, Agg backend: no display)."""
from __future__ import annotations

import os

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from drake_vs.core.camera import CameraIntrinsics  # noqa: E402

PLOT_FILES = ("image_trajectories.png", "error.png", "twist.png", "camera_trajectory.png")


def _save(fig, path: str) -> None:
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def _pair_of_axes(log: dict, key_groups, titles, ylabels, path: str, legend_kw=None) -> None:
    """Two stacked panels over t, one line per key."""
    t = log["t"]
    fig, axes = plt.subplots(2, 1, figsize=(7, 6), sharex=True)
    for ax, keys, title, ylabel in zip(axes, key_groups, titles, ylabels):
        for k in keys:
            ax.plot(t, log[k], lw=1, label=k)
        ax.set_title(title)
        ax.set_ylabel(ylabel)
        ax.legend(**(legend_kw or {}))
        ax.grid(alpha=0.3)
    axes[-1].set_xlabel("t (s)")
    _save(fig, path)


def _point_count(log: dict) -> int:
    return sum(1 for k in log if k.startswith("u") and k[1:].isdigit())


def plot_image_trajectories(log: dict, camera: CameraIntrinsics, goal_uv: np.ndarray, path: str) -> None:
    n = _point_count(log)
    fig, ax = plt.subplots(figsize=(6.4, 6.4 * camera.height / camera.width + 0.6))
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for i in range(n):
        c = colors[i % len(colors)]
        u, v = log[f"u{i}"], log[f"v{i}"]
        ax.plot(u, v, "-", color=c, lw=1.2)
        ax.plot(u[0], v[0], "o", color=c, mfc="none", label="start" if i == 0 else None)
        ax.plot(goal_uv[i, 0], goal_uv[i, 1], "x", color=c, ms=9, mew=2, label="goal" if i == 0 else None)
        ax.plot(u[-1], v[-1], ".", color=c, label="end" if i == 0 else None)
    ax.set_xlim(-0.5, camera.width - 0.5)
    ax.set_ylim(camera.height - 0.5, -0.5)
    ax.set_aspect("equal")
    ax.set_xlabel("u (px)")
    ax.set_ylabel("v (px)")
    ax.set_title("Feature trajectories in the image")
    ax.legend(loc="best", fontsize=8)
    ax.grid(alpha=0.3)
    _save(fig, path)


def plot_error(log: dict, path: str) -> None:
    """Error norm (log scale) on top, error components below."""
    t = log["t"]
    m = sum(1 for k in log if k.startswith("e") and k[1:].isdigit())
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(7, 6), sharex=True)
    a1.semilogy(t, np.maximum(log["error_norm"], 1e-16))
    a1.set_ylabel("||e|| (task units)")
    a1.set_title("Error norm")
    a1.grid(alpha=0.3, which="both")
    for i in range(m):
        a2.plot(t, log[f"e{i}"], lw=1, label=f"e{i}")
    a2.set_xlabel("t (s)")
    a2.set_ylabel("e_i")
    a2.set_title("Error components")
    a2.legend(ncol=4, fontsize=7)
    a2.grid(alpha=0.3)
    _save(fig, path)


def plot_twist(log: dict, path: str) -> None:
    """Commanded translational (top) and rotational (bottom) camera velocity."""
    _pair_of_axes(log, [("vx", "vy", "vz"), ("wx", "wy", "wz")],
                  ["Commanded camera twist (camera frame)", ""], ["m/s", "rad/s"], path)


def plot_camera_trajectory(log: dict, target_W: np.ndarray, path: str, goal_position=None) -> None:
    p = np.column_stack([log["X_WC_x"], log["X_WC_y"], log["X_WC_z"]])
    fig = plt.figure(figsize=(7, 6))
    ax = fig.add_subplot(projection="3d")
    ax.plot(p[:, 0], p[:, 1], p[:, 2], "-", lw=1.5, label="camera path")
    ax.scatter(*p[0], marker="o", s=30, label="start")
    ax.scatter(*p[-1], marker=".", s=40, label="end")
    if goal_position is not None:
        ax.scatter(*goal_position, marker="x", s=60, label="goal")
    closed = np.vstack([target_W, target_W[:1]])
    ax.plot(closed[:, 0], closed[:, 1], closed[:, 2], "k-", lw=1)
    ax.scatter(target_W[:, 0], target_W[:, 1], target_W[:, 2], c="k", s=15, label="target")
    allp = np.vstack([p, target_W])
    centre = 0.5 * (allp.max(0) + allp.min(0))
    half = 0.5 * max(np.ptp(allp, axis=0).max(), 1e-3)
    ax.set_xlim(centre[0] - half, centre[0] + half)
    ax.set_ylim(centre[1] - half, centre[1] + half)
    ax.set_zlim(centre[2] - half, centre[2] + half)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_zlabel("z (m)")
    ax.set_title("Camera trajectory (world frame)")
    ax.legend(fontsize=8)
    _save(fig, path)


def plot_joints(log: dict, path: str) -> str:
    """Joint positions (top) and velocities (bottom) over time."""
    nq = sum(1 for k in log if k.startswith("q") and k[1:].isdigit())
    _pair_of_axes(log, [[f"q{i}" for i in range(nq)], [f"qdot{i}" for i in range(nq)]],
                  ["Joint positions", "Joint velocities"], ["rad", "rad/s"], path,
                  legend_kw=dict(ncol=3, fontsize=7))
    return path


def write_plots(out_dir: str, log: dict, camera: CameraIntrinsics, goal_uv: np.ndarray,
                target_W: np.ndarray, goal_position=None) -> list[str]:
    paths = [os.path.join(out_dir, f) for f in PLOT_FILES]
    plot_image_trajectories(log, camera, goal_uv, paths[0])
    plot_error(log, paths[1])
    plot_twist(log, paths[2])
    plot_camera_trajectory(log, target_W, paths[3], goal_position)
    return paths


def plot_comparison(out_dir: str, runs, camera: CameraIntrinsics, target_W: np.ndarray,
                    goal_uv: np.ndarray) -> list[str]:
    """Overlaid plots of several runs: image paths side by side, 3D camera paths, error norms."""
    paths = []
    k = len(runs)
    fig, axes = plt.subplots(1, k, figsize=(4.2 * k, 3.6), squeeze=False)
    for ax, (name, r) in zip(axes[0], runs):
        log = r.log
        for i in range(_point_count(log)):
            ax.plot(log[f"u{i}"], log[f"v{i}"], lw=1)
            ax.plot(goal_uv[i, 0], goal_uv[i, 1], "kx")
        ax.set_xlim(-0.5, camera.width - 0.5)
        ax.set_ylim(camera.height - 0.5, -0.5)
        ax.set_aspect("equal")
        ax.set_title(f"{name} ({r.summary['status']})", fontsize=9)
    paths.append(os.path.join(out_dir, "compare_image.png"))
    _save(fig, paths[-1])

    fig = plt.figure(figsize=(7, 6))
    ax = fig.add_subplot(projection="3d")
    for name, r in runs:
        ax.plot(r.log["X_WC_x"], r.log["X_WC_y"], r.log["X_WC_z"], label=name)
    closed = np.vstack([target_W, target_W[:1]])
    ax.plot(closed[:, 0], closed[:, 1], closed[:, 2], "k-")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_zlabel("z (m)")
    ax.legend(fontsize=8)
    ax.set_title("Camera paths")
    paths.append(os.path.join(out_dir, "compare_camera.png"))
    _save(fig, paths[-1])

    fig, ax = plt.subplots(figsize=(7, 4))
    for name, r in runs:
        ax.semilogy(r.log["t"], np.maximum(r.log["pixel_error_norm"], 1e-9), label=name)
    ax.set_xlabel("t (s)")
    ax.set_ylabel("||uv - uv*|| (px)")
    ax.set_title("Pixel error norm")
    ax.grid(alpha=0.3, which="both")
    ax.legend()
    paths.append(os.path.join(out_dir, "compare_error.png"))
    _save(fig, paths[-1])
    return paths
