"""Straight lines as :class:`~drake_vs.core.features.base.Feature` objects: the image
line (rho, theta) of a 3D line of the target (Espiau, Chaumette & Rives 1992; ViSP's
``vpFeatureLine``).

The 3D line through P1, P2 (m, in O) images to x cos(theta) + y sin(theta) = rho in normalised
coordinates (x right, y down), theta in (-pi, pi].  The representation is fixed by the oriented
line P1 -> P2 (no reference, no state): with n = P2 x P1 in the camera frame C,
theta = atan2(n_y, n_x), rho = -n_z / ||(n_x, n_y)|| (a signed distance), continuous through
rho = 0.  :func:`polygon_edges` with corners clockwise on screen gives outward normals.  The
interaction matrix (:func:`line_interaction_matrix`) takes any plane A X + B Y + C Z + D = 0
(in C, D != 0) through the line; :meth:`ImageLine.plane` by default the one perpendicular to
the interpretation plane.  A detector's unoriented line is matched to the prediction by
:func:`drake_vs.perception.line_detection.match_lines`.

Frames: C camera, O object; X_CO = cMo (Drake RigidTransform).

Theory: docs/theory/points_lines_ellipses.md
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np
from pydrake.math import RigidTransform

from drake_vs.core.features.base import Feature, wrap_angle
from drake_vs.core.features.config import FEATURES, FeatureConfig, bounded

#: Below this ||(n_x, n_y)|| / (||P1|| ||P2||) the image line is undefined: the camera
#: centre is (nearly) on the 3D line, or the line lies in the focal plane.
_DEGENERATE = 1e-12


def line_interaction_matrix(rho: float, theta: float, plane) -> np.ndarray:
    """L (2, 6) of the image line (rho, theta) of a 3D line on the plane
    ``plane`` = (A, B, C, D), A X + B Y + C Z + D = 0 in the camera frame, D != 0
    (module docstring; Espiau, Chaumette & Rives 1992)."""
    A, B, C, D = (float(v) for v in np.asarray(plane, dtype=float).reshape(4))
    scale = math.sqrt(A * A + B * B + C * C)
    if not (abs(D) > 1e-9 * max(scale, 1e-300)) or not math.isfinite(D):
        raise ValueError("the line's plane passes through the camera centre (D = 0)")
    co, si = math.cos(theta), math.sin(theta)
    lr = (A * rho * co + B * rho * si + C) / D
    lt = (A * si - B * co) / D
    r2 = 1.0 + rho * rho
    return np.array([[lr * co, lr * si, -lr * rho, r2 * si, -r2 * co, 0.0],
                     [lt * co, lt * si, -lt * rho, -rho * co, -rho * si, -1.0]])


class ImageLine(Feature):
    """The image (rho, theta) of the 3D line through ``p1_O`` and ``p2_O`` (3,) m in O,
    oriented from p1 to p2 (module docstring)."""

    name = "line"
    size = 2
    row_names = ("rho", "theta")

    def __init__(self, p1_O, p2_O):
        p = np.array([p1_O, p2_O], dtype=float)
        if p.shape != (2, 3) or not np.all(np.isfinite(p)):
            raise ValueError(f"a line needs two finite 3D points (m), got shape {p.shape}")
        if not np.linalg.norm(p[1] - p[0]) > 1e-9:
            raise ValueError("a line needs two distinct points")
        self.points_O = p

    def endpoints_C(self, X_CO: RigidTransform) -> np.ndarray:
        """The two points in the camera frame (2, 3), m; both must be in front of it."""
        P = X_CO.multiply(self.points_O.T).T
        if not np.all(P[:, 2] > 0):
            raise ValueError("a line endpoint is behind the camera")
        return P

    def _normal(self, P: np.ndarray) -> np.ndarray:
        n = np.cross(P[1], P[0])
        if not np.hypot(n[0], n[1]) > _DEGENERATE * np.linalg.norm(P[0]) * np.linalg.norm(P[1]):
            raise ValueError("the image line is undefined: the camera centre is on the 3D line")
        return n

    def measure(self, X_CO: RigidTransform) -> np.ndarray:
        n = self._normal(self.endpoints_C(X_CO))
        return np.array([-n[2] / math.hypot(n[0], n[1]), float(wrap_angle(math.atan2(n[1], n[0])))])

    def plane(self, X_CO: RigidTransform, direction_C=None) -> np.ndarray:
        """(A, B, C, D) of a plane through the line, in C, (A, B, C) unit: by default the
        plane perpendicular to the interpretation plane (module docstring); with
        ``direction_C`` (3,), the plane through the line and that direction (not parallel
        to the line; the plane must not contain the camera centre)."""
        P = self.endpoints_C(X_CO)
        u = P[1] - P[0]
        w = self._normal(P) if direction_C is None else np.asarray(direction_C, dtype=float)
        N = np.cross(u, w)
        norm = np.linalg.norm(N)
        if not norm > 1e-12 * np.linalg.norm(u) * np.linalg.norm(w):
            raise ValueError("the plane direction is parallel to the line")
        N = N / norm
        return np.append(N, -N @ P[0])

    def interaction_matrix(self, s, X_CO: RigidTransform, plane=None) -> np.ndarray:
        """L (2, 6) at s = (rho, theta), the plane from the pose (:meth:`plane`) unless
        ``plane`` = (A, B, C, D) in C is given."""
        rho, theta = np.asarray(s, dtype=float).reshape(2)
        return line_interaction_matrix(rho, theta, self.plane(X_CO) if plane is None else plane)

    def error(self, s, s_star) -> np.ndarray:
        """(rho - rho*, theta - theta* wrapped to (-pi, pi]); s and s* in the same
        (oriented) representation, as :meth:`measure` gives them."""
        d = np.asarray(s, dtype=float) - np.asarray(s_star, dtype=float)
        return np.array([d[0], float(wrap_angle(d[1]))])


def polygon_edges(points_O, closed: bool = True) -> list[ImageLine]:
    """The lines of a polygon's edges, corner k -> corner k + 1 (``points_O`` (n, 3), m,
    in O; ``closed``: with the edge from the last corner back to the first).  With the
    corners clockwise on screen the normals point outward (module docstring)."""
    p = np.asarray(points_O, dtype=float)
    if p.ndim != 2 or p.shape[1] != 3 or p.shape[0] < 2:
        raise ValueError("polygon corners must be an (n >= 2, 3) array in metres, "
                         f"got shape {p.shape}")
    n = p.shape[0]
    pairs = [(k, (k + 1) % n) for k in range(n if closed and n > 2 else n - 1)]
    return [ImageLine(p[a], p[b]) for a, b in pairs]


def square_edges(points_O) -> list[ImageLine]:
    """The four edge lines of a quadrilateral (4, 3) (:func:`polygon_edges`)."""
    p = np.asarray(points_O, dtype=float)
    if p.shape != (4, 3):
        raise ValueError(f"a square needs 4 corners (4, 3), got shape {p.shape}")
    return polygon_edges(p)


# --- the scenario blocks (servo.scheme: !Features {features: [...]}) ---------------------------


@FEATURES.register
@dataclasses.dataclass
class Lines(FeatureConfig):
    """The image lines (rho, theta) of the edges of the polygon whose corners are
    target.points, in order (corner k to k + 1, closed): 2 rows per edge."""
    free_flying_image = False               # (edges are detected on the robot's renders only)

    def build(self, ctx):
        return polygon_edges(ctx.points_O)


@FEATURES.register
@dataclasses.dataclass
class Line(FeatureConfig):
    """The image line (rho, theta) of the 3D line through ``p1`` and ``p2`` (m, in O;
    its direction fixes the sign of rho): 2 rows."""
    free_flying_image = False
    p1: list[float] = bounded(None, -100.0, 100.0, factory=lambda: [0.0, 0.0, 0.0])
    p2: list[float] = bounded(None, -100.0, 100.0, factory=lambda: [0.1, 0.0, 0.0])

    def build(self, ctx):
        return [ImageLine(self.p1, self.p2)]

    def check(self, key, ctx):
        if not (len(self.p1) == 3 and len(self.p2) == 3 and self.p1 != self.p2):
            raise ValueError(f"{key}: p1 and p2 are two different 3-vectors (m, in O)")


__all__ = ["ImageLine", "line_interaction_matrix", "polygon_edges", "square_edges", "Lines", "Line"]
