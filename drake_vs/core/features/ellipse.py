"""The image of a circle: an ellipse, s = (xg, yg, n20, n11, n02) (normalised coordinates).

A circle of radius r (m) centred at c with unit normal n (camera frame, from the target frame
through X_CO) projects to an ellipse, computed exactly from the cone of rays through it; s is
the image region's centroid and normalised centred moments n_ij = mu_ij / a.  The interaction
matrix is Chaumette's (2004) region rows on the circle's plane
(:func:`drake_vs.core.features.image_moments.plane_coefficients`), checked against finite
differences.  A circle is invariant to rotations about its axis: the task's rank is 5
(FeatureTask reports it); a point on the rim gives the sixth.

Theory: docs/theory/points_lines_ellipses.md
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np
from pydrake.math import RigidTransform

from drake_vs.core.features.base import Feature
from drake_vs.core.features.config import FEATURES, FeatureConfig, PrintedShape, bounded
from drake_vs.core.features.image_moments import (area_interaction_row, centred_moment_interaction_row,
                                                  centroid_interaction_rows, plane_coefficients)


def circle_image_conic(c_C, n_C, r: float) -> np.ndarray:
    """Q (3, 3) with q^T Q q = 0 on the image of the circle (centre ``c_C``, normal ``n_C``,
    radius ``r``, camera frame), q = (x, y, 1); negative inside."""
    c = np.asarray(c_C, dtype=float).reshape(3)
    n = np.asarray(n_C, dtype=float).reshape(3)
    n = n / np.linalg.norm(n)
    d = float(n @ c)
    return (d * d * np.eye(3) - d * (np.outer(c, n) + np.outer(n, c))
            + (float(c @ c) - r * r) * np.outer(n, n))


def ellipse_from_conic(Q) -> tuple[np.ndarray, np.ndarray]:
    """(p0 (2,), S (2, 2)) of the ellipse {(p - p0)^T S^-1 (p - p0) <= 1} of the conic Q
    (interior q^T Q q < 0); raises if Q is not a bounded ellipse."""
    Q = np.asarray(Q, dtype=float)
    if Q[0, 0] + Q[1, 1] < 0:
        Q = -Q                              # interior where q^T Q q < 0 needs M > 0
    M, b, e = Q[:2, :2], Q[:2, 2], Q[2, 2]
    if not (M[0, 0] > 0 and np.linalg.det(M) > 0):
        raise ValueError("the circle's image is not a bounded ellipse (is the circle in front "
                         "of the camera?)")
    p0 = -np.linalg.solve(M, b)
    k = float(b @ np.linalg.solve(M, b)) - e          # b^T M^-1 b - e
    if not k > 0:
        raise ValueError("the circle's image is degenerate")
    return p0, k * np.linalg.inv(M)


class ImageEllipse(Feature):
    """The image of a circle of radius ``radius`` (m) centred at ``center_O`` with normal
    ``normal_O`` in the target frame O: s = (xg, yg, n20, n11, n02) (module docstring)."""

    name = "ellipse"
    size = 5
    row_names = ("xg", "yg", "n20", "n11", "n02")

    def __init__(self, center_O, normal_O, radius: float):
        self.center_O = np.asarray(center_O, dtype=float).reshape(3)
        n = np.asarray(normal_O, dtype=float).reshape(3)
        if not np.all(np.isfinite(self.center_O)) or not np.all(np.isfinite(n)) or np.linalg.norm(n) == 0:
            raise ValueError("the circle needs a finite centre and a non-zero normal")
        self.normal_O = n / np.linalg.norm(n)
        if not (radius > 0 and math.isfinite(radius)):
            raise ValueError(f"the circle's radius must be positive, got {radius}")
        self.radius = float(radius)

    def _in_camera(self, X_CO: RigidTransform):
        return X_CO.multiply(self.center_O), X_CO.rotation().multiply(self.normal_O)

    def ellipse(self, X_CO: RigidTransform) -> tuple[np.ndarray, np.ndarray]:
        """(centre (2,), S (2, 2)) of the image ellipse, normalised coordinates."""
        c, n = self._in_camera(X_CO)
        # the circle's lowest depth: its centre's less r times the in-plane part of the z axis
        if not c[2] - self.radius * math.sqrt(max(0.0, 1.0 - n[2] * n[2])) > 0.0:
            raise ValueError("the circle is not entirely in front of the camera")
        return ellipse_from_conic(circle_image_conic(c, n, self.radius))

    def plane(self, X_CO: RigidTransform) -> tuple[float, float, float]:
        """(A, B, C) of the circle's plane, 1/Z = A x + B y + C."""
        c, n = self._in_camera(X_CO)
        return plane_coefficients(n, c)

    def measure(self, X_CO):
        p0, S = self.ellipse(X_CO)
        return np.array([p0[0], p0[1], S[0, 0] / 4.0, S[0, 1] / 4.0, S[1, 1] / 4.0])

    def interaction_matrix(self, s, X_CO):
        xg, yg, n20, n11, n02 = np.asarray(s, dtype=float)
        A, B, C = self.plane(X_CO)
        nu = np.zeros((4, 4))                 # mu / a up to order 3 (odd orders 0)
        nu[0, 0], nu[2, 0], nu[1, 1], nu[0, 2] = 1.0, n20, n11, n02
        La_a = area_interaction_row(1.0, xg, yg, A, B, C)
        rows = [centroid_interaction_rows(xg, yg, n20, n11, n02, A, B, C)]
        for (i, j) in [(2, 0), (1, 1), (0, 2)]:
            rows.append((centred_moment_interaction_row(i, j, nu, xg, yg, A, B, C)
                         - nu[i, j] * La_a)[None, :])
        return np.vstack(rows)


def ellipse_features_from_moments(M) -> np.ndarray:
    """s = (xg, yg, n20, n11, n02) of an image region of moments ``M``
    (:class:`~drake_vs.core.features.image_moments.RegionMoments`, e.g. measured on an image):
    the same quantities :meth:`ImageEllipse.measure` gives for the image of a disc."""
    return np.array([M.xg, M.yg, M.n(2, 0), M.n(1, 1), M.n(0, 2)])


# --- the scenario block (servo.scheme: !Features {features: [...]}) ----------------------------


@FEATURES.register
@dataclasses.dataclass
class Ellipse(FeatureConfig):
    """The image of a circle of the target (a disc's rim): centre ``center`` (m, in O),
    ``normal`` (in O) and ``radius`` (m); 5 rows (xg, yg, n20, n11, n02).  Measured on the
    robot's images (``measure: image``) it is a dark disc printed on target.plate."""
    printed = True
    center: list[float] = bounded(None, -100.0, 100.0, factory=lambda: [0.0, 0.0, 0.0])
    normal: list[float] = bounded(None, -1e3, 1e3, factory=lambda: [0.0, 0.0, 1.0])
    radius: float = bounded(0.1, 0.0, 100.0, low_open=True)

    def build(self, ctx):
        return [ImageEllipse(self.center, self.normal, self.radius)]

    def check(self, key, ctx):
        if not (len(self.center) == 3 and len(self.normal) == 3):
            raise ValueError(f"{key}: center and normal are 3-vectors")

    def printed_shape(self, key):
        c, n = self.center, self.normal
        if not (abs(c[2]) < 1e-9 and abs(n[0]) < 1e-12 and abs(n[1]) < 1e-12):
            raise ValueError(f"{key}: printed on the plate, the disc has center z = 0 and normal [0, 0, 1]")
        return PrintedShape(center=(float(c[0]), float(c[1])), radius=float(self.radius))


__all__ = ["ImageEllipse", "circle_image_conic", "ellipse_from_conic", "ellipse_features_from_moments", "Ellipse"]
