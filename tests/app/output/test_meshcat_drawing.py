"""Meshcat: waiting for a viewer and serving after the run (bounded here: timeouts, a fake
Meshcat), the close view and the camera's frames in the recorded page, and no "listening
for connections" line when Meshcat only records."""
import base64
import re
import struct

import numpy as np
import pytest

from drake_vs.app import cli, runner
from drake_vs.app.output import meshcat_drawing as md
from drake_vs.app.scenario import load_scenario

from support import scenario_path

LISTENING = "listening for connections"


class FakeMeshcat:
    """GetNumActiveConnections() is 0 for ``connect_after`` polls, then 1."""

    def __init__(self, connect_after=None):
        self.connect_after = connect_after
        self.polls = 0

    def web_url(self):
        return "http://localhost:7999"

    def GetNumActiveConnections(self):
        self.polls += 1
        return int(self.connect_after is not None and self.polls > self.connect_after)


class FakeClock:
    def __init__(self):
        self.t = 0.0

    def __call__(self):
        return self.t

    def sleep(self, dt):
        self.t += dt


def test_no_wait_simulates_at_once():
    said = []
    assert md.wait_for_viewer(FakeMeshcat(), 0, say=said.append) is False
    assert "simulating anyway" in said[-1] and "http://localhost:7999" in said[-1]


def test_waits_until_a_viewer_connects():
    clock, said = FakeClock(), []
    fake = FakeMeshcat(connect_after=3)
    assert md.wait_for_viewer(fake, 60, poll=0.5, say=said.append, sleep=clock.sleep, clock=clock)
    assert clock.t == pytest.approx(1.5) and "connected" in said[-1]


def test_gives_up_after_the_timeout():
    clock, said = FakeClock(), []
    assert not md.wait_for_viewer(FakeMeshcat(), 2.0, poll=0.5, say=said.append, sleep=clock.sleep, clock=clock)
    assert clock.t == pytest.approx(2.0)
    assert "waiting up to 2 s" in said[0] and "no viewer after 2 s; simulating anyway" in said[-1]


def test_serves_until_ctrl_c_or_the_timeout():
    said = []
    assert md.serve_until_interrupted(FakeMeshcat(), timeout=0, say=said.append) == "timeout"
    assert said == ["meshcat        serving at http://localhost:7999; Ctrl-C to stop"]

    def ctrl_c(_):
        raise KeyboardInterrupt

    assert md.serve_until_interrupted(FakeMeshcat(), say=said.append, sleep=ctrl_c) == "interrupted"


def said(capfd, caplog) -> str:
    """What reached the terminal or Python's logging (pytest captures the ``drake`` logger's
    records in caplog; on a terminal they are printed to stderr)."""
    out, err = capfd.readouterr()
    text = out + err + caplog.text
    caplog.clear()
    return text


def test_a_recording_meshcat_says_nothing_a_live_one_says_where(capfd, caplog):
    caplog.set_level("INFO", logger="drake")
    said(capfd, caplog)
    md.recording_meshcat()
    assert LISTENING not in said(capfd, caplog)
    md.live_meshcat()
    assert LISTENING in said(capfd, caplog)


def commands(html: str) -> list[bytes]:
    """The scene commands embedded in a StaticHtml page (msgpack, base64 in data URLs)."""
    return [base64.b64decode(c) for c in
            re.findall(r'fetch\("data:application/octet-binary;base64,([^"]+)"\)', html)]


def floats_after(command: bytes, key: bytes, n: int = 3) -> np.ndarray:
    """The msgpack array of n float64 after ``key``."""
    i = command.index(key) + len(key)
    assert command[i] == 0x90 + n
    return np.array([struct.unpack(">d", command[i + 2 + 9 * k: i + 10 + 9 * k])[0] for k in range(n)])


def camera_in_page(html: str):
    """(camera position, target) in Drake's z-up world from the page's last camera commands."""
    pos = [c for c in commands(html) if b"/Cameras/default/rotated/<object>" in c and b"position" in c]
    tgt = [c for c in commands(html) if b"set_target" in c]
    p = floats_after(pos[-1], b"\xa5value")
    t = floats_after(tgt[-1], b"\xa5value")
    # three.js is y-up: (x, y, z) of Drake's world is (x, z, -y) there
    return np.array([p[0], -p[2], p[1]]), np.array([t[0], -t[2], t[1]])


def test_view_and_images_are_in_the_page():
    meshcat = md.recording_meshcat()
    eye, look_at = md.set_workcell_view(meshcat, [0.0, 0.0, 0.0], [0.55, 0.0, 0.2])
    # close: a metre and a half, not the default's several metres, looking at the cell
    assert 1.0 < np.linalg.norm(eye - look_at) < 2.0
    assert 0.0 < look_at[0] < 0.55 and 0.1 < look_at[2] < 0.5
    image = np.zeros((48, 64, 3), np.uint8)
    paths = md.show_images(meshcat, [("first", image), ("last", image)], eye, look_at)
    assert paths == [md.IMAGES_PATH + "/first", md.IMAGES_PATH + "/last"]
    assert all(meshcat.HasPath(p) for p in paths)
    html = meshcat.StaticHtml()
    p, t = camera_in_page(html)
    np.testing.assert_allclose(p, eye, atol=1e-9)
    np.testing.assert_allclose(t, look_at, atol=1e-9)
    quads = [c for c in commands(html) if md.IMAGES_PATH.encode() in c and b"set_object" in c]
    assert len(quads) == 2 and all(b"data:image/png;base64," in c for c in quads)


@pytest.mark.slow
def test_a_recorded_robot_run_opens_close_with_its_images_and_prints_no_url(tmp_path, capfd, caplog):
    caplog.set_level("INFO", logger="drake")
    sc = load_scenario(scenario_path("eye_in_hand_ibvs.yaml"), overrides=["stop.max_steps=6"])
    result = runner.run(scenario=sc, out_dir=str(tmp_path / "run"), make_plots=False)
    assert LISTENING not in said(capfd, caplog)
    html = (tmp_path / "run" / "meshcat.html").read_text(encoding="utf-8")
    p, t = camera_in_page(html)
    assert np.linalg.norm(p - t) < 2.0
    quads = [c for c in commands(html) if md.IMAGES_PATH.encode() in c and b"set_object" in c]
    assert len(quads) == 2 and all(b"data:image/png;base64," in c for c in quads)
    assert result.summary["steps"] == 6


@pytest.mark.slow
def test_cli_meshcat_waits_then_serves(tmp_path, monkeypatch, capsys):
    """--meshcat --meshcat-wait 0: says no viewer, simulates, then serves (bounded here)."""
    served = []
    real = md.serve_until_interrupted
    monkeypatch.setattr(md, "serve_until_interrupted",
                        lambda meshcat, **kw: served.append(real(meshcat, timeout=0, **kw)))
    code = cli.main(["run", scenario_path("eye_in_hand_ibvs.yaml"), "--meshcat", "--meshcat-wait", "0",
                     "--set", "stop.max_steps=3", "--set", "platform.meshcat=false", "--no-plots"])
    out = capsys.readouterr().out
    assert code in (0, 1), out
    assert "simulating anyway" in out and "; Ctrl-C to stop" in out and served == ["timeout"]
    assert out.index("simulating anyway") < out.index("status") < out.index("Ctrl-C to stop")


def test_bad_meshcat_wait_is_refused(capsys):
    code = cli.main(["run", scenario_path("eye_in_hand_ibvs.yaml"), "--meshcat", "--meshcat-wait", "-1"])
    assert code == runner.EXIT_BAD_SCENARIO and "--meshcat-wait" in capsys.readouterr().err


@pytest.mark.parametrize("argv", [["--meshcat", "--meshcat-wait", "1e9"], ["--meshcat-wait", "5"]],
                         ids=["over_an_hour", "without_meshcat"])
def test_meshcat_wait_has_a_range_and_needs_meshcat(argv, capsys):
    code = cli.main(["run", scenario_path("eye_in_hand_ibvs.yaml"), *argv])
    assert code == runner.EXIT_BAD_SCENARIO and "--meshcat-wait" in capsys.readouterr().err
