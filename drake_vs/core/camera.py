"""Pinhole camera intrinsics: pixels <-> normalised image coordinates.

Frames: the camera frame C has X right, Y down, Z forward (optical axis), as in
OpenCV and Drake's render cameras.  Normalised coordinates are x = X/Z, y = Y/Z;
pixels are u = fx*x + cx, v = fy*y + cy.

Pixel convention (decided once, here): **OpenCV's**, the centre of the top-left
pixel is (0, 0), so a W-pixel-wide image spans u in [-0.5, W - 0.5].  This is
the convention of ``cv2.aruco`` corner detections and ``cv2.solvePnP``.
Drake's ``CameraInfo`` measures from the top-left *corner* of the image, so its
principal point is 0.5 px larger in both axes (measured: a square centred on
``CameraInfo``'s (cx, cy) renders 0.5 px up-left; ``tests/perception/test_render_convention.py``
pins the shift on Drake's renders).  :meth:`CameraIntrinsics.from_camera_info` and
:meth:`CameraIntrinsics.to_camera_info` apply that half-pixel shift.

Lens distortion: OpenCV's model with coefficients (k1, k2, p1, p2, k3) acting on the
normalised coordinates; pixels are then u = fx*xd + cx.  With a non-zero ``distortion``
:meth:`CameraIntrinsics.unnormalize` distorts (``cv2.projectPoints``) and
:meth:`CameraIntrinsics.normalize` undistorts (``cv2.undistortPointsIter``); with
zero coefficients both are the pinhole maps above.  Drake renders pinhole images only: a
distorted true camera is made by warping the render (:mod:`drake_vs.systems.lens_distortion`).

Theory: docs/theory/conventions.md (image coordinates)
"""
from __future__ import annotations

import dataclasses
import math

import cv2
import numpy as np
from pydrake.systems.sensors import CameraInfo

#: Offset added to an OpenCV-convention principal point to get Drake's.
DRAKE_HALF_PIXEL = 0.5


@dataclasses.dataclass(frozen=True)
class CameraIntrinsics:
    """Image size (px), pinhole intrinsics (px), OpenCV pixel convention, and the lens
    ``distortion`` (k1, k2, p1, p2, k3), zero by default."""

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float
    distortion: tuple = (0.0, 0.0, 0.0, 0.0, 0.0)

    def __post_init__(self):
        if int(self.width) != self.width or int(self.height) != self.height:
            raise ValueError("camera width and height must be whole numbers of pixels")
        if self.width <= 0 or self.height <= 0:
            raise ValueError(
                f"camera width and height must be positive, got {self.width}x{self.height}")
        if not (self.fx > 0 and self.fy > 0):
            raise ValueError(f"camera focal lengths must be positive, got fx={self.fx}, fy={self.fy}")
        if not (math.isfinite(self.cx) and math.isfinite(self.cy)):
            raise ValueError("camera principal point must be finite")
        d = tuple(float(c) for c in self.distortion)
        if len(d) != 5 or not all(math.isfinite(c) for c in d):
            raise ValueError(f"camera distortion must be 5 finite numbers (k1, k2, p1, p2, k3), got {self.distortion}")
        object.__setattr__(self, "distortion", d)

    @property
    def distorted(self) -> bool:
        """True when any distortion coefficient is non-zero."""
        return any(self.distortion)

    def pinhole(self) -> "CameraIntrinsics":
        """The same intrinsics without distortion."""
        return dataclasses.replace(self, distortion=(0.0,) * 5)

    # --- construction -----------------------------------------------------
    @staticmethod
    def from_fov(width: int, height: int, fov_y: float) -> "CameraIntrinsics":
        """Square pixels, vertical field of view ``fov_y`` (rad), centred principal point."""
        f = height / 2.0 / math.tan(fov_y / 2.0)
        return CameraIntrinsics(width, height, f, f, width / 2.0 - 0.5, height / 2.0 - 0.5)

    @staticmethod
    def from_camera_info(info) -> "CameraIntrinsics":
        """From a ``pydrake.systems.sensors.CameraInfo`` (half-pixel shift applied)."""
        return CameraIntrinsics(
            info.width(), info.height(), info.focal_x(), info.focal_y(),
            info.center_x() - DRAKE_HALF_PIXEL, info.center_y() - DRAKE_HALF_PIXEL)

    def to_camera_info(self):
        """To a ``pydrake.systems.sensors.CameraInfo`` (half-pixel shift applied); the
        render is pinhole, so the distortion is not part of it."""
        return CameraInfo(self.width, self.height, self.fx, self.fy,
                          self.cx + DRAKE_HALF_PIXEL, self.cy + DRAKE_HALF_PIXEL)

    @property
    def K(self) -> np.ndarray:
        """3x3 camera matrix (OpenCV convention)."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    # --- conversions ------------------------------------------------------
    def normalize(self, uv) -> np.ndarray:
        """Pixels (..., 2) -> normalised (undistorted) coordinates (..., 2)."""
        uv = np.asarray(uv, dtype=float)
        if not self.distorted:
            return (uv - (self.cx, self.cy)) / (self.fx, self.fy)
        flat = uv.reshape(-1, 1, 2)
        out = np.full(flat.shape, np.nan)
        ok = np.isfinite(flat).all(axis=-1)[:, 0]
        if ok.any():
            out[ok] = cv2.undistortPointsIter(
                np.ascontiguousarray(flat[ok]), self.K, np.array(self.distortion), None, None,
                (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 100, 1e-14))
        return out.reshape(uv.shape)

    def unnormalize(self, xy) -> np.ndarray:
        """Normalised coordinates (..., 2) -> pixels (..., 2), distorted by the lens."""
        xy = np.asarray(xy, dtype=float)
        if not self.distorted:
            return xy * (self.fx, self.fy) + (self.cx, self.cy)
        flat = xy.reshape(-1, 2)
        out = np.full(flat.shape, np.nan)
        ok = np.isfinite(flat).all(axis=-1)
        if ok.any():
            p = np.column_stack([flat[ok], np.ones(ok.sum())])
            uv, _ = cv2.projectPoints(p, np.zeros(3), np.zeros(3), self.K, np.array(self.distortion))
            out[ok] = uv.reshape(-1, 2)
        return out.reshape(xy.shape)

    def in_image(self, uv, margin: float = 0.0) -> np.ndarray:
        """True where pixel (..., 2) lies inside the image, at least ``margin`` px from its border."""
        uv = np.asarray(uv, dtype=float)
        lo = -0.5 + margin
        return ((uv[..., 0] >= lo) & (uv[..., 0] <= self.width - 0.5 - margin)
                & (uv[..., 1] >= lo) & (uv[..., 1] <= self.height - 0.5 - margin))

    def border_distance(self, uv) -> np.ndarray:
        """Signed distance (px) of pixel (..., 2) to the nearest image border; negative outside."""
        uv = np.asarray(uv, dtype=float)
        return np.minimum.reduce([uv[..., 0] + 0.5, self.width - 0.5 - uv[..., 0],
                                  uv[..., 1] + 0.5, self.height - 0.5 - uv[..., 1]])


@dataclasses.dataclass(frozen=True)
class Projection:
    """Points seen by a camera: normalised coordinates, pixels, depth, visibility.

    ``in_front`` is False for a point with Z <= ``min_depth``; its ``xy``/``uv`` are
    then NaN (never silently projected).  ``visible`` = in front and inside the image.
    """

    xy: np.ndarray        # (n, 2) normalised coordinates
    uv: np.ndarray        # (n, 2) pixels
    depth: np.ndarray     # (n,) Z in the camera frame, m
    in_front: np.ndarray  # (n,) bool
    visible: np.ndarray   # (n,) bool


def project_points(camera: CameraIntrinsics, p_C, min_depth: float = 1e-6) -> Projection:
    """Project points ``p_C`` (n, 3), expressed in the camera frame C (m)."""
    p_C = np.atleast_2d(np.asarray(p_C, dtype=float))
    if p_C.shape[-1] != 3:
        raise ValueError(f"points must have shape (n, 3), got {p_C.shape}")
    Z = p_C[:, 2].copy()
    in_front = Z > min_depth
    with np.errstate(divide="ignore", invalid="ignore"):
        xy = np.where(in_front[:, None], p_C[:, :2] / Z[:, None], np.nan)
    uv = camera.unnormalize(xy)
    visible = in_front & camera.in_image(uv)
    return Projection(xy=xy, uv=uv, depth=Z, in_front=in_front, visible=visible)
