"""Discrete moments of a set of image points and the moment features built on them
(Tahri & Chaumette 2005, "Point-based and region-based image moments for visual servoing
of planar objects", IEEE T-RO 21(6), its point-based case).

Moments of N image points
-------------------------
For normalised image points (x_k, y_k), k = 1..N (x right, y down):

    m_ij  = sum_k x_k^i y_k^j                      (m_00 = N)
    xg    = m_10 / N,   yg = m_01 / N              (the mean point)
    mu_ij = sum_k (x_k - xg)^i (y_k - yg)^j        (mu_10 = mu_01 = 0)

A point listed twice is summed twice: a repeated point weighs double (the sums run over
the list, not over distinct positions).  These are sums, not integrals over a region:
there is no area m_00 that moves with the camera (N is constant), so the quantity that
plays the area's part is the spread of the points about their mean,

    a = mu_20 + mu_02                              (the discrete "area")

which scales as 1/Z^2 when a fronto-parallel point set moves in depth, as a region's area
does.

Features (what :class:`PointMomentFeatures` measures), s = (xn, yn, an, alpha):

    an    = Z* sqrt(a* / a),   xn = an xg,   yn = an yg
    alpha = 1/2 atan2(2 mu_11, mu_20 - mu_02)      (the principal axis of the points)

with a* the discrete area at the goal pose and Z* the goal depth of the set: the harmonic
mean of the points' goal depths, 1/Z* = (1/N) sum_k 1/Z*_k.  For points on a plane
1/Z = A x + B y + C that is exactly the plane's depth on the ray of the mean point
(1/Z is affine in (x, y), so its mean is its value at the mean point) -- the Z* of the
region features -- and it is defined for any point set.  For a fronto-parallel set at
depth Z (same shape as at the goal) an = Z, xn = X_g, yn = Y_g: the 3-D mean point.

alpha over a full turn.  alpha is the axis's orientation, defined modulo pi.  As for the
region features (:func:`~drake_vs.core.features.image_moments.principal_angle`), with
``full_turn`` the direction along which the third-order skewness
mu30' = c^3 mu30 + 3 c^2 s mu21 + 3 c s^2 mu12 + s^3 mu03 (c, s of the axis angle) is
positive is taken, which makes alpha a function over (-pi, pi] (its derivative, hence its
row, unchanged; the error wrapped to (-pi, pi]); ``full_turn=False`` keeps the paper's
modulo-pi alpha (error wrapped to (-pi/2, pi/2]).  alpha is undefined for an isotropic
set (mu20 = mu02 and mu11 = 0: the corners of a square, a regular polygon's vertices),
the full turn also where mu30' = 0 (a set symmetric across the perpendicular to its axis:
two points, a rectangle's corners); the feature refuses such a set at the goal.  A
repeated point changes that: a square's four corners with one of them listed twice are
neither isotropic nor symmetric across the perpendicular to their axis (the diagonal
through the doubled corner), so alpha is defined over a full turn.

Interaction matrices
--------------------
Each point moves by the point rows L_k = (L_xk; L_yk) at its depth Z_k
(:func:`~drake_vs.core.features.point.point_interaction_matrix`), so any function of the
points has the row sum_k (df/dx_k L_xk + df/dy_k L_yk).  For the moments:

    d m_ij / dx_k  = i x_k^(i-1) y_k^j,            d m_ij / dy_k  = j x_k^i y_k^(j-1)
    d mu_ij / dx_k = i (dx_k^(i-1) dy_k^j - mu_(i-1,j) / N)
    d mu_ij / dy_k = j (dx_k^i dy_k^(j-1) - mu_(i,j-1) / N)

(dx_k = x_k - xg, dy_k = y_k - yg; the 1/N terms are the mean point's own motion, they
vanish for i + j <= 1 and for mu_20, mu_02, mu_11 since mu_10 = mu_01 = 0).  This needs
only each point's depth, so it holds for a non-planar set too (:func:`point_moment_rows`).

For points on the plane 1/Z = A x + B y + C, substituting 1/Z_k and summing gives the
rows in moments alone (derived here; the discrete counterpart of Chaumette 2004's region
rows, as in Tahri & Chaumette 2005):

    L_mij = [ -i (A m_ij + B m_(i-1,j+1) + C m_(i-1,j)),
              -j (A m_(i+1,j-1) + B m_ij + C m_(i,j-1)),
              (i + j) (A m_(i+1,j) + B m_(i,j+1) + C m_ij),
              (i + j) m_(i,j+1) + j m_(i,j-1),
              -(i + j) m_(i+1,j) - i m_(i-1,j),
              i m_(i-1,j+1) - j m_(i+1,j-1) ]

(:func:`discrete_raw_moment_interaction_row`; a moment with a negative index is 0; equal
to the chain rule to round-off, tested).  Chaumette's region rows
(:func:`~drake_vs.core.features.image_moments.raw_moment_interaction_row`) differ: a
region's area element moves too, so they carry i + j + 3 where the points have i + j and
extra -A m_ij, -B m_ij, -C m_ij terms in vx, vy, vz.  Applied to point sums they are wrong
(m_00 = N would change as a region's area does), and the tests show that finite
differences catch them.

The features' rows by the chain rule:

    L_a     = L_mu20 + L_mu02,        L_an = -an L_a / (2 a)
    L_xg    = (1/N) sum_k L_xk,       L_xn = an L_xg + xg L_an    (and yn alike)
    L_alpha = ((mu20 - mu02) L_mu11 - mu11 (L_mu20 - L_mu02)) / ((mu20 - mu02)^2 + 4 mu11^2)

At a pose where the set is fronto-parallel (all Z_k = Z) the (xn, yn, an) rows against
(vx, vy, vz) are -I and alpha's wz entry is -1 at any pose (tested).  A fronto-parallel
square of side l centred on the axis at depth Z (corners (+-l/2Z, +-l/2Z)) has
xg = yg = 0, mu20 = mu02 = l^2 / Z^2, mu11 = 0, a = 2 l^2 / Z^2, an = Z (goal at any
fronto-parallel depth), xn = yn = 0, alpha undefined (isotropic), and
L_xn = [-1, 0, 0, 0, -(Z + l^2 / 4Z), 0], L_yn = [0, -1, 0, Z + l^2 / 4Z, 0, 0],
L_an = [0, 0, -1, 0, 0, 0] (tested).

Checked against central finite differences of the measured features under camera twists
(``tests/core/features/test_point_moments.py``, planar and non-planar sets at random
poses); the four rows of (xn, yn, an, alpha) carry vx, vy, vz, wz only near
fronto-parallel poses; wx and wy need the C-invariants (not here), so a 6-DOF task adds
other rows (the shipped ``diagrams/ibvs_point_moments.yaml`` adds theta u).

On the free-flying camera the feature is evaluated at the pose estimate (``pose: truth``).
Measured on the robot's images (``measure: image``) s comes from the detected image points
of its target points (the tag's corners; a set of one point per corner, or with repeats --
the tag's four corners alone are a square, whose isotropic moments leave alpha undefined);
L still takes the points and depths from the pose estimate.
"""
from __future__ import annotations

import dataclasses
import math
import typing

import numpy as np
from pydrake.math import RigidTransform

from drake_vs.core.features.base import Feature
from drake_vs.core.features.config import FEATURES, FeatureConfig, bounded
from drake_vs.core.features.image_moments import alpha_undefined, moment_error, principal_angle
from drake_vs.core.features.moments import _xy
from drake_vs.core.features.point import point_interaction_matrix

DEFAULT_ORDER = 3


# --- moments of a point set ----------------------------------------------------------------
@dataclasses.dataclass(frozen=True)
class DiscreteMoments:
    """Moments of N image points up to ``order``: ``m[i, j]`` raw, ``mu[i, j]`` centred
    ((order + 1) x (order + 1), 0 where i + j > order); m[0, 0] = mu[0, 0] = N."""

    m: np.ndarray
    mu: np.ndarray
    order: int

    @property
    def count(self) -> int:
        return int(round(self.m[0, 0]))

    @property
    def xg(self) -> float:
        return float(self.m[1, 0] / self.m[0, 0])

    @property
    def yg(self) -> float:
        return float(self.m[0, 1] / self.m[0, 0])

    @property
    def area(self) -> float:
        """The discrete "area" a = mu20 + mu02."""
        return float(self.mu[2, 0] + self.mu[0, 2])


def _sums(x, y, order: int) -> np.ndarray:
    px = np.stack([x ** k for k in range(order + 1)])
    py = np.stack([y ** k for k in range(order + 1)])
    out = np.zeros((order + 1, order + 1))
    for i in range(order + 1):
        for j in range(order + 1 - i):
            out[i, j] = float(px[i] @ py[j])
    return out


def discrete_moments(xy, order: int = DEFAULT_ORDER) -> DiscreteMoments:
    """Raw and centred moments of the image points ``xy`` (N, 2) to ``order`` (>= 2); a point
    listed twice counts twice."""
    xy = _xy(xy)
    order = int(order)
    if xy.shape[0] < 1:
        raise ValueError("moments of a point set need at least one point")
    if order < 2:
        raise ValueError(f"moment order must be >= 2, got {order}")
    x, y = xy[:, 0], xy[:, 1]
    m = _sums(x, y, order)
    mu = _sums(x - m[1, 0] / m[0, 0], y - m[0, 1] / m[0, 0], order)
    mu[1, 0] = mu[0, 1] = 0.0                          # exactly, not to rounding
    return DiscreteMoments(m=m, mu=mu, order=order)


def moment_gradient(xy, i: int, j: int, centred: bool) -> np.ndarray:
    """d m_ij / d(x_k, y_k) (or d mu_ij, ``centred``): (N, 2) (module docstring)."""
    xy = _xy(xy)
    n = xy.shape[0]
    x, y = xy[:, 0], xy[:, 1]
    if centred:
        x, y = x - x.mean(), y - y.mean()
    g = np.zeros((n, 2))
    if i > 0:
        g[:, 0] = i * x ** (i - 1) * y ** j
        if centred:
            g[:, 0] -= i * float(np.sum(x ** (i - 1) * y ** j)) / n
    if j > 0:
        g[:, 1] = j * x ** i * y ** (j - 1)
        if centred:
            g[:, 1] -= j * float(np.sum(x ** i * y ** (j - 1))) / n
    return g


def point_moment_rows(xy, Z, i: int, j: int, centred: bool = True) -> np.ndarray:
    """L (6,) of mu_ij (``centred``) or m_ij of the points ``xy`` (N, 2) at depths ``Z`` (N,)
    or a scalar: the chain rule through each point's row (any point set, planar or not)."""
    xy = _xy(xy)
    return moment_gradient(xy, i, j, centred).reshape(-1) @ point_interaction_matrix(xy, Z)


def discrete_raw_moment_interaction_row(i: int, j: int, m: np.ndarray, A: float, B: float,
                                        C: float) -> np.ndarray:
    """L_mij (6,) of the raw discrete moment m_ij of points on the plane 1/Z = A x + B y + C
    (module docstring); ``m`` to order i + j + 1."""
    def g(p, q):
        if p < 0 or q < 0:
            return 0.0
        if p + q >= m.shape[0]:
            raise ValueError(f"moment ({p}, {q}) needed: compute the moments to order >= {p + q}")
        return float(m[p, q])
    k = i + j
    return np.array([
        -i * (A * g(i, j) + B * g(i - 1, j + 1) + C * g(i - 1, j)),
        -j * (A * g(i + 1, j - 1) + B * g(i, j) + C * g(i, j - 1)),
        k * (A * g(i + 1, j) + B * g(i, j + 1) + C * g(i, j)),
        k * g(i, j + 1) + j * g(i, j - 1),
        -k * g(i + 1, j) - i * g(i - 1, j),
        i * g(i - 1, j + 1) - j * g(i + 1, j - 1)])


def point_moment_features(M: DiscreteMoments, a_star: float, Z_star: float,
                          full_turn: bool = True) -> np.ndarray:
    """s = (xn, yn, an, alpha) of the point set of moments ``M`` (goal a*, Z*)."""
    a = M.area
    if not a > 0.0:
        raise ValueError("the image points coincide: their discrete area mu20 + mu02 is 0")
    an = Z_star * math.sqrt(a_star / a)
    return np.array([an * M.xg, an * M.yg, an, principal_angle(M.mu, full_turn)])


def point_moment_interaction_matrix(xy, Z, a_star: float, Z_star: float,
                                    with_alpha: bool = True) -> np.ndarray:
    """L (4, 6) of (xn, yn, an, alpha) of the points ``xy`` (N, 2) at depths ``Z`` (without
    ``with_alpha``: the (3, 6) rows of xn, yn, an, defined for an isotropic set too)."""
    xy = _xy(xy)
    M = discrete_moments(xy, 2)
    mu, a, xg, yg = M.mu, M.area, M.xg, M.yg
    if not a > 0.0:
        raise ValueError("the image points coincide: their discrete area mu20 + mu02 is 0")
    Lp = point_interaction_matrix(xy, Z).reshape(-1, 2, 6)
    L20, L11, L02 = (point_moment_rows(xy, Z, i, j) for (i, j) in ((2, 0), (1, 1), (0, 2)))
    an = Z_star * math.sqrt(a_star / a)
    L_an = -an * (L20 + L02) / (2.0 * a)
    Lg = Lp.mean(axis=0)
    rows = [an * Lg[0] + xg * L_an, an * Lg[1] + yg * L_an, L_an]
    if not with_alpha:
        return np.vstack(rows)
    d = mu[2, 0] - mu[0, 2]
    den = d * d + 4.0 * mu[1, 1] ** 2
    if not den > 0.0:
        raise ValueError("the points' second-order moments are isotropic: alpha is undefined")
    L_alpha = (d * L11 - mu[1, 1] * (L20 - L02)) / den
    return np.vstack(rows + [L_alpha])


# --- the feature -----------------------------------------------------------------------
class PointMomentFeatures(Feature):
    """s = (xn, yn, an, alpha) of the images of the target points ``points_O`` (N, 3), m, in
    O (a point listed twice counts twice); a*, Z* from the goal pose ``X_CdO`` (module
    docstring)."""

    name = "point_moments"
    size = 4
    row_names = ("xn", "yn", "an", "alpha")
    ALPHA = 3

    def __init__(self, points_O, X_CdO: RigidTransform, *, full_turn: bool = True):
        p = np.asarray(points_O, dtype=float)
        if p.ndim != 2 or p.shape[1] != 3 or p.shape[0] < 2 or not np.all(np.isfinite(p)):
            raise ValueError(f"point moments need a finite (N >= 2, 3) array of points, got shape {p.shape}")
        self.points_O = p
        self.full_turn = bool(full_turn)
        self.X_CdO = X_CdO
        xy, Z = self._image(X_CdO)
        M = discrete_moments(xy, DEFAULT_ORDER)
        self.a_star = M.area
        if not self.a_star > 0.0:
            raise ValueError("the points coincide in the goal image: their discrete area is 0")
        self.Z_star = float(len(Z) / np.sum(1.0 / Z))
        why = alpha_undefined(M.mu, M.count, self.full_turn)
        if why == "isotropic":
            raise ValueError("the points' second-order moments are isotropic at the goal (a square's "
                             "corners, a regular polygon): alpha is undefined there")
        if why == "symmetric":
            raise ValueError("the points are symmetric across the perpendicular to their principal "
                             "axis at the goal: alpha over a full turn is undefined (use full_turn: false)")

    def _image(self, X_CO: RigidTransform) -> tuple[np.ndarray, np.ndarray]:
        p = X_CO.multiply(self.points_O.T).T
        if not np.all(p[:, 2] > 0):
            raise ValueError("a target point is behind the camera")
        return p[:, :2] / p[:, 2:3], p[:, 2]

    def moments(self, X_CO: RigidTransform, order: int = DEFAULT_ORDER) -> DiscreteMoments:
        return discrete_moments(self._image(X_CO)[0], order)

    def measure(self, X_CO):
        return self.value_from_points(self._image(X_CO)[0])

    def value_from_points(self, xy) -> np.ndarray:
        """s of the image points ``xy`` (N, 2) normalised, in the order of ``points_O`` (e.g.
        detected on an image), with this feature's goal a* and Z*."""
        order = DEFAULT_ORDER if self.full_turn else 2
        return point_moment_features(discrete_moments(xy, order), self.a_star, self.Z_star, self.full_turn)

    def interaction_matrix(self, s, X_CO):
        """The chain rule through the points' rows at their depths at X_CO (``s`` is not
        needed beyond what the pose gives)."""
        xy, Z = self._image(X_CO)
        return point_moment_interaction_matrix(xy, Z, self.a_star, self.Z_star)

    def error(self, s, s_star):
        return moment_error(s, s_star, self.ALPHA, self.full_turn)


# --- the scenario block (servo.scheme: !Features {features: [...]}) ----------------------------


@FEATURES.register
@dataclasses.dataclass
class PointMoments(FeatureConfig):
    """Discrete moments of the images of target points (Tahri & Chaumette 2005): 4 rows
    (xn, yn, an, alpha), an from the "area" mu20 + mu02; ``indices``: which of target.points
    (null: all; a repeated index counts that point twice) or ``points``: the points
    themselves (m, in O); ``full_turn``: alpha over (-pi, pi] (false: modulo pi, for a
    symmetric set).  Rank 4: add rows for wx, wy (e.g. ``!ThetaU``) for 6
    DOF.  Evaluated at the pose estimate, or (``measure: image``, robot) from the detected
    image points of target.points."""
    indices: typing.Optional[list[int]] = bounded(None, 0, 1e6)
    points: typing.Optional[list[list[float]]] = bounded(None, -100.0, 100.0)
    full_turn: bool = True

    def build(self, ctx):
        if self.points is not None:
            P = np.asarray(self.points, dtype=float)
        else:
            P = np.asarray(ctx.points_O, dtype=float).reshape(-1, 3)
            if self.indices is not None:
                P = P[list(self.indices)]
        return [PointMomentFeatures(P, ctx.X_CdO, full_turn=self.full_turn)]

    def row_names(self, ctx):
        return PointMomentFeatures.row_names     # (its build needs the goal pose)

    def check(self, key, ctx):
        if self.indices is not None and self.points is not None:
            raise ValueError(f"{key}: give indices (of target.points) or points, not both")
        if self.indices is not None:
            n = ctx.num_points
            if not (len(self.indices) >= 2 and all(int(k) == k and 0 <= k < n for k in self.indices)):
                raise ValueError(f"{key}.indices: at least 2 point indices in [0, {n}) (repeats count twice)")
        if self.points is not None and not (len(self.points) >= 2 and all(len(p) == 3 for p in self.points)):
            raise ValueError(f"{key}.points: at least 2 points (x, y, z), m, in O")
        if self.indices is None and self.points is None and ctx.num_points < 2:
            raise ValueError(f"{key}: point moments need at least 2 target points")

    def printed_shape(self, key):
        return None                 # points, not a printed region


__all__ = ["DiscreteMoments", "discrete_moments", "moment_gradient", "point_moment_rows",
           "discrete_raw_moment_interaction_row", "point_moment_features",
           "point_moment_interaction_matrix", "PointMomentFeatures", "DEFAULT_ORDER", "PointMoments"]
