"""Image points and 3D features as :class:`~drake_vs.core.features.base.Feature` objects,
to mix with other features in one :class:`~drake_vs.core.feature_task.FeatureTask`.

* :class:`ImagePoints` -- n points of the target, s = (x1, y1, ...) normalised; the point
  rows of :func:`drake_vs.core.features.point.point_interaction_matrix` at the depths
  the pose gives.
* :class:`Point3d` -- a target point in the camera frame, s = c p (m); L = [-I, [c p]x].
* :class:`ThetaU` -- the rotation to the goal, s = theta u of cdRc (s* = 0);
  L = [0, Lw], Lw = I + (theta/2)[u]x + a [u]x^2 (formulas.md, the sign trap).
* :class:`Translation` -- the camera's position in the goal frame, s = cd t c (s* = 0);
  L = [cdRc, 0].

Frames: C current camera, Cd goal camera, O object; X_CO = cMo (Drake RigidTransform).
"""
from __future__ import annotations

import numpy as np
from pydrake.math import RigidTransform

from drake_vs.core.features.base import Feature
from drake_vs.core.features.point import point_interaction_matrix
from drake_vs.core.features.pose import (cd_t_c_interaction_matrix, point_3d_interaction_matrix,
                                         theta_u_feature, theta_u_interaction_matrix)


def _points(points_O) -> np.ndarray:
    p = np.asarray(points_O, dtype=float)
    if p.ndim != 2 or p.shape[1] != 3 or p.shape[0] < 1 or not np.all(np.isfinite(p)):
        raise ValueError(f"points must be a finite (n, 3) array in metres, got shape {p.shape}")
    return p


class ImagePoints(Feature):
    """The image of n target points (``points_O`` (n, 3), m, in O)."""

    name = "points"

    def __init__(self, points_O):
        self.points_O = _points(points_O)
        self.size = 2 * self.points_O.shape[0]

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


class Point3d(Feature):
    """A target point ``p_O`` (3,) m in O, seen in the camera frame."""

    name = "point3d"
    size = 3

    def __init__(self, p_O):
        self.p_O = _points(np.reshape(p_O, (1, 3)))[0]

    def measure(self, X_CO):
        return X_CO.multiply(self.p_O)

    def interaction_matrix(self, s, X_CO):
        return point_3d_interaction_matrix(s)


class ThetaU(Feature):
    """The rotation from the current camera to the goal camera X_CdO (cMo at the goal)."""

    name = "theta_u"
    size = 3

    def __init__(self, X_CdO: RigidTransform):
        self.X_CdO = X_CdO

    def measure(self, X_CO):
        R_CdC = self.X_CdO.rotation().multiply(X_CO.rotation().inverse())
        return theta_u_feature(R_CdC)

    def interaction_matrix(self, s, X_CO):
        return theta_u_interaction_matrix(s)


class Translation(Feature):
    """The current camera origin in the goal camera frame, cd t c (goal X_CdO)."""

    name = "translation"
    size = 3

    def __init__(self, X_CdO: RigidTransform):
        self.X_CdO = X_CdO

    def measure(self, X_CO):
        return (self.X_CdO @ X_CO.inverse()).translation()

    def interaction_matrix(self, s, X_CO):
        return cd_t_c_interaction_matrix(self.X_CdO.rotation().multiply(X_CO.rotation().inverse()))


__all__ = ["ImagePoints", "Point3d", "ThetaU", "Translation"]
