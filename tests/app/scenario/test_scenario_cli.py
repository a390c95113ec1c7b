"""Scenario loading, bad input, and ``drake-vs run`` end to end."""
import json
import os
import subprocess
import sys

import numpy as np
import pytest

from drake_vs.app import cli, runner
from drake_vs.app.output.results import read_log_csv
from drake_vs.app.scenario import ConstantGain, ObjectInCamera, ScenarioError, parse_scenario

from support import scenario_path

GOOD = open(scenario_path("ibvs_four_points.yaml"), encoding="utf-8").read()


def _bad(text, *expected):
    with pytest.raises(ScenarioError) as info:
        parse_scenario(text)
    for word in expected:
        assert word in str(info.value), str(info.value)
    return str(info.value)


def test_good_scenario_loads():
    sc = parse_scenario(GOOD)
    assert sc.platform.period == 0.04 and len(sc.target.points) == 4
    assert isinstance(sc.initial, ObjectInCamera) and sc.initial.theta_u_deg == [10.0, -10.0, 50.0]
    assert isinstance(sc.servo.gain, ConstantGain) and sc.servo.gain.value == 0.5


def test_set_one_element_of_a_list():
    sc = parse_scenario(GOOD, overrides=["initial.theta_u_deg[2]=170", "target.points[1]=[0.2, -0.1, 0.0]"])
    assert sc.initial.theta_u_deg == [10.0, -10.0, 170.0]
    assert sc.target.points[1] == [0.2, -0.1, 0.0] and sc.target.points[0] == [-0.1, -0.1, 0.0]
    with pytest.raises(ScenarioError, match=r"'initial.theta_u_deg' is a list of 3; element 3"):
        parse_scenario(GOOD, overrides=["initial.theta_u_deg[3]=1"])
    with pytest.raises(ScenarioError, match=r"'goal.theta_u_deg' is not a list in the file"):
        parse_scenario(GOOD, overrides=["goal.theta_u_deg[0]=1"])


def test_typo_in_key_is_named():
    _bad(GOOD.replace("max_steps:", "max_step:"), "stop.max_step", "unknown key", "max_steps")
    _bad(GOOD.replace("interaction: current", "interation: current"), "servo.interation")
    _bad(GOOD.replace("period: 0.04", "perod: 0.04"), "platform.perod", "FreeFlying")
    _bad(GOOD.replace("!ConstantGain {value: 0.5}", "!ConstantGian {value: 0.5}"), "servo.gain",
         "unknown kind !ConstantGian", "!AdaptiveGain")
    _bad(GOOD.replace("!ConstantGain {value: 0.5}", "!AdaptiveGain {value: 0.5}"), "servo.gain.value",
         "unknown key", "gain_at_zero")


def test_bad_values_are_named():
    _bad(GOOD.replace("period: 0.04", "period: -0.04"), "platform.period", "must be in [0.0001, 10]")
    _bad(GOOD.replace("period: 0.04", "period: fast"), "platform.period", "expected a number")
    _bad(GOOD.replace("interaction: current", "interaction: median"), "servo.interaction", "median")
    _bad(GOOD.replace("!ConstantGain {value: 0.5}", "!ConstantGain {value: -0.5}"), "servo.gain.value")
    _bad(GOOD.replace("max_steps: 300", "max_steps: 0"), "stop.max_steps")


def test_fewer_than_three_points_rejected():
    text = GOOD.replace("  - [0.1, 0.1, 0.0]\n  - [-0.1, 0.1, 0.0]\n", "")
    assert text != GOOD
    _bad(text, "target.points", "at least 3")


def test_target_behind_camera_rejected():
    text = GOOD.replace("translation: [0.15, -0.1, 1.0]", "translation: [0.15, -0.1, -1.0]")
    _bad(text, "initial", "behind the camera")


def test_target_outside_image_rejected():
    text = GOOD.replace("translation: [0.15, -0.1, 1.0]", "translation: [2.0, -0.1, 1.0]")
    _bad(text, "outside the image")


def test_goal_pixels_count_and_missing_depth():
    px = open(scenario_path("ibvs_pixels.yaml"), encoding="utf-8").read()
    assert "  - [700, 300]\n" in px
    _bad(px.replace("  - [700, 300]\n", ""), "goal.pixels", "3 pixels for 4")
    # the desired interaction matrix needs Z*, which pixels alone do not give
    _bad(px.replace("interaction: current", "interaction: desired"), "desired depth")
    parse_scenario(px.replace("interaction: current", "interaction: desired")
                   .replace("goal: !Pixels\n", "goal: !Pixels\n  depth: 1.0\n"))


def test_cli_rejects_bad_scenario_with_exit_code(tmp_path, capsys):
    bad = tmp_path / "bad.yaml"
    bad.write_text(GOOD.replace("period: 0.04", "period: -1"))
    assert cli.main(["run", str(bad), "--out", str(tmp_path / "o")]) == runner.EXIT_BAD_SCENARIO
    assert "period" in capsys.readouterr().err
    assert cli.main(["run", str(tmp_path / "missing.yaml")]) == runner.EXIT_BAD_SCENARIO


def _check_run_folder(out, n_points):
    for f in ("log.csv", "summary.json", "image_trajectories.png", "error.png", "twist.png",
              "camera_trajectory.png"):
        path = os.path.join(out, f)
        assert os.path.getsize(path) > 0, f
    with open(os.path.join(out, "image_trajectories.png"), "rb") as f:
        assert f.read(8) == b"\x89PNG\r\n\x1a\n"
    summary = json.load(open(os.path.join(out, "summary.json")))
    for key in ("converged", "steps", "final_error_norm", "steps_to_threshold",
                "max_condition_number", "min_depth", "max_depth", "camera_path_length"):
        assert key in summary, key
    log = read_log_csv(os.path.join(out, "log.csv"))
    for key in ["t", "error_norm", "vx", "vy", "vz", "wx", "wy", "wz", "X_WC_x", "X_WC_y", "X_WC_z",
                "X_WC_rx", "X_WC_ry", "X_WC_rz"] + [f"e{i}" for i in range(2 * n_points)]:
        assert key in log, key
    assert len(log["t"]) == summary["steps"]
    np.testing.assert_allclose(np.diff(log["t"]), summary["period"], rtol=1e-9)
    e = np.column_stack([log[f"e{i}"] for i in range(2 * n_points)])
    np.testing.assert_allclose(np.linalg.norm(e, axis=1), log["error_norm"], rtol=1e-12)
    assert summary["final_error_norm"] == pytest.approx(log["error_norm"][-1])
    assert summary["max_condition_number"] == pytest.approx(log["condition_number"].max())
    p = np.column_stack([log["X_WC_x"], log["X_WC_y"], log["X_WC_z"]])
    assert summary["camera_path_length"] == pytest.approx(
        np.sum(np.linalg.norm(np.diff(p, axis=0), axis=1)))
    return summary, log


def test_cli_four_points(tmp_path):
    out = str(tmp_path / "demo")
    assert cli.main(["run", scenario_path("ibvs_four_points.yaml"), "--out", out]) == 0
    summary, log = _check_run_folder(out, 4)
    assert summary["converged"] and summary["steps"] == 300
    assert summary["steps_to_threshold"] == int(np.argmax(log["error_norm"] <= 0.002))
    assert summary["final_position_error"] < 0.005
    assert 0.74 < summary["min_depth"] < summary["max_depth"] < 1.1


def test_cli_pixels(tmp_path):
    out = str(tmp_path / "px")
    assert cli.main(["run", scenario_path("ibvs_pixels.yaml"), "--out", out]) == 0
    summary, log = _check_run_folder(out, 4)
    assert summary["converged"]
    assert log["pixel_error_norm"][-1] < 0.5 <= log["pixel_error_norm"][-2]
    np.testing.assert_allclose([log["u0"][-1], log["v0"][-1]], [300, 300], atol=0.5)
    # in pixel units the task error norm is the pixel error norm
    np.testing.assert_allclose(log["error_norm"], log["pixel_error_norm"], rtol=1e-9)
    # the camera ends 1 m from the target (400 px for 0.5 m at f = 800 px)
    assert summary["min_depth"] == pytest.approx(1.0, abs=0.01)


def test_diverging_run_reports_failure(tmp_path, four_points):
    # a huge gain makes the sampled loop unstable (lambda T > 2)
    four_points.servo.gain = ConstantGain(value=60.0)
    r = runner.run(scenario=four_points)
    assert r.status.diverged and r.exit_code == runner.EXIT_DIVERGED
    assert not r.summary["converged"] and r.summary["message"]


def test_console_script_runs():
    exe = os.path.join(os.path.dirname(sys.executable), "drake-vs")
    if not os.path.exists(exe):
        pytest.skip("console script not installed in this environment")
    res = subprocess.run([exe, "run", scenario_path("ibvs_four_points.yaml"), "--no-plots"],
                         capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stderr
    assert "converged" in res.stdout


def test_set_layers_values_through_the_loader():
    """--set edits the parsed tree: a mapping merges into the same kind, a tag switches it,
    numbers YAML 1.1 reads as strings are numbers, and the key is named when it is wrong."""
    from drake_vs.app.scenario import AdaptiveGain
    sc = parse_scenario(GOOD, overrides=["servo.gain.value=2", "platform.period=4e-2"])
    assert sc.servo.gain == ConstantGain(2.0) and sc.platform.period == 0.04
    sc = parse_scenario(GOOD, overrides=["servo.gain=!AdaptiveGain {gain_at_zero: 3.0}"])
    assert sc.servo.gain == AdaptiveGain(gain_at_zero=3.0)
    sc = parse_scenario(GOOD, overrides=["servo.scheme=!Pbvs {form: cto}", "servo.scheme.pose=truth"])
    assert (sc.servo.scheme.form, sc.servo.scheme.pose) == ("cto", "truth")
    sc = parse_scenario(GOOD, overrides=["initial.theta_u_deg=[0, 0, 30]"])
    assert isinstance(sc.initial, ObjectInCamera) and sc.initial.theta_u_deg == [0.0, 0.0, 30.0]
    _bad_set = lambda item, *words: _bad_override(item, *words)
    _bad_set("servo.gain.valu=2", "servo.gain.valu", "unknown key")
    _bad_set("stop.max_steps.x=2", "stop.max_steps", "not a mapping")
    _bad_set("servo.scheme=!Pbvs {form: cto", "--set servo.scheme", "not valid YAML")
    _bad_set("no_equals_sign", "expected KEY=VALUE")


def _bad_override(item, *words):
    with pytest.raises(ScenarioError) as info:
        parse_scenario(GOOD, overrides=[item])
    for word in words:
        assert word in str(info.value), str(info.value)


def test_duplicated_key_is_refused():
    _bad(GOOD.replace("stop: {", "stop: {max_steps: 5, "), "duplicated key 'max_steps'")


def test_set_reaches_into_a_list_element_and_names_a_missing_one():
    from drake_vs.app.scenario import load_scenario
    from support import scenario_path
    sc = load_scenario(scenario_path("ibvs_mixed.yaml"), ["servo.scheme.features[2].radius=0.04",
                                                          "servo.scheme.features[0].weight=3"])
    assert sc.servo.scheme.features[2].radius == 0.04 and sc.servo.scheme.features[0].weight == 3.0
    assert sc.servo.scheme.features[1].weight == 1.0
    with pytest.raises(ScenarioError, match=r"'servo.scheme.features' is a list of 3; element 7 cannot be set"):
        load_scenario(scenario_path("ibvs_mixed.yaml"), ["servo.scheme.features[7].radius=1"])
    with pytest.raises(ScenarioError, match=r"servo.scheme.features\[2\].radius: must be in \(0, 100\], got -1"):
        load_scenario(scenario_path("ibvs_mixed.yaml"), ["servo.scheme.features[2].radius=-1"])
