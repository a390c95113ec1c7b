"""The eye-to-hand station and diagram (drake_vs.diagrams.eye_to_hand): the fixed camera renders
the tag on the flange where the forward kinematics puts it, the true camera pose is constant,
the true tag pose follows the arm; a short servo run shrinks the true image error."""
import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource

from drake_vs.core.camera import CameraIntrinsics, project_points
from drake_vs.core.se3 import Pose
from drake_vs.diagrams import station as st
from drake_vs.perception.tag import tag_corners_O
from drake_vs.systems.tag_detector import TagDetector

CAMERA = CameraIntrinsics(640, 480, 600.0, 600.0, 319.5, 239.5)
CAMERA_POSE = Pose(translation=[1.15, 0.0, 0.55], theta_u_deg=[-69.282032, -69.282032, 69.282032])
ROBOT = st.RobotConfig(eye_to_hand=st.EyeToHandConfig(camera_pose=CAMERA_POSE))
Q0 = np.array([3.064371, -1.086885, 0.82939, 0.452791, 1.683406, 0.214225])
Q_GOAL = np.array([2.866311, -1.366503, 1.184374, 0.182123, 1.295517, 0.0])


def test_fixed_camera_renders_the_flange_tag_where_the_kinematics_put_it():
    builder = DiagramBuilder()
    station = st.MakeStation(builder, ROBOT, Q0, CAMERA, st.SensorConfig(roi_margin=None),
                             tag=st.TagConfig(0, 0.1))
    hold = builder.AddSystem(ConstantVectorSource(np.concatenate([Q0, np.zeros(6)])))
    builder.Connect(hold.get_output_port(), station.GetInputPort("desired_state"))
    detector = builder.AddSystem(TagDetector(0, CAMERA.width, CAMERA.height))
    for name in ("color_image", "depth_image", "image_time"):
        builder.Connect(station.GetOutputPort(name), detector.GetInputPort(name))
    diagram = builder.Build()
    sim = Simulator(diagram)
    sim.AdvanceTo(0.02)
    root = sim.get_context()
    ctx = detector.GetMyContextFromRoot(root)
    corners = detector.GetOutputPort("corners").Eval(ctx).reshape(4, 2)
    assert np.all(detector.GetOutputPort("corner_valid").Eval(ctx) > 0.5)
    # the truth: the station's camera pose (constant) and tag pose (from the arm state)
    X_WC = station.GetOutputPort("X_WC").Eval(station.camera_pose.GetMyContextFromRoot(root))
    assert X_WC.IsNearlyEqualTo(CAMERA_POSE.transform(), 1e-12)
    tag_pose = diagram.GetSubsystemByName("tag_pose")
    X_WT = station.GetOutputPort("X_WT").Eval(tag_pose.GetMyContextFromRoot(root))
    assert X_WT.IsNearlyEqualTo(st.tag_pose_at(ROBOT, Q0), 1e-4)     # the arm holds q0 (ID control)
    X_CT = X_WC.inverse() @ X_WT
    uv = project_points(CAMERA, tag_corners_O(0.1) @ X_CT.rotation().matrix().T + X_CT.translation()).uv
    assert np.max(np.linalg.norm(corners - uv, axis=1)) < 1.0
    # the tag moved with the arm: at another q it is elsewhere in the fixed camera
    assert not st.tag_pose_at(ROBOT, Q_GOAL).IsNearlyEqualTo(X_WT, 1e-2)


def test_eye_to_hand_config_needs_the_tag_frame():
    with pytest.raises(ValueError, match="no eye_to_hand"):
        st.tag_pose_at(st.RobotConfig(), Q0)


@pytest.mark.slow
def test_short_run_shrinks_the_true_image_error():
    """20 servo steps of diagrams/eye_to_hand_ibvs.yaml: the true pixel error (analytic
    projection from the arm's state) falls; the logged pose is the camera seen from the tag."""
    from drake_vs.app import builders
    from drake_vs.app.scenario import load_scenario
    from drake_vs.diagrams.simulation import simulate
    from support import scenario_path
    sc = load_scenario(scenario_path("eye_to_hand_ibvs.yaml"), ["stop.max_steps=20"])
    system = builders.make_diagram(sc)
    sim = simulate(system, builders.make_stop_rule(sc))
    r = sim.records
    uv_true = CAMERA.unnormalize(r["true_features"].reshape(-1, 4, 2))
    uv_star = CAMERA.unnormalize(system.desired_xy)
    err = np.linalg.norm(uv_true - uv_star, axis=2).mean(axis=1)
    assert err[-1] < 0.6 * err[0]
    X_TC0 = builders.eye_to_hand_camera_in_tag(sc, sc.initial.q)
    from drake_vs.core.se3 import pose_from_vector
    assert pose_from_vector(r["pose"][0]).IsNearlyEqualTo(X_TC0, 1e-3)
