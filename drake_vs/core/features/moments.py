"""Image features of a set of points: segment angle, polygon area, sqrt(area), centroids.

Used by partitioned IBVS (Corke & Hutchinson 2001; :class:`drake_vs.core.schemes.PartitionedIbvs`).
All in normalised image coordinates (x right, y down), camera twist
v = (vx, vy, vz, wx, wy, wz) in the camera frame; each interaction row is the chain rule through
the point rows (:mod:`drake_vs.core.features.point`), exact for points at the given depths.
The segment angle theta_ij = atan2(dy, dx) has d theta/dt = -wz (y down); the shoelace area is
signed (vertices in polygon order).  Moments of any order and Chaumette's rows for them are in
:mod:`drake_vs.core.features.image_moments`.

Theory: docs/theory/points_lines_ellipses.md (features), docs/theory/pose_schemes.md
(the partitioned law and its wz sign)
"""
from __future__ import annotations

import math

import numpy as np

from drake_vs.core.features.point import point_interaction_matrix


def _xy(xy) -> np.ndarray:
    xy = np.asarray(xy, dtype=float)
    if xy.ndim != 2 or xy.shape[1] != 2:
        raise ValueError(f"points must have shape (n, 2), got {xy.shape}")
    return xy


def wrap_angle(a: float) -> float:
    """Angle (rad) wrapped to (-pi, pi]."""
    w = math.remainder(float(a), 2.0 * math.pi)      # in [-pi, pi]
    return math.pi if w == -math.pi else w


# --- segment angle ----------------------------------------------------------
def segment_angle(xy, i: int, j: int) -> float:
    """theta_ij = atan2(y_j - y_i, x_j - x_i) (rad) of image points i -> j."""
    xy = _xy(xy)
    dx, dy = xy[j] - xy[i]
    if dx == 0.0 and dy == 0.0:
        raise ValueError(f"points {i} and {j} coincide: their segment has no angle")
    return math.atan2(dy, dx)


def segment_angle_interaction_row(xy, Z, i: int, j: int) -> np.ndarray:
    """L_theta (6,): d theta_ij/dt = L_theta v, points at depths ``Z`` (n,) or a scalar."""
    xy = _xy(xy)
    if i == j:
        raise ValueError("a segment needs two different points")
    Z = np.broadcast_to(np.asarray(Z, dtype=float), xy.shape[:1])
    Li = point_interaction_matrix(xy[[i]], Z[[i]])
    Lj = point_interaction_matrix(xy[[j]], Z[[j]])
    dx, dy = xy[j] - xy[i]
    l2 = dx * dx + dy * dy
    if l2 == 0.0:
        raise ValueError(f"points {i} and {j} coincide: their segment has no angle")
    dL = Lj - Li
    return (dx * dL[1] - dy * dL[0]) / l2


def longest_segment(xy) -> tuple[int, int]:
    """(i, j), i < j, of the two points farthest apart (Corke & Hutchinson's advice)."""
    xy = _xy(xy)
    d = np.linalg.norm(xy[:, None, :] - xy[None, :, :], axis=-1)
    i, j = np.unravel_index(int(np.argmax(d)), d.shape)
    return (int(min(i, j)), int(max(i, j)))


# --- area -------------------------------------------------------------------
def polygon_area(xy) -> float:
    """Signed shoelace area of the polygon with vertices ``xy`` (n, 2) in order.

    Positive when the vertices run clockwise as displayed (y down), e.g. the tag
    order top-left, top-right, bottom-right, bottom-left.
    """
    xy = _xy(xy)
    if xy.shape[0] < 3:
        raise ValueError(f"a polygon needs at least 3 points, got {xy.shape[0]}")
    x, y = xy[:, 0], xy[:, 1]
    return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(np.roll(x, -1), y))


def polygon_area_gradient(xy) -> np.ndarray:
    """d(area)/d(x_1, y_1, ..., x_n, y_n) (2n,) of the signed shoelace area."""
    xy = _xy(xy)
    x, y = xy[:, 0], xy[:, 1]
    g = np.empty_like(xy)
    g[:, 0] = 0.5 * (np.roll(y, -1) - np.roll(y, 1))
    g[:, 1] = 0.5 * (np.roll(x, 1) - np.roll(x, -1))
    return g.reshape(-1)


def polygon_area_interaction_row(xy, Z) -> np.ndarray:
    """L_a (6,) of the signed area, points at depths ``Z`` (n,) or a scalar."""
    xy = _xy(xy)
    if xy.shape[0] < 3:
        raise ValueError(f"a polygon needs at least 3 points, got {xy.shape[0]}")
    return polygon_area_gradient(xy) @ point_interaction_matrix(xy, Z)


def sqrt_area(xy) -> float:
    """sigma = sqrt(|area|) of the polygon (Corke & Hutchinson's depth feature)."""
    a = polygon_area(xy)
    if a == 0.0:
        raise ValueError("the polygon of the points has zero area")
    return math.sqrt(abs(a))


def sqrt_area_interaction_row(xy, Z) -> np.ndarray:
    """L_sigma (6,) = sign(a) L_a / (2 sigma)."""
    a = polygon_area(xy)
    if a == 0.0:
        raise ValueError("the polygon of the points has zero area")
    return math.copysign(1.0, a) * polygon_area_interaction_row(xy, Z) / (2.0 * math.sqrt(abs(a)))


# --- centroids ----------------------------------------------------------------
def points_centroid(xy) -> np.ndarray:
    """Mean (2,) of the image points (not the image of a 3D point: projection is not affine)."""
    return _xy(xy).mean(axis=0)


def points_centroid_interaction_matrix(xy, Z) -> np.ndarray:
    """(2, 6): the mean of the point rows."""
    xy = _xy(xy)
    return point_interaction_matrix(xy, Z).reshape(-1, 2, 6).mean(axis=0)


def polygon_moments(xy) -> dict:
    """Area a (signed), centroid (xg, yg) and centred moments mu20, mu11, mu02 of the polygon
    region with vertices ``xy`` in order (Green's theorem; the signs follow a's)."""
    xy = _xy(xy)
    a = polygon_area(xy)
    if a == 0.0:
        raise ValueError("the polygon of the points has zero area")
    x, y = xy[:, 0], xy[:, 1]
    x1, y1 = np.roll(x, -1), np.roll(y, -1)
    c = x * y1 - x1 * y
    xg = float(np.sum((x + x1) * c)) / (6.0 * a)
    yg = float(np.sum((y + y1) * c)) / (6.0 * a)
    m20 = float(np.sum(c * (x * x + x * x1 + x1 * x1))) / 12.0
    m02 = float(np.sum(c * (y * y + y * y1 + y1 * y1))) / 12.0
    m11 = float(np.sum(c * (x * y1 + 2 * x * y + 2 * x1 * y1 + x1 * y))) / 24.0
    return dict(a=a, xg=xg, yg=yg, mu20=m20 - a * xg * xg, mu11=m11 - a * xg * yg,
                mu02=m02 - a * yg * yg)


def polygon_centroid(xy) -> np.ndarray:
    """Centroid (xg, yg) of the polygon region (Chaumette's xg = m10/m00, yg = m01/m00)."""
    m = polygon_moments(xy)
    return np.array([m["xg"], m["yg"]])


def polygon_centroid_gradient(xy) -> np.ndarray:
    """d(xg, yg)/d(x_1, y_1, ..., x_n, y_n): (2, 2n)."""
    xy = _xy(xy)
    n = xy.shape[0]
    m = polygon_moments(xy)
    a, xg, yg = m["a"], m["xg"], m["yg"]
    x, y = xy[:, 0], xy[:, 1]
    x1, y1 = np.roll(x, -1), np.roll(y, -1)
    c = x * y1 - x1 * y
    G = np.zeros((2, n, 2))          # [xg|yg, vertex, d/dx | d/dy]
    nxt = np.roll(np.arange(n), -1)
    for k in range(n):                # term k couples vertex k and vertex k+1
        j = nxt[k]
        dc = {(k, 0): y1[k], (k, 1): -x1[k], (j, 0): -y[k], (j, 1): x[k]}   # dc_k/d(vertex, coord)
        for (v, comp), d in dc.items():
            G[0, v, comp] += (x[k] + x1[k]) * d
            G[1, v, comp] += (y[k] + y1[k]) * d
        G[0, k, 0] += c[k]
        G[0, j, 0] += c[k]
        G[1, k, 1] += c[k]
        G[1, j, 1] += c[k]
    G /= 6.0 * a
    ga = polygon_area_gradient(xy).reshape(n, 2)
    G[0] -= xg * ga / a
    G[1] -= yg * ga / a
    return G.reshape(2, 2 * n)


def polygon_centroid_interaction_matrix(xy, Z) -> np.ndarray:
    """(2, 6) rows of the polygon-region centroid, by the chain rule through the vertices.
    For vertices on a plane this equals Chaumette's (2004) Lxg, Lyg (tested)."""
    return polygon_centroid_gradient(xy) @ point_interaction_matrix(_xy(xy), Z)


# --- partitioned IBVS: the twist columns its scalar features set -----------
Z_COLUMNS = (2, 5)            # vz, wz


__all__ = ["wrap_angle", "segment_angle", "segment_angle_interaction_row", "longest_segment",
           "polygon_area", "polygon_area_gradient", "polygon_area_interaction_row", "sqrt_area",
           "sqrt_area_interaction_row", "points_centroid", "points_centroid_interaction_matrix",
           "polygon_moments", "polygon_centroid", "polygon_centroid_gradient",
           "polygon_centroid_interaction_matrix", "Z_COLUMNS"]
