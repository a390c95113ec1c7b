"""Image moments of a planar region and the moment features of Tahri & Chaumette (2005).

Moments of a region of the normalised image plane (x right, y down): raw m_ij, area a = m00,
centroid (xg, yg), centred mu_ij, n_ij = mu_ij / a -- exact for a polygon
(:func:`polygon_raw_moments`, :func:`polygon_region_moments`), or of a binary or weighted image
(:func:`binary_image_moments`, :func:`weighted_image_moments`: ``cv2.moments`` in OpenCV pixels
converted to normalised coordinates; ``pixel="square"`` counts a pixel as a unit square).
Chaumette's (2004) interaction rows of every moment for a region on the plane
1/Z = A x + B y + C (:func:`plane_coefficients`), and :class:`MomentFeatures`
s = (xn, yn, an, alpha, r1, r2) or (.., sx, sy) (``invariants="s_pair"``, for targets with a
mirror axis), alpha over a full turn (``full_turn``) or modulo pi.  The camera twist is in the
camera frame, the target fixed; every row is checked against finite differences
(``tests/core/features/test_image_moments.py``).

Theory: docs/theory/moments.md
"""
from __future__ import annotations

import dataclasses
import math
import typing

import cv2
import numpy as np
from pydrake.math import RigidTransform

from drake_vs.core.features.base import Feature, wrap_angle
from drake_vs.core.features.config import FEATURES, FeatureConfig, PrintedShape, bounded
from drake_vs.core.features.moments import _xy, polygon_area

DEFAULT_ORDER = 4


# --- moments of a region ------------------------------------------------------
@dataclasses.dataclass(frozen=True)
class RegionMoments:
    """Moments of an image region up to ``order``: ``m[i, j]`` raw, ``mu[i, j]`` centred
    ((order + 1) x (order + 1) arrays, 0 where i + j > order), area ``a`` = m00 (> 0),
    centroid ``xg``, ``yg``."""

    m: np.ndarray
    mu: np.ndarray
    order: int

    @property
    def a(self) -> float:
        return float(self.m[0, 0])

    @property
    def xg(self) -> float:
        return float(self.m[1, 0] / self.m[0, 0])

    @property
    def yg(self) -> float:
        return float(self.m[0, 1] / self.m[0, 0])

    def n(self, i: int, j: int) -> float:
        """n_ij = mu_ij / a."""
        return float(self.mu[i, j] / self.m[0, 0])


def _binomial_table(n: int) -> np.ndarray:
    C = np.zeros((n + 1, n + 1))
    for i in range(n + 1):
        for k in range(i + 1):
            C[i, k] = math.comb(i, k)
    return C


def polygon_raw_moments(xy, order: int = DEFAULT_ORDER) -> np.ndarray:
    """Raw moments m[p, q] = int x^p y^q over the polygon with vertices ``xy`` (n, 2) in order,
    p + q <= ``order`` (exact; signed like :func:`~drake_vs.core.features.moments.polygon_area`,
    positive for vertices clockwise as displayed in y-down coordinates).

    m_pq = sum_edges c_i sum_{k<=p, l<=q} C(k+l, l) C(p+q-k-l, q-l) x_i^k x_{i+1}^(p-k)
           y_i^l y_{i+1}^(q-l) / ((p+q+2)(p+q+1) C(p+q, p)),  c_i = x_i y_{i+1} - x_{i+1} y_i
    """
    xy = _xy(xy)
    if xy.shape[0] < 3:
        raise ValueError(f"a polygon needs at least 3 vertices, got {xy.shape[0]}")
    order = int(order)
    if order < 0:
        raise ValueError(f"moment order must be >= 0, got {order}")
    x0, y0 = xy[:, 0], xy[:, 1]
    x1, y1 = np.roll(x0, -1), np.roll(y0, -1)
    c = x0 * y1 - x1 * y0
    Cb = _binomial_table(order)
    px0 = np.stack([x0 ** k for k in range(order + 1)])      # [k, edge]
    px1 = np.stack([x1 ** k for k in range(order + 1)])
    py0 = np.stack([y0 ** k for k in range(order + 1)])
    py1 = np.stack([y1 ** k for k in range(order + 1)])
    m = np.zeros((order + 1, order + 1))
    for p in range(order + 1):
        for q in range(order + 1 - p):
            acc = np.zeros_like(c)
            for k in range(p + 1):
                for l in range(q + 1):
                    acc += (Cb[k + l, l] * Cb[p + q - k - l, q - l]
                            * px0[k] * px1[p - k] * py0[l] * py1[q - l])
            m[p, q] = float(c @ acc) / ((p + q + 2) * (p + q + 1) * Cb[p + q, p])
    return m


def polygon_region_moments(xy, order: int = DEFAULT_ORDER) -> RegionMoments:
    """Raw and centred moments of the polygon *region* (orientation-free: the signs of a
    clockwise-as-displayed polygon, area > 0, whatever the vertex order)."""
    xy = _xy(xy)
    a = polygon_area(xy)
    if a == 0.0:
        raise ValueError("the polygon has zero area")
    sign = math.copysign(1.0, a)
    m = sign * polygon_raw_moments(xy, order)
    g = np.array([m[1, 0], m[0, 1]]) / m[0, 0] if order >= 1 else _centroid(xy)
    mu = sign * polygon_raw_moments(xy - g, order)
    if order >= 1:
        mu[1, 0] = mu[0, 1] = 0.0                      # exactly, not to rounding
    return RegionMoments(m=m, mu=mu, order=order)


def _centroid(xy) -> np.ndarray:
    m = polygon_raw_moments(xy, 1)
    return np.array([m[1, 0], m[0, 1]]) / m[0, 0]


def raw_from_centred(a: float, xg: float, yg: float, mu: np.ndarray) -> np.ndarray:
    """m_pq = sum_{k<=p, l<=q} C(p,k) C(q,l) xg^(p-k) yg^(q-l) mu_kl (mu00 = a)."""
    order = mu.shape[0] - 1
    mu = np.array(mu, dtype=float)
    mu[0, 0] = a
    Cb = _binomial_table(order)
    m = np.zeros_like(mu)
    for p in range(order + 1):
        for q in range(order + 1 - p):
            m[p, q] = sum(Cb[p, k] * Cb[q, l] * xg ** (p - k) * yg ** (q - l) * mu[k, l]
                          for k in range(p + 1) for l in range(q + 1) if k + l <= order)
    return m


#: how a pixel counts in the moments of an image region: ``square`` -- a unit square of
#: uniform density (the integral over the square: mu20 and mu02 gain a/12 px^4 against the
#: centre sums, the odd orders nothing), ``point`` -- a point mass at its centre (the sums
#: ``cv2.moments`` gives)
PIXEL_MODELS = ("square", "point")


def _pixel_model(pixel: str) -> str:
    if pixel not in PIXEL_MODELS:
        raise ValueError(f"pixel: one of {', '.join(PIXEL_MODELS)}, got {pixel!r}")
    return pixel


def binary_image_moments(mask, fx: float, fy: float, cx: float, cy: float, *, pixel: str = "square",
                         order: int = 3) -> RegionMoments:
    """Moments (``order`` 3 or 4) in normalised coordinates of the non-zero pixels of
    ``mask`` (2D), from ``cv2.moments`` (pixel centres at integer (u, v), OpenCV's
    convention; ``pixel``: how a pixel counts, :data:`PIXEL_MODELS`; order 4 from numpy,
    cv2 stops at 3)."""
    mask = np.asarray(mask)
    if mask.ndim != 2:
        raise ValueError(f"a binary image is 2D, got shape {mask.shape}")
    return _cv_moments((mask != 0).astype(np.uint8), True, fx, fy, cx, cy, (0, 0), pixel, order)


def weighted_image_moments(weights, fx: float, fy: float, cx: float, cy: float,
                           origin=(0, 0), *, pixel: str = "square", order: int = 3) -> RegionMoments:
    """Moments (``order`` 3 or 4) in normalised coordinates of a region given as per-pixel
    coverage ``weights`` (2D, floats in [0, 1]: 1 inside, 0 outside, the share of the
    pixel covered on the border -- e.g. a grey level between the region's and the
    background's), as :func:`binary_image_moments` does for a mask (``pixel``: each pixel
    a square of density w, or a point of mass w).  ``origin`` (u0, v0): the pixel of
    ``weights[0, 0]`` in the full image (a window)."""
    w = np.asarray(weights, dtype=np.float64)
    if w.ndim != 2:
        raise ValueError(f"a weight image is 2D, got shape {w.shape}")
    return _cv_moments(w, False, fx, fy, cx, cy, origin, pixel, order)


def _pixel_powers(d: np.ndarray, k: int, pixel: str) -> np.ndarray:
    """Per pixel, the integral of t^k over the pixel centred at offset ``d`` (``square``:
    ((d + 1/2)^(k+1) - (d - 1/2)^(k+1)) / (k + 1)) or d^k (``point``)."""
    if pixel == "point":
        return d ** k
    return ((d + 0.5) ** (k + 1) - (d - 0.5) ** (k + 1)) / (k + 1)


def _cv_moments(image, binary: bool, fx, fy, cx, cy, origin, pixel: str = "square",
                order: int = 3) -> RegionMoments:
    pixel = _pixel_model(pixel)
    if order not in (3, 4):
        raise ValueError(f"image moments of order 3 or 4, got {order}")
    M = cv2.moments(image, binaryImage=binary)
    a_px = M["m00"]
    if not a_px > 0:
        raise ValueError("the image region is empty")
    ug_w, vg_w = M["m10"] / a_px, M["m01"] / a_px          # in the window
    ug, vg = ug_w + origin[0], vg_w + origin[1]
    mu_px = np.zeros((order + 1, order + 1))
    mu_px[0, 0] = a_px
    for (i, j) in [(2, 0), (1, 1), (0, 2), (3, 0), (2, 1), (1, 2), (0, 3)]:
        mu_px[i, j] = M[f"mu{i}{j}"]
    if pixel == "square":
        mu_px[2, 0] += a_px / 12.0
        mu_px[0, 2] += a_px / 12.0
    if order == 4:
        w = (np.asarray(image) != 0).astype(np.float64) if binary else np.asarray(image, dtype=np.float64)
        rows, cols = np.nonzero(w)
        mass = w[rows, cols]
        du, dv = cols - ug_w, rows - vg_w
        for i in range(5):
            mu_px[i, 4 - i] = float(np.sum(mass * _pixel_powers(du, i, pixel) * _pixel_powers(dv, 4 - i, pixel)))
    scale = np.array([[1.0 / (fx ** (i + 1) * fy ** (j + 1)) for j in range(order + 1)]
                      for i in range(order + 1)])
    mu = mu_px * scale
    a = float(mu[0, 0])
    xg, yg = (ug - cx) / fx, (vg - cy) / fy
    m = raw_from_centred(a, xg, yg, mu)
    return RegionMoments(m=m, mu=mu, order=order)


# --- interaction rows (Chaumette 2004) ---------------------------------------------
def plane_coefficients(n_C, p_C) -> tuple[float, float, float]:
    """(A, B, C) of 1/Z = A x + B y + C for the plane through ``p_C`` with normal ``n_C``
    (camera frame); the plane must not pass through the camera centre."""
    n_C = np.asarray(n_C, dtype=float).reshape(3)
    d = float(n_C @ np.asarray(p_C, dtype=float).reshape(3))
    if abs(d) < 1e-12 * max(1.0, float(np.linalg.norm(p_C))):
        raise ValueError("the target plane passes through the camera centre")
    A, B, C = n_C / d
    return float(A), float(B), float(C)


def _get(M: np.ndarray, i: int, j: int) -> float:
    if i < 0 or j < 0:
        return 0.0
    if i + j >= M.shape[0]:
        raise ValueError(f"moment ({i}, {j}) needed: compute the moments to order >= {i + j}")
    return float(M[i, j])


def area_interaction_row(a: float, xg: float, yg: float, A: float, B: float, C: float) -> np.ndarray:
    """La = a [-A, -B, 3/Zg - C, 3 yg, -3 xg, 0], 1/Zg = A xg + B yg + C."""
    inv_zg = A * xg + B * yg + C
    return a * np.array([-A, -B, 3.0 * inv_zg - C, 3.0 * yg, -3.0 * xg, 0.0])


def centroid_interaction_rows(xg: float, yg: float, n20: float, n11: float, n02: float,
                              A: float, B: float, C: float) -> np.ndarray:
    """(2, 6): Lxg, Lyg of Chaumette (2004) (n_ij = mu_ij / a)."""
    iz = A * xg + B * yg + C
    return np.array([
        [-iz, 0.0, xg * iz + 4 * (A * n20 + B * n11), xg * yg + 4 * n11, -(1 + xg * xg + 4 * n20), yg],
        [0.0, -iz, yg * iz + 4 * (A * n11 + B * n02), 1 + yg * yg + 4 * n02, -xg * yg - 4 * n11, -xg]])


def raw_moment_interaction_row(i: int, j: int, m: np.ndarray, A: float, B: float, C: float) -> np.ndarray:
    """L_mij (6,) of the raw moment m_ij (Chaumette 2004, eq. for m_ij); needs order i+j+1."""
    g = lambda p, q: _get(m, p, q)  # noqa: E731
    return np.array([
        -i * (A * g(i, j) + B * g(i - 1, j + 1) + C * g(i - 1, j)) - A * g(i, j),
        -j * (A * g(i + 1, j - 1) + B * g(i, j) + C * g(i, j - 1)) - B * g(i, j),
        (i + j + 3) * (A * g(i + 1, j) + B * g(i, j + 1) + C * g(i, j)) - C * g(i, j),
        (i + j + 3) * g(i, j + 1) + j * g(i, j - 1),
        -(i + j + 3) * g(i + 1, j) - i * g(i - 1, j),
        i * g(i - 1, j + 1) - j * g(i + 1, j - 1)])


def centred_moment_interaction_row(i: int, j: int, mu: np.ndarray, xg: float, yg: float,
                                   A: float, B: float, C: float) -> np.ndarray:
    """L_muij (6,) of the centred moment mu_ij (Chaumette 2004); ``mu`` up to order i+j+1 with
    mu[0, 0] = a.  Linear in mu: with mu / a it gives L_muij / a."""
    g = lambda p, q: _get(mu, p, q)  # noqa: E731
    a = float(mu[0, 0])
    n11, n02, n20 = g(1, 1) / a, g(0, 2) / a, g(2, 0) / a
    wx = ((i + j + 3) * g(i, j + 1) + i * xg * g(i - 1, j + 1) + (i + 2 * j + 3) * yg * g(i, j)
          - 4 * i * n11 * g(i - 1, j) - 4 * j * n02 * g(i, j - 1))
    wy = (-(i + j + 3) * g(i + 1, j) - (2 * i + j + 3) * xg * g(i, j) - j * yg * g(i + 1, j - 1)
          + 4 * i * n20 * g(i - 1, j) + 4 * j * n11 * g(i, j - 1))
    wz = i * g(i - 1, j + 1) - j * g(i + 1, j - 1)
    vx = -(i + 1) * A * g(i, j) - i * B * g(i - 1, j + 1)
    vy = -j * A * g(i + 1, j - 1) - (j + 1) * B * g(i, j)
    vz = -A * wy + B * wx + (i + j + 2) * C * g(i, j)
    return np.array([vx, vy, vz, wx, wy, wz])


def centred_moment_interaction_rows(mu: np.ndarray, xg: float, yg: float, A: float, B: float,
                                    C: float, order: int) -> dict:
    """{(i, j): L_muij} for 2 <= i + j <= ``order`` (mu known to order + 1)."""
    return {(i, k - i): centred_moment_interaction_row(i, k - i, mu, xg, yg, A, B, C)
            for k in range(2, order + 1) for i in range(k + 1)}


# --- the moment features of Tahri & Chaumette 2005 ----------------------------------
def principal_angle(mu: np.ndarray, full_turn: bool = True) -> float:
    """alpha = 1/2 atan2(2 mu11, mu20 - mu02) (rad), moved by pi when the skewness along the
    axis mu30' < 0 if ``full_turn`` (see the module docstring)."""
    alpha = 0.5 * math.atan2(2.0 * mu[1, 1], mu[2, 0] - mu[0, 2])
    if full_turn:
        if _axis_skewness(mu, alpha) < 0.0:
            alpha += math.pi
        alpha = float(wrap_angle(alpha))
    return alpha


def _axis_skewness(mu: np.ndarray, alpha: float) -> float:
    c, s = math.cos(alpha), math.sin(alpha)
    return float(c ** 3 * mu[3, 0] + 3 * c * c * s * mu[2, 1] + 3 * c * s * s * mu[1, 2] + s ** 3 * mu[0, 3])


def alpha_undefined(mu: np.ndarray, mass: float, full_turn: bool) -> str | None:
    """Why alpha is undefined for centred moments ``mu`` of a region (or point set) of
    ``mass`` (its area, or its point count): ``"isotropic"`` (mu20 = mu02, mu11 = 0 to 1e-12
    of I3^2), ``"symmetric"`` (with ``full_turn``: the skewness along the principal axis
    within 1e-9 of its scale I3^1.5 / sqrt(mass)), or None when it is defined."""
    I3 = mu[2, 0] + mu[0, 2]
    if (mu[2, 0] - mu[0, 2]) ** 2 + 4 * mu[1, 1] ** 2 <= 1e-12 * I3 ** 2:
        return "isotropic"
    if full_turn:
        alpha0 = 0.5 * math.atan2(2.0 * mu[1, 1], mu[2, 0] - mu[0, 2])
        if abs(_axis_skewness(mu, alpha0)) <= 1e-9 * I3 ** 1.5 / math.sqrt(mass):
            return "symmetric"
    return None


def invariants_px_py(mu: np.ndarray) -> tuple[float, float]:
    """(r1, r2) = (Px, Py) = (I1 / I3^2, a I2 / I3^3) (module docstring); mu[0, 0] = a."""
    I1 = (mu[2, 0] - mu[0, 2]) ** 2 + 4 * mu[1, 1] ** 2
    I2 = (mu[0, 3] - 3 * mu[2, 1]) ** 2 + (mu[3, 0] - 3 * mu[1, 2]) ** 2
    I3 = mu[2, 0] + mu[0, 2]
    return float(I1 / I3 ** 2), float(mu[0, 0] * I2 / I3 ** 3)


def invariants_sx_sy(mu: np.ndarray) -> tuple[float, float]:
    """(sx, sy) of the module docstring (ViSP's vpMomentCInvariant Sx, Sy); mu[0, 0] = a."""
    c1, s1 = mu[2, 0] - mu[0, 2], 2.0 * mu[1, 1]
    c2, s2 = mu[0, 3] - 3.0 * mu[2, 1], mu[3, 0] - 3.0 * mu[1, 2]
    c3, s3 = c1 * c1 - s1 * s1, 2.0 * s1 * c1
    I1, I3 = c1 * c1 + s1 * s1, mu[2, 0] + mu[0, 2]
    K = I1 * I3 ** 1.5 / math.sqrt(mu[0, 0])
    return float((c2 * c3 + s2 * s3) / K), float((s2 * c3 - c2 * s3) / K)


#: ``invariants`` of :class:`MomentFeatures`: the last two rows' names
INVARIANT_PAIRS = {"p_pair": ("r1", "r2"), "s_pair": ("sx", "sy")}


def _check_planar(vertices_O: np.ndarray) -> np.ndarray:
    """Unit normal of the plane of the vertices (raises if they are not coplanar)."""
    p = np.asarray(vertices_O, dtype=float)
    if p.ndim != 2 or p.shape[1] != 3 or p.shape[0] < 3 or not np.all(np.isfinite(p)):
        raise ValueError(f"polygon vertices must be a finite (n >= 3, 3) array, got shape {p.shape}")
    centred = p - p.mean(axis=0)
    _, sv, Vt = np.linalg.svd(centred)
    if sv[1] <= 1e-12 * max(sv[0], 1e-300):
        raise ValueError("the polygon's vertices are collinear")
    if sv[2] > 1e-9 * sv[0]:
        raise ValueError("the polygon's vertices are not coplanar")
    return Vt[2]


def moment_error(s, s_star, alpha: int, full_turn: bool) -> np.ndarray:
    """s - s* with the alpha entry (index ``alpha``) wrapped: to (-pi, pi] over a full turn,
    else (the modulo-pi axis angle) to (-pi/2, pi/2]."""
    e = np.asarray(s, dtype=float) - np.asarray(s_star, dtype=float)
    e[..., alpha] = wrap_angle(e[..., alpha]) if full_turn else 0.5 * wrap_angle(2.0 * e[..., alpha])
    return e


class MomentFeatures(Feature):
    """s = (xn, yn, an, alpha, r1, r2) of a planar polygonal target (``vertices_O`` (n, 3), m,
    in O, in polygon order, coplanar; non-symmetric for alpha over a full turn and for the
    invariants); Z*, a* from the goal pose ``X_CdO`` (module docstring).  ``invariants``:
    ``"p_pair"`` (r1, r2 = Px, Py, non-symmetric targets) or ``"s_pair"`` (sx, sy, for
    targets with a mirror symmetry; with ``full_turn=False`` when the mirror axis is across
    the principal axis)."""

    name = "moments"
    size = 6
    row_names = ("xn", "yn", "an", "alpha", "r1", "r2")      # p_pair; an instance's own below
    ALPHA = 3

    @staticmethod
    def names_for(invariants: str = "p_pair") -> tuple:
        if invariants not in INVARIANT_PAIRS:
            raise ValueError(f"invariants: one of {sorted(INVARIANT_PAIRS)}, got {invariants!r}")
        return ("xn", "yn", "an", "alpha") + INVARIANT_PAIRS[invariants]

    #: where L's moments come from: ``model`` (the polygon at the pose estimate) or
    #: ``measured`` (the region measured on the image, :meth:`interaction_matrix_from_moments`)
    INTERACTION_MOMENTS = ("model", "measured")
    #: where a* comes from: ``pose`` (the polygon at the goal pose) or ``image`` (the region
    #: measured on the desired image, :meth:`teach`)
    GOAL_AREAS = ("pose", "image")

    def __init__(self, vertices_O, X_CdO: RigidTransform, *, full_turn: bool = True,
                 invariants: str = "p_pair", interaction_moments: str = "model", goal_area: str = "pose"):
        self.row_names = self.names_for(invariants)
        self.invariants = invariants
        if interaction_moments not in self.INTERACTION_MOMENTS:
            raise ValueError(f"interaction_moments: one of {', '.join(self.INTERACTION_MOMENTS)}, "
                             f"got {interaction_moments!r}")
        if goal_area not in self.GOAL_AREAS:
            raise ValueError(f"goal_area: one of {', '.join(self.GOAL_AREAS)}, got {goal_area!r}")
        self.interaction_moments = interaction_moments
        self.goal_area = goal_area
        self.vertices_O = np.asarray(vertices_O, dtype=float)
        self.normal_O = _check_planar(self.vertices_O)
        self.full_turn = bool(full_turn)
        self.X_CdO = X_CdO
        M = self.region_moments(X_CdO)
        A, B, C = self._plane(X_CdO)
        self.a_star = M.a
        self.Z_star = 1.0 / (A * M.xg + B * M.yg + C)
        mu = M.mu
        why = alpha_undefined(mu, M.a, self.full_turn)
        if why == "isotropic":
            raise ValueError("the target's second-order moments are isotropic at the goal: "
                             "alpha and r1 are undefined there")
        if why == "symmetric":
            raise ValueError("the target is symmetric about its principal axis at the goal: "
                             "alpha over a full turn is undefined (use full_turn=False)")
        if self.invariants == "s_pair":
            third = math.hypot(mu[0, 3] - 3 * mu[2, 1], mu[3, 0] - 3 * mu[1, 2])
            if third <= 1e-9 * (mu[2, 0] + mu[0, 2]) ** 1.5 / math.sqrt(M.a):
                raise ValueError("the target's third-order moments vanish at the goal (a centrally "
                                 "symmetric target): sx, sy are 0 there, use invariants of order 4 "
                                 "(not implemented)")

    # geometry ------------------------------------------------------------------
    def image_vertices(self, X_CO: RigidTransform) -> np.ndarray:
        p = X_CO.multiply(self.vertices_O.T).T
        if not np.all(p[:, 2] > 0):
            raise ValueError("a target vertex is behind the camera")
        return p[:, :2] / p[:, 2:3]

    def region_moments(self, X_CO: RigidTransform, order: int = DEFAULT_ORDER) -> RegionMoments:
        return polygon_region_moments(self.image_vertices(X_CO), order)

    def _plane(self, X_CO: RigidTransform) -> tuple[float, float, float]:
        n_C = X_CO.rotation().multiply(self.normal_O)
        return plane_coefficients(n_C, X_CO.multiply(self.vertices_O[0]))

    # Feature -------------------------------------------------------------------
    def value_from_moments(self, M: RegionMoments) -> np.ndarray:
        """s = (xn, yn, an, alpha, r1, r2) of a region of moments ``M`` (order >= 3; e.g.
        measured on an image by :func:`binary_image_moments` / :func:`weighted_image_moments`),
        with this feature's goal a* and Z*."""
        return self._value(M)

    def _value(self, M: RegionMoments) -> np.ndarray:
        an = self.Z_star * math.sqrt(self.a_star / M.a)
        pair = invariants_sx_sy if self.invariants == "s_pair" else invariants_px_py
        r1, r2 = pair(M.mu)
        return np.array([an * M.xg, an * M.yg, an, principal_angle(M.mu, self.full_turn), r1, r2])

    def measure(self, X_CO):
        return self._value(self.region_moments(X_CO))

    def set_goal_area(self, a_star: float) -> None:
        """Take the goal area a* (normalised) from elsewhere than the goal pose's polygon --
        the region measured on the desired image (``goal_area: image``): an = Z* there."""
        a_star = float(a_star)
        if not (math.isfinite(a_star) and a_star > 0):
            raise ValueError(f"the goal area must be positive and finite, got {a_star}")
        self.a_star = a_star

    @property
    def needs_measurement(self) -> bool:
        """Whether L reads the measured moments (a measured task then requires them)."""
        return self.interaction_moments == "measured"

    def teach(self, M: RegionMoments) -> np.ndarray:
        """s* from the region ``M`` measured on the desired image; with ``goal_area: image``
        a* is that region's area first (:meth:`set_goal_area`), so an* = Z*."""
        if self.goal_area == "image":
            self.set_goal_area(M.a)
        return self.value_from_moments(M)

    def interaction_matrix_measured(self, s, X_CO: RigidTransform, data) -> np.ndarray:
        """L with the measurement's ``data`` (the region's moments): from them with
        ``interaction_moments: measured``, else from the model (:meth:`interaction_matrix`)."""
        if self.interaction_moments != "measured":
            return self.interaction_matrix(s, X_CO)
        if not isinstance(data, RegionMoments):
            raise ValueError("interaction_moments: measured needs the region's measured moments")
        return self.interaction_matrix_from_moments(data, X_CO)

    def interaction_matrix(self, s, X_CO):
        """The chain rule through Chaumette's rows at the pose's moments and plane (``s`` is
        not needed beyond what the pose gives: the region's moments of order 4 are not in s)."""
        return self.interaction_matrix_from_moments(self.region_moments(X_CO), X_CO)

    def interaction_matrix_from_moments(self, M: RegionMoments, X_CO: RigidTransform) -> np.ndarray:
        """The same rows at the moments ``M`` (order 4; e.g. measured on the image,
        ``interaction_moments: measured``) with the plane 1/Z = Ax + By + C from the pose
        ``X_CO``."""
        if M.order < 4:
            raise ValueError(f"the interaction rows need the moments of order 4, got order {M.order}")
        A, B, C = self._plane(X_CO)
        a, xg, yg, mu = M.a, M.xg, M.yg, M.mu
        La = area_interaction_row(a, xg, yg, A, B, C)
        Lg = centroid_interaction_rows(xg, yg, M.n(2, 0), M.n(1, 1), M.n(0, 2), A, B, C)
        Lmu = centred_moment_interaction_rows(mu, xg, yg, A, B, C, order=3)
        an = self.Z_star * math.sqrt(self.a_star / a)
        L_an = -an * La / (2.0 * a)
        L_xn = an * Lg[0] + xg * L_an
        L_yn = an * Lg[1] + yg * L_an
        d = mu[2, 0] - mu[0, 2]
        L_alpha = (d * Lmu[1, 1] - mu[1, 1] * (Lmu[2, 0] - Lmu[0, 2])) / (d * d + 4 * mu[1, 1] ** 2)
        # r1 = I1 / I3^2, r2 = a I2 / I3^3
        I1 = d * d + 4 * mu[1, 1] ** 2
        c2, s2 = mu[0, 3] - 3 * mu[2, 1], mu[3, 0] - 3 * mu[1, 2]
        I2 = c2 * c2 + s2 * s2
        I3 = mu[2, 0] + mu[0, 2]
        L_I1 = 2 * d * (Lmu[2, 0] - Lmu[0, 2]) + 8 * mu[1, 1] * Lmu[1, 1]
        L_I2 = 2 * c2 * (Lmu[0, 3] - 3 * Lmu[2, 1]) + 2 * s2 * (Lmu[3, 0] - 3 * Lmu[1, 2])
        L_I3 = Lmu[2, 0] + Lmu[0, 2]
        if self.invariants == "s_pair":
            L_r1, L_r2 = self._sx_sy_rows(mu, a, La, Lmu)
        else:
            L_r1 = L_I1 / I3 ** 2 - 2 * I1 * L_I3 / I3 ** 3
            L_r2 = (La * I2 + a * L_I2) / I3 ** 3 - 3 * a * I2 * L_I3 / I3 ** 4
        return np.vstack([L_xn, L_yn, L_an, L_alpha, L_r1, L_r2])

    @staticmethod
    def _sx_sy_rows(mu, a, La, Lmu):
        """L_sx, L_sy by the chain rule (module docstring): sx = Nx / K, sy = Ny / K."""
        c1, s1 = mu[2, 0] - mu[0, 2], 2.0 * mu[1, 1]
        c2, s2 = mu[0, 3] - 3.0 * mu[2, 1], mu[3, 0] - 3.0 * mu[1, 2]
        c3, s3 = c1 * c1 - s1 * s1, 2.0 * s1 * c1
        I1, I3 = c1 * c1 + s1 * s1, mu[2, 0] + mu[0, 2]
        L_c1, L_s1 = Lmu[2, 0] - Lmu[0, 2], 2.0 * Lmu[1, 1]
        L_c2, L_s2 = Lmu[0, 3] - 3.0 * Lmu[2, 1], Lmu[3, 0] - 3.0 * Lmu[1, 2]
        L_c3 = 2.0 * c1 * L_c1 - 2.0 * s1 * L_s1
        L_s3 = 2.0 * (s1 * L_c1 + c1 * L_s1)
        L_I1 = 2.0 * c1 * L_c1 + 2.0 * s1 * L_s1
        L_I3 = Lmu[2, 0] + Lmu[0, 2]
        K = I1 * I3 ** 1.5 / math.sqrt(a)
        L_K = K * (L_I1 / I1 + 1.5 * L_I3 / I3 - 0.5 * La / a)
        Nx, Ny = c2 * c3 + s2 * s3, s2 * c3 - c2 * s3
        L_Nx = L_c2 * c3 + c2 * L_c3 + L_s2 * s3 + s2 * L_s3
        L_Ny = L_s2 * c3 + s2 * L_c3 - L_c2 * s3 - c2 * L_s3
        return (L_Nx - Nx * L_K / K) / K, (L_Ny - Ny * L_K / K) / K

    def error(self, s, s_star):
        return moment_error(s, s_star, self.ALPHA, self.full_turn)


# --- the scenario block (servo.scheme: !Features {features: [...]}) ----------------------------


@FEATURES.register
@dataclasses.dataclass
class Moments(FeatureConfig):
    """Image moments of a planar polygon (Tahri & Chaumette 2005): 6 rows (xn, yn, an,
    alpha, r1, r2); ``polygon``: its vertices (m, in O, in order; null: target.points --
    on the robot a polygon printed on target.plate, since the tag's square is symmetric);
    ``invariants``: p_pair (r1, r2: non-symmetric targets) or s_pair (rows sx, sy: a target
    with a mirror axis, e.g. an isosceles triangle); ``full_turn``: alpha over (-pi, pi]
    (false: modulo pi, for a target symmetric across its principal axis's perpendicular).
    Measured on the image (``measure: image``): ``interaction_moments`` -- L from the
    polygon's moments at the pose estimate (``model``) or from the region's moments measured
    on the image (``measured``; the plane still from the pose estimate); ``goal_area`` -- a*
    from the polygon at the goal pose (``pose``) or from the region measured on the desired
    image (``image``, with ``desired: image``)."""
    printed = True
    polygon: typing.Optional[list[list[float]]] = bounded(None, -100.0, 100.0)
    full_turn: bool = True
    invariants: str = "p_pair"
    interaction_moments: str = "model"
    goal_area: str = "pose"

    def build(self, ctx):
        P = ctx.points_O if self.polygon is None else np.asarray(self.polygon, float)
        return [MomentFeatures(P, ctx.X_CdO, full_turn=self.full_turn, invariants=self.invariants,
                               interaction_moments=self.interaction_moments, goal_area=self.goal_area)]

    def row_names(self, ctx):
        return MomentFeatures.names_for(self.invariants)     # (its build needs the goal pose)

    def check(self, key, ctx):
        if self.invariants not in INVARIANT_PAIRS:
            raise ValueError(f"{key}.invariants: one of {', '.join(sorted(INVARIANT_PAIRS))} "
                             f"(p_pair: r1, r2 for non-symmetric targets; s_pair: sx, sy for "
                             f"symmetric ones), got {self.invariants!r}")
        if self.interaction_moments not in MomentFeatures.INTERACTION_MOMENTS:
            raise ValueError(f"{key}.interaction_moments: model (the polygon's moments at the pose "
                             f"estimate) or measured (the image region's), got {self.interaction_moments!r}")
        if self.goal_area not in MomentFeatures.GOAL_AREAS:
            raise ValueError(f"{key}.goal_area: pose (the polygon at the goal pose) or image (the "
                             f"desired image's region), got {self.goal_area!r}")
        if self.interaction_moments == "measured" and ctx.measure != "image":
            raise ValueError(f"{key}.interaction_moments: 'measured' takes L from the moments measured "
                             "on the image: needs servo.scheme.measure: image")
        if self.goal_area == "image" and ctx.measure != "image":
            raise ValueError(f"{key}.goal_area: 'image' takes a* from the desired image: needs "
                             "servo.scheme.measure: image and desired: image")
        if self.polygon is not None and not (len(self.polygon) >= 3 and all(len(p) == 3 for p in self.polygon)):
            raise ValueError(f"{key}.polygon: at least 3 vertices (x, y, z), m, in O")

    def printed_shape(self, key):
        if self.polygon is None:
            raise ValueError(f"{key}.polygon: the polygon printed on target.plate")
        if not all(abs(p[2]) < 1e-9 for p in self.polygon):
            raise ValueError(f"{key}.polygon: printed on the plate, its vertices have z = 0")
        return PrintedShape(polygon=np.asarray(self.polygon, dtype=float))


__all__ = ["RegionMoments", "polygon_raw_moments", "polygon_region_moments", "raw_from_centred",
           "binary_image_moments", "weighted_image_moments", "PIXEL_MODELS", "plane_coefficients", "area_interaction_row",
           "centroid_interaction_rows", "raw_moment_interaction_row",
           "centred_moment_interaction_row", "centred_moment_interaction_rows",
           "principal_angle", "alpha_undefined", "invariants_px_py", "invariants_sx_sy", "INVARIANT_PAIRS",
           "MomentFeatures", "DEFAULT_ORDER", "Moments"]
