"""``drake-vs run --foxglove``: the record topics live on a Foxglove WebSocket server, read by a
client on loopback speaking the Foxglove WebSocket protocol (``foxglove.sdk.v1``, as foxglove-sdk 0.30
names it; ``foxglove.websocket.v1`` before) with the ``websockets`` package."""
from __future__ import annotations

import asyncio
import json
import struct
import sys
import threading

import numpy as np
import pytest

pytest.importorskip("foxglove")
websockets = pytest.importorskip("websockets")

from drake_vs.app import cli, runner  # noqa: E402
from drake_vs.app.output import foxglove_live  # noqa: E402
from drake_vs.app.scenario import load_scenario  # noqa: E402

SCENARIO = "diagrams/ibvs_four_points.yaml"
STEPS = 50
TOPICS = {"/tf": "foxglove.FrameTransforms", "/servo/twist": "drake_vs.CameraTwist",
          "/camera/calibration": "foxglove.CameraCalibration", "/run/verdict": "foxglove.Log"}


def _scenario():
    return load_scenario(SCENARIO, overrides=[f"stop.max_steps={STEPS}"])


async def _listen(url: str, topics):
    """{topic: [log time ns, ...]}, {topic: schema name}, {topic: [payload bytes, ...]} of what
    the server sends the client subscribed to ``topics`` (as advertised), until it closes."""
    times, schemas, subs, sizes = {}, {}, {}, {}
    async with websockets.connect(url, subprotocols=["foxglove.sdk.v1", "foxglove.websocket.v1"], open_timeout=30,
                                  max_size=None) as ws:
        while True:
            try:
                msg = await asyncio.wait_for(ws.recv(), timeout=60)
            except websockets.ConnectionClosed:
                break
            if isinstance(msg, str):
                op = json.loads(msg)
                if op.get("op") == "advertise":
                    want = [c for c in op["channels"] if c["topic"] in topics and c["topic"] not in schemas]
                    for c in want:
                        schemas[c["topic"]] = c["schemaName"]
                        subs[len(subs) + 1] = c["topic"]
                    if want:
                        await ws.send(json.dumps({"op": "subscribe", "subscriptions": [
                            {"id": i, "channelId": c["id"]} for i, c in zip(range(len(subs) - len(want) + 1,
                                                                                    len(subs) + 1), want)]}))
                continue
            assert msg[0] == 0x01                                   # message data
            sub, log_time = struct.unpack_from("<IQ", msg, 1)
            times.setdefault(subs[sub], []).append(log_time)
            sizes.setdefault(subs[sub], []).append(len(msg) - 13)
    return times, schemas, sizes


def _live_run(scenario, topics):
    """(the run's result, {topic: [log time ns]}, {topic: schema name}, {topic: [payload bytes]})
    of ``scenario`` run with a server on a free loopback port and a client subscribed to ``topics``."""
    server = foxglove_live.LiveServer(0)
    out = {}

    def simulate():
        try:
            out["result"] = runner.run(scenario=scenario, foxglove=server, foxglove_wait=60.0, realtime_rate=1.0)
        finally:
            server.stop()

    thread = threading.Thread(target=simulate, daemon=True)
    thread.start()
    times, schemas, sizes = asyncio.run(_listen(server.url, set(topics)))
    thread.join(300)
    assert "result" in out
    return out["result"], times, schemas, sizes


def _assert_same_log(live, baseline):
    assert list(live.log) == list(baseline.log)
    for k in baseline.log:
        np.testing.assert_array_equal(live.log[k], baseline.log[k], err_msg=k)
    assert live.summary["status"] == baseline.summary["status"]


def _assert_every_row(times, result, topics):
    """Each of ``topics`` got one message per log row at the row's time (the client subscribed
    before the run started: the publisher waited for it)."""
    t_log = np.rint(result.log["t"] * 1e9).astype(np.int64)
    for topic in topics:
        t = np.array(times[topic], dtype=np.int64)
        assert np.all(np.diff(t) > 0), topic
        np.testing.assert_array_equal(t, t_log, err_msg=topic)


def test_live_topics_arrive_in_order_and_the_run_is_unchanged():
    baseline = runner.run(scenario=_scenario())
    result, times, schemas, _ = _live_run(_scenario(), TOPICS)
    assert schemas == TOPICS
    _assert_every_row(times, result, ("/tf", "/servo/twist", "/camera/calibration"))
    assert len(times["/run/verdict"]) == 1 and times["/run/verdict"][0] == times["/tf"][-1]
    assert result.foxglove["/tf"] == len(baseline.log["t"]) == STEPS
    _assert_same_log(result, baseline)


ROBOT = {"/camera/image": "foxglove.RawImage", "/tf": "foxglove.FrameTransforms",
         "/robot/joint_states": "foxglove.JointStates", "/camera/annotations": "foxglove.ImageAnnotations"}


@pytest.mark.slow
@pytest.mark.xfail(strict=False, reason="open defect: in two CI rehearsals (pytest -n auto on 2 cores) the client "
                   "received no /tf at all from the robot run (KeyError '/tf'); it passes alone and with CPU "
                   "burners; the cause (subscription timing or the server dropping for a slow client) is not found")
def test_a_robot_run_streams_its_camera_images_and_is_unchanged():
    scenario = lambda: load_scenario("diagrams/eye_in_hand_ibvs.yaml", overrides=["stop.max_steps=20"])  # noqa: E731
    baseline = runner.run(scenario=scenario())
    result, times, schemas, sizes = _live_run(scenario(), ROBOT)
    assert schemas == ROBOT
    _assert_every_row(times, result, ("/tf", "/robot/joint_states", "/camera/annotations"))
    images = np.array(times["/camera/image"], dtype=np.int64)
    assert len(images) >= 2 and np.all(np.diff(images) > 0)
    # one per new frame, at the servo step that used it (the camera's capture time changed)
    capture = baseline.log["capture_time"]
    steps = np.flatnonzero(np.isfinite(capture) & (np.diff(capture, prepend=np.nan) != 0))
    np.testing.assert_array_equal(images, np.rint(baseline.log["t"][steps] * 1e9).astype(np.int64))
    w, h = scenario().camera.width, scenario().camera.height
    assert all(n > 3 * w * h for n in sizes["/camera/image"])       # the rgb8 pixels are there
    _assert_same_log(result, baseline)


def test_a_port_in_use_is_exit_2_naming_the_flag(capsys):
    busy = foxglove_live.LiveServer(0)
    try:
        code = cli.main(["run", SCENARIO, "--set", "stop.max_steps=2", "--quiet", "--foxglove",
                         "--foxglove-port", str(busy.port), "--foxglove-wait", "0"])
    finally:
        busy.stop()
    err = capsys.readouterr().err
    assert code == 2
    assert "--foxglove-port" in err and str(busy.port) in err
    assert "Traceback" not in err


def test_without_foxglove_sdk_it_is_exit_2_naming_the_extra(capsys, monkeypatch):
    monkeypatch.setitem(sys.modules, "foxglove", None)          # import foxglove: ImportError
    code = cli.main(["run", SCENARIO, "--set", "stop.max_steps=2", "--quiet", "--foxglove"])
    err = capsys.readouterr().err
    assert code == 2
    assert "--foxglove" in err and "interop" in err
    assert "Traceback" not in err


@pytest.mark.parametrize("argv, flag", [(["--foxglove-port", "9000"], "--foxglove-port"),
                                        (["--foxglove-wait", "1"], "--foxglove-wait"),
                                        (["--foxglove", "--foxglove-port", "70000"], "--foxglove-port"),
                                        (["--foxglove", "--foxglove-wait", "nan"], "--foxglove-wait")])
def test_bad_foxglove_flags_are_exit_2_naming_them(capsys, argv, flag):
    code = cli.main(["run", SCENARIO, "--set", "stop.max_steps=2", "--quiet", *argv])
    err = capsys.readouterr().err
    assert code == 2
    assert flag in err
    assert "Traceback" not in err
