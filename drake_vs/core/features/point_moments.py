"""Discrete moments of a set of image points and the moment features built on them
(Tahri & Chaumette 2005, the point-based case): :class:`PointMomentFeatures`
s = (xn, yn, an, alpha).

Sums over the listed normalised points (x right, y down; a point listed twice weighs double),
the discrete "area" a = mu20 + mu02, Z* the harmonic mean of the points' goal depths.  The rows
by the chain rule through the point rows at each point's depth (:func:`point_moment_rows`, any
point set), or in moments alone for points on a plane
(:func:`discrete_raw_moment_interaction_row`: not Chaumette's region rows).  alpha is undefined
for an isotropic set (a square's corners) and, with ``full_turn``, for one symmetric across the
perpendicular to its axis; such a goal is refused.  The four rows carry vx, vy, vz, wz near
fronto-parallel poses only: a 6-DOF task adds other rows.

With ``measure: image`` s comes from the detected image points (the tag's corners); L still
takes the points and depths from the pose estimate X_CO.

Theory: docs/theory/moments.md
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
