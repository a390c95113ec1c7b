"""The camera-twist Jacobian of the arm against finite differences of the camera's forward
kinematics (the true mount as X_FC): X_WC(q + h qdot) = X_WC(q) exp(h J_C qdot)."""
import numpy as np
import pytest

from drake_vs.core.se3 import se3_exp
from drake_vs.diagrams import station
from drake_vs.diagrams.arm_jacobian import camera_twist_jacobian


@pytest.mark.parametrize("seed", range(3))
def test_camera_twist_jacobian_matches_finite_differences(seed):
    robot = station.RobotConfig()
    rng = np.random.default_rng(seed)
    q = rng.uniform(-1.0, 1.0, 6)
    J = camera_twist_jacobian(robot, q, robot.camera_mount.transform())
    assert J.shape == (6, 6)
    h = 1e-6
    for k in range(6):
        dq = np.zeros(6)
        dq[k] = h
        X_CCp = station.camera_pose_at(robot, q - dq).inverse() @ station.camera_pose_at(robot, q + dq)
        # X_CC' = exp(2h J_k): compare with the exponential of the predicted twist
        predicted = se3_exp(J[:, k], 2 * h)
        np.testing.assert_allclose(X_CCp.translation(), predicted.translation(), atol=1e-10)
        np.testing.assert_allclose(X_CCp.rotation().matrix(), predicted.rotation().matrix(), atol=1e-10)
