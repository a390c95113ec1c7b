"""``drake-vs run --record run.mcap`` (drake_vs/app/output/mcap_recording.py): real runs
recorded and read back with the ``mcap`` reader (Foxglove's protobuf messages decoded from
the schemas the file carries, with the small wire-format reader below), against the run's
log, the scenario's numbers and forward kinematics; and the --record path's hostile cases."""
import json
import math
import os
import struct
import sys

import cv2
import numpy as np
import pytest

from support import scenario_path

pytest.importorskip("foxglove", reason="the interop extra (foxglove-sdk) is not installed")
mcap_reader = pytest.importorskip("mcap.reader", reason="the interop extra (mcap) is not installed")

from drake_vs.app import builders, cli, runner                       # noqa: E402
from drake_vs.app.output import mcap_recording                       # noqa: E402
from drake_vs.app.scenario import load_scenario                      # noqa: E402

FREE = {"/camera/calibration": "foxglove.CameraCalibration", "/camera/annotations": "foxglove.ImageAnnotations",
        "/tf": "foxglove.FrameTransforms", "/servo/twist": "drake_vs.CameraTwist",
        "/servo/error": "drake_vs.ServoError", "/run/verdict": "foxglove.Log"}
ROBOT = {**FREE, "/camera/image": "foxglove.RawImage", "/robot/joint_states": "foxglove.JointStates"}


# --- a protobuf wire-format reader, driven by the FileDescriptorSet in the file's schema -----------
def _varint(buf, i):
    shift = value = 0
    while True:
        b = buf[i]
        i += 1
        value |= (b & 0x7F) << shift
        shift += 7
        if not b & 0x80:
            return value, i


def _fields(buf):
    """(field number, wire type, raw value) of a serialized message."""
    i, out = 0, []
    while i < len(buf):
        key, i = _varint(buf, i)
        number, wire = key >> 3, key & 7
        if wire == 0:
            value, i = _varint(buf, i)
        elif wire == 1:
            value, i = buf[i:i + 8], i + 8
        elif wire == 2:
            n, i = _varint(buf, i)
            value, i = buf[i:i + n], i + n
        elif wire == 5:
            value, i = buf[i:i + 4], i + 4
        else:
            raise ValueError(f"wire type {wire}")
        out.append((number, wire, value))
    return out


def _descriptors(schema_data):
    """{".package.Message": {field number: (name, type, repeated, type name)}} of a FileDescriptorSet."""
    types = {}

    def message(buf, prefix):
        name = next(v.decode() for n, _, v in _fields(buf) if n == 1)
        full, fields = f"{prefix}.{name}", {}
        for n, _, v in _fields(buf):
            if n == 2:                       # FieldDescriptorProto
                f = {k: val for k, _, val in _fields(v)}
                fields[f[3]] = (f[1].decode(), f[5], f.get(4) == 3, f.get(6, b"").decode())
            elif n == 3:                     # nested type
                message(v, full)
        types[full] = fields

    for n, _, file in _fields(schema_data):
        if n == 1:
            parts = {k: v for k, _, v in _fields(file) if k == 2}
            package = "." + parts[2].decode() if 2 in parts else ""
            for k, _, v in _fields(file):
                if k == 4:
                    message(v, package)
    return types


_FIXED = {6: "Q", 7: "I", 15: "i", 16: "q"}


def decode(types, type_name, buf):
    """A protobuf message as a dict (repeated fields as lists; scalars of the types we use)."""
    fields, out = types[type_name], {}
    for number, wire, raw in _fields(buf):
        if number not in fields:
            continue
        name, kind, repeated, sub = fields[number]
        if kind == 1:                        # double, packed when repeated
            values = list(struct.unpack(f"<{len(raw) // 8}d", raw)) if wire == 2 else [struct.unpack("<d", raw)[0]]
        elif kind == 2:
            values = list(struct.unpack(f"<{len(raw) // 4}f", raw)) if wire == 2 else [struct.unpack("<f", raw)[0]]
        elif kind in _FIXED:                 # fixed32 / fixed64, signed or not
            fmt = _FIXED[kind]
            size = struct.calcsize(fmt)
            values = list(struct.unpack(f"<{len(raw) // size}{fmt}", raw))
        elif kind == 9:
            values = [raw.decode()]
        elif kind == 12:
            values = [bytes(raw)]
        elif kind == 11:
            values = [decode(types, sub, raw)]
        else:                                # varints: ints, enums, bools
            values = [raw]
        if repeated:
            out.setdefault(name, []).extend(values)
        else:
            out[name] = values[0]
    return out


def read(path):
    """{topic: [(log_time ns, decoded message)]}, {topic: schema name}, the file's metadata."""
    with open(path, "rb") as f:
        reader = mcap_reader.make_reader(f)
        messages, schemas = {}, {}
        types = {}
        for schema, channel, message in reader.iter_messages(log_time_order=False):
            schemas[channel.topic] = schema.name
            if channel.message_encoding == "json":
                value = json.loads(message.data, parse_constant=_reject)
            else:
                if schema.id not in types:
                    types[schema.id] = _descriptors(schema.data)
                value = decode(types[schema.id], "." + schema.name, message.data)
            messages.setdefault(channel.topic, []).append((message.log_time, value))
        f.seek(0)
        metadata = {m.name: m.metadata for m in mcap_reader.make_reader(f).iter_metadata()}
    return messages, schemas, metadata


def _reject(value):
    raise ValueError(f"not strict JSON: {value}")


def stamp(message):
    t = message.get("timestamp", {})
    return t.get("seconds", 0) * 1_000_000_000 + t.get("nanos", 0)


def _rotation(q):
    """The rotation matrix of a quaternion dict (x, y, z, w), by the formula."""
    x, y, z, w = (q.get(k, 0.0) for k in "xyzw")
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def transform(message, parent, child):
    """(R, p) of ``parent``->``child`` in one FrameTransforms message."""
    for tf in message["transforms"]:
        if tf["parent_frame_id"] == parent and tf["child_frame_id"] == child:
            p = tf.get("translation", {})
            return _rotation(tf["rotation"]), np.array([p.get(k, 0.0) for k in "xyz"])
    raise AssertionError(f"no {parent}->{child} in {[(t['parent_frame_id'], t['child_frame_id']) for t in message['transforms']]}")


def log_pose(log, k):
    """(R, p) of the log's X_WC at row k (angle-axis through OpenCV's Rodrigues)."""
    R, _ = cv2.Rodrigues(np.array([log[f"X_WC_r{c}"][k] for c in "xyz"], dtype=float))
    return R, np.array([log[f"X_WC_{c}"][k] for c in "xyz"])


# --- recorded runs -------------------------------------------------------------------------------
def _recorded(folder, name, steps):
    """(the run's result, the recording's path, what :func:`read` reads in it)."""
    path = str(folder / "run.mcap")
    result = runner.run(scenario=load_scenario(scenario_path(name), overrides=[f"stop.max_steps={steps}"]),
                        record=path)
    return result, path, read(path)


@pytest.fixture(scope="module")
def free_run(tmp_path_factory):
    return _recorded(tmp_path_factory.mktemp("ff"), "ibvs_four_points.yaml", 25)


@pytest.fixture(scope="module")
def robot_run(tmp_path_factory):
    return _recorded(tmp_path_factory.mktemp("robot"), "eye_in_hand_ibvs.yaml", 30)


@pytest.mark.parametrize("which, topics", [("free_run", FREE), ("robot_run", ROBOT)])
def test_topics_schemas_and_counts(request, which, topics):
    result, path, (messages, schemas, metadata) = request.getfixturevalue(which)
    assert schemas == topics                 # free-flying: no rendered image, no joints
    rows = len(result.log["t"])
    assert rows > 0
    for topic in ("/camera/annotations", "/tf", "/servo/twist", "/servo/error"):
        assert len(messages[topic]) == rows, topic
    assert len(messages["/camera/calibration"]) == len(messages["/run/verdict"]) == 1
    assert result.recording.messages == {t: len(v) for t, v in messages.items()}
    assert result.recording.path == os.path.abspath(path)
    assert metadata["drake_vs"]["scenario"] == result.summary["scenario"]


@pytest.mark.parametrize("which", ["free_run", "robot_run"])
def test_timestamps_are_the_simulation_clock(request, which):
    result, _, (messages, _, _) = request.getfixturevalue(which)
    t_ns = [round(t * 1e9) for t in result.log["t"]]
    for topic in ("/tf", "/servo/twist", "/servo/error", "/camera/annotations"):
        times = [t for t, _ in messages[topic]]
        assert times == t_ns, topic
    assert all(b > a for a, b in zip(t_ns, t_ns[1:]))          # monotonic
    for _, tfs in messages["/tf"]:
        assert {stamp(tf) for tf in tfs["transforms"]} == {stamp(tfs["transforms"][0])}
    assert [stamp(tfs["transforms"][0]) for _, tfs in messages["/tf"]] == t_ns
    assert messages["/run/verdict"][0][0] == t_ns[-1]
    assert messages["/camera/calibration"][0][0] == t_ns[0]


@pytest.mark.parametrize("which", ["free_run", "robot_run"])
def test_verdict_and_calibration(request, which):
    result, _, (messages, _, _) = request.getfixturevalue(which)
    verdict = messages["/run/verdict"][0][1]
    assert verdict["message"] == result.summary["message"]
    assert result.summary["status"] == "not_converged"         # a short run: a warning (LogLevel 3)
    assert verdict["level"] == 3 and verdict["name"] == "drake-vs"
    cal = messages["/camera/calibration"][0][1]
    fx, cx, cy = (800.0, 319.5, 239.5) if which == "free_run" else (600.0, 319.5, 239.5)   # the YAMLs
    assert cal["K"] == [fx, 0.0, cx, 0.0, fx, cy, 0.0, 0.0, 1.0]
    assert cal["P"] == [fx, 0.0, cx, 0.0, 0.0, fx, cy, 0.0, 0.0, 0.0, 1.0, 0.0]
    assert (cal["width"], cal["height"], cal["frame_id"]) == (640, 480, "camera")
    assert cal["distortion_model"] == "plumb_bob" and cal.get("D", [0.0] * 5) == [0.0] * 5


def test_free_flying_transforms_twist_error_and_features(free_run):
    result, _, (messages, _, _) = free_run
    log = result.log
    for k, (_, tfs) in enumerate(messages["/tf"]):
        R, p = transform(tfs, "world", "camera")
        R_log, p_log = log_pose(log, k)
        np.testing.assert_allclose(p, p_log, atol=1e-12)
        np.testing.assert_allclose(R, R_log, atol=1e-12)
        R, p = transform(tfs, "world", "target")            # the YAML's X_WO: the origin
        np.testing.assert_allclose(R, np.eye(3), atol=1e-15)
        np.testing.assert_allclose(p, 0.0, atol=1e-15)
    for k, (_, twist) in enumerate(messages["/servo/twist"]):
        assert twist == {c: float(log[c][k]) for c in ("vx", "vy", "vz", "wx", "wy", "wz")}
    for k, (_, error) in enumerate(messages["/servo/error"]):
        assert error["error_norm"] == float(log["error_norm"][k])
        assert [error[f"e{i}"] for i in range(8)] == [float(log[f"e{i}"][k]) for i in range(8)]
    goal = _goal_pixels()
    for k, (_, notes) in enumerate(messages["/camera/annotations"]):
        lines, desired, current = notes["points"]
        uv = [(p.get("x", 0.0), p.get("y", 0.0)) for p in current["points"]]
        # Foxglove's pixel origin is the top-left pixel's corner: OpenCV's + 0.5
        np.testing.assert_allclose(uv, [(log[f"u{i}"][k] + 0.5, log[f"v{i}"][k] + 0.5) for i in range(4)],
                                   atol=1e-9)
        np.testing.assert_allclose([(p.get("x", 0.0), p.get("y", 0.0)) for p in desired["points"]],
                                   goal + 0.5, atol=1e-9)
        assert len(lines["points"]) == 8 and notes["points"][0]["type"] == 4       # LINE_LIST


def _goal_pixels():
    """ibvs_four_points' goal: the 20 cm square 0.75 m straight ahead, f = 800 px."""
    half = 800.0 * 0.1 / 0.75
    return np.array([[319.5 - half, 239.5 - half], [319.5 + half, 239.5 - half],
                     [319.5 + half, 239.5 + half], [319.5 - half, 239.5 + half]])


def test_robot_images_at_the_camera_rate(robot_run):
    result, _, (messages, _, metadata) = robot_run
    log = result.log
    images = messages["/camera/image"]
    captures = sorted(set(float(c) for c in log["capture_time"] if math.isfinite(c)))
    assert len(images) == len(captures) == len(log["t"])        # a new frame at every servo step
    assert metadata["drake_vs"]["frame_stride"] == "1"
    # at the servo step that used it, stamped with its capture time, 30 Hz
    assert [t for t, _ in images] == [round(t * 1e9) for t in log["t"]]
    assert [stamp(m) for _, m in images] == [round(c * 1e9) for c in captures]
    assert np.allclose(np.diff(captures), 1 / 30.0, atol=1e-9)
    for _, m in images:
        assert (m["width"], m["height"], m["encoding"], m["step"]) == (640, 480, "rgb8", 1920)
        pixels = np.frombuffer(m["data"], np.uint8).reshape(480, 640, 3)
        assert pixels.std() > 10                                  # a rendered scene, not a blank
    # the annotations sit on the image they describe
    assert [stamp(m) for _, m in messages["/camera/annotations"]] == [stamp(m) for _, m in images]


def test_robot_transform_tree_against_forward_kinematics(robot_run):
    result, _, (messages, _, _) = robot_run
    scenario = load_scenario(scenario_path("eye_in_hand_ibvs.yaml"))
    log = result.log
    for k in (0, len(log["t"]) // 2, len(log["t"]) - 1):
        tfs = messages["/tf"][k][1]
        R_WF, p_WF = transform(tfs, "world", "flange")
        R_FC, p_FC = transform(tfs, "flange", "camera")
        X_WC = builders.camera_pose_at(scenario, [log[f"q{i}"][k] for i in range(6)])   # FK of the logged q
        np.testing.assert_allclose(R_WF @ R_FC, X_WC.rotation().matrix(), atol=1e-9)
        np.testing.assert_allclose(R_WF @ p_FC + p_WF, X_WC.translation(), atol=1e-9)
        R_WO, p_WO = transform(tfs, "world", "target")
        np.testing.assert_allclose(p_WO, [0.55, 0.0, 0.2005], atol=1e-12)
        np.testing.assert_allclose(R_WO, [[0, 1, 0], [-1, 0, 0], [0, 0, 1]], atol=1e-12)   # -90 deg about z
        R_WB, p_WB = transform(tfs, "world", "base")
        np.testing.assert_allclose(R_WB, np.eye(3), atol=1e-15)


def test_robot_joint_states_and_twist(robot_run):
    result, _, (messages, _, _) = robot_run
    log = result.log
    names = None
    for k, (_, js) in enumerate(messages["/robot/joint_states"]):
        joints = js["joints"]
        assert [j.get("position", 0.0) for j in joints] == [float(log[f"q{i}"][k]) for i in range(6)]
        assert [j.get("velocity", 0.0) for j in joints] == [float(log[f"qdot{i}"][k]) for i in range(6)]
        names = [j["name"] for j in joints]
    assert len(set(names)) == 6 and all(names)                     # the model's joint names
    keys = ("vx", "vy", "vz", "wx", "wy", "wz", "cmd_vx", "cmd_vy", "cmd_vz", "cmd_wx", "cmd_wy", "cmd_wz")
    for k, (_, twist) in enumerate(messages["/servo/twist"]):
        assert twist == {c: float(log[c][k]) for c in keys}


def test_recording_does_not_change_the_run(robot_run, tmp_path):
    """The full-size frame recorder --record adds does not change the simulation."""
    result, _, _ = robot_run
    plain = runner.run(scenario=load_scenario(scenario_path("eye_in_hand_ibvs.yaml"), overrides=["stop.max_steps=30"]))
    assert plain.recording is None
    assert list(plain.log) == list(result.log)
    for column in plain.log:
        np.testing.assert_array_equal(plain.log[column], result.log[column], err_msg=column)


def test_moving_target_and_photometric(tmp_path):
    """A moving target's /tf follows the log's X_WO; photometric VS has no points: no annotations."""
    path = str(tmp_path / "moving.mcap")
    result = runner.run(scenario=load_scenario(scenario_path("moving_target.yaml"), overrides=["stop.max_steps=6"]),
                        record=path)
    messages, _, _ = read(path)
    for k, (_, tfs) in enumerate(messages["/tf"]):
        np.testing.assert_allclose(transform(tfs, "world", "target")[1],
                                   [result.log[f"X_WO_{c}"][k] for c in "xyz"], atol=1e-12)
    moved = [transform(tfs, "world", "target")[1] for _, tfs in messages["/tf"]]
    assert np.linalg.norm(moved[-1] - moved[0]) > 0
    path = str(tmp_path / "photometric.mcap")
    result = runner.run(scenario=load_scenario(scenario_path("photometric_plane.yaml"),
                                               overrides=["stop.max_steps=3"]), record=path)
    messages, schemas, _ = read(path)
    assert set(schemas) == set(FREE) - {"/camera/annotations"}
    assert [e["image_error_rms"] for _, e in messages["/servo/error"]] == list(result.log["image_error_rms"])


# --- the command line and its hostile cases -----------------------------------------------------
def run_cli(*args):
    return cli.main(["run", scenario_path("ibvs_four_points.yaml"), "--set", "stop.max_steps=5", "--quiet", *args])


def test_cli_records_and_replaces_an_earlier_recording(tmp_path, capsys):
    path = tmp_path / "sub" / "run.mcap"               # a missing folder is made
    assert run_cli("--record", str(path)) == 1
    first = path.read_bytes()
    assert first.startswith(mcap_recording.MCAP_MAGIC)
    out = capsys.readouterr().out
    assert f"recorded in    {path}" in out and "/servo/twist" in out
    assert run_cli("--record", str(path), "--set", "stop.max_steps=6") == 1       # replaced
    messages, _, _ = read(str(path))
    assert len(messages["/tf"]) == 6
    assert sorted(os.listdir(path.parent)) == ["run.mcap"]                       # no staged file left


def _refused(capsys, *args, words):
    code = run_cli(*args)
    err = capsys.readouterr().err
    assert code == 2, err
    assert "Traceback" not in err
    for word in words:
        assert word in err, (word, err)
    return err


def test_record_to_a_symbolic_link_is_refused(tmp_path, capsys):
    target = tmp_path / "real.mcap"
    target.write_bytes(mcap_recording.MCAP_MAGIC + b"earlier")
    link = tmp_path / "link.mcap"
    link.symlink_to(target)
    _refused(capsys, "--record", str(link), words=["--record", str(link), "symbolic link"])
    assert target.read_bytes() == mcap_recording.MCAP_MAGIC + b"earlier"
    dangling = tmp_path / "dangling.mcap"
    dangling.symlink_to(tmp_path / "nothing")
    _refused(capsys, "--record", str(dangling), words=["--record", "symbolic link"])


@pytest.mark.parametrize("case", ["folder", "parent is a file", "not an mcap", "empty", "inside --out",
                                  "read-only folder"])
def test_unusable_record_paths(tmp_path, capsys, case):
    if case == "folder":
        path, words, extra = tmp_path, ["is a folder"], []
    elif case == "parent is a file":
        (tmp_path / "file").write_text("mine")
        path, words, extra = tmp_path / "file" / "run.mcap", ["a part of the path is a file, not a folder"], []
    elif case == "not an mcap":
        path, words, extra = tmp_path / "notes.txt", ["not an MCAP file"], []
        path.write_text("my notes")
    elif case == "empty":
        path, words, extra = "", ["give a file name"], []
    elif case == "inside --out":
        path, words, extra = tmp_path / "out" / "run.mcap", ["inside --out"], ["--out", str(tmp_path / "out")]
    else:
        if os.geteuid() == 0:
            pytest.skip("root writes into a read-only folder")
        ro = tmp_path / "ro"
        ro.mkdir()
        ro.chmod(0o500)
        path, words, extra = ro / "run.mcap", ["Permission denied"], []
    _refused(capsys, "--record", str(path), *extra, words=["--record", *words])
    if case == "not an mcap":
        assert path.read_text() == "my notes"
    if case == "inside --out":
        assert not (tmp_path / "out").exists()          # refused before anything is written


def test_a_failed_write_leaves_the_earlier_recording(tmp_path, capsys, monkeypatch):
    path = tmp_path / "run.mcap"
    assert run_cli("--record", str(path)) == 1
    earlier = path.read_bytes()
    capsys.readouterr()

    def full_disk(*args, **kwargs):
        raise OSError(28, "No space left on device")
    monkeypatch.setattr(mcap_recording, "write_mcap", full_disk)
    _refused(capsys, "--record", str(path), words=["--record", str(path), "No space left on device",
                                                   "untouched"])
    assert path.read_bytes() == earlier
    assert sorted(os.listdir(tmp_path)) == ["run.mcap"]


def test_write_errors_surface_as_oserror(tmp_path, capfd):
    """foxglove-sdk prints a failed write and goes on: the writer raises it after closing."""
    class Full:
        def write(self, data):
            raise OSError(28, "No space left on device")

        def seek(self, offset, whence=0):
            return 0

        def tell(self):
            return 0

        def flush(self):
            pass
    result = runner.run(scenario=load_scenario(scenario_path("ibvs_four_points.yaml"),
                                               overrides=["stop.max_steps=3"]))
    scenario = load_scenario(scenario_path("ibvs_four_points.yaml"))
    with pytest.raises(OSError, match="No space left"):
        mcap_recording.write_mcap(str(tmp_path / "x.mcap"), scenario, result.log, result.summary,
                                  stream=Full())
    assert "Traceback" not in capfd.readouterr().err


def test_without_the_interop_extra(tmp_path, capsys, monkeypatch):
    monkeypatch.setitem(sys.modules, "foxglove", None)          # import foxglove raises ImportError
    out = tmp_path / "out"
    err = _refused(capsys, "--record", str(tmp_path / "run.mcap"), "--out", str(out),
                   words=["--record", "interop", 'pip install ".[interop]"'])
    assert "foxglove" in err
    assert not out.exists() and not (tmp_path / "run.mcap").exists()    # checked before simulating


@pytest.mark.slow
def test_whole_eye_in_hand_run_keeps_every_frame(tmp_path):
    """The shipped eye_in_hand_ibvs (10 s): 300 frames at 30 Hz, none thinned (1 GiB budget)."""
    path = str(tmp_path / "run.mcap")
    result = runner.run(scenario=scenario_path("eye_in_hand_ibvs.yaml"), record=path)
    messages, _, metadata = read(path)
    assert len(messages["/camera/image"]) == len(result.log["t"]) == 300
    assert metadata["drake_vs"]["frame_stride"] == "1"
    t = np.array([t for t, _ in messages["/camera/image"]]) / 1e9
    assert np.allclose(np.diff(t), 1 / 30.0, atol=1e-9)
    assert messages["/run/verdict"][0][1]["message"] == result.summary["message"]


def test_eye_to_hand_transform_tree(tmp_path):
    """Eye-to-hand: world->camera fixed, world->flange->target the tag, against FK of the logged q."""
    from drake_vs.diagrams.station import tag_pose_at
    scenario = load_scenario(scenario_path("eye_to_hand_ibvs.yaml"), overrides=["stop.max_steps=10"])
    path = str(tmp_path / "run.mcap")
    result = runner.run(scenario=scenario, record=path)
    messages, _, _ = read(path)
    robot = builders.robot_config(scenario)
    log = result.log
    nq = sum(1 for c in log if c[:1] == "q" and c[1:].isdigit())
    for k, (_, tfs) in enumerate(messages["/tf"]):
        R_WF, p_WF = transform(tfs, "world", "flange")
        R_FT, p_FT = transform(tfs, "flange", "target")
        X_WT = tag_pose_at(robot, [log[f"q{i}"][k] for i in range(nq)])
        np.testing.assert_allclose(R_WF @ R_FT, X_WT.rotation().matrix(), atol=1e-9)
        np.testing.assert_allclose(R_WF @ p_FT + p_WF, X_WT.translation(), atol=1e-9)
        R_WC, p_WC = transform(tfs, "world", "camera")
        X_WC = builders.eye_to_hand_camera_pose(scenario)
        np.testing.assert_allclose(p_WC, X_WC.translation(), atol=1e-12)
