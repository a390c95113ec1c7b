"""The arm's Jacobian as a camera on its flange sees it: the camera twist per joint velocity.

For a camera at X_FC on the flange F (the law's hand-eye estimate, not necessarily the true
mount) the flange's spatial velocity J_F(q) qdot (Drake's CalcJacobianSpatialVelocity, in F)
is carried to the camera frame by the twist transform of X_FC: J_C(q) = Ad^-1 [J_v; J_w],
the camera twist (v, w) in C.  The model image Jacobian an uncalibrated law starts from is
L(s, Z) J_C(q) (Broyden's ``init: model``)."""
from __future__ import annotations

import numpy as np
from pydrake.math import RigidTransform
from pydrake.multibody.tree import JacobianWrtVariable

from drake_vs.core.hand_eye import camera_to_flange_twist
from drake_vs.diagrams import station


def camera_twist_jacobian(robot: station.RobotConfig, q, X_FC: RigidTransform) -> np.ndarray:
    """J_C (6, nq): the twist (vx, vy, vz, wx, wy, wz) of a camera at ``X_FC`` on ``robot``'s
    flange, in the camera frame (m/s, rad/s), per joint velocity at joint positions ``q``."""
    plant = station.make_control_plant(robot)
    context = plant.CreateDefaultContext()
    plant.SetPositions(context, np.asarray(q, dtype=float))
    F = plant.GetFrameByName(robot.flange_frame)
    J_F = plant.CalcJacobianSpatialVelocity(context, JacobianWrtVariable.kV, F, np.zeros(3),
                                            plant.world_frame(), F)     # rows (w, v), in F
    Ad = np.column_stack([camera_to_flange_twist(X_FC, e) for e in np.eye(6)])
    return np.linalg.solve(Ad, np.vstack([J_F[3:], J_F[:3]]))


__all__ = ["camera_twist_jacobian"]
