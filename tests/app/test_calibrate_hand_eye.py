"""``drake-vs calibrate hand-eye``: rendered tag views, PnP and OpenCV's hand-eye methods,
checked against the scenario's true mount / fixed camera, and the servo run with the
calibrated estimate checked against the true goal pose."""
import json
import os
import types

import numpy as np
import pytest
import yaml

from drake_vs.app import builders, calibrate_hand_eye, runner
from drake_vs.app.scenario import load_scenario
from drake_vs.core.se3 import Pose

from support import scenario_path

STRICT = ("tsai", "park", "horaud", "daniilidis")


def _args(scenario, out, **kw):
    d = dict(scenario=scenario, out=out, poses=12, seed=0, method="auto", set=[], quiet=True)
    d.update(kw)
    return types.SimpleNamespace(**d)


def _flow(value) -> str:
    """A YAML mapping as one-line flow text for --set."""
    return yaml.safe_dump(value, default_flow_style=True, width=10_000).strip()


def _error(X_est, X_true):
    dX = X_true.inverse() @ X_est
    return float(np.degrees(dX.rotation().ToAngleAxis().angle())), float(1e3 * np.linalg.norm(
        X_est.translation() - X_true.translation()))


def test_free_flying_scenario_refused(tmp_path, capsys):
    code = calibrate_hand_eye.command(_args(scenario_path("ibvs_four_points.yaml"), str(tmp_path / "o")))
    assert code == 2
    assert "needs a robot scenario" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("flag, value, words", [("poses", 2, "--poses"), ("poses", 1000, "--poses"),
                                                ("seed", -1, "--seed"), ("method", "magic", "--method")])
def test_bad_options_refused(tmp_path, capsys, flag, value, words):
    code = calibrate_hand_eye.command(_args(scenario_path("eye_in_hand_ibvs.yaml"), str(tmp_path / "o"),
                                            **{flag: value}))
    assert code == 2 and words in capsys.readouterr().err


def test_pose_plan_does_not_use_the_true_mount():
    """The plan uses the law's belief: changing the true mount but not the estimate leaves
    the joint positions alone."""
    path = scenario_path("eye_in_hand_ibvs.yaml")
    sc = load_scenario(path)
    X_FC = builders.robot_config(sc).camera_mount.transform()
    est = Pose.from_transform(X_FC)
    set_est = f"platform.hand_eye_estimate={_flow(dict(translation=est.translation, theta_u_deg=est.theta_u_deg))}"
    moved = Pose.from_transform(X_FC @ builders.make_pose(Pose([0.004, 0.0, 0.0], [0.0, 2.0, 0.0])))
    set_mount = f"platform.camera_mount={_flow(dict(translation=moved.translation, theta_u_deg=moved.theta_u_deg))}"
    a, _ = calibrate_hand_eye.plan_poses(load_scenario(path, [set_est]), 4, 0)
    b, _ = calibrate_hand_eye.plan_poses(load_scenario(path, [set_est, set_mount]), 4, 0)
    assert len(a) >= 4 and len(a) == len(b)
    assert np.allclose(np.array(a), np.array(b), atol=1e-9)


def _calibrate_and_check(path, out, *, key, X_true, extra_sets=()):
    code = calibrate_hand_eye.command(_args(path, str(out)))
    assert code == 0
    assert sorted(os.listdir(out)) == sorted([".drake-vs-results", "hand_eye.json", "poses.csv", "hand_eye.yaml"])
    report = json.loads((out / "hand_eye.json").read_text())
    assert report["poses_used"] == 12 and report["rotation_spread"]["axis_spread_deg"] > 45
    for m in STRICT:                   # rendered PnP poses: every classic method close to the truth
        assert report["methods"][m]["rotation_error_deg"] < 0.5, (m, report["methods"][m])
        assert report["methods"][m]["translation_error_mm"] < 2.0, (m, report["methods"][m])
    tree = yaml.safe_load((out / "hand_eye.yaml").read_text())
    value = tree["platform"]
    for part in key.split(".")[1:]:
        value = value[part]
    assert sorted(value) == ["theta_u_deg", "translation"]
    rot, tr = _error(builders.make_pose(Pose(value["translation"], value["theta_u_deg"])), X_true)
    chosen = report["methods"][report["chosen"]]
    assert rot == pytest.approx(chosen["rotation_error_deg"], abs=1e-4)
    assert tr == pytest.approx(chosen["translation_error_mm"], abs=1e-3)
    assert rot < 0.5 and tr < 2.0
    return list(extra_sets) + [f"{key}={_flow(value)}", "platform.meshcat=false"], report


@pytest.mark.slow
def test_eye_in_hand_calibration_and_servo(tmp_path):
    path = scenario_path("eye_in_hand_ibvs.yaml")
    sc = load_scenario(path)
    X_FC = builders.robot_config(sc).camera_mount.transform()
    sets, report = _calibrate_and_check(path, tmp_path / "cal", key="platform.hand_eye_estimate", X_true=X_FC)
    run = runner.run(scenario=load_scenario(path, sets), out_dir=None, make_plots=False)
    s = run.summary
    assert s["status"] == "converged", s["message"]
    assert s["final_position_error"] < 0.002 and s["final_rotation_error_deg"] < 0.5
    assert s["law_model"]["hand_eye_rotation_error_deg"] < 0.5          # the run used the estimate


@pytest.mark.slow
def test_eye_to_hand_calibration_removes_the_pose_offset(tmp_path):
    """eye_to_hand_wrong_extrinsics.yaml ends about 41 mm / 5 deg off its joint goal with its
    camera_pose_error; with the calibrated camera_pose_estimate it ends on the goal."""
    path = scenario_path("eye_to_hand_wrong_extrinsics.yaml")
    sc = load_scenario(path)
    assert sc.platform.eye_to_hand.camera_pose_error != Pose()       # the scenario's wrong belief
    X_WC = builders.eye_to_hand_camera_pose(sc)
    zero = "platform.eye_to_hand.camera_pose_error={translation: [0, 0, 0], theta_u_deg: [0, 0, 0]}"
    sets, report = _calibrate_and_check(path, tmp_path / "cal", key="platform.eye_to_hand.camera_pose_estimate",
                                        X_true=X_WC, extra_sets=[zero])
    assert report["setup"] == "eye_to_hand"
    run = runner.run(scenario=load_scenario(path, sets), out_dir=None, make_plots=False)
    s = run.summary
    assert s["status"] == "converged", s["message"]
    assert s["final_position_error"] < 0.002 and s["final_rotation_error_deg"] < 0.5
