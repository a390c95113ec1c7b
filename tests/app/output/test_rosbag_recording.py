"""``drake-vs run --rosbag DIR`` (drake_vs/app/output/rosbag_recording.py): real runs written
as ROS 2 bags and read back with rosbags' Reader and its typestore's CDR deserialisation,
against the run's log, the scenario's numbers, forward kinematics and the camera's recorded
frames; metadata.yaml against the rosbag2 metadata format; and the --rosbag path's hostile cases."""
import os
import sys

import numpy as np
import pytest
import yaml
from scipy.spatial.transform import Rotation

from support import scenario_path

rosbag2 = pytest.importorskip("rosbags.rosbag2", reason="the interop extra (rosbags) is not installed")
from rosbags.typesys import Stores, get_typestore                    # noqa: E402

from drake_vs.app import builders, cli, runner                       # noqa: E402
from drake_vs.app.output import rosbag_recording                     # noqa: E402
from drake_vs.app.scenario import load_scenario                      # noqa: E402

STORE = get_typestore(Stores.ROS2_JAZZY)
FREE = {"/camera/camera_info": "sensor_msgs/msg/CameraInfo", "/tf": "tf2_msgs/msg/TFMessage",
        "/tf_static": "tf2_msgs/msg/TFMessage", "/servo/twist": "geometry_msgs/msg/TwistStamped",
        "/rosout": "rcl_interfaces/msg/Log"}
ROBOT = {**FREE, "/camera/image_raw": "sensor_msgs/msg/Image", "/joint_states": "sensor_msgs/msg/JointState",
         "/servo/twist_command": "geometry_msgs/msg/TwistStamped"}


def read(path):
    """{topic: [(bag timestamp ns, deserialised message)]}, {topic: type name}."""
    messages, types = {}, {}
    with rosbag2.Reader(path) as reader:
        for connection in reader.connections:
            types[connection.topic] = connection.msgtype
        for connection, timestamp, raw in reader.messages():
            messages.setdefault(connection.topic, []).append(
                (timestamp, STORE.deserialize_cdr(raw, connection.msgtype)))
    return messages, types


def stamp(header_or_time):
    t = getattr(header_or_time, "stamp", header_or_time)
    return t.sec * 1_000_000_000 + t.nanosec


def transform(tf_message, parent, child):
    """(R, p) of ``parent``->``child`` in one TFMessage."""
    for tf in tf_message.transforms:
        if tf.header.frame_id == parent and tf.child_frame_id == child:
            r, p = tf.transform.rotation, tf.transform.translation
            return Rotation.from_quat([r.x, r.y, r.z, r.w]).as_matrix(), np.array([p.x, p.y, p.z])
    raise AssertionError(f"no {parent}->{child}")


def _recorded(folder, name, steps, storage="mcap"):
    """(the run's result, the bag's folder, what :func:`read` reads in it, the camera's frames)."""
    path = str(folder / "run_bag")
    seen = []
    original = runner._recorded_frames

    def keep(*args):
        seen.append(original(*args))
        return seen[-1]
    runner._recorded_frames = keep
    try:
        result = runner.run(scenario=load_scenario(scenario_path(name), overrides=[f"stop.max_steps={steps}"]),
                            rosbag=path, rosbag_storage=storage)
    finally:
        runner._recorded_frames = original
    return result, path, read(path), seen[0]


@pytest.fixture(scope="module")
def free_run(tmp_path_factory):
    return _recorded(tmp_path_factory.mktemp("ff"), "ibvs_four_points.yaml", 30)


@pytest.fixture(scope="module")
def robot_run(tmp_path_factory):
    return _recorded(tmp_path_factory.mktemp("robot"), "eye_in_hand_ibvs.yaml", 30)


@pytest.mark.parametrize("which, topics", [("free_run", FREE), ("robot_run", ROBOT)])
def test_topics_types_and_counts(request, which, topics):
    result, path, (messages, types), frames = request.getfixturevalue(which)
    assert types == topics
    rows = len(result.log["t"])
    assert rows == 30
    for topic in set(topics) & {"/tf", "/servo/twist", "/servo/twist_command", "/joint_states"}:
        assert len(messages[topic]) == rows, topic
    assert len(messages["/tf_static"]) == len(messages["/rosout"]) == 1
    if which == "robot_run":
        assert len(messages["/camera/image_raw"]) == len(messages["/camera/camera_info"]) == len(frames) == rows
    else:
        assert frames is None and len(messages["/camera/camera_info"]) == 1
    assert result.rosbag.messages == {t: len(v) for t, v in messages.items()}
    assert result.rosbag.path == os.path.abspath(path)
    assert sorted(os.listdir(path)) == ["metadata.yaml", "run_bag.mcap"]
    for name in os.listdir(os.path.dirname(path)):
        assert ".partial-" not in name                              # no staged folder left


@pytest.mark.parametrize("which", ["free_run", "robot_run"])
def test_stamps_are_the_simulation_clock(request, which):
    result, _, (messages, _), _ = request.getfixturevalue(which)
    t_ns = [round(t * 1e9) for t in result.log["t"]]
    assert all(b > a for a, b in zip(t_ns, t_ns[1:]))
    for topic in ("/tf", "/servo/twist", "/servo/twist_command", "/joint_states"):
        if topic not in messages:
            continue
        assert [t for t, _ in messages[topic]] == t_ns, topic
        headers = [m.transforms[0].header if topic == "/tf" else m.header for _, m in messages[topic]]
        assert [stamp(h) for h in headers] == t_ns, topic
    for _, m in messages["/tf"]:
        assert {stamp(tf.header) for tf in m.transforms} == {stamp(m.transforms[0].header)}
    (t_static, static), = messages["/tf_static"]
    assert t_static == t_ns[0] and {stamp(tf.header) for tf in static.transforms} == {t_ns[0]}
    (t_log, log_msg), = messages["/rosout"]
    assert t_log == stamp(log_msg.stamp) == t_ns[-1]


@pytest.mark.parametrize("which", ["free_run", "robot_run"])
def test_verdict_and_camera_info(request, which):
    result, _, (messages, _), _ = request.getfixturevalue(which)
    (_, verdict), = messages["/rosout"]
    assert result.summary["status"] == "not_converged"        # a short run: WARN (rcl_interfaces 30)
    assert verdict.level == 30 and verdict.msg == result.summary["message"] and verdict.name == "drake_vs"
    fx, cx, cy = (800.0, 319.5, 239.5) if which == "free_run" else (600.0, 319.5, 239.5)   # the YAMLs
    for _, info in messages["/camera/camera_info"]:
        assert list(info.k) == [fx, 0.0, cx, 0.0, fx, cy, 0.0, 0.0, 1.0]
        assert list(info.p) == [fx, 0.0, cx, 0.0, 0.0, fx, cy, 0.0, 0.0, 0.0, 1.0, 0.0]
        assert list(info.r) == [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]
        assert (info.width, info.height, info.header.frame_id) == (640, 480, "camera")
        assert info.distortion_model == "plumb_bob" and list(info.d) == [0.0] * 5


def test_free_flying_transforms_and_twist(free_run):
    result, _, (messages, _), _ = free_run
    log = result.log
    for k, (_, tfs) in enumerate(messages["/tf"]):
        assert [(tf.header.frame_id, tf.child_frame_id) for tf in tfs.transforms] == [("world", "camera")]
        R, p = transform(tfs, "world", "camera")
        np.testing.assert_allclose(p, [log[f"X_WC_{c}"][k] for c in "xyz"], atol=1e-12)
        np.testing.assert_allclose(R, Rotation.from_rotvec([log[f"X_WC_r{c}"][k] for c in "xyz"]).as_matrix(),
                                   atol=1e-12)
    R, p = transform(messages["/tf_static"][0][1], "world", "target")      # the YAML's X_WO: the origin
    np.testing.assert_allclose(R, np.eye(3), atol=1e-15)
    np.testing.assert_allclose(p, 0.0, atol=1e-15)
    for k, (_, twist) in enumerate(messages["/servo/twist"]):
        assert twist.header.frame_id == "camera"
        v, w = twist.twist.linear, twist.twist.angular
        assert [v.x, v.y, v.z, w.x, w.y, w.z] == [float(log[c][k]) for c in ("vx", "vy", "vz", "wx", "wy", "wz")]


def test_robot_images_are_the_recorded_frames(robot_run):
    result, _, (messages, _), frames = robot_run
    images = messages["/camera/image_raw"]
    assert [t for t, _ in images] == [round(t * 1e9) for t in frames.times] == [round(t * 1e9) for t in result.log["t"]]
    assert [stamp(m.header) for _, m in images] == [round(t * 1e9) for t in frames.image_times]
    assert [stamp(m.header) for _, m in messages["/camera/camera_info"]] == [stamp(m.header) for _, m in images]
    for _, m in images:
        assert (m.width, m.height, m.encoding, m.step, m.is_bigendian, m.header.frame_id) == \
            (640, 480, "rgb8", 1920, 0, "camera")
    k = len(images) // 2
    pixels = np.asarray(images[k][1].data, dtype=np.uint8).reshape(480, 640, 3)
    np.testing.assert_array_equal(pixels, frames.images[k])
    assert pixels.std() > 10                                       # a rendered scene, not a blank


def test_robot_transform_tree_against_forward_kinematics(robot_run):
    result, _, (messages, _), _ = robot_run
    scenario = load_scenario(scenario_path("eye_in_hand_ibvs.yaml"))
    log = result.log
    static = messages["/tf_static"][0][1]
    assert sorted((tf.header.frame_id, tf.child_frame_id) for tf in static.transforms) == \
        [("flange", "camera"), ("world", "base"), ("world", "target")]
    R_FC, p_FC = transform(static, "flange", "camera")
    R_WO, p_WO = transform(static, "world", "target")
    np.testing.assert_allclose(p_WO, [0.55, 0.0, 0.2005], atol=1e-12)
    np.testing.assert_allclose(R_WO, [[0, 1, 0], [-1, 0, 0], [0, 0, 1]], atol=1e-12)    # -90 deg about z
    np.testing.assert_allclose(transform(static, "world", "base")[0], np.eye(3), atol=1e-15)
    for k in (0, len(log["t"]) // 2, len(log["t"]) - 1):
        tfs = messages["/tf"][k][1]
        assert [(tf.header.frame_id, tf.child_frame_id) for tf in tfs.transforms] == [("world", "flange")]
        R_WF, p_WF = transform(tfs, "world", "flange")
        X_WC = builders.camera_pose_at(scenario, [log[f"q{i}"][k] for i in range(6)])   # FK of the logged q
        np.testing.assert_allclose(R_WF @ R_FC, X_WC.rotation().matrix(), atol=1e-9)
        np.testing.assert_allclose(R_WF @ p_FC + p_WF, X_WC.translation(), atol=1e-9)


def test_robot_joint_states_and_command(robot_run):
    result, _, (messages, _), _ = robot_run
    log = result.log
    for k, (_, js) in enumerate(messages["/joint_states"]):
        assert list(js.position) == [float(log[f"q{i}"][k]) for i in range(6)]
        assert list(js.velocity) == [float(log[f"qdot{i}"][k]) for i in range(6)]
        assert len(set(js.name)) == 6 and all(js.name)                # the model's joint names
    for k, (_, twist) in enumerate(messages["/servo/twist_command"]):
        v, w = twist.twist.linear, twist.twist.angular
        assert [v.x, v.y, v.z, w.x, w.y, w.z] == [float(log[f"cmd_{c}"][k]) for c in ("vx", "vy", "vz", "wx", "wy", "wz")]


def test_the_bag_file_is_plain_ros2_mcap(robot_run):
    """Read by the reference MCAP reader, not rosbags: profile ros2, the standard type names as
    ros2msg schemas, cdr messages, zstd chunks (rosbag2's MCAP plugin reads them; the frames
    compress well below their raw size); decoded by mcap-ros2-support when it is installed."""
    mcap_reader = pytest.importorskip("mcap.reader", reason="the interop extra (mcap) is not installed")
    result, path, (messages, _), frames = robot_run
    file = os.path.join(path, "run_bag.mcap")
    with open(file, "rb") as f:
        reader = mcap_reader.make_reader(f)
        assert reader.get_header().profile == "ros2"
        summary = reader.get_summary()
    channels = {c.topic: (summary.schemas[c.schema_id].name, summary.schemas[c.schema_id].encoding,
                          c.message_encoding, summary.statistics.channel_message_counts[c.id])
                for c in summary.channels.values()}
    assert channels == {t: (ROBOT[t], "ros2msg", "cdr", len(v)) for t, v in messages.items()}
    assert {chunk.compression for chunk in summary.chunk_indexes} == {"zstd"}
    assert os.path.getsize(file) < 0.2 * sum(image.nbytes for image in frames.images)
    try:
        from mcap_ros2.decoder import DecoderFactory
    except ImportError:
        return
    with open(file, "rb") as f:
        decoded = [m for _, _, _, m in mcap_reader.make_reader(f, decoder_factories=[DecoderFactory()])
                   .iter_decoded_messages(topics=["/camera/image_raw"])]
    assert len(decoded) == len(frames)
    np.testing.assert_array_equal(np.frombuffer(decoded[-1].data, np.uint8).reshape(480, 640, 3), frames.images[-1])


# --- metadata.yaml against the rosbag2 metadata format (version 8) ---------------------------------
QOS_KEYS = {"history": int, "depth": int, "reliability": int, "durability": int, "deadline": dict,
            "lifespan": dict, "liveliness": int, "liveliness_lease_duration": dict,
            "avoid_ros_namespace_conventions": bool}


def check_metadata(path, messages, storage):
    """Assert the rosbag2 metadata keys and their types, and that they describe the bag."""
    with open(os.path.join(path, "metadata.yaml"), encoding="utf-8") as f:
        doc = yaml.safe_load(f)
    info = doc["rosbag2_bagfile_information"]
    assert info["version"] == 8 and type(info["version"]) is int
    assert info["storage_identifier"] == storage
    files = info["relative_file_paths"]
    assert isinstance(files, list) and all(isinstance(f, str) for f in files)
    assert all(os.path.isfile(os.path.join(path, f)) for f in files)
    times = sorted(t for v in messages.values() for t, _ in v)
    assert type(info["duration"]["nanoseconds"]) is int and info["duration"]["nanoseconds"] == times[-1] - times[0]
    assert type(info["starting_time"]["nanoseconds_since_epoch"]) is int
    assert info["starting_time"]["nanoseconds_since_epoch"] == times[0]
    assert type(info["message_count"]) is int and info["message_count"] == len(times)
    assert info["compression_format"] == "" and info["compression_mode"] == ""
    assert isinstance(info["custom_data"], dict) and info["custom_data"]["status"] == "not_converged"
    topics = {}
    for entry in info["topics_with_message_count"]:
        meta = entry["topic_metadata"]
        assert type(entry["message_count"]) is int
        assert isinstance(meta["name"], str) and isinstance(meta["type"], str)
        assert meta["serialization_format"] == "cdr"
        assert meta["type_description_hash"].startswith("RIHS01_")
        profiles = yaml.safe_load(meta["offered_qos_profiles"])      # version 8: a YAML string
        assert isinstance(meta["offered_qos_profiles"], str) and isinstance(profiles, list) and len(profiles) == 1
        for key, kind in QOS_KEYS.items():
            assert type(profiles[0][key]) is kind, (meta["name"], key)
        for key in ("deadline", "lifespan", "liveliness_lease_duration"):
            assert set(profiles[0][key]) == {"sec", "nsec"}
        topics[meta["name"]] = (meta["type"], entry["message_count"], profiles[0])
    assert {t: (ty, n) for t, (ty, n, _) in topics.items()} == \
        {t: (STORE_TYPES[t], len(v)) for t, v in messages.items()}
    assert topics["/tf_static"][2]["durability"] == 1 and topics["/tf_static"][2]["depth"] == 1  # transient local
    assert topics["/tf"][2]["durability"] == 2 and topics["/tf"][2]["reliability"] == 1          # volatile, reliable
    return info


STORE_TYPES = rosbag_recording.TYPES


@pytest.mark.parametrize("which", ["free_run", "robot_run"])
def test_metadata_file_follows_the_rosbag2_format(request, which):
    _, path, (messages, _), _ = request.getfixturevalue(which)
    info = check_metadata(path, messages, "mcap")
    assert info["relative_file_paths"] == ["run_bag.mcap"]


def test_sqlite3_storage(tmp_path):
    result, path, (messages, types), _ = _recorded(tmp_path, "ibvs_four_points.yaml", 8, storage="sqlite3")
    assert types == FREE
    assert sorted(os.listdir(path)) == ["metadata.yaml", "run_bag.db3"]
    assert [t for t, _ in messages["/servo/twist"]] == [round(t * 1e9) for t in result.log["t"]]
    check_metadata(path, messages, "sqlite3")


# --- the command line and its hostile cases -----------------------------------------------------
def run_cli(*args):
    return cli.main(["run", scenario_path("ibvs_four_points.yaml"), "--set", "stop.max_steps=5", "--quiet", *args])


def test_cli_writes_and_replaces_an_earlier_bag(tmp_path, capsys):
    path = tmp_path / "sub" / "bag"                    # a missing folder is made
    assert run_cli("--rosbag", str(path)) == 1
    out = capsys.readouterr().out
    assert f"ROS 2 bag in   {path}/ (mcap;" in out and "/servo/twist" in out
    assert run_cli("--rosbag", str(path), "--set", "stop.max_steps=6") == 1          # replaced
    messages, _ = read(str(path))
    assert len(messages["/tf"]) == 6
    assert sorted(os.listdir(path.parent)) == ["bag"]                               # nothing staged left
    (tmp_path / "empty").mkdir()                                                    # an empty folder is taken
    assert run_cli("--rosbag", str(tmp_path / "empty"), "--rosbag-storage", "sqlite3") == 1
    assert sorted(os.listdir(tmp_path / "empty")) == ["empty.db3", "metadata.yaml"]


def _refused(capsys, *args, words):
    code = run_cli(*args)
    err = capsys.readouterr().err
    assert code == 2, err
    assert "Traceback" not in err
    for word in words:
        assert word in err, (word, err)
    return err


@pytest.mark.parametrize("case", ["not a bag", "a file", "a link", "inside --out", "empty name"])
def test_unusable_bag_paths(tmp_path, capsys, case):
    extra = []
    if case == "not a bag":
        path = tmp_path / "notes"
        path.mkdir()
        (path / "mine.txt").write_text("my notes")
        words = ["is not a ROS 2 bag"]
    elif case == "a file":
        path = tmp_path / "file"
        path.write_text("mine")
        words = ["is a file"]
    elif case == "a link":
        real = tmp_path / "real"
        real.mkdir()
        path = tmp_path / "link"
        path.symlink_to(real)
        words = ["symbolic link"]
    elif case == "inside --out":
        path, words, extra = tmp_path / "out" / "bag", ["inside --out"], ["--out", str(tmp_path / "out")]
    else:
        path, words = "", ["give a folder name"]
    before = sorted(os.listdir(tmp_path))
    _refused(capsys, "--rosbag", str(path), *extra, words=["--rosbag", *words, str(path)])
    assert sorted(os.listdir(tmp_path)) == before                  # refused before anything is written
    if case == "not a bag":
        assert os.listdir(path) == ["mine.txt"] and (path / "mine.txt").read_text() == "my notes"
    if case == "a link":
        assert os.path.islink(path) and os.listdir(tmp_path / "real") == []


def test_bad_storage_is_refused(tmp_path, capsys):
    with pytest.raises(SystemExit) as exit_:                       # argparse's choices: exit 2
        run_cli("--rosbag", str(tmp_path / "bag"), "--rosbag-storage", "zip")
    err = capsys.readouterr().err
    assert exit_.value.code == 2 and "--rosbag-storage" in err and "Traceback" not in err
    assert not (tmp_path / "bag").exists()


def test_a_failed_write_leaves_the_earlier_bag(tmp_path, capsys, monkeypatch):
    path = tmp_path / "bag"
    assert run_cli("--rosbag", str(path)) == 1
    earlier = (path / "metadata.yaml").read_text()
    capsys.readouterr()

    def full_disk(*args, **kwargs):
        raise OSError(28, "No space left on device")
    monkeypatch.setattr(rosbag_recording, "write_rosbag", full_disk)
    _refused(capsys, "--rosbag", str(path), "--set", "stop.max_steps=3",
             words=["--rosbag", str(path), "No space left on device", "untouched"])
    assert (path / "metadata.yaml").read_text() == earlier
    assert sorted(os.listdir(tmp_path)) == ["bag"]


def test_without_the_interop_extra(tmp_path, capsys, monkeypatch):
    monkeypatch.setitem(sys.modules, "rosbags.rosbag2", None)        # import rosbags.rosbag2 raises ImportError
    out = tmp_path / "out"
    err = _refused(capsys, "--rosbag", str(tmp_path / "bag"), "--out", str(out),
                   words=["--rosbag", "interop", 'pip install ".[interop]"', "rosbags"])
    assert "Traceback" not in err
    assert not out.exists() and not (tmp_path / "bag").exists()      # checked before simulating
