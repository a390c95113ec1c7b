"""--video: camera.mp4 with one frame per recorded camera frame (robot) or servo step
(free-flying), the camera's size, the desired features drawn where they are; the recorder
changes nothing in the run."""
import math
import os

import numpy as np
import pytest

from drake_vs.app import cli, runner
from drake_vs.app.output import video
from drake_vs.app.output.results import read_log_csv
from drake_vs.app.scenario import load_scenario

from support import scenario_path

#: tolerance on a colour read back from the mp4 (MPEG-4 part 2 blurs thin lines a little)
COLOUR_TOL = 70


def near(bgr, colour, tol=COLOUR_TOL) -> bool:
    return int(np.max(np.abs(np.asarray(bgr, int) - np.asarray(colour, int)))) <= tol


def desired_uv(scenario):
    system = runner.build(scenario)
    return system.intrinsics.unnormalize(system.desired_xy), system.intrinsics


def assert_desired_markers_drawn(frame, goal_uv):
    for u, v in goal_uv:
        assert near(frame[int(round(v)), int(round(u))], video.DESIRED_BGR), (u, v, frame[int(round(v)), int(round(u))])


def test_draw_features_puts_each_marker_where_it_belongs():
    image = np.zeros((480, 640, 3), np.uint8)
    video.draw_features(image, [[160.0, 120.0], [np.nan, np.nan]], [[400.0, 320.0], [80.0, 400.0]],
                        text="t = 0.00 s")
    assert tuple(image[320, 400]) == video.DESIRED_BGR and tuple(image[400, 80]) == video.DESIRED_BGR
    # on the circle (radius 9, 2 px thick, antialiased) and on the pair's line, half way
    assert any(near(p, video.DETECTED_BGR, tol=30) for p in image[118:123, 167:172].reshape(-1, 3))
    assert any(near(p, video.PAIR_LINE_BGR, tol=30) for p in image[218:223, 278:283].reshape(-1, 3))
    assert image[5:20, 5:20].any()                              # the caption's corner
    assert not image[200:230, 580:620].any()                    # nothing elsewhere


def test_free_flying_video_frames_size_and_markers(tmp_path):
    out = tmp_path / "ff"
    code = cli.main(["run", scenario_path("ibvs_four_points.yaml"), "--no-plots", "--video", "--out", str(out)])
    assert code == 0
    path = out / "camera.mp4"
    assert path.exists()
    log = read_log_csv(str(out / "log.csv"))
    frames = video.read_frames(str(path))
    assert len(frames) == len(log["t"]) == video.count_frames(str(path))
    sc = load_scenario(scenario_path("ibvs_four_points.yaml"))
    goal_uv, camera = desired_uv(sc)
    assert frames[0].shape == (camera.height, camera.width, 3)
    assert_desired_markers_drawn(frames[0], goal_uv)
    assert_desired_markers_drawn(frames[-1], goal_uv)
    # the first frame's detected point 0 is drawn where the log has it (a green circle around it)
    u, v = log["u0"][0], log["v0"][0]
    ring = [frames[0][int(round(v + dv)), int(round(u + du))] for du, dv in ((8, 0), (-8, 0), (0, 8), (0, -8))]
    assert any(near(p, video.DETECTED_BGR) for p in ring), ring


def test_free_flying_log_is_the_same_with_and_without_video(tmp_path, four_points):
    a = runner.run(scenario=four_points, out_dir=str(tmp_path / "a"), make_plots=False)
    b = runner.run(scenario=four_points, out_dir=str(tmp_path / "b"), make_plots=False, video=True)
    assert list(a.log) == list(b.log)
    for k in a.log:
        np.testing.assert_array_equal(a.log[k], b.log[k], err_msg=k)
    assert (tmp_path / "b" / "camera.mp4").exists() and not (tmp_path / "a" / "camera.mp4").exists()


def test_without_a_codec_the_frames_become_a_gif(tmp_path):
    # (frames differ: Pillow merges equal consecutive frames into one longer one)
    frames = [video.draw_features(np.full((48, 64, 3), 10 * k, np.uint8), [[10.0, 10.0]], [[40.0, 30.0]])
              for k in range(7)]
    path = video.write_video(str(tmp_path), lambda: iter(frames), 30.0, formats=(("camera.mp4", "XXXX"),))
    assert path.endswith("camera.gif") and not os.path.exists(tmp_path / "camera.mp4")
    back = video.read_frames(path)
    assert len(back) == 7 and back[0].shape == (48, 64, 3)
    assert near(back[0][30, 40], video.DESIRED_BGR, tol=10)


def test_the_mp4_codec_works_here(tmp_path):
    """The shipped choice (mp4v) opens and reads back in this OpenCV: no GIF fallback."""
    frames = [np.full((48, 64, 3), 10 * k, np.uint8) for k in range(5)]
    path = video.write_video(str(tmp_path), lambda: iter(frames), 30.0)
    assert path.endswith("camera.mp4") and video.count_frames(path) == 5


def test_video_needs_an_out_folder(capsys):
    code = cli.main(["run", scenario_path("ibvs_four_points.yaml"), "--video"])
    assert code == runner.EXIT_BAD_SCENARIO
    assert "--video needs --out" in capsys.readouterr().err


@pytest.mark.slow
def test_robot_video_and_the_recorder_changes_nothing(tmp_path):
    sc = load_scenario(scenario_path("eye_in_hand_ibvs.yaml"), overrides=["stop.max_steps=24"])
    plain = runner.run(scenario=sc, out_dir=str(tmp_path / "plain"), make_plots=False, record_meshcat=False)
    filmed = runner.run(scenario=sc, out_dir=str(tmp_path / "filmed"), make_plots=False,
                        record_meshcat=False, video=True)
    assert list(plain.log) == list(filmed.log)
    for k in plain.log:
        np.testing.assert_array_equal(plain.log[k], filmed.log[k], err_msg=k)
    path = str(tmp_path / "filmed" / "camera.mp4")
    frames = video.read_frames(path)
    # one frame per servo step that had an image (all of them here: the first image comes first)
    n_images = int(np.sum(np.isfinite(filmed.log["capture_time"])))
    assert n_images == 24 and len(frames) == n_images
    goal_uv, camera = desired_uv(sc)
    assert frames[0].shape == (camera.height, camera.width, 3)
    assert_desired_markers_drawn(frames[0], goal_uv)
    assert_desired_markers_drawn(frames[-1], goal_uv)
    assert math.isfinite(filmed.log["u0"][-1])
