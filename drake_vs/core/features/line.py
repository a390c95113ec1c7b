"""Straight lines as :class:`~drake_vs.core.features.base.Feature` objects: the image
line (rho, theta) of a 3D line of the target (Espiau, Chaumette & Rives 1992; ViSP's
``vpFeatureLine``).

Value
-----
A 3D line of the target is given by two of its points P1, P2 (m, in O).  Its image, in
normalised coordinates (x right, y down, the image plane at Z = 1), is the line

    x cos(theta) + y sin(theta) = rho,        s = (rho, theta),  theta in (-pi, pi].

**Orientation convention.**  (rho, theta) and (-rho, theta + pi) are the same unoriented
line; the feature fixes the representation with the *oriented* 3D line P1 -> P2, so that
no reference and no state are needed: with P1, P2 in the camera frame C,

    n = P2 x P1   (the normal of the plane through the camera centre and the line),
    theta = atan2(n_y, n_x),   rho = -n_z / ||(n_x, n_y)||.

For endpoints in front of the camera, p_i = (x_i, y_i) their images, this is
(cos theta, sin theta) = (y2 - y1, x1 - x2) / ||p2 - p1||: the image direction p1 -> p2
turned by -90 deg in (x right, y down) coordinates (on screen: to the left of the
direction of travel), and rho = (x1 y2 - x2 y1) / ||p2 - p1||, a *signed* distance (rho
may be negative).  n is a smooth function of the pose, so (rho, theta) is continuous (theta
up to the 2 pi of atan2, which :meth:`ImageLine.error` wraps) on every path that keeps the
camera centre off the 3D line and the line off the focal plane Z = 0 -- in particular
through rho = 0 (the line through the principal point), where the "rho >= 0" convention
would flip theta by pi.  This is the form of ViSP's ``vpLine`` (rho = -c / ||(a, b)||,
theta = atan2(b, a) for the interpretation-plane normal (a, b, c)), which orients the
normal by the order of the line's two planes, (a, b, c) = d1 (A2, B2, C2) - d2 (A1, B1, C1).
For :func:`polygon_edges` with the corners clockwise on screen (in (x right, y down):
top-left, top-right, bottom-right, bottom-left; e.g. the corners (-a, -a), (a, -a),
(a, a), (-a, a) of O's xy-plane seen by a camera with O's axes), every normal points
out of the polygon and rho > 0 for each edge while the principal point is inside it.  An unoriented measurement (a
detector's) is put in this representation by choosing, of (rho, theta) and (-rho,
theta + pi), the one closest to the prediction
(:func:`drake_vs.perception.line_detection.match_lines` does).

Interaction matrix
------------------
With the 3D line on a plane A X + B Y + C Z + D = 0 (in C, D != 0) and
c = cos(theta), s = sin(theta) (Espiau, Chaumette & Rives 1992; the form ViSP's
``vpFeatureLine`` uses):

    lambda_rho   = (A rho c + B rho s + C) / D,      lambda_theta = (A s - B c) / D
    L_rho   = [lambda_rho c,   lambda_rho s,   -lambda_rho rho,   (1 + rho^2) s, -(1 + rho^2) c,  0]
    L_theta = [lambda_theta c, lambda_theta s, -lambda_theta rho, -rho c,        -rho s,         -1]

(derivation: on the line, 1/Z = -(A x + B y + C)/D = -lambda_rho + t lambda_theta at the
point x = rho (c, s) + t (-s, c); differentiate x c + y s = rho with the point's motion
field and identify the terms in t^0 and t^1).  Checked against central finite
differences of :meth:`ImageLine.measure` under the camera twist (rel. error < 1e-9, see
``tests/core/features/test_line.py``); the published rows agree with them in this convention
(camera twist in C, target fixed), including the sign of lambda_rho and the -1 of
theta against wz.  The matrix is the same for the two representations of a line:
(rho, theta) -> (-rho, theta + pi) leaves lambda_rho and L_theta unchanged and negates
lambda_theta and L_rho, as the derivative of -rho must be.

The line lies on infinitely many planes; any plane through it and not through the camera
centre gives the same L (the two lambdas depend on the plane only through the line).
:meth:`ImageLine.plane` takes by default the plane through the line *perpendicular to the
interpretation plane* (the plane through the line and the camera centre), whose
distance to the camera centre is the distance of the line to it, so D = 0 only when the
camera centre is on the line, where the image line is undefined anyway.

Frames: C camera, O object; X_CO = cMo (Drake RigidTransform).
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
