"""Photometric scenarios through the loader and the CLI: every bad input refused at load
time with its key named, and the reference example run to the goal (slow)."""
import json

import cv2
import numpy as np
import pytest

from drake_vs.app import cli, runner
from drake_vs.app.output.results import read_log_csv
from drake_vs.app.scenario import ScenarioError, load_scenario

from support import scenario_path

PLANE = scenario_path("photometric_plane.yaml")
TEXT = open(PLANE, encoding="utf-8").read()


def _refused(*overrides, path=PLANE):
    with pytest.raises(ScenarioError) as info:
        load_scenario(path, list(overrides))
    return str(info.value)


def test_the_shipped_scenario_loads():
    sc = load_scenario(PLANE)
    assert sc.servo.scheme.border == 10 and sc.servo.inverse.schedule == ((3.6, 1e-4),)


def test_texture_files_that_cannot_serve(tmp_path):
    assert "no such texture file" in _refused(f"target.texture.image={tmp_path / 'none.png'}")
    text = tmp_path / "not_an_image.png"
    text.write_text("hello")
    assert "not an image" in _refused(f"target.texture.image={text}")
    flat = tmp_path / "flat.png"
    cv2.imwrite(str(flat), np.full((64, 64), 128, np.uint8))
    message = _refused(f"target.texture.image={flat}")
    assert "target.texture.image" in message and "textureless" in message


def test_region_and_subspace_checks():
    assert "servo.scheme.border" in _refused("servo.scheme.border=200")
    assert "servo.scheme.border" in _refused("servo.scheme.border=2")
    assert "even sides" in _refused("camera.width=321", "servo.scheme.subspace=!Dct {k: 32}")
    assert "servo.scheme.subspace.k" in _refused("servo.scheme.subspace=!Pca {k: 64, views: 40}")


def test_what_photometric_vs_does_not_honour_is_refused():
    assert "stop.pixel_error_threshold" in _refused("stop.pixel_error_threshold=1.0")
    assert "servo.feature_filter" in _refused("servo.feature_filter=!LowPass {}")
    assert "servo.depth" in _refused("servo.depth=!ConstantDepth {value: 1.0}")
    assert "platform" in _refused("platform.delay_steps=1")
    assert "servo.inverse.schedule" in _refused("servo.inverse.schedule=[[2.0, 0.1], [1.0, 0.1]]")
    assert "servo.inverse.mu" in _refused("servo.inverse.mu=-1")
    assert "target.texture.light_changes" in _refused("target.texture.light_changes=[[1.0, -2.0]]")


def test_the_panel_must_fill_the_goal_view_and_be_seen_at_the_start():
    assert "does not fill" in _refused("goal.translation=[0.0, 0.0, 3.0]")
    assert "not in view" in _refused("initial.translation=[2.0, 0.0, 1.2]")


def test_photometric_keys_on_a_point_scenario_are_refused():
    points = scenario_path("ibvs_four_points.yaml")
    assert "target.texture" in _refused("target.texture={size: [0.5, 0.5]}", path=points)
    assert "servo.inverse" in _refused("servo.inverse=!LevenbergMarquardt {}", path=points)
    assert "stop.image_error_threshold" in _refused("stop.image_error_threshold=1.0", path=points)
    # a photometric scheme on the point target: the texture is missing
    assert "target.texture" in _refused("servo.scheme=!Photometric {}", path=points)


def test_cli_exit_code_and_no_output_for_a_bad_texture(tmp_path, capsys):
    out = tmp_path / "run"
    code = cli.main(["run", PLANE, "--set", f"target.texture.image={tmp_path / 'x.png'}", "--out", str(out)])
    assert code == runner.EXIT_BAD_SCENARIO
    assert "target.texture.image" in capsys.readouterr().err
    assert not out.exists()


@pytest.mark.slow
def test_reference_example_converges_to_the_goal(tmp_path):
    out = tmp_path / "run"
    assert cli.main(["run", PLANE, "--out", str(out)]) == runner.EXIT_CONVERGED
    s = json.loads((out / "summary.json").read_text())
    assert s["final_position_error"] < 1e-3 and s["final_rotation_error_deg"] < 0.1
    log = read_log_csv(str(out / "log.csv"))
    e = log["image_error_rms"]
    first = int(np.argmax(e < 0.01 * e[0]))
    assert e[first] < 0.01 * e[0] and first < 400
    assert s["final_image_error_rms"] < 0.01 * s["initial_image_error_rms"]
    for name in ("error.png", "images.png", "twist.png", "camera_trajectory.png", "scenario.yaml"):
        assert (out / name).exists(), name
    # the run folder's scenario.yaml repeats the run
    again = runner.run(scenario=str(out / "scenario.yaml"), make_plots=False)
    for key in ("X_WC_x", "X_WC_rz", "image_error_rms", "vx"):
        assert np.allclose(again.log[key], log[key], rtol=0, atol=1e-12), key


def test_analyze_compare_and_video_refuse_photometric_runs_with_a_reason(tmp_path, capsys):
    for argv, words in ((["analyze", PLANE], "not modelled"),
                        (["compare", PLANE], "photometric VS has none"),
                        (["compare", scenario_path("ibvs_four_points.yaml"), "--schemes", "ibvs,photometric"],
                         "photometric VS has none"),
                        (["run", PLANE, "--video"], "--video")):
        assert cli.main(argv + ["--out", str(tmp_path / "o")]) == runner.EXIT_BAD_SCENARIO, argv
        err = capsys.readouterr().err
        assert words in err and "Traceback" not in err, err


def test_more_load_time_checks(tmp_path):
    assert "times must increase" in _refused("target.texture.light_changes=[[2.0, 0.5], [1.0, 0.7]]")
    message = _refused("servo.scheme.depth=0.2")           # the goal sees the panel at 1.0 m
    assert "servo.scheme.depth" in message and "1 m" in message
    assert "GiB" in _refused("servo.scheme.subspace=!Pca {k: 32, views: 5000}")
    big = tmp_path / "big.png"
    cv2.imwrite(str(big), np.tile((np.arange(4100) % 256).astype(np.uint8), (4000, 1)))
    assert "million" in _refused(f"target.texture.image={big}")


def test_the_pca_cache_key_of_a_robot_goal():
    # a robot's goal is its joints: the key uses the goal camera pose they give
    from drake_vs.app import builders, photometric_setup
    sc = load_scenario(scenario_path("photometric_robot.yaml"), ["servo.scheme.subspace=!Pca {k: 8, views: 10}"])
    X_goal = builders.desired_X_WC(sc)
    key = photometric_setup._basis_key(sc, b"texture", X_goal)
    moved = X_goal @ __import__("drake_vs.core.se3", fromlist=["pose"]).pose([0.001, 0, 0])
    assert key != photometric_setup._basis_key(sc, b"texture", moved)


@pytest.mark.slow
def test_per_pixel_depth_with_the_current_image_moves_the_camera():
    # the start view shows a sliver of background (no depth return: points at infinity)
    sc = load_scenario(PLANE, ["servo.scheme.depth=null", "servo.interaction=current",
                               "servo.inverse=!PseudoInverse {}", "servo.gain.value=10", "stop.max_steps=60"])
    r = runner.run(scenario=sc, make_plots=False)
    assert np.all(r.log["valid"] == 1) and r.log["panel_coverage"].min() < 1.0
    # from this far start Gauss-Newton at the current image is slow: 0.36 -> 0.30 m in 60 steps
    assert r.log["goal_position_error"][-1] < 0.9 * r.log["goal_position_error"][0]


@pytest.mark.slow
def test_blank_frames_give_no_command_on_the_robot():
    sc = load_scenario(scenario_path("photometric_robot.yaml"),
                       ["platform.sensor.dropouts=[[0.2, 0.4]]", "stop.max_steps=30", "platform.meshcat=false"])
    r = runner.run(scenario=sc, make_plots=False)
    blank = (r.log["capture_time"] >= 0.2) & (r.log["capture_time"] < 0.4)
    assert blank.any() and np.all(r.log["valid"][blank] == 0) and np.all(r.log["panel_coverage"][blank] == 0)
    assert np.all(r.log[["vx", "vy", "vz"][0]][blank] == 0)
    assert np.all(r.log["valid"][~blank] == 1)
