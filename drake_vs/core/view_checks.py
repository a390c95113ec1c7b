"""Load-time checks that a target and its views can be servoed on: points in front of the
camera and inside the image, a target that fixes the camera (not coincident or collinear
points), an interaction matrix that is not singular at a view, a goal in pixels that some
pose of the target reproduces.  Each raises :class:`~drake_vs.core.registry.ConfigError`
with a message naming the scenario ``key`` it is given."""
from __future__ import annotations

import numpy as np

from drake_vs.core.camera import CameraIntrinsics, Projection, project_points
from drake_vs.core.registry import ConfigError

#: above this condition number the point interaction matrix is numerically singular
SINGULAR_CONDITION = 1e8


def check_start_view(view: Projection, key: str) -> None:
    """Every target point in front of the camera and inside the image at the start."""
    behind = np.flatnonzero(~view.in_front)
    if behind.size:
        raise ConfigError(f"{key}: target points {behind.tolist()} are behind the camera "
                          f"at the start (depths {np.round(view.depth[behind], 3).tolist()} m)")
    outside = np.flatnonzero(~view.visible)
    if outside.size:
        raise ConfigError(f"{key}: target points {outside.tolist()} are outside the image at "
                          f"the start (pixels {np.round(view.uv[outside], 1).tolist()})")


def check_goal_view(view: Projection, key: str) -> None:
    """Every target point in front of the camera and inside the image at the goal."""
    if not np.all(view.in_front):
        raise ConfigError(f"{key}: target points are behind the camera at the goal")
    if not np.all(view.visible):
        raise ConfigError(f"{key}: target points are outside the image at the goal")


def check_point_spread(points: np.ndarray, key: str = "target.points") -> None:
    """Refuse points that coincide or lie on one line: no camera pose is determined by them
    (the interaction matrix is singular everywhere)."""
    P = np.asarray(points, dtype=float).reshape(-1, 3)
    spread = np.linalg.svd(P - P.mean(axis=0), compute_uv=False)
    if spread[0] <= 1e-9:
        raise ConfigError(f"{key}: all points coincide; give at least 3 distinct, non-collinear points")
    if len(spread) < 2 or spread[1] <= 1e-9 * max(1.0, spread[0]):
        raise ConfigError(f"{key}: the points are collinear; a line of points does not "
                          "fix the camera (give at least 3 non-collinear points)")


def check_conditioning(L: np.ndarray, key: str) -> None:
    """Refuse a view whose interaction matrix ``L`` is singular (cond > SINGULAR_CONDITION)."""
    cond = np.linalg.cond(L)
    if not np.isfinite(cond) or cond > SINGULAR_CONDITION:
        raise ConfigError(f"{key}: the interaction matrix of the target's points is singular there "
                          f"(cond(L) = {cond:.3g} > {SINGULAR_CONDITION:g}): the view does not fix "
                          "the camera's motion")


def reprojection_rms(camera: CameraIntrinsics, uv: np.ndarray, points: np.ndarray, X_CO) -> float:
    """RMS (px) of the points ``points`` (n, 3, in O) seen at ``X_CO`` against ``uv`` (n, 2);
    inf when a point is behind the camera."""
    P = np.asarray(points, dtype=float)
    p_C = P @ X_CO.rotation().matrix().T + X_CO.translation()
    proj = project_points(camera, p_C)
    if not np.all(proj.in_front):
        return float("inf")
    return float(np.sqrt(np.mean(np.sum((proj.uv - uv) ** 2, axis=1))))


__all__ = ["SINGULAR_CONDITION", "check_start_view", "check_goal_view", "check_point_spread",
           "check_conditioning", "reprojection_rms"]
