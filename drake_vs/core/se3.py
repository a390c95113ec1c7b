"""Rigid-body helpers on top of Drake's ``RigidTransform`` / ``RotationMatrix``.

Notation (used across the package):

* ``X_AB`` (Drake) = ``aMb`` (ViSP): pose of frame B in frame A, p_A = X_AB * p_B.
  ``cMo`` = ``X_CO`` (object in camera), ``wMc`` = ``X_WC`` (camera in world).
* A *camera twist* is the 6-vector (vx, vy, vz, wx, wy, wz) -- linear first, in m/s
  and rad/s, expressed in the moving frame (a body twist).  Drake's
  ``SpatialVelocity`` orders (w, v); :func:`twist_to_spatial_velocity` converts.
* ``theta_u`` is the angle-axis vector theta * u of a rotation, theta in [0, pi].
* A *pose vector* is the 7-vector (qw, qx, qy, qz, x, y, z), Drake's ordering for a
  floating body's positions.

Theory: docs/theory/conventions.md
"""
from __future__ import annotations

import math

import numpy as np
from pydrake.common.eigen_geometry import AngleAxis, Quaternion
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.math import SpatialVelocity

_SMALL_ANGLE = 1e-2   # below: series for the translation coefficients (see se3_exp)


def rotation_from_theta_u(theta_u) -> RotationMatrix:
    """Rotation matrix of the angle-axis vector ``theta_u`` (rad)."""
    w = np.asarray(theta_u, dtype=float).reshape(3)
    angle = float(np.linalg.norm(w))
    if angle == 0.0:
        return RotationMatrix()
    return RotationMatrix(AngleAxis(angle, w / angle))


def theta_u(R) -> np.ndarray:
    """Angle-axis vector theta*u (rad) of a ``RotationMatrix`` or 3x3 array."""
    if not isinstance(R, RotationMatrix):
        R = RotationMatrix(np.asarray(R, dtype=float))
    aa = R.ToAngleAxis()
    return aa.angle() * np.asarray(aa.axis())


def pose(translation, theta_u_vec=(0.0, 0.0, 0.0)) -> RigidTransform:
    """``RigidTransform`` from a translation (m) and an angle-axis vector (rad)."""
    return RigidTransform(rotation_from_theta_u(theta_u_vec), np.asarray(translation, dtype=float))


def look_at(position, target, up_hint) -> RigidTransform:
    """X_WC of a camera at ``position`` whose optical axis (z) points at ``target``, its x
    axis along ``up_hint`` made orthogonal to z."""
    z = np.asarray(target, float) - np.asarray(position, float)
    z /= np.linalg.norm(z)
    x = np.asarray(up_hint, float) - z * (np.asarray(up_hint, float) @ z)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    return RigidTransform(RotationMatrix(np.column_stack([x, y, z])), np.asarray(position, float))


def pose_to_vector(X: RigidTransform) -> np.ndarray:
    """``RigidTransform`` -> pose vector (qw, qx, qy, qz, x, y, z)."""
    q = X.rotation().ToQuaternion()
    return np.concatenate([q.wxyz(), X.translation()])


def pose_from_vector(x) -> RigidTransform:
    """Pose vector (qw, qx, qy, qz, x, y, z) -> ``RigidTransform`` (quaternion renormalised)."""
    x = np.asarray(x, dtype=float)
    q = x[:4] / np.linalg.norm(x[:4])
    return RigidTransform(Quaternion(q), x[4:7])


def twist_to_spatial_velocity(twist) -> SpatialVelocity:
    """Camera twist (v, w) -> Drake ``SpatialVelocity`` (w, v)."""
    twist = np.asarray(twist, dtype=float)
    return SpatialVelocity(w=twist[3:6], v=twist[0:3])


def se3_exp(twist, dt: float = 1.0) -> RigidTransform:
    """Exact SE(3) exponential of a body twist held constant for ``dt`` seconds.

    Returns X_AB such that a frame moving with constant body twist ``twist``
    = (v, w) (expressed in the moving frame) goes from A to B in ``dt``:
    X_WC(t + dt) = X_WC(t) * se3_exp(V_C, dt).

    The rotation is Drake's ``RotationMatrix(AngleAxis(|w| dt, w/|w|))``; the
    translation is the closed form p = (I + c1 [w dt]x + c2 [w dt]x^2) v dt with
    c1 = (1 - cos t)/t^2, c2 = (t - sin t)/t^3 (t = |w| dt), the SO(3) left
    Jacobian, with their series below 1e-2 rad (truncation below 1e-20).
    Checked against Drake's integration of the same motion in tests/core/test_se3.py.
    """
    twist = np.asarray(twist, dtype=float).reshape(6)
    v = twist[:3] * dt
    w = twist[3:] * dt
    t2 = float(w @ w)
    angle = math.sqrt(t2)
    if angle < _SMALL_ANGLE:
        c1 = 0.5 - t2 / 24.0 + t2 * t2 / 720.0 - t2 * t2 * t2 / 40320.0
        c2 = 1.0 / 6.0 - t2 / 120.0 + t2 * t2 / 5040.0 - t2 * t2 * t2 / 362880.0
    else:
        c1 = (1.0 - math.cos(angle)) / t2
        c2 = (angle - math.sin(angle)) / (t2 * angle)
    W = skew(w)
    Wv = W @ v
    p = v + c1 * Wv + c2 * (W @ Wv)
    R = RotationMatrix(AngleAxis(angle, w / angle)) if angle > 0 else RotationMatrix()
    return RigidTransform(R, p)


def skew(w) -> np.ndarray:
    """[w]x, the 3x3 cross-product matrix of w."""
    return np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])


def pose_error(X_a: RigidTransform, X_b: RigidTransform) -> tuple[float, float]:
    """(translation distance in m, rotation angle in rad) between two poses."""
    dX = X_a.inverse() @ X_b
    return float(np.linalg.norm(dX.translation())), float(dX.rotation().ToAngleAxis().angle())


__all__ = ["rotation_from_theta_u", "theta_u", "pose", "pose_to_vector", "pose_from_vector",
           "twist_to_spatial_velocity", "se3_exp", "skew", "pose_error", "Pose"]


import dataclasses  # noqa: E402  (kept with the one addition below)


@dataclasses.dataclass
class Pose:
    """A pose as plain data (for config files): ``translation`` (m) and the
    angle-axis vector ``theta_u_deg`` (deg).  :meth:`transform` gives the
    ``RigidTransform``; loadable by ``pydrake.common.yaml.yaml_load_typed``."""
    translation: list[float] = dataclasses.field(default_factory=lambda: [0.0, 0.0, 0.0])
    theta_u_deg: list[float] = dataclasses.field(default_factory=lambda: [0.0, 0.0, 0.0])

    def transform(self) -> RigidTransform:
        return pose(self.translation, np.radians(np.asarray(self.theta_u_deg, dtype=float)))

    @staticmethod
    def from_transform(X: RigidTransform) -> "Pose":
        """The ``Pose`` of a ``RigidTransform`` (theta_u in [0, 180] deg)."""
        return Pose(translation=[float(x) for x in X.translation()],
                    theta_u_deg=[float(x) for x in np.degrees(theta_u(X.rotation()))])


# This module uses postponed annotations (strings); pydrake's yaml reads dataclass
# field types as objects, so give Pose's fields theirs.
for _f in dataclasses.fields(Pose):
    _f.type = list[float]
del _f
