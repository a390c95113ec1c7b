"""``drake-vs run SCENARIO --rosbag DIR``: the run as a ROS 2 bag (rosbag2 format version 8,
as ROS 2 Jazzy's ``ros2 bag record`` writes it) in standard message types, written with
``rosbags`` (the ``interop`` extra: pure Python, no ROS installation).  Storage: MCAP
(``DIR/DIR.mcap``, the default; zstd chunks, as rosbag2's MCAP plugin reads) or SQLite3
(``DIR/DIR.db3``, uncompressed: 0.92 MB a frame); ``DIR/metadata.yaml`` lists
the topics with their types, ``cdr`` serialization, offered QoS profiles and counts.

Written after the run from its log, summary and the robot camera's frames (the streams of
:mod:`~drake_vs.app.output.recorded_streams`, the same as ``--record``'s).  A message's bag
timestamp is the simulation time in ns of the servo step it belongs to (the epoch is the
run's start); its header stamp is the same instant, except for images and their camera
info, stamped with the frame's capture time.

=======================  ==============================  ===================================
topic                    type                            messages
=======================  ==============================  ===================================
/camera/image_raw        sensor_msgs/msg/Image (rgb8)    robot: one per kept frame, at the
                                                         servo step that used it (30 Hz in
                                                         the shipped scenarios); free-flying
                                                         and photometric: no topic
/camera/camera_info      sensor_msgs/msg/CameraInfo      one per image, with its header; no
                                                         image: one at the first step; K, P,
                                                         R, D (plumb_bob), the camera's size
/tf                      tf2_msgs/msg/TFMessage          one per log row, the moving frames:
                                                         world->camera (free-flying);
                                                         world->flange (robot); world->target
                                                         for a moving target
/tf_static               tf2_msgs/msg/TFMessage          one, at the first step (QoS
                                                         transient local): world->target;
                                                         robot: world->base, flange->camera;
                                                         eye-to-hand: world->camera,
                                                         flange->target (the tag)
/servo/twist             geometry_msgs/msg/TwistStamped  one per log row: vx..wz, frame
                                                         camera, m/s, rad/s
/servo/twist_command     geometry_msgs/msg/TwistStamped  robot: one per log row: cmd_vx..cmd_wz
                                                         (what the safety layer passes on)
/joint_states            sensor_msgs/msg/JointState      robot: one per log row (the joint
                                                         loop decimated to the servo rate, as
                                                         in log.csv): the joints' names, q, qdot
/rosout                  rcl_interfaces/msg/Log          one, at the last step: the summary's
                                                         message; INFO converged, WARN not
                                                         converged / wall time, ERROR otherwise
=======================  ==============================  ===================================

frame_ids: world, base, flange, camera, target.  ``metadata.yaml``'s ``custom_data`` holds
the scenario's name, the servo period, the status and the frames' stride.
"""
from __future__ import annotations

import os

import numpy as np
import yaml

from drake_vs.app.output import recorded_streams as streams
from drake_vs.app.output.mcap_recording import INSTALL, Recording
from drake_vs.app.output.recorded_streams import RecordError

#: the storages ``--rosbag-storage`` takes (rosbags writes both)
STORAGES = ("mcap", "sqlite3")
#: the rosbag2 metadata version written (ROS 2 Jazzy's: offered QoS profiles as a YAML string)
BAG_VERSION = 8
#: rcl_interfaces/msg/Log's levels
LOG_LEVELS = {"info": 20, "warning": 30, "error": 40}

TYPES = {"/camera/image_raw": "sensor_msgs/msg/Image", "/camera/camera_info": "sensor_msgs/msg/CameraInfo",
         "/tf": "tf2_msgs/msg/TFMessage", "/tf_static": "tf2_msgs/msg/TFMessage",
         "/servo/twist": "geometry_msgs/msg/TwistStamped", "/servo/twist_command": "geometry_msgs/msg/TwistStamped",
         "/joint_states": "sensor_msgs/msg/JointState", "/rosout": "rcl_interfaces/msg/Log"}


def require_rosbags():
    """rosbags' ``rosbag2`` and ``typesys`` modules and its QoS types, or RecordError naming the
    interop extra."""
    try:
        import rosbags.interfaces as interfaces
        import rosbags.rosbag2 as rosbag2
        import rosbags.typesys as typesys
        return rosbag2, typesys, interfaces
    except ImportError as ex:
        raise RecordError(f"--rosbag needs the 'interop' extra (rosbags: {ex}): {INSTALL}") from None


def is_bag(path: str) -> bool:
    """Whether the folder ``path`` holds a rosbag2 ``metadata.yaml``."""
    try:
        with open(os.path.join(path, "metadata.yaml"), encoding="utf-8") as f:
            meta = yaml.safe_load(f)
    except (OSError, UnicodeDecodeError, yaml.YAMLError):
        return False
    return isinstance(meta, dict) and isinstance(meta.get("rosbag2_bagfile_information"), dict)


def check_bag_path(path: str, out_dir: str | None = None) -> str:
    """The absolute path of a usable ``--rosbag`` folder, or RecordError naming ``--rosbag``:
    not a link, a file or a folder holding something else than a bag (an empty folder is
    taken); not inside ``--out``."""
    full = streams.check_output_path(path, out_dir, "--rosbag", "folder name")
    if os.path.lexists(full):
        if not os.path.isdir(full):
            raise RecordError(f"--rosbag {path}: is a file; give a folder name (e.g. run_bag)")
        try:
            empty = not os.listdir(full)
        except OSError as ex:
            raise RecordError(f"--rosbag {path}: cannot read the folder ({ex.strerror})") from None
        if not empty and not is_bag(full):
            raise RecordError(f"--rosbag {path}: exists and is not a ROS 2 bag (no rosbag2 metadata.yaml); "
                              "drake-vs replaces only a bag (give a new name)")
    return full


def staged_bag(path: str, out_dir: str | None = None):
    """A context yielding a path (not there yet) beside ``path`` to write the bag folder at;
    on success the bag replaces ``path``, on any exception ``path`` is left as it was
    (:func:`~drake_vs.app.output.recorded_streams.staged_output`)."""
    return streams.staged_output(check_bag_path(path, out_dir), path, "--rosbag", is_folder=True)


def write_rosbag(path: str, scenario, log: dict, summary: dict, *, frames=None, joint_names=None,
                 storage: str = "mcap") -> Recording:
    """Write the run as a ROS 2 bag at ``path`` (a folder rosbags creates; topics: the module's
    table).  ``scenario``, ``log``, ``summary``, ``frames``, ``joint_names``: as
    :func:`~drake_vs.app.output.mcap_recording.write_mcap`'s; ``storage``: ``mcap`` or
    ``sqlite3``.  OSError on a write failure."""
    if storage not in STORAGES:
        raise RecordError(f"--rosbag-storage {storage}: not one of {', '.join(STORAGES)}")
    rosbag2, typesys, interfaces = require_rosbags()
    store = typesys.get_typestore(typesys.Stores.ROS2_JAZZY)
    plugin = {"mcap": rosbag2.StoragePlugin.MCAP, "sqlite3": rosbag2.StoragePlugin.SQLITE3}[storage]
    counts: dict[str, int] = {}
    try:
        writer = rosbag2.Writer(path, version=BAG_VERSION, storage_plugin=plugin)
        if storage == "mcap":        # zstd chunks, read by any MCAP reader (metadata: no bag compression)
            writer.set_compression(rosbag2.CompressionMode.STORAGE, rosbag2.CompressionFormat.ZSTD)
        for key, value in streams.run_metadata(scenario, summary, frames).items():
            writer.set_custom_data(key, value)
        with writer:
            _write(writer, store, _profiles(interfaces), scenario, log, summary, frames, joint_names, counts)
    except rosbag2.WriterError as ex:            # e.g. the folder is there already
        raise RecordError(f"--rosbag {path}: {ex}") from None
    return Recording(path=path, messages=counts)


def _profiles(i) -> dict[str, object]:
    """The offered QoS per topic: rclcpp's default (reliable, volatile, keep last 10); /tf_static
    as tf2's static broadcaster (transient local, depth 1); /rosout as rcl's (transient local, 1000)."""
    zero = i.QosTime(sec=0, nsec=0)

    def qos(depth, durability):
        return i.Qos(history=i.QosHistory.KEEP_LAST, depth=depth, reliability=i.QosReliability.RELIABLE,
                     durability=durability, deadline=zero, lifespan=zero, liveliness=i.QosLiveliness.AUTOMATIC,
                     liveliness_lease_duration=zero, avoid_ros_namespace_conventions=False)
    return {"default": qos(10, i.QosDurability.VOLATILE), "/tf_static": qos(1, i.QosDurability.TRANSIENT_LOCAL),
            "/rosout": qos(1000, i.QosDurability.TRANSIENT_LOCAL)}


def _write(writer, store, profiles, scenario, log, summary, frames, joint_names, counts) -> None:
    T = store.types
    connections: dict[str, object] = {}

    def emit(topic, message, t_ns):
        if topic not in connections:
            connections[topic] = writer.add_connection(
                topic, TYPES[topic], typestore=store,
                offered_qos_profiles=[profiles.get(topic, profiles["default"])])
            counts[topic] = 0
        writer.write(connections[topic], int(t_ns), store.serialize_cdr(message, TYPES[topic]))
        counts[topic] += 1

    def header(stamp_ns, frame_id):
        stamp = T["builtin_interfaces/msg/Time"](sec=int(stamp_ns // 1_000_000_000), nanosec=int(stamp_ns % 1_000_000_000))
        return T["std_msgs/msg/Header"](stamp=stamp, frame_id=frame_id)

    def tf_message(transforms, k, stamp_ns):
        V, Q = T["geometry_msgs/msg/Vector3"], T["geometry_msgs/msg/Quaternion"]
        return T["tf2_msgs/msg/TFMessage"](transforms=[T["geometry_msgs/msg/TransformStamped"](
            header=header(stamp_ns, x.parent), child_frame_id=x.child,
            transform=T["geometry_msgs/msg/Transform"](
                translation=V(x=float(x.positions[k, 0]), y=float(x.positions[k, 1]), z=float(x.positions[k, 2])),
                rotation=Q(x=float(x.quaternions[k, 0]), y=float(x.quaternions[k, 1]),
                           z=float(x.quaternions[k, 2]), w=float(x.quaternions[k, 3]))))
            for x in transforms])

    def twist_message(v, stamp_ns):
        V = T["geometry_msgs/msg/Vector3"]
        return T["geometry_msgs/msg/TwistStamped"](header=header(stamp_ns, "camera"), twist=T["geometry_msgs/msg/Twist"](
            linear=V(x=float(v[0]), y=float(v[1]), z=float(v[2])), angular=V(x=float(v[3]), y=float(v[4]), z=float(v[5]))))

    cal = streams.calibration(scenario.camera)
    roi = T["sensor_msgs/msg/RegionOfInterest"](x_offset=0, y_offset=0, height=0, width=0, do_rectify=False)

    def camera_info(stamp_ns):
        return T["sensor_msgs/msg/CameraInfo"](
            header=header(stamp_ns, "camera"), height=cal["height"], width=cal["width"],
            distortion_model=cal["distortion_model"], d=np.array(cal["D"], dtype=np.float64),
            k=np.array(cal["K"], dtype=np.float64), r=np.array(cal["R"], dtype=np.float64),
            p=np.array(cal["P"], dtype=np.float64), binning_x=0, binning_y=0, roi=roi)

    t_ns = streams.log_times_ns(log)
    t0 = int(t_ns[0]) if len(t_ns) else 0
    images = 0
    for image, ti, tc in streams.image_frames(frames):
        h, w = image.shape[:2]
        emit("/camera/image_raw", T["sensor_msgs/msg/Image"](
            header=header(tc, "camera"), height=h, width=w, encoding="rgb8", is_bigendian=0, step=3 * w,
            data=image.reshape(-1)), ti)
        emit("/camera/camera_info", camera_info(tc), ti)
        images += 1
    if not images:
        emit("/camera/camera_info", camera_info(t0), t0)
    tf = streams.transforms(scenario, log)
    fixed, moving = [x for x in tf if x.fixed], [x for x in tf if not x.fixed]
    if fixed:
        emit("/tf_static", tf_message(fixed, 0, t0), t0)
    twist, command = streams.twists(log), streams.twists(log, streams.COMMAND)
    joints = streams.joint_states(log, joint_names)
    for k, tk in enumerate(int(t) for t in t_ns):
        if moving:
            emit("/tf", tf_message(moving, k, tk), tk)
        if twist is not None:
            emit("/servo/twist", twist_message(twist[k], tk), tk)
        if command is not None:
            emit("/servo/twist_command", twist_message(command[k], tk), tk)
        if joints is not None:
            names, q, qdot = joints
            emit("/joint_states", T["sensor_msgs/msg/JointState"](
                header=header(tk, ""), name=list(names), position=np.array(q[k], dtype=np.float64),
                velocity=np.zeros(0) if qdot is None else np.array(qdot[k], dtype=np.float64),
                effort=np.zeros(0)), tk)
    t_end = int(t_ns[-1]) if len(t_ns) else 0
    emit("/rosout", T["rcl_interfaces/msg/Log"](
        stamp=header(t_end, "").stamp, level=LOG_LEVELS[streams.verdict_level(summary)], name="drake_vs",
        msg=str(summary.get("message", "")), file=str(scenario.name or ""), function="run", line=0), t_end)


__all__ = ["BAG_VERSION", "STORAGES", "TYPES", "check_bag_path", "is_bag", "require_rosbags", "staged_bag",
           "write_rosbag"]
