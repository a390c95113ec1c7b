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
from drake_vs.app.errors import ScenarioError
from drake_vs.app.scenario import load_scenario
from drake_vs.core import se3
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


def _use_line(text: str) -> str:
    """The KEY=VALUE of hand_eye.yaml's "# use: drake-vs run SCENARIO --set '...'" line."""
    line = next(x for x in text.splitlines() if x.startswith("# use: drake-vs run SCENARIO --set '"))
    assert line.endswith("'")
    return line[len("# use: drake-vs run SCENARIO --set '"):-1]


@pytest.mark.parametrize("setup, path", [("eye_in_hand", "eye_in_hand_ibvs.yaml"),
                                         ("eye_to_hand", "eye_to_hand_wrong_extrinsics.yaml")])
def test_written_yaml_is_the_scenario_estimate(tmp_path, setup, path):
    """hand_eye.yaml layered onto a scenario that has an error model (both refused together)
    makes the law use exactly the estimate: through its --set line and as the file's mapping."""
    from pydrake.math import RigidTransform, RollPitchYaw
    X = RigidTransform(RollPitchYaw(0.3, -0.2, 2.0), [0.0123, -0.0456, 0.0789])
    if setup == "eye_to_hand":
        X = builders.eye_to_hand_camera_pose(load_scenario(scenario_path(path))) @ RigidTransform(
            RollPitchYaw(0.01, 0.02, -0.01), [0.004, 0.0, -0.003])
    error = ("platform.hand_eye_error={theta_u_deg: [0, 3, 0]}" if setup == "eye_in_hand" else None)
    text = calibrate_hand_eye.scenario_yaml(X, setup, "# header\n")
    (tmp_path / "hand_eye.yaml").write_text(text)
    tree = yaml.safe_load((tmp_path / "hand_eye.yaml").read_text())
    key, value = calibrate_hand_eye.scenario_value(X, setup)
    node = tree
    for part in key.split("."):
        node = node[part]
    from_file = f"{key}={_flow(node)}"
    base = [error] if error else []
    for sets in (base + [_use_line(text)], base + [from_file]):
        sc = load_scenario(scenario_path(path), sets)
        used = (builders.hand_eye_estimate(sc) if setup == "eye_in_hand"
                else builders.eye_to_hand_camera_pose(sc, estimate=True))
        rot, tr = _error(used, X)
        assert rot < 1e-6 and tr < 1e-6
        if setup == "eye_to_hand":        # the true camera and the tag mount are kept
            assert builders.eye_to_hand_camera_pose(sc).IsNearlyEqualTo(
                builders.eye_to_hand_camera_pose(load_scenario(scenario_path(path))), 1e-12)
    # the estimate alone, without the zero error, is refused next to the scenario's error model
    only = f"{key}.{next(iter(value))}={_flow(next(iter(value.values())))}"
    with pytest.raises(ScenarioError, match="not both"):
        load_scenario(scenario_path(path), base + [only])


def _calibrate_and_check(path, out, *, key, X_true):
    """Calibrate, check the per-method errors and hand_eye.yaml; return the file's --set line."""
    code = calibrate_hand_eye.command(_args(path, str(out)))
    assert code == 0
    assert sorted(os.listdir(out)) == sorted([".drake-vs-results", "hand_eye.json", "poses.csv", "hand_eye.yaml"])
    report = json.loads((out / "hand_eye.json").read_text())
    assert report["poses_used"] == 12 and report["rotation_spread"]["axis_spread_deg"] > 45
    for m in STRICT:                   # rendered PnP poses: every classic method close to the truth
        assert report["methods"][m]["rotation_error_deg"] < 0.5, (m, report["methods"][m])
        assert report["methods"][m]["translation_error_mm"] < 2.0, (m, report["methods"][m])
    text = (out / "hand_eye.yaml").read_text()
    tree = yaml.safe_load(text)
    value = tree["platform"]
    for part in key.split(".")[1:]:
        value = value[part]
    assert sorted(value) == ["theta_u_deg", "translation"]
    rot, tr = _error(builders.make_pose(Pose(value["translation"], value["theta_u_deg"])), X_true)
    chosen = report["methods"][report["chosen"]]
    assert rot == pytest.approx(chosen["rotation_error_deg"], abs=1e-4)
    assert tr == pytest.approx(chosen["translation_error_mm"], abs=1e-3)
    assert rot < 0.5 and tr < 2.0
    return _use_line(text), report


def _final_camera_error(log, X_WC_goal):
    """(mm, deg) of the last logged true camera pose X_WC against X_WC_goal."""
    X = se3.pose([log[f"X_WC_{c}"][-1] for c in "xyz"], [log[f"X_WC_r{c}"][-1] for c in "xyz"])
    dp, dr = se3.pose_error(X, X_WC_goal)
    return 1e3 * dp, float(np.degrees(dr))


def _servo_to_the_goal_through(path, sets, X_FC_belief):
    """The goal is the flange pose at goal.q (a robot-frame goal); the desired image is where
    the law, believing the mount X_FC_belief, expects the tag from there.  Returns the summary
    and the final true camera pose error (mm, deg) against the true goal X_WF(goal.q) X_FC."""
    sc = load_scenario(path, sets)
    X_FC = builders.robot_config(sc).camera_mount.transform()
    X_WC_goal = builders.camera_pose_at(sc, sc.goal.q)
    X_WF_goal = X_WC_goal @ X_FC.inverse()
    uv = builders.project_from(sc, X_WF_goal @ X_FC_belief).uv
    goal = "goal=!Pixels " + _flow(dict(pixels=[[round(float(a), 4) for a in p] for p in uv]))
    run = runner.run(scenario=load_scenario(path, sets + [goal]), out_dir=None, make_plots=False)
    return run.summary, _final_camera_error(run.log, X_WC_goal)


@pytest.mark.slow
def test_eye_in_hand_calibration_and_servo(tmp_path):
    """The servo with the calibrated X_FC reaches the robot-frame goal within 2 mm / 0.5 deg;
    the same run with a 5 deg / 1 cm hand-eye error ends off it (so the check can fail).
    (With the shipped taught-image goal the final pose does not depend on X_FC at all: the
    goal image is rendered by the true camera.)"""
    path = scenario_path("eye_in_hand_ibvs.yaml")
    sc = load_scenario(path)
    X_FC = builders.robot_config(sc).camera_mount.transform()
    use, report = _calibrate_and_check(path, tmp_path / "cal", key="platform.hand_eye_estimate", X_true=X_FC)
    sets = ["platform.meshcat=false", use]
    X_cal = builders.hand_eye_estimate(load_scenario(path, sets))
    s, (dp, dr) = _servo_to_the_goal_through(path, sets, X_cal)
    assert s["status"] == "converged", s["message"]
    assert s["final_true_pixel_error_rms"] < 1.0
    assert dp < 2.0 and dr < 0.5, (dp, dr)
    assert s["law_model"]["hand_eye_rotation_error_deg"] < 0.5          # the run used the estimate
    X_wrong = X_FC @ builders.make_pose(Pose([0.0, 0.006, 0.008], [3.0, 4.0, 0.0]))
    wrong = ["platform.meshcat=false", "platform.hand_eye_estimate=" + _flow(dict(
        translation=Pose.from_transform(X_wrong).translation, theta_u_deg=Pose.from_transform(X_wrong).theta_u_deg))]
    s, (dp, dr) = _servo_to_the_goal_through(path, wrong, X_wrong)
    assert s["status"] == "converged", s["message"]
    assert dp > 8.0 and dr > 4.5, (dp, dr)


@pytest.mark.slow
def test_eye_to_hand_calibration_removes_the_pose_offset(tmp_path):
    """eye_to_hand_wrong_extrinsics.yaml ends about 41 mm / 5 deg off its joint goal with its
    camera_pose_error; with hand_eye.yaml's estimate (its --set line, which also zeroes the
    error) it ends on the goal."""
    path = scenario_path("eye_to_hand_wrong_extrinsics.yaml")
    sc = load_scenario(path)
    assert sc.platform.eye_to_hand.camera_pose_error != Pose()       # the scenario's wrong belief
    X_WC = builders.eye_to_hand_camera_pose(sc)
    use, report = _calibrate_and_check(path, tmp_path / "cal", key="platform.eye_to_hand.camera_pose_estimate",
                                       X_true=X_WC)
    assert report["setup"] == "eye_to_hand"
    run = runner.run(scenario=load_scenario(path, [use, "platform.meshcat=false"]), out_dir=None, make_plots=False)
    s = run.summary
    assert s["status"] == "converged", s["message"]
    assert s["final_true_pixel_error_rms"] < 1.0
    assert s["final_position_error"] < 0.002 and s["final_rotation_error_deg"] < 0.5
    assert s["law_model"]["camera_pose_rotation_error_deg"] < 0.5
    assert s["law_model"]["predicted_goal_offset_mm"] < 2.0
