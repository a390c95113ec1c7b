"""EyeToHandTransform and RelativePose on an eye-to-hand station's control plant: the system's
flange twist moves the tag so that the image moves as the law's L v_c predicts (central finite
differences of the projection through the station's own frames), zero in gives zero out."""
import numpy as np
import pytest
from pydrake.multibody.tree import JacobianWrtVariable

from drake_vs.core import se3
from drake_vs.core.features.point import point_interaction_matrix
from drake_vs.core.se3 import Pose
from drake_vs.diagrams import station
from drake_vs.perception.tag import tag_corners_O
from drake_vs.systems.eye_to_hand_transform import EyeToHandTransform
from drake_vs.systems.relative_pose import RelativePose

CAMERA = Pose(translation=[1.15, 0.0, 0.55], theta_u_deg=[-69.282032, -69.282032, 69.282032])
MOUNT = Pose(translation=[0.0, 0.01, 0.06], theta_u_deg=[0.0, 0.0, 30.0])
ROBOT = station.RobotConfig(eye_to_hand=station.EyeToHandConfig(camera_pose=CAMERA, tag_mount=MOUNT))
Q = np.array([2.866311, -1.366503, 1.184374, 0.182123, 1.295517, 0.0])


@pytest.fixture(scope="module")
def plant():
    return station.make_control_plant(ROBOT)


def corners_xy(q) -> np.ndarray:
    """The tag corners' normalised image coordinates at q (station FK, independent of the systems)."""
    X_CT = station.camera_pose_at(ROBOT, q).inverse() @ station.tag_pose_at(ROBOT, q)
    p = tag_corners_O(0.1) @ X_CT.rotation().matrix().T + X_CT.translation()
    return p[:, :2] / p[:, 2:], p[:, 2]


def flange_output(system, q, v_c) -> np.ndarray:
    ctx = system.CreateDefaultContext()
    system.GetInputPort("camera_twist").FixValue(ctx, v_c)
    system.GetInputPort("state").FixValue(ctx, np.concatenate([q, np.zeros(6)]))
    return system.GetOutputPort("flange_twist").Eval(ctx)


def test_camera_is_fixed_and_tag_follows_the_flange(plant):
    X_WC = CAMERA.transform()
    for q in (Q, Q + 0.1):
        assert station.camera_pose_at(ROBOT, q).IsNearlyEqualTo(X_WC, 1e-12)
        ctx = plant.CreateDefaultContext()
        plant.SetPositions(ctx, q)
        X_WF = plant.GetFrameByName("flange").CalcPoseInWorld(ctx)
        assert station.tag_pose_at(ROBOT, q).IsNearlyEqualTo(X_WF @ MOUNT.transform(), 1e-12)


def test_relative_pose_is_the_camera_seen_from_the_tag(plant):
    rp = RelativePose(plant, station.TAG_FRAME, station.CAMERA_FRAME)
    ctx = rp.CreateDefaultContext()
    q = Q + 0.05
    rp.GetInputPort("state").FixValue(ctx, np.concatenate([q, np.zeros(6)]))
    X_TC = station.tag_pose_at(ROBOT, q).inverse() @ CAMERA.transform()
    assert rp.GetOutputPort("X_AB").Eval(ctx).IsNearlyEqualTo(X_TC, 1e-12)
    assert np.allclose(rp.GetOutputPort("pose").Eval(ctx), se3.pose_to_vector(X_TC), atol=1e-12)


@pytest.mark.parametrize("seed", range(3))
def test_system_command_moves_the_image_by_L_v(plant, seed):
    rng = np.random.default_rng(seed)
    system = EyeToHandTransform(plant, "flange", CAMERA.transform())
    q = Q + rng.uniform(-0.1, 0.1, 6)
    v_c = rng.normal(size=6) * [0.1, 0.1, 0.1, 0.3, 0.3, 0.3]
    V_F = flange_output(system, q, v_c)
    ctx = plant.CreateDefaultContext()
    plant.SetPositions(ctx, q)
    F = plant.GetFrameByName("flange")
    J = plant.CalcJacobianSpatialVelocity(ctx, JacobianWrtVariable.kV, F, np.zeros(3), plant.world_frame(), F)
    qdot = np.linalg.solve(np.vstack([J[3:], J[:3]]), V_F)
    h = 1e-6
    fd = ((corners_xy(q + h * qdot)[0] - corners_xy(q - h * qdot)[0]) / (2 * h)).reshape(-1)
    xy, Z = corners_xy(q)
    predicted = point_interaction_matrix(xy, Z) @ v_c
    assert np.linalg.norm(predicted - fd) <= 1e-6 * np.linalg.norm(fd)


def test_zero_twist_gives_zero_flange_twist(plant):
    system = EyeToHandTransform(plant, "flange", CAMERA.transform())
    assert np.array_equal(flange_output(system, Q, np.zeros(6)), np.zeros(6))
