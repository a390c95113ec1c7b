"""``drake-vs replay SOURCE --scenario S.yaml`` (drake_vs/app/replay/): the scenario's tag detector
and law on recorded images, open loop.  Truth: the recording's own live detections and commands
(its /camera/annotations and /servo/twist, or the live run's log.csv), and the same frames
through other containers (PNG folder, calibration YAMLs); hostile recordings end in exit 2
naming the problem."""
import json
import os
import shutil

import cv2
import numpy as np
import pytest

from support import scenario_path

pytest.importorskip("mcap.reader", reason="the interop extra (mcap) is not installed")

from drake_vs.app import cli, runner                                  # noqa: E402
from drake_vs.app.output.results import read_log_csv                  # noqa: E402
from drake_vs.app.replay import sources                               # noqa: E402
from drake_vs.app.replay.protobuf import Schema                       # noqa: E402
from drake_vs.app.scenario import load_scenario                       # noqa: E402

DATA = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "data")
RECORDING = os.path.join(DATA, "replay_eye_in_hand.mcap")
SCENARIO = scenario_path("eye_in_hand_ibvs.yaml")
#: tests/data/make_replay_data.py's overrides: the whole frame rendered, constant depth
OVERRIDES = ["stop.max_steps=5", "platform.meshcat=false", "platform.sensor.roi_margin=null",
             "servo.depth=!ConstantDepth {}"]
SETS = [a for o in OVERRIDES for a in ("--set", o)]
TWIST = ("vx", "vy", "vz", "wx", "wy", "wz")


def replay(capsys, *args):
    code = cli.main(["replay", *args, "--scenario", SCENARIO, *SETS, "--no-plots"])
    out, err = capsys.readouterr()
    assert "Traceback" not in err
    return code, out, err


def recorded_live(path):
    """The live run's corners (n, 8) px and twists (n, 6) in an MCAP of ``drake-vs run --record``."""
    from mcap.reader import make_reader
    uv, twist, schemas = [], [], {}
    with open(path, "rb") as f:
        for schema, channel, message in make_reader(f).iter_messages():
            if channel.topic == "/servo/twist":
                row = json.loads(message.data)
                twist.append([row[c] for c in TWIST])
            elif channel.topic == "/camera/annotations":
                schemas.setdefault(schema.id, Schema(schema.data))
                ann = schemas[schema.id].decode(schema.name, message.data)
                points = ann["points"][-1]["points"]           # the current features (OpenCV + 0.5)
                uv.append([p.get(k, 0.0) - 0.5 for p in points for k in "xy"])
    return np.array(uv), np.array(twist)


@pytest.fixture(scope="module")
def shipped(tmp_path_factory):
    out = tmp_path_factory.mktemp("replay") / "out"
    code = cli.main(["replay", RECORDING, "--scenario", SCENARIO, *SETS, "--out", str(out)])
    return code, out, read_log_csv(str(out / "log.csv")), json.loads((out / "summary.json").read_text())


def test_shipped_recording_replays_to_its_live_detections_and_commands(shipped):
    code, out, log, summary = shipped
    assert code == 0
    uv, twist = recorded_live(RECORDING)
    assert len(log["t"]) == len(uv) == 5
    replayed = np.column_stack([log[f"{a}{i}"] for i in range(4) for a in "uv"])
    assert np.max(np.abs(replayed - uv)) < 1e-9
    assert np.max(np.abs(np.column_stack([log[c] for c in TWIST]) - twist)) < 1e-9
    r = summary["replay"]
    assert (r["frames_read"], r["frames_dropped"], r["out_of_order"], r["without_calibration"], r["detected"]) \
        == (5, 0, 0, 0, 5)
    assert r["camera"]["width"] == 640 and r["depth_source"] == "constant"
    assert summary["twist"]["first"] == pytest.approx(twist[0].tolist(), abs=1e-12)
    assert {"log.csv", "summary.json", "twist.png", "error.png"} <= set(os.listdir(out))


def _frames_as_pngs(folder):
    rec = sources.read_mcap(RECORDING)
    folder.mkdir()
    for k, (_, image) in enumerate(rec.frames):
        cv2.imwrite(str(folder / f"frame_{k:03d}.png"), cv2.cvtColor(image, cv2.COLOR_RGB2BGR))
    return rec.camera


def _ros_yaml(path, cam, width=None):
    path.write_text(
        f"image_width: {width or cam.width}\nimage_height: {cam.height}\ncamera_name: c\n"
        f"camera_matrix: {{rows: 3, cols: 3, data: [{cam.fx}, 0, {cam.cx}, 0, {cam.fy}, {cam.cy}, 0, 0, 1]}}\n"
        "distortion_model: plumb_bob\ndistortion_coefficients: {rows: 1, cols: 5, data: [0, 0, 0, 0, 0]}\n")


@pytest.mark.parametrize("fmt", ["ros", "opencv"])
def test_folder_of_pngs_with_calibration_replays_as_the_mcap(tmp_path, capsys, shipped, fmt):
    cam = _frames_as_pngs(tmp_path / "frames")
    calib = tmp_path / "calib.yaml"
    if fmt == "ros":
        _ros_yaml(calib, cam)
    else:
        fs = cv2.FileStorage(str(calib), cv2.FILE_STORAGE_WRITE)
        fs.write("image_width", cam.width)
        fs.write("image_height", cam.height)
        fs.write("camera_matrix", np.array([[cam.fx, 0, cam.cx], [0, cam.fy, cam.cy], [0, 0, 1]]))
        fs.write("distortion_coefficients", np.zeros((1, 5)))
        fs.release()
    code, out, _ = replay(capsys, str(tmp_path / "frames"), "--calibration", str(calib), "--fps", "30",
                          "--out", str(tmp_path / "out"))
    assert code == 0 and "folder" in out
    log, mcap_log = read_log_csv(str(tmp_path / "out" / "log.csv")), shipped[2]
    for k in ("u0", "v2", "vx", "wz"):            # PNG is lossless: the same pixels, the same law
        assert np.array_equal(log[k], mcap_log[k]), k


def test_video_replays(tmp_path, capsys):
    rec = sources.read_mcap(RECORDING)
    video = str(tmp_path / "clip.avi")
    writer = cv2.VideoWriter(video, cv2.VideoWriter_fourcc(*"MJPG"), 30.0, (rec.camera.width, rec.camera.height))
    for _, image in rec.frames:
        writer.write(cv2.cvtColor(image, cv2.COLOR_RGB2BGR))
    writer.release()
    _ros_yaml(tmp_path / "calib.yaml", rec.camera)
    code, out, _ = replay(capsys, video, "--calibration", str(tmp_path / "calib.yaml"), "--out", str(tmp_path / "o"))
    assert code == 0
    summary = json.loads((tmp_path / "o" / "summary.json").read_text())
    assert summary["replay"]["kind"] == "video" and summary["replay"]["detected"] == 5


def test_gaps_are_counted_as_dropped_frames(tmp_path, capsys):
    _frames_as_pngs(tmp_path / "frames")
    cam = sources.read_mcap(RECORDING).camera
    _ros_yaml(tmp_path / "c.yaml", cam)
    rec = sources.read_folder(str(tmp_path / "frames"), cam, 30.0, "c.yaml")
    rec.frames = rec.frames[:2] + rec.frames[4:]            # frames 2 and 3 lost
    from drake_vs.app.replay import frame_report
    report = frame_report(rec, 1 / 30)
    assert report["frames_dropped"] == 2 and len(report["gaps"]) == 1


# --- hostile recordings: exit 2, the message names the problem, no traceback ------------------------
def test_truncated_mcap(tmp_path, capsys):
    cut = tmp_path / "cut.mcap"
    data = open(RECORDING, "rb").read()
    cut.write_bytes(data[:len(data) // 2])
    code, _, err = replay(capsys, str(cut))
    assert code == 2 and "cut.mcap" in err and "truncated or corrupt" in err


def test_missing_topic(capsys):
    code, _, err = replay(capsys, RECORDING, "--image-topic", "/front/image")
    assert code == 2 and "/front/image" in err and "--image-topic" in err and "/camera/image" in err


def test_wrong_encoding(tmp_path, capsys):
    import foxglove
    import foxglove.channels as ch
    import foxglove.messages as m
    path = tmp_path / "yuv.mcap"
    ctx = foxglove.Context()
    with open(path, "wb") as f:
        writer = foxglove.open_mcap(f, context=ctx)
        cam = sources.read_mcap(RECORDING).camera
        ch.CameraCalibrationChannel("/camera/calibration", context=ctx).log(m.CameraCalibration(
            width=cam.width, height=cam.height, K=[cam.fx, 0, cam.cx, 0, cam.fy, cam.cy, 0, 0, 1]), log_time=0)
        ch.RawImageChannel("/camera/image", context=ctx).log(m.RawImage(
            width=cam.width, height=cam.height, encoding="yuv422", step=2 * cam.width,
            data=bytes(2 * cam.width * cam.height)), log_time=1)
        writer.close()
    code, _, err = replay(capsys, str(path))
    assert code == 2 and "yuv422" in err and "/camera/image" in err


def test_calibration_for_another_resolution(tmp_path, capsys):
    cam = _frames_as_pngs(tmp_path / "frames")
    _ros_yaml(tmp_path / "c.yaml", cam, width=320)
    code, _, err = replay(capsys, str(tmp_path / "frames"), "--calibration", str(tmp_path / "c.yaml"))
    assert code == 2 and "320x480" in err and "640x480" in err and "image_width" in err


@pytest.mark.parametrize("case", ["empty", "unreadable", "no_calibration", "calibration_without_key"])
def test_bad_folders(tmp_path, capsys, case):
    folder = tmp_path / "frames"
    folder.mkdir()
    calib = tmp_path / "c.yaml"
    calib.write_text("image_width: 640\nimage_height: 480\ncamera_matrix: {data: [600, 0, 319.5, 0, 600, 239.5, 0, 0, 1]}\n")
    args = [str(folder), "--calibration", str(calib)]
    if case == "unreadable":
        (folder / "a.png").write_bytes(b"not a png")
    elif case == "no_calibration":
        args = [str(folder)]
    elif case == "calibration_without_key":
        (folder / "a.png").write_bytes(b"")
        calib.write_text("image_width: 640\nimage_height: 480\n")
    code, _, err = replay(capsys, *args)
    assert code == 2
    expected = {"empty": "no images", "unreadable": "a.png", "no_calibration": "--calibration",
                "calibration_without_key": "camera_matrix"}[case]
    assert expected in err


def test_scenario_the_replay_cannot_run(capsys):
    code = cli.main(["replay", RECORDING, "--scenario", SCENARIO, *SETS, "--set",
                     "servo.depth=!EstimatedDepth {}"])
    err = capsys.readouterr().err
    assert code == 2 and "servo.depth" in err and "Traceback" not in err


def test_earlier_results_untouched_on_a_bad_recording(tmp_path, capsys, shipped):
    out = tmp_path / "out"
    shutil.copytree(shipped[1], out)
    before = (out / "summary.json").read_text()
    code, _, _ = replay(capsys, str(tmp_path / "missing.mcap"), "--out", str(out))
    assert code == 2 and (out / "summary.json").read_text() == before


# --- round trip: a live run recorded, then replayed --------------------------------------------------
@pytest.mark.slow
@pytest.mark.parametrize("depth", ["constant", "measured"])
def test_round_trip_live_run(tmp_path, depth):
    """30 servo steps recorded with --record and replayed with the same scenario.  With the whole
    frame rendered (roi_margin null; a region of interest changes the corner refinement by ~2e-4
    px) and constant depth the replay is the live law on the live pixels: equal corners and
    twists.  With measured depth the live law read the rendered depth image, the replay the depths
    at the tag's PnP pose: same corners, twists within the depth error's effect."""
    overrides = ["stop.max_steps=30", "platform.meshcat=false", "platform.sensor.roi_margin=null"]
    if depth == "constant":
        overrides.append("servo.depth=!ConstantDepth {}")
    mcap = str(tmp_path / "run.mcap")
    live = runner.run(scenario=load_scenario(SCENARIO, overrides=overrides), record=mcap)
    from drake_vs.app.replay import replay as run_replay
    result = run_replay(mcap, load_scenario(SCENARIO, overrides=overrides))
    a, b = live.log, result.log
    assert len(b["t"]) == len(a["t"]) == 30
    assert np.max(np.abs(b["t"] - a["t"])) < 1e-8                     # ns stamps
    for k in [f"{c}{i}" for i in range(4) for c in "uv"]:
        assert np.max(np.abs(b[k] - a[k])) < 1e-9, k
    twist_a = np.column_stack([a[c] for c in TWIST])
    twist_b = np.column_stack([b[c] for c in TWIST])
    if depth == "constant":
        assert np.max(np.abs(twist_b - twist_a)) < 1e-9
    else:
        dz = np.max(np.abs(np.column_stack([b[f"depth_used{i}"] - a[f"depth_used{i}"] for i in range(4)])))
        assert dz < 5e-4                                                # m: PnP vs the depth image (7.4e-5)
        assert np.max(np.abs(twist_b - twist_a)) < 5e-3 * np.max(np.abs(twist_a))      # (8.7e-4)


@pytest.mark.slow
def test_round_trip_rosbag(tmp_path):
    """The same round trip through a ROS 2 bag of ``run --rosbag`` (sensor_msgs Image and
    CameraInfo, read with rosbags): the live corners and commands."""
    import inspect
    pytest.importorskip("rosbags", reason="the interop extra (rosbags) is not installed")
    if "rosbag" not in inspect.signature(runner.run).parameters:
        pytest.skip("run --rosbag is not in this checkout")
    overrides = ["stop.max_steps=10", "platform.meshcat=false", "platform.sensor.roi_margin=null",
                 "servo.depth=!ConstantDepth {}"]
    bag = str(tmp_path / "bag")
    live = runner.run(scenario=load_scenario(SCENARIO, overrides=overrides), rosbag=bag)
    from drake_vs.app.replay import replay as run_replay
    result = run_replay(bag, load_scenario(SCENARIO, overrides=overrides))
    assert result.summary["replay"]["kind"] == "rosbag"
    for k in [f"{c}{i}" for i in range(4) for c in "uv"] + list(TWIST):
        assert np.max(np.abs(result.log[k] - live.log[k])) < 1e-9, k


def test_a_law_camera_model_is_refused_not_ignored():
    # the recording's calibration is the camera the law reads the pixels through
    from drake_vs.app.replay.diagram import check_scenario
    from drake_vs.app.scenario import ScenarioError, load_scenario
    sc = load_scenario(scenario_path("eye_in_hand_ibvs.yaml"), overrides=["servo.camera_model={fx: 610.0}"])
    with pytest.raises(ScenarioError, match="servo.camera_model"):
        check_scenario(sc)
