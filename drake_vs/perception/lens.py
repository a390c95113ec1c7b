"""Lens distortion of the true camera, applied to Drake's pinhole renders with ``cv2.remap``.

Drake renders pinhole images only.  A camera with OpenCV distortion (k1, k2, p1, p2, k3,
:class:`drake_vs.core.camera.CameraIntrinsics`) is made by warping a pinhole render: every
pixel ``uv`` of the DISTORTED output image shows the scene point on the ray
``camera.normalize(uv)`` (undistorted normalised coordinates, ``cv2.undistortPointsIter``),
which the pinhole render shows at ``render.unnormalize(camera.normalize(uv))``.  The maps
hold those render pixels (OpenCV pixel convention, as ``cv2.remap`` reads them); colour is
sampled bilinearly, depth (Z along the optical axis, the same for the distorted pixel as for
the 3D point it sees) with the nearest neighbour, so no depth is invented across an edge.

Barrel distortion (k1 < 0) sees more than the pinhole image of the same size: the rays of
the distorted image's corners leave that image.  :func:`render_camera` gives the pinhole
intrinsics (same fx, fy; the image grown and the principal point shifted) whose render covers
every ray of the distorted image, so the warped image has no blank border.

:func:`check_invertible` refuses coefficients whose distortion folds over inside the image
(the radial map r -> r (1 + k1 r^2 + k2 r^4 + k3 r^6) must increase up to the image
corners, and undistorting the border pixels must give back the same pixels), so that
undistortion, and therefore the maps, are well defined.
"""
from __future__ import annotations

import dataclasses
import math

import cv2
import numpy as np

from drake_vs.core.camera import CameraIntrinsics

#: px: the render pinhole image is grown by this much beyond the sampled area (bilinear needs a neighbour)
RENDER_MARGIN = 2
#: px: largest round-trip error (undistort, distort) accepted on the image border
ROUND_TRIP_PX = 1e-3


def _border_pixels(camera: CameraIntrinsics, per_side: int = 64) -> np.ndarray:
    """(n, 2) pixels along the four image borders (corners included), OpenCV convention."""
    u = np.linspace(-0.5, camera.width - 0.5, per_side)
    v = np.linspace(-0.5, camera.height - 0.5, per_side)
    lo_u, hi_u, lo_v, hi_v = -0.5, camera.width - 0.5, -0.5, camera.height - 0.5
    return np.concatenate([np.column_stack([u, np.full_like(u, lo_v)]),
                           np.column_stack([u, np.full_like(u, hi_v)]),
                           np.column_stack([np.full_like(v, lo_u), v]),
                           np.column_stack([np.full_like(v, hi_u), v])])


def check_invertible(camera: CameraIntrinsics) -> None:
    """ValueError unless ``camera``'s distortion is one-to-one over the image (see module doc)."""
    if not camera.distorted:
        return
    k1, k2, p1, p2, k3 = camera.distortion
    corners = np.array([[-0.5, -0.5], [camera.width - 0.5, -0.5],
                        [-0.5, camera.height - 0.5], [camera.width - 0.5, camera.height - 0.5]])
    # the distorted radius the image reaches (pinhole estimate), with a margin for tangential terms
    r_image = float(np.max(np.hypot(*camera.pinhole().normalize(corners).T)))
    r = np.linspace(0.0, 4.0 * r_image + 1.0, 20001)
    r2 = r * r
    radial = r * (1 + k1 * r2 + k2 * r2 * r2 + k3 * r2 ** 3)
    slope = 1 + 3 * k1 * r2 + 5 * k2 * r2 * r2 + 7 * k3 * r2 ** 3
    reach = np.nonzero(radial >= 1.05 * r_image)[0]
    if reach.size == 0 or np.any(slope[:reach[0] + 1] <= 0):
        raise ValueError(
            f"the distortion {list(camera.distortion)} is not monotonic over the image (its radial "
            f"map r (1 + k1 r^2 + k2 r^4 + k3 r^6) stops increasing before the image corners, "
            f"normalised radius {r_image:.3g}): undistortion is not defined there")
    border = _border_pixels(camera)
    back = camera.unnormalize(camera.normalize(border))
    err = float(np.max(np.abs(back - border))) if np.isfinite(back).all() else math.inf
    if not err <= ROUND_TRIP_PX:
        raise ValueError(
            f"the distortion {list(camera.distortion)} cannot be undone on the image border "
            f"(undistort then distort is off by {err:.3g} px): it folds over inside the image")


def render_camera(camera: CameraIntrinsics) -> CameraIntrinsics:
    """The pinhole intrinsics to render so that warping to ``camera`` samples only rendered
    pixels: ``camera.pinhole()`` grown to contain every ray of the distorted image (plus
    :data:`RENDER_MARGIN` px); ``camera`` itself (pinhole) when it has no distortion."""
    if not camera.distorted:
        return camera
    pin = camera.pinhole()
    uv = pin.unnormalize(camera.normalize(_border_pixels(camera, 256)))
    lo = np.floor(np.minimum(uv.min(axis=0), [0.0, 0.0])) - RENDER_MARGIN
    hi = np.ceil(np.maximum(uv.max(axis=0), [camera.width - 1.0, camera.height - 1.0])) + RENDER_MARGIN
    x0, y0 = int(lo[0]), int(lo[1])            # <= 0: the pinhole image's (0, 0) moves to (-x0, -y0)
    return CameraIntrinsics(int(hi[0]) - x0 + 1, int(hi[1]) - y0 + 1, camera.fx, camera.fy,
                            camera.cx - x0, camera.cy - y0)


def distortion_maps(camera: CameraIntrinsics, render: CameraIntrinsics | None = None):
    """(map_x, map_y), float32 (H, W) for ``cv2.remap``: for every pixel of the distorted
    image of ``camera``, the pixel of the pinhole image rendered with ``render`` (default
    ``camera.pinhole()``) that shows the same ray,
    ``render.unnormalize(camera.normalize(pixel))``."""
    render = camera.pinhole() if render is None else render
    if render.distorted:
        raise ValueError("the render camera must be pinhole (Drake renders pinhole images)")
    u, v = np.meshgrid(np.arange(camera.width, dtype=float), np.arange(camera.height, dtype=float))
    uv = render.unnormalize(camera.normalize(np.stack([u, v], axis=-1)))
    return uv[..., 0].astype(np.float32), uv[..., 1].astype(np.float32)


def distort_image(img: np.ndarray, maps, nearest: bool = False, border_value=0) -> np.ndarray:
    """``img`` (the pinhole render, (h, w) or (h, w, c)) warped to the distorted image of the
    maps' shape: bilinear (colour) or ``nearest`` (depth, labels).  Pixels whose ray the
    render does not hold get ``border_value``."""
    map_x, map_y = maps
    squeeze = img.ndim == 3 and img.shape[2] == 1      # cv2.remap drops a single channel
    out = cv2.remap(img, map_x, map_y, cv2.INTER_NEAREST if nearest else cv2.INTER_LINEAR,
                    borderMode=cv2.BORDER_CONSTANT, borderValue=border_value)
    return out[..., None] if squeeze else out


@dataclasses.dataclass(frozen=True)
class LensWarp:
    """What a renderer needs for a distorted ``camera``: the pinhole ``render`` intrinsics
    (:func:`render_camera`) and the maps from it to the distorted image."""
    camera: CameraIntrinsics
    render: CameraIntrinsics
    maps: tuple

    @staticmethod
    def of(camera: CameraIntrinsics) -> "LensWarp":
        render = render_camera(camera)
        return LensWarp(camera, render, distortion_maps(camera, render))

    def apply(self, color: np.ndarray, depth: np.ndarray):
        """(colour, depth) of the distorted camera from the pinhole render's (colour
        bilinear, depth nearest; no ray: black colour, no depth return)."""
        out_color = distort_image(color, self.maps)
        out_depth = distort_image(depth, self.maps, nearest=True, border_value=float("inf"))
        return out_color, out_depth


__all__ = ["check_invertible", "render_camera", "distortion_maps", "distort_image", "LensWarp",
           "RENDER_MARGIN"]
