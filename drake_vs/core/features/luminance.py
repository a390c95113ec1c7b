"""The luminance feature of direct (photometric) visual servoing (Collewet & Marchand 2011).

s = I(region): the grey levels of every pixel of the image minus a ``border`` (px) on each side,
in row-major order, e = I - I*.  One interaction row per pixel, L_I = -(Ix L_x + Iy L_y), with
L_x, L_y the point rows at the pixel's normalised coordinates and depth Z (m; constant, or per
pixel), (Ix, Iy) = (fx dI/du, fy dI/dv) the gradient in grey levels per normalised unit, and
the camera twist in the camera frame (m/s, rad/s).  The gradient is ViSP's 7-tap derivative
filter (``vpImageFilter::derivativeFilterX``) along one axis, no smoothing across it, by
``cv2.sepFilter2D``; it reaches 3 pixels beyond the region, so ``border`` >= 3.  Checked against
central differences of rendered and analytic images (tests/core/features/test_luminance.py).

Theory: docs/theory/photometric.md
"""
from __future__ import annotations

import dataclasses

import cv2
import numpy as np

from drake_vs.core.camera import CameraIntrinsics

#: The 7-tap derivative kernel (correlation order: weights of I[u-3] .. I[u+3]).
DERIVATIVE_KERNEL = np.array([-112.0, -913.0, -2047.0, 0.0, 2047.0, 913.0, 112.0]) / 8418.0
#: Half-width of the kernel: the least border (px).
KERNEL_RADIUS = 3
#: Slopes below this (grey levels per pixel) are round-off of the float32 filter, taken as 0.
GRADIENT_FLOOR = 1e-3


def grey(image) -> np.ndarray:
    """A float32 grey image (H, W) in grey levels [0, 255] from an (H, W), (H, W, 1),
    (H, W, 3) RGB or (H, W, 4) RGBA image (uint8 or float): converted once, here."""
    a = np.asarray(image)
    if a.ndim == 3 and a.shape[2] == 1:
        a = a[..., 0]
    if a.ndim == 3 and a.shape[2] in (3, 4):
        code = cv2.COLOR_RGBA2GRAY if a.shape[2] == 4 else cv2.COLOR_RGB2GRAY
        src = a if a.dtype in (np.uint8, np.float32) else a.astype(np.float32)
        a = cv2.cvtColor(np.ascontiguousarray(src), code)
    if a.ndim != 2:
        raise ValueError(f"an image must be (H, W), (H, W, 1), (H, W, 3) or (H, W, 4), got {np.shape(image)}")
    return a.astype(np.float32, copy=False)


def image_gradient(I: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(dI/du, dI/dv) of a grey image, grey levels per pixel, by the 7-tap kernel (float32)."""
    one = np.ones(1, dtype=np.float32)
    k = DERIVATIVE_KERNEL.astype(np.float32)
    Iu = cv2.sepFilter2D(I, cv2.CV_32F, k, one, borderType=cv2.BORDER_REPLICATE)
    Iv = cv2.sepFilter2D(I, cv2.CV_32F, one, k, borderType=cv2.BORDER_REPLICATE)
    return Iu, Iv


@dataclasses.dataclass(frozen=True)
class Luminance:
    """The luminance feature of a ``camera``'s images: the pixels at least ``border`` px
    from the image's edges (``size`` = (H - 2 border)(W - 2 border) entries)."""

    camera: CameraIntrinsics
    border: int = 10

    name = "luminance"

    def __post_init__(self):
        c = self.camera
        if int(self.border) != self.border or self.border < KERNEL_RADIUS:
            raise ValueError(f"the border must be a whole number of pixels >= {KERNEL_RADIUS} "
                             f"(the gradient kernel's reach), got {self.border}")
        h, w = c.height - 2 * self.border, c.width - 2 * self.border
        if h < 2 or w < 2:
            raise ValueError(f"a border of {self.border} px leaves no region in a "
                             f"{c.width}x{c.height} image")
        b = self.border
        u, v = np.meshgrid(np.arange(b, b + w, dtype=float), np.arange(b, b + h, dtype=float))
        x, y = ((u - c.cx) / c.fx).ravel(), ((v - c.cy) / c.fy).ravel()
        object.__setattr__(self, "_x", x)
        object.__setattr__(self, "_y", y)
        # the per-pixel constants of L_I's rotation columns, computed once
        object.__setattr__(self, "_xy", x * y)
        object.__setattr__(self, "_1px2", 1.0 + x * x)
        object.__setattr__(self, "_1py2", 1.0 + y * y)
        object.__setattr__(self, "_slice", (slice(b, b + h), slice(b, b + w)))

    @property
    def shape(self) -> tuple[int, int]:
        """(rows, columns) of the region."""
        return (self.camera.height - 2 * self.border, self.camera.width - 2 * self.border)

    @property
    def size(self) -> int:
        return self.shape[0] * self.shape[1]

    @property
    def xy(self) -> tuple[np.ndarray, np.ndarray]:
        """The normalised coordinates (x, y) of the region's pixels, row-major."""
        return self._x, self._y

    def crop(self, image: np.ndarray) -> np.ndarray:
        """The region of a full (H, W) array."""
        if image.shape[:2] != (self.camera.height, self.camera.width):
            raise ValueError(f"expected a {self.camera.width}x{self.camera.height} image, "
                             f"got {image.shape[1]}x{image.shape[0]}")
        return image[self._slice]

    def value(self, I: np.ndarray) -> np.ndarray:
        """s: the region's grey levels (float64, row-major) of a grey image (H, W)."""
        return self.crop(I).astype(float).ravel()

    def gradient(self, I: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(Ix, Iy) over the region, in grey levels per normalised unit (fx dI/du, fy dI/dv);
        slopes below :data:`GRADIENT_FLOOR` are zero (so a textureless image has L = 0
        exactly, a singular H, not round-off to invert)."""
        out = []
        for D, f in zip(image_gradient(I), (self.camera.fx, self.camera.fy)):
            d = self.crop(D).astype(float).ravel()
            d[np.abs(d) < GRADIENT_FLOOR] = 0.0
            out.append(f * d)
        return out[0], out[1]

    def interaction_matrix(self, I: np.ndarray, Z) -> np.ndarray:
        """L_I (size, 6) of grey image ``I`` (H, W), with depth ``Z`` (m): a scalar, or a
        full (H, W) depth image (its region is used; inf where nothing returned: the pixel
        is taken as a point at infinity, whose translation rows are zero)."""
        Ix, Iy = self.gradient(I)
        return self.interaction_from_gradient(Ix, Iy, Z)

    def interaction_from_gradient(self, Ix: np.ndarray, Iy: np.ndarray, Z) -> np.ndarray:
        """L_I from the region's gradient (normalised units) and depth(s)."""
        x, y = self._x, self._y
        Z = np.asarray(Z, dtype=float)
        if Z.ndim >= 2:
            Z = self.crop(Z.reshape(self.camera.height, self.camera.width)).ravel()
        if not np.all(Z > 0):           # (NaN compares False: refused too)
            raise ValueError("the luminance interaction matrix needs positive depths")
        # a pixel without a depth return (inf) is a point at infinity: 1/Z = 0
        # built as the rows of Lt = L^T (6, n), each row written in place (one temporary),
        # and returned as its transpose: contiguous rows make H = L^T L and L^T e fast
        iz = 1.0 / Z
        Lt = np.empty((6, x.size))
        tmp = np.empty(x.size)
        np.multiply(Ix, iz, out=Lt[0])
        np.multiply(Iy, iz, out=Lt[1])
        np.multiply(x, Ix, out=Lt[2])
        Lt[2] += np.multiply(y, Iy, out=tmp)
        Lt[2] *= iz
        np.negative(Lt[2], out=Lt[2])
        np.multiply(self._xy, Ix, out=Lt[3])
        Lt[3] += np.multiply(self._1py2, Iy, out=tmp)
        np.negative(Lt[3], out=Lt[3])
        np.multiply(self._1px2, Ix, out=Lt[4])
        Lt[4] += np.multiply(self._xy, Iy, out=tmp)
        np.multiply(x, Iy, out=Lt[5])
        Lt[5] -= np.multiply(y, Ix, out=tmp)
        return Lt.T


__all__ = ["DERIVATIVE_KERNEL", "KERNEL_RADIUS", "GRADIENT_FLOOR", "grey", "image_gradient", "Luminance"]
