"""The plots of a photometric run: the image error and the pose error over the iterations,
the images (start, desired, end and their differences to the desired one), the twist and
the camera path (the last two are :mod:`drake_vs.app.output.plots`')."""
from __future__ import annotations

import os

import numpy as np

from drake_vs.app.output import formatting, plots
from drake_vs.app.output.plots import plt

PLOT_FILES = ("error.png", "images.png", "twist.png", "camera_trajectory.png")


def figure_error(log: dict, image_threshold=None):
    """RMS grey-level error over the region (log scale) with the threshold, and the camera's
    position (mm) and rotation (deg) error against the goal pose, per iteration."""
    k = np.arange(len(log["t"]))
    fig, (a_img, a_pose) = plt.subplots(2, 1, figsize=(7.5, 6.5), sharex=True, layout="constrained")
    a_img.semilogy(k, np.maximum(log["image_error_rms"], plots.LOG_FLOOR), lw=1.3, gid="image_error_rms",
                   label="RMS of I - I* over the servo region (grey levels)")
    if image_threshold is not None:
        a_img.axhline(image_threshold, color="tab:red", ls=":", lw=1.5, gid="image_error_threshold",
                      label=f"threshold {formatting.setting(image_threshold)} grey levels")
    a_img.set_ylabel("image error (grey levels)")
    a_img.set_title("Photometric error over the region")
    a_img.legend(fontsize=8, loc="upper right")
    a_img.grid(alpha=0.3, which="both")
    if "goal_position_error" in log:
        a_pose.semilogy(k, np.maximum(1000 * log["goal_position_error"], plots.LOG_FLOOR), lw=1.3,
                        label="position error (mm)", gid="goal_position_error")
        a_pose.semilogy(k, np.maximum(log["goal_rotation_error_deg"], plots.LOG_FLOOR), lw=1.3,
                        label="rotation error (deg)", gid="goal_rotation_error_deg")
        a_pose.legend(fontsize=8, loc="upper right")
    a_pose.set_xlabel("iteration")
    a_pose.set_title("Camera pose against the goal")
    a_pose.grid(alpha=0.3, which="both")
    return fig


def figure_images(start, desired, end, region_rms=(None, None)):
    """Start, desired and end images (grey) over their differences to the desired one, each
    difference titled with its RMS over the whole image and, ``region_rms`` (the summary's
    initial and final ``image_error_rms``), over the servo region (the console's figure): two
    quantities, both named."""
    fig, axes = plt.subplots(2, 3, figsize=(11, 6), layout="constrained")
    for ax, img, title in zip(axes[0], (start, desired, end), ("start I(0)", "desired I*", "end I(N)")):
        ax.imshow(img, cmap="gray", vmin=0, vmax=255)
        ax.set_title(title)
    for ax, img, title, region in zip(axes[1], (start - desired, None, end - desired),
                                      ("I(0) - I*", None, "I(N) - I*"), (region_rms[0], None, region_rms[1])):
        if img is None:
            ax.set_axis_off()
            continue
        ax.imshow(img, cmap="gray", vmin=-255, vmax=255)
        whole = formatting.measured(np.sqrt(np.mean(img.astype(float) ** 2)))
        in_region = "" if region is None else f"RMS {formatting.measured(region)} in the servo region\n"
        ax.set_title(f"{title} (grey levels)\n{in_region}RMS {whole} over the whole image", fontsize=9)
    for ax in axes.flat:
        ax.set_xticks([])
        ax.set_yticks([])
    return fig


def write_plots(out_dir: str, log: dict, images, panel_W: np.ndarray, goal_position=None, *,
                image_threshold=None, region_rms=(None, None)) -> list[str]:
    """The PNGs of :data:`PLOT_FILES`; ``images`` = (start, desired, end) grey images,
    ``region_rms``: :func:`figure_images`'."""
    paths = [os.path.join(out_dir, f) for f in PLOT_FILES]
    plots._save(figure_error(log, image_threshold), paths[0])
    plots._save(figure_images(*images, region_rms=region_rms), paths[1])
    plots.plot_twist(log, paths[2])
    plots.plot_camera_trajectory(log, panel_W, paths[3], goal_position)
    return paths


__all__ = ["PLOT_FILES", "figure_error", "figure_images", "write_plots"]
