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


async def _listen(url: str, topics, done: threading.Event):
    """{topic: [log time ns, ...]}, {topic: schema name} of what the server sends the client
    subscribed to ``topics`` (from the first advertise), until it closes the connection."""
    times, schemas, subs = {}, {}, {}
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
    return times, schemas


def test_live_topics_arrive_in_order_and_the_run_is_unchanged():
    baseline = runner.run(scenario=_scenario())
    server = foxglove_live.LiveServer(0)
    out = {}
    done = threading.Event()

    def simulate():
        try:
            out["result"] = runner.run(scenario=_scenario(), foxglove=server, foxglove_wait=60.0,
                                       realtime_rate=1.0)
        finally:
            server.stop()
            done.set()

    thread = threading.Thread(target=simulate, daemon=True)
    thread.start()
    times, schemas = asyncio.run(_listen(server.url, set(TOPICS), done))
    thread.join(120)
    assert "result" in out
    assert schemas == TOPICS
    for topic in ("/tf", "/servo/twist"):
        t = np.array(times[topic], dtype=np.int64)
        # the client subscribed before the run started (the publisher waited for it)
        assert len(t) == STEPS + 1 or len(t) == STEPS, (topic, len(t))
        assert np.all(np.diff(t) > 0)
        np.testing.assert_array_equal(t, np.rint(out["result"].log["t"][-len(t):] * 1e9).astype(np.int64))
    assert len(times["/run/verdict"]) == 1
    assert out["result"].foxglove["/tf"] == len(baseline.log["t"])
    live_log = out["result"].log
    assert list(live_log) == list(baseline.log)
    for k in baseline.log:
        np.testing.assert_array_equal(live_log[k], baseline.log[k], err_msg=k)
    assert out["result"].summary["status"] == baseline.summary["status"]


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
