"""Image points and 3D features as :class:`~drake_vs.core.features.base.Feature` objects,
to mix with other features in one :class:`~drake_vs.core.feature_task.FeatureTask`.

* :class:`ImagePoints` -- n points of the target, s = (x1, y1, ...) normalised; the point
  rows of :func:`drake_vs.core.features.point.point_interaction_matrix` at the depths
  the pose gives.
* :class:`Point3dFeature` -- a target point in the camera frame, s = c p (m); L = [-I, [c p]x].
* :class:`ThetaUFeature` -- the rotation to the goal, s = theta u of cdRc (s* = 0);
  L = [0, Lw], Lw = I + (theta/2)[u]x + a [u]x^2 (Malis, Chaumette & Boudet 1999; the sign
  of the [u]x term follows from s = theta u of cdRc, tested against finite differences).
* :class:`TranslationFeature` -- the camera's position in the goal frame, s = cd t c (s* = 0);
  L = [cdRc, 0].

Frames: C current camera, Cd goal camera, O object; X_CO = cMo (Drake RigidTransform).

Theory: docs/theory/pose_schemes.md
"""
from __future__ import annotations

import dataclasses
import typing

import numpy as np
from pydrake.math import RigidTransform

from drake_vs.core.features.base import Feature
from drake_vs.core.features.config import FEATURES, FeatureConfig, bounded, vector3
from drake_vs.core.features.point import point_interaction_matrix
from drake_vs.core.features.pose import (cd_t_c_interaction_matrix, point_3d_interaction_matrix,
                                         theta_u_feature, theta_u_interaction_matrix)


def _points(points_O) -> np.ndarray:
    p = np.asarray(points_O, dtype=float)
    if p.ndim != 2 or p.shape[1] != 3 or p.shape[0] < 1 or not np.all(np.isfinite(p)):
        raise ValueError(f"points must be a finite (n, 3) array in metres, got shape {p.shape}")
    return p


class ImagePoints(Feature):
    """The image of n target points (``points_O`` (n, 3), m, in O); rows ``x{k}, y{k}`` with
    k the point's label (``labels``: one integer per point, e.g. its index in target.points;
    default 0 .. n-1)."""

    name = "points"

    def __init__(self, points_O, labels=None):
        self.points_O = _points(points_O)
        self.size = 2 * self.points_O.shape[0]
        n = self.points_O.shape[0]
        self.labels = tuple(range(n)) if labels is None else tuple(int(k) for k in labels)
        if len(self.labels) != n or len(set(self.labels)) != n:
            raise ValueError(f"image points: {n} distinct labels expected, got {labels}")

    @property
    def row_names(self):
        return tuple(f"{c}{k}" for k in self.labels for c in "xy")

    def _in_camera(self, X_CO: RigidTransform) -> np.ndarray:
        p = X_CO.multiply(self.points_O.T).T
        if not np.all(p[:, 2] > 0):
            raise ValueError("a target point is behind the camera")
        return p

    def measure(self, X_CO):
        p = self._in_camera(X_CO)
        return (p[:, :2] / p[:, 2:3]).reshape(-1)

    def interaction_matrix(self, s, X_CO):
        return point_interaction_matrix(np.asarray(s, dtype=float).reshape(-1, 2),
                                        self._in_camera(X_CO)[:, 2])


class Point3dFeature(Feature):
    """A target point ``p_O`` (3,) m in O, seen in the camera frame."""

    name = "point3d"
    size = 3
    row_names = ("X", "Y", "Z")

    def __init__(self, p_O):
        self.p_O = _points(np.reshape(p_O, (1, 3)))[0]

    def measure(self, X_CO):
        return X_CO.multiply(self.p_O)

    def interaction_matrix(self, s, X_CO):
        return point_3d_interaction_matrix(s)


class ThetaUFeature(Feature):
    """The rotation from the current camera to the goal camera X_CdO (cMo at the goal)."""

    name = "theta_u"
    size = 3
    row_names = ("theta_u_x", "theta_u_y", "theta_u_z")

    def __init__(self, X_CdO: RigidTransform):
        self.X_CdO = X_CdO

    def measure(self, X_CO):
        R_CdC = self.X_CdO.rotation().multiply(X_CO.rotation().inverse())
        return theta_u_feature(R_CdC)

    def interaction_matrix(self, s, X_CO):
        return theta_u_interaction_matrix(s)


class TranslationFeature(Feature):
    """The current camera origin in the goal camera frame, cd t c (goal X_CdO)."""

    name = "translation"
    size = 3
    row_names = ("t_x", "t_y", "t_z")

    def __init__(self, X_CdO: RigidTransform):
        self.X_CdO = X_CdO

    def measure(self, X_CO):
        return (self.X_CdO @ X_CO.inverse()).translation()

    def interaction_matrix(self, s, X_CO):
        return cd_t_c_interaction_matrix(self.X_CdO.rotation().multiply(X_CO.rotation().inverse()))


# --- the scenario blocks (servo.scheme: !Features {features: [...]}) ---------------------------


@FEATURES.register
@dataclasses.dataclass
class Points(FeatureConfig):
    """The image of the target's points (2 rows each, x{k}, y{k} of target point k),
    normalised coordinates; ``indices``: a subset of target.points (null: all)."""
    indices: typing.Optional[list[int]] = bounded(None, 0, 1e6)

    def build(self, ctx):
        P = np.asarray(ctx.points_O, dtype=float)
        return [ImagePoints(P if self.indices is None else P[self.indices], labels=self.indices)]

    def check(self, key, ctx):
        n = ctx.num_points
        if self.indices is not None and not (len(self.indices) >= 1 and all(0 <= k < n for k in self.indices)
                                             and len(set(self.indices)) == len(self.indices)):
            raise ValueError(f"{key}.indices: distinct point indices in [0, {n})")


@FEATURES.register
@dataclasses.dataclass
class Point3d(FeatureConfig):
    """A target point ``point`` (m, in O) seen in the camera frame (3 rows X, Y, Z)."""
    pose_feature = True
    point: list[float] = bounded(None, -100.0, 100.0, factory=lambda: [0.0, 0.0, 0.0])

    def build(self, ctx):
        return [Point3dFeature(self.point)]

    def check(self, key, ctx):
        vector3(self.point, f"{key}.point")


@FEATURES.register
@dataclasses.dataclass
class ThetaU(FeatureConfig):
    """The rotation to the goal camera, theta u of cdRc (3 rows theta_u_x, theta_u_y,
    theta_u_z, rad)."""
    pose_feature = True

    def build(self, ctx):
        return [ThetaUFeature(ctx.X_CdO)]


@FEATURES.register
@dataclasses.dataclass
class Translation(FeatureConfig):
    """The camera's position in the goal camera frame, cd t c (3 rows t_x, t_y, t_z, m)."""
    pose_feature = True

    def build(self, ctx):
        return [TranslationFeature(ctx.X_CdO)]


__all__ = ["ImagePoints", "Point3dFeature", "ThetaUFeature", "TranslationFeature",
           "Points", "Point3d", "ThetaU", "Translation"]
