"""The SE(3) exponential against Drake's integrator and against a matrix exponential."""
import numpy as np
import pytest
from pydrake.math import CalculateQuaternionDtFromAngularVelocityExpressedInB
from pydrake.common.eigen_geometry import Quaternion
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import LeafSystem

from drake_vs.core import se3
from scipy.linalg import expm   # independent of se3


def _hat(twist):
    M = np.zeros((4, 4))
    M[:3, :3] = se3.skew(twist[3:])
    M[:3, 3] = twist[:3]
    return M


class _ConstantTwistBody(LeafSystem):
    """Continuous state (q_wxyz, p): q' from Drake's quaternion kinematics, p' = R v."""

    def __init__(self, twist):
        super().__init__()
        self._twist = np.asarray(twist, dtype=float)
        self.DeclareContinuousState(7)

    def DoCalcTimeDerivatives(self, context, derivatives):
        x = context.get_continuous_state_vector().CopyToVector()
        q = Quaternion(x[:4] / np.linalg.norm(x[:4]))
        qdot = CalculateQuaternionDtFromAngularVelocityExpressedInB(q, self._twist[3:])
        pdot = q.rotation() @ self._twist[:3]
        derivatives.get_mutable_vector().SetFromVector(np.concatenate([qdot, pdot]))


def _integrate_with_drake(twist, dt):
    system = _ConstantTwistBody(twist)
    sim = Simulator(system)
    ctx = sim.get_mutable_context()
    ctx.SetContinuousState(np.array([1.0, 0, 0, 0, 0, 0, 0]))
    integrator = sim.get_mutable_integrator()
    integrator.set_target_accuracy(1e-12)
    sim.AdvanceTo(dt)
    return se3.pose_from_vector(ctx.get_continuous_state_vector().CopyToVector())


@pytest.mark.parametrize("seed", range(5))
def test_se3_exp_matches_drake_integration(seed):
    rng = np.random.default_rng(seed)
    twist = np.concatenate([rng.normal(size=3) * 0.5, rng.normal(size=3)])
    dt = 0.7
    X = se3.se3_exp(twist, dt)
    X_ref = _integrate_with_drake(twist, dt)
    np.testing.assert_allclose(X.GetAsMatrix4(), X_ref.GetAsMatrix4(), atol=1e-8)


@pytest.mark.parametrize("scale", [1e-9, 1e-7, 1e-5, 1e-3, 0.3, 2.0, 3.1])
def test_se3_exp_matches_matrix_exponential(scale):
    rng = np.random.default_rng(1)
    for _ in range(10):
        twist = np.concatenate([rng.normal(size=3), rng.normal(size=3) * scale])
        np.testing.assert_allclose(se3.se3_exp(twist, 1.0).GetAsMatrix4(), expm(_hat(twist)),
                                   atol=1e-12, rtol=0)


def test_pose_vector_and_theta_u_roundtrip():
    rng = np.random.default_rng(2)
    for _ in range(20):
        w = rng.normal(size=3)
        w *= min(1.0, 3.0 / np.linalg.norm(w))
        X = se3.pose(rng.normal(size=3), w)
        np.testing.assert_allclose(se3.theta_u(X.rotation()), w, atol=1e-12)
        Y = se3.pose_from_vector(se3.pose_to_vector(X))
        np.testing.assert_allclose(Y.GetAsMatrix4(), X.GetAsMatrix4(), atol=1e-14)


def test_pose_error():
    X = se3.pose([1, 2, 3], [0, 0, 0.1])
    Y = X @ se3.pose([0.003, 0, 0.004], [0.02, 0, 0])
    dp, dr = se3.pose_error(X, Y)
    assert dp == pytest.approx(0.005)
    assert dr == pytest.approx(0.02)


def test_look_at_points_the_optical_axis_at_the_target():
    X = se3.look_at([0.1, -0.2, 0.3], [0.0, 0.0, 1.0], [1.0, 0.5, 0.0])
    R = X.rotation().matrix()
    np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-12)
    assert np.linalg.det(R) == pytest.approx(1.0)
    np.testing.assert_allclose(X.translation(), [0.1, -0.2, 0.3])
    aim = np.array([0.0, 0.0, 1.0]) - X.translation()
    np.testing.assert_allclose(R[:, 2], aim / np.linalg.norm(aim), atol=1e-12)
    assert R[:, 0] @ [1.0, 0.5, 0.0] > 0 and abs(R[:, 0] @ R[:, 2]) < 1e-12    # x along the hint, made orthogonal
