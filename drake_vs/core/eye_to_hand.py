"""Eye-to-hand twist transform: the law's camera twist -> the flange twist that realises it.

Frames: W world; C the fixed camera's optical frame (X right, Y down, Z forward), at X_WC;
F the flange frame (the resolver's E), at X_WF(q) from the arm's forward kinematics; T the
tag frame, rigidly on the flange at X_FT.  Twists are (v, w), each expressed in its own
frame, v the velocity of the frame's origin (m/s, rad/s).

The law's twist v_c is the camera's motion relative to the tag; the camera stands still, so
the flange moves with V_F = -Ad(X_FC) v_c, X_FC(q) = X_WF(q)^-1 X_WC (X_FT cancels), and the
joint law is q' = +lambda (L Ad(X_CF) J_F)^+ e: the sign flips compared with eye-in-hand
(Chaumette & Hutchinson 2007, Part II).  Checked by finite differences of the projection in
tests/core/test_eye_to_hand.py.

Theory: docs/theory/conventions.md (eye-to-hand)
"""
from __future__ import annotations

import numpy as np
from pydrake.math import RigidTransform

from drake_vs.core.hand_eye import camera_to_flange_twist


def flange_twist(X_WF: RigidTransform, X_WC: RigidTransform, camera_twist) -> np.ndarray:
    """The flange twist (v_F, w_F) in F that moves the tag so that the camera's motion
    relative to it is ``camera_twist`` (v_c, w_c) in C: -Ad(X_FC) v_c, X_FC = X_WF^-1 X_WC
    (``X_WC``: the camera pose the law believes, an estimate)."""
    X_FC = X_WF.inverse() @ X_WC
    return camera_to_flange_twist(X_FC, -np.asarray(camera_twist, dtype=float))


def camera_twist(X_WF: RigidTransform, X_WC: RigidTransform, flange_twist_F) -> np.ndarray:
    """The inverse map: the camera's twist relative to the tag (in C) that a flange twist
    (v_F, w_F) in F causes, -Ad(X_CF) V_F."""
    X_CF = X_WC.inverse() @ X_WF
    return camera_to_flange_twist(X_CF, -np.asarray(flange_twist_F, dtype=float))


def twist_matrix(X_WF: RigidTransform, X_WC: RigidTransform) -> np.ndarray:
    """The 6 x 6 matrix of :func:`flange_twist` (V_F = M v_c), column by column."""
    return np.column_stack([flange_twist(X_WF, X_WC, e) for e in np.eye(6)])


def feature_jacobian(L, X_WF: RigidTransform, X_WC: RigidTransform, J_F) -> np.ndarray:
    """s' = J q' for the eye-to-hand arm: J = L (-Ad(X_CF)) J_F, with ``L`` (k x 6) the
    interaction matrix (camera twist (v, w) in C) and ``J_F`` (6 x nv) the flange body
    Jacobian with rows (v, w) expressed in F."""
    M = np.column_stack([camera_twist(X_WF, X_WC, e) for e in np.eye(6)])
    return np.asarray(L, dtype=float) @ M @ np.asarray(J_F, dtype=float)


__all__ = ["flange_twist", "camera_twist", "twist_matrix", "feature_jacobian"]
