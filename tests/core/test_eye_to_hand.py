"""Eye-to-hand twist transform (drake_vs.core.eye_to_hand): the sign and the frames checked
against central finite differences of the projection of the tag corners moving with the arm
(the UR5e-class arm's forward kinematics, a camera fixed in the world)."""
import numpy as np
import pytest
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.tree import JacobianWrtVariable

from drake_vs.core import se3
from drake_vs.core.eye_to_hand import camera_twist, feature_jacobian, flange_twist, twist_matrix
from drake_vs.core.features.point import point_interaction_matrix
from drake_vs.diagrams import station
from drake_vs.perception.tag import tag_corners_O

R_WC = RotationMatrix(np.array([[0.0, 0.0, -1.0], [1.0, 0.0, 0.0], [0.0, -1.0, 0.0]]))
X_WC = RigidTransform(R_WC, [1.15, 0.0, 0.55])           # the fixed camera (diagrams/eye_to_hand_ibvs.yaml)
X_FT = se3.pose([0.01, -0.02, 0.06], np.radians([4.0, -3.0, 20.0]))   # a tag mount that is not trivial
Q_GOAL = np.array([2.866311, -1.366503, 1.184374, 0.182123, 1.295517, 0.0])
P_T = tag_corners_O(0.1)


class Arm:
    """FK and the flange body Jacobian of the UR5e-class arm (Drake's control plant)."""

    def __init__(self):
        self.plant = station.make_control_plant(station.RobotConfig())
        self.ctx = self.plant.CreateDefaultContext()
        self.F = self.plant.GetFrameByName("flange")

    def X_WF(self, q) -> RigidTransform:
        self.plant.SetPositions(self.ctx, q)
        return self.F.CalcPoseInWorld(self.ctx)

    def J_F(self, q) -> np.ndarray:
        """6 x 6, rows (v, w) of the flange's body twist, expressed in F."""
        self.plant.SetPositions(self.ctx, q)
        J = self.plant.CalcJacobianSpatialVelocity(self.ctx, JacobianWrtVariable.kV, self.F, np.zeros(3),
                                                   self.plant.world_frame(), self.F)
        return np.vstack([J[3:], J[:3]])

    def corners_C(self, q) -> np.ndarray:
        X_CT = X_WC.inverse() @ self.X_WF(q) @ X_FT
        return P_T @ X_CT.rotation().matrix().T + X_CT.translation()


def xy(p_C) -> np.ndarray:
    return (p_C[:, :2] / p_C[:, 2:]).reshape(-1)


@pytest.fixture(scope="module")
def arm():
    return Arm()


def random_q(rng) -> np.ndarray:
    return Q_GOAL + rng.uniform(-0.15, 0.15, 6)


def central_difference(arm, q, qdot, h=1e-6) -> np.ndarray:
    return (xy(arm.corners_C(q + h * qdot)) - xy(arm.corners_C(q - h * qdot))) / (2 * h)


@pytest.mark.parametrize("seed", range(5))
def test_image_velocity_matches_finite_differences(arm, seed):
    """s' = -L Ad(X_CF) J_F q' (Chaumette & Hutchinson 2007, eye-to-hand) equals the finite difference."""
    rng = np.random.default_rng(seed)
    q, qdot = random_q(rng), rng.normal(size=6)
    p_C = arm.corners_C(q)
    assert np.all(p_C[:, 2] > 0.2)
    L = point_interaction_matrix(xy(p_C).reshape(-1, 2), p_C[:, 2])
    predicted = feature_jacobian(L, arm.X_WF(q), X_WC, arm.J_F(q)) @ qdot
    fd = central_difference(arm, q, qdot)
    assert np.linalg.norm(predicted - fd) <= 1e-6 * np.linalg.norm(fd)


@pytest.mark.parametrize("seed", range(5))
def test_the_transformed_command_moves_the_image_as_the_law_predicts(arm, seed):
    """A camera twist v_c (relative to the tag) sent through flange_twist and the arm's
    Jacobian moves the image by L v_c: the law's own model, eye-in-hand or eye-to-hand."""
    rng = np.random.default_rng(100 + seed)
    q, v_c = random_q(rng), rng.normal(size=6) * [0.1, 0.1, 0.1, 0.3, 0.3, 0.3]
    p_C = arm.corners_C(q)
    L = point_interaction_matrix(xy(p_C).reshape(-1, 2), p_C[:, 2])
    V_F = flange_twist(arm.X_WF(q), X_WC, v_c)
    qdot = np.linalg.solve(arm.J_F(q), V_F)
    fd = central_difference(arm, q, qdot)
    assert np.linalg.norm(L @ v_c - fd) <= 1e-6 * np.linalg.norm(fd)
    # the eye-in-hand sign (the tag moved with +v_c) predicts the opposite motion
    qdot_wrong = np.linalg.solve(arm.J_F(q), -V_F)
    assert np.linalg.norm(L @ v_c - central_difference(arm, q, qdot_wrong)) > np.linalg.norm(fd)


def test_the_command_reduces_the_error(arm):
    """The IBVS command through the transform, applied for 20 ms, shrinks the image error
    by about lambda dt; the eye-in-hand sign would grow it."""
    rng = np.random.default_rng(7)
    s_star = xy(arm.corners_C(Q_GOAL))
    lam, dt = 1.0, 0.02
    for _ in range(5):
        q = Q_GOAL + rng.uniform(-0.02, 0.02, 6)
        p_C = arm.corners_C(q)
        e = xy(p_C) - s_star
        L = point_interaction_matrix(xy(p_C).reshape(-1, 2), p_C[:, 2])
        v_c = -lam * np.linalg.pinv(L) @ e
        V_F = flange_twist(arm.X_WF(q), X_WC, v_c)
        q_next = q + dt * np.linalg.solve(arm.J_F(q), V_F)
        e_next = xy(arm.corners_C(q_next)) - s_star
        assert np.linalg.norm(e_next) < (1 - 0.5 * lam * dt) * np.linalg.norm(e)
        q_wrong = q - dt * np.linalg.solve(arm.J_F(q), V_F)
        assert np.linalg.norm(xy(arm.corners_C(q_wrong)) - s_star) > np.linalg.norm(e)


def test_zero_error_gives_zero_command(arm):
    q = Q_GOAL
    p_C = arm.corners_C(q)
    L = point_interaction_matrix(xy(p_C).reshape(-1, 2), p_C[:, 2])
    v_c = -np.linalg.pinv(L) @ (xy(p_C) - xy(p_C))
    assert np.array_equal(flange_twist(arm.X_WF(q), X_WC, v_c), np.zeros(6))


def test_matrix_and_inverse(arm):
    """twist_matrix is flange_twist's matrix; camera_twist inverts it."""
    rng = np.random.default_rng(3)
    q, v_c = random_q(rng), rng.normal(size=6)
    X_WF = arm.X_WF(q)
    M = twist_matrix(X_WF, X_WC)
    assert np.allclose(M @ v_c, flange_twist(X_WF, X_WC, v_c), atol=1e-14)
    assert np.allclose(camera_twist(X_WF, X_WC, M @ v_c), v_c, atol=1e-12)
