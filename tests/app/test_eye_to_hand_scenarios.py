"""Eye-to-hand scenarios: the load-time checks of platform.eye_to_hand (key paths named), and
the two shipped runs (slow): diagrams/eye_to_hand_ibvs.yaml converges onto the goal pose;
diagrams/eye_to_hand_wrong_extrinsics.yaml converges in the image and ends off the goal pose
by the camera-to-base error carried through (closed form below)."""
import numpy as np
import pytest
from pydrake.math import RigidTransform

from drake_vs.app import builders
from drake_vs.diagrams import eye_to_hand
from drake_vs.app.output import results
from drake_vs.app.errors import ScenarioError
from drake_vs.app.runner import run
from drake_vs.app.scenario import load_scenario
from drake_vs.core import se3

from support import scenario_path

IBVS = scenario_path("eye_to_hand_ibvs.yaml")
WRONG = scenario_path("eye_to_hand_wrong_extrinsics.yaml")


def test_shipped_files_load_as_eye_to_hand():
    for path in (IBVS, WRONG):
        sc = load_scenario(path)
        assert builders.is_eye_to_hand(sc)
    sc = load_scenario(WRONG)
    E = builders.eye_to_hand_camera_pose(sc).inverse() @ builders.eye_to_hand_camera_pose(sc, estimate=True)
    assert abs(np.degrees(E.rotation().ToAngleAxis().angle()) - 5.0) < 1e-9
    assert abs(np.linalg.norm(E.translation()) - 0.01) < 1e-12
    # with no error the joint goal is the goal pose of eye_to_hand_ibvs.yaml (0.50 m head-on)
    X_CdT = builders.eye_to_hand_true_goal(sc)
    assert X_CdT.IsNearlyEqualTo(builders.make_pose(load_scenario(IBVS).goal), 1e-5)


@pytest.mark.parametrize("override, message", [
    ("target.X_WO={translation: [0.5, 0, 0.2]}", "target.X_WO: with platform.eye_to_hand"),
    ("platform.camera_mount={translation: [0, 0, 0.05]}", "platform.camera_mount"),
    ("platform.hand_eye_error={theta_u_deg: [0, 0, 5]}", "platform.hand_eye_error"),
    ("platform.eye_to_hand.camera_pose_error={translation: [2, 0, 0]}",
     r"platform.eye_to_hand.camera_pose_error.translation\[0\]: must be in"),
    ("platform.eye_to_hand.tag_mount={translation: [0, 0, 5]}",
     r"platform.eye_to_hand.tag_mount.translation\[2\]: must be in"),
    ("platform.eye_to_hand.camera_pose={translation: [1.15, 0, 0.55], theta_u_deg: [0, 0, 0]}",
     "initial.q: the tag on the flange is (behind|outside)"),
    ("platform.eye_to_hand.tag_mount={translation: [0, 0, 0.06], theta_u_deg: [180, 0, 0]}",
     "initial.q: the tag on the flange shows its back"),
    ("goal={translation: [0.3, 0, 0.5]}", "goal: .*outside the (fixed camera.s )?image"),
    ("target.motion={velocity: [0.01, 0, 0]}", "target.motion: not supported with platform.eye_to_hand"),
])
def test_bad_keys_are_refused_with_their_path(override, message):
    with pytest.raises(ScenarioError, match=message):
        load_scenario(IBVS, [override])


def test_estimate_and_error_together_are_refused():
    with pytest.raises(ScenarioError, match="camera_pose_estimate: give the law's X_WC or an error"):
        load_scenario(WRONG, ["platform.eye_to_hand.camera_pose_estimate={translation: [1.15, 0, 0.55]}"])


def _offset_prediction(sc) -> RigidTransform:
    """Where the image goal puts the tag: the law's goal X_WC_est^-1 X_WT(q_goal), now read in
    the true camera (the image converges onto it)."""
    return eye_to_hand.tag_in_camera(builders.robot_config(sc), builders.eye_to_hand_camera_pose(sc, estimate=True),
                                     sc.goal.q)


def _final_tag_pose(log) -> RigidTransform:
    """X_CT at the last row: the inverse of the logged camera-in-tag pose (X_WC_* columns)."""
    p = [log[f"X_WC_{c}"][-1] for c in "xyz"]
    r = [log[f"X_WC_r{c}"][-1] for c in "xyz"]
    return se3.pose(p, r).inverse()


@pytest.mark.slow
def test_eye_to_hand_ibvs_converges_onto_the_goal_pose(tmp_path):
    result = run(scenario=IBVS, out_dir=str(tmp_path / "out"), make_plots=False)
    s = result.summary
    assert s["status"] == "converged" and not s["limits_exceeded"]
    assert s["final_true_pixel_error_rms"] < 1.0
    assert s["final_position_error"] < 2e-3 and s["final_rotation_error_deg"] < 0.5
    # the same figures from the ground truth in log.csv, against cdMo
    log = results.read_log_csv(str(tmp_path / "out" / "log.csv"))
    dp, dr = se3.pose_error(_final_tag_pose(log), builders.make_pose(load_scenario(IBVS).goal))
    assert dp < 2e-3 and np.degrees(dr) < 0.5
    assert abs(dp - s["final_position_error"]) < 1e-6
    assert "law_model" not in s                  # the law knows the true camera pose here


@pytest.mark.slow
def test_wrong_extrinsics_converge_in_the_image_but_off_the_goal_pose(tmp_path):
    sc = load_scenario(WRONG)
    result = run(scenario=sc, out_dir=str(tmp_path / "out"), make_plots=False)
    s = result.summary
    assert s["status"] == "converged"
    assert s["final_true_pixel_error_rms"] < 1.0
    # off the true goal by the calibration error carried through: 5 deg, ~41 mm here
    predicted = _offset_prediction(sc)
    dp_pred, dr_pred = se3.pose_error(predicted, builders.eye_to_hand_true_goal(sc))
    assert 0.03 < dp_pred < 0.05 and abs(np.degrees(dr_pred) - 5.0) < 1e-6
    assert abs(s["final_position_error"] - dp_pred) < 2e-3
    assert abs(s["final_rotation_error_deg"] - np.degrees(dr_pred)) < 0.5
    # the summary reports the law's camera-to-base error and the offset it predicts
    m = s["law_model"]
    assert abs(m["camera_pose_rotation_error_deg"] - 5.0) < 1e-9
    assert abs(m["camera_pose_translation_error_mm"] - 10.0) < 1e-9
    assert abs(m["predicted_goal_offset_mm"] - 1e3 * dp_pred) < 1e-6
    assert abs(m["predicted_goal_offset_deg"] - np.degrees(dr_pred)) < 1e-6
    log = results.read_log_csv(str(tmp_path / "out" / "log.csv"))
    dp, dr = se3.pose_error(_final_tag_pose(log), predicted)
    assert dp < 2e-3 and np.degrees(dr) < 0.5


@pytest.mark.slow
def test_wrong_extrinsics_with_an_image_goal_leave_no_offset():
    """eye_to_hand_ibvs.yaml (goal: the tag pose in the camera, i.e. an image goal) with the
    same 5 deg / 1 cm camera_pose_error: the error bends the path only, the tag ends on the
    goal (the offset of eye_to_hand_wrong_extrinsics.yaml comes from its robot-frame goal)."""
    error = "platform.eye_to_hand.camera_pose_error={translation: [0.0, 0.006, 0.008], theta_u_deg: [3.0, 4.0, 0.0]}"
    s = run(scenario=load_scenario(IBVS, [error]), out_dir=None, make_plots=False).summary
    assert s["status"] == "converged"
    assert s["final_true_pixel_error_rms"] < 1.0
    assert s["final_position_error"] < 2e-3 and s["final_rotation_error_deg"] < 0.5
    assert abs(s["law_model"]["camera_pose_rotation_error_deg"] - 5.0) < 1e-9
    assert "predicted_goal_offset_mm" not in s["law_model"]
