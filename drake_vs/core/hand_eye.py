"""Hand-eye twist transform: camera twist -> end-effector (flange) twist.

With X_EC the pose of the camera frame C in the flange frame E (ViSP's eMc), a
rigid mount gives V_E = Ad(X_EC) V_C:

    w_E = R_EC w_C,    v_E = R_EC v_C + p_EC x w_E

(twists as (v, w), each expressed in its own frame, v the velocity of the frame's
origin).  Computed with Drake's ``SpatialVelocity.Rotate`` / ``Shift``.
"""
from __future__ import annotations

import numpy as np
from pydrake.math import RigidTransform
from pydrake.multibody.math import SpatialVelocity


def camera_to_flange_twist(X_EC: RigidTransform, twist_C) -> np.ndarray:
    """Flange twist (v_E, w_E) in E from the camera twist (v_C, w_C) in C."""
    twist_C = np.asarray(twist_C, dtype=float)
    V_C_E = SpatialVelocity(w=twist_C[3:], v=twist_C[:3]).Rotate(X_EC.rotation())
    V_E_E = V_C_E.Shift(-X_EC.translation())          # p_CoEo_E = -p_EC
    return np.concatenate([V_E_E.translational(), V_E_E.rotational()])
