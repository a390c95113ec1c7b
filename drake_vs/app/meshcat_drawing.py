"""Meshcat drawings for a run: the camera frustum following the camera, and its path."""
from __future__ import annotations

import numpy as np
from pydrake.geometry import Rgba

from drake_vs.core import se3
from drake_vs.core.camera import CameraIntrinsics

FRUSTUM_PATH = "/drake_vs/camera_frustum"
CAMERA_PATH_PATH = "/drake_vs/camera_path"


def frustum_segments(camera: CameraIntrinsics, depth: float = 0.1):
    """(start, end) 3 x m arrays of the frustum's edges in the camera frame (m)."""
    corners_px = np.array([[-0.5, -0.5], [camera.width - 0.5, -0.5],
                           [camera.width - 0.5, camera.height - 0.5], [-0.5, camera.height - 0.5]])
    xy = camera.normalize(corners_px)
    far = np.column_stack([xy * depth, np.full(4, depth)])
    starts = [np.zeros(3)] * 4 + [far[i] for i in range(4)]
    ends = [far[i] for i in range(4)] + [far[(i + 1) % 4] for i in range(4)]
    return np.array(starts).T, np.array(ends).T


def draw_camera_path(meshcat, log: dict, camera: CameraIntrinsics) -> None:
    """Draw the camera's path (polyline) and a frustum animated along it in the recording."""
    p = np.vstack([log["X_WC_x"], log["X_WC_y"], log["X_WC_z"]])
    meshcat.SetLine(CAMERA_PATH_PATH, p, 2.0, Rgba(1.0, 0.5, 0.0, 1.0))
    start, end = frustum_segments(camera)
    meshcat.SetLineSegments(FRUSTUM_PATH, start, end, 1.5, Rgba(0.1, 0.4, 1.0, 1.0))
    for k, t in enumerate(log["t"]):
        X = se3.pose(p[:, k], [log["X_WC_rx"][k], log["X_WC_ry"][k], log["X_WC_rz"][k]])
        meshcat.SetTransform(FRUSTUM_PATH, X, float(t))
