"""The recordings ``drake-vs replay`` reads: an MCAP file (``drake-vs run --record``: Foxglove's
RawImage and CameraCalibration), a ROS 2 bag (sensor_msgs/Image and CameraInfo, with
``rosbags``), a folder of images or a video file with a calibration YAML (OpenCV's
``cv2.FileStorage`` format or ROS's camera_info YAML).  Each gives a :class:`Recording`; a
recording that cannot be used raises :class:`ReplayError` naming the file, topic or key."""
from __future__ import annotations

import dataclasses
import os
from pathlib import Path

import cv2
import numpy as np
import yaml

from drake_vs.app.errors import ScenarioError
from drake_vs.app.replay.protobuf import DecodeError, Schema
from drake_vs.core.camera import CameraIntrinsics

IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg")
INSTALL = 'pip install ".[interop]" (from the repository) or pip install "drake-vs[interop]"'
#: the encodings read, as (channels, the cv2 conversion to RGB or None)
ENCODINGS = {"rgb8": (3, None), "bgr8": (3, cv2.COLOR_BGR2RGB), "rgba8": (4, cv2.COLOR_RGBA2RGB),
             "bgra8": (4, cv2.COLOR_BGRA2RGB), "mono8": (1, cv2.COLOR_GRAY2RGB)}


class ReplayError(ScenarioError):
    """The recording (or a replay flag) cannot be used; the message names the file, topic or key."""


@dataclasses.dataclass
class Recording:
    """Frames (capture time s, RGB uint8 (H, W, 3)) sorted by time, the camera they were
    taken with, and what reading found: ``out_of_order`` frames (stored after a later one:
    sorted back), ``duplicates`` (a second frame at a time already seen: dropped),
    ``without_calibration`` (frames before the first calibration message: replayed with
    it), and ``delay`` (s, capture to use, when the recording says; else None)."""
    kind: str
    source: str
    frames: list
    camera: CameraIntrinsics
    out_of_order: int = 0
    duplicates: int = 0
    without_calibration: int = 0
    delay: float | None = None

    @property
    def times(self) -> np.ndarray:
        return np.array([t for t, _ in self.frames], dtype=float)


def _sorted_frames(stamped: list) -> tuple[list, int, int]:
    """(frames sorted by time with duplicate times dropped, out of order, duplicates)."""
    late = sum(1 for a, b in zip(stamped, stamped[1:]) if b[0] < a[0])
    frames, seen = [], set()
    for t, image in sorted(stamped, key=lambda f: f[0]):
        if t in seen:
            continue
        seen.add(t)
        frames.append((t, image))
    return frames, late, len(stamped) - len(frames)


def check_size(frames: list, camera: CameraIntrinsics, where: str, keys: str) -> None:
    """ReplayError unless every frame has the calibration's size (``keys``: its size keys)."""
    sizes = sorted({image.shape[1::-1] for _, image in frames})
    if len(sizes) > 1:
        raise ReplayError(f"{where}: the images are not all one size ({', '.join(f'{w}x{h}' for w, h in sizes)})")
    if sizes and tuple(sizes[0]) != (camera.width, camera.height):
        w, h = sizes[0]
        raise ReplayError(f"{where}: the calibration is for {camera.width}x{camera.height} images ({keys}) "
                          f"but the images are {w}x{h}; give the calibration of this camera at this resolution")


def _camera(width, height, K, D, where: str) -> CameraIntrinsics:
    K = np.asarray(K, dtype=float).reshape(-1)
    D = [float(d) for d in np.asarray(D if D is not None else [], dtype=float).reshape(-1)]
    if K.size != 9 or not np.isfinite(K).all() or K[0] <= 0 or K[4] <= 0:
        raise ReplayError(f"{where}: the camera matrix must be 3x3 with positive fx, fy (got {K.tolist()})")
    try:
        width, height = int(width), int(height)
    except (TypeError, ValueError):
        raise ReplayError(f"{where}: image_width / image_height must be whole pixels, got "
                          f"{width!r} x {height!r}") from None
    if width <= 0 or height <= 0:
        raise ReplayError(f"{where}: image_width / image_height must be positive, got {width}x{height}")
    if len(D) not in (0, 4, 5, 8) or not all(np.isfinite(D)) or any(D[5:]):
        raise ReplayError(f"{where}: distortion_coefficients must be 4 or 5 finite numbers (plumb_bob: "
                          f"k1, k2, p1, p2, k3), got {D}")
    D = (D + [0.0] * 5)[:5]
    try:
        return CameraIntrinsics(width, height, K[0], K[4], K[2], K[5], distortion=tuple(D))
    except ValueError as ex:
        raise ReplayError(f"{where}: {ex}") from None


# --- calibration YAML -----------------------------------------------------------------------------
def read_calibration(path: str) -> CameraIntrinsics:
    """The camera of a calibration YAML: OpenCV's ``cv2.FileStorage`` file (``%YAML:1.0``;
    camera_matrix, distortion_coefficients as !!opencv-matrix) or ROS's camera_info YAML
    (camera_matrix.data, distortion_coefficients.data); both with image_width, image_height."""
    where = f"--calibration {path}"
    try:
        with open(path, encoding="utf-8", errors="replace") as f:
            text = f.read()
    except OSError as ex:
        raise ReplayError(f"{where}: cannot read the file ({ex.strerror})") from None
    if text.lstrip().startswith("%YAML"):
        return _opencv_calibration(path, where)
    try:
        doc = yaml.safe_load(text)
    except yaml.YAMLError as ex:
        raise ReplayError(f"{where}: not a YAML file ({str(ex).splitlines()[0]})") from None
    if not isinstance(doc, dict):
        raise ReplayError(f"{where}: not a calibration (a mapping with camera_matrix, image_width, image_height)")
    for key in ("camera_matrix", "image_width", "image_height"):
        if key not in doc:
            raise ReplayError(f"{where}: no '{key}' key (OpenCV's or ROS's camera calibration YAML)")

    def data(key):
        value = doc.get(key)
        if value is None:
            return None
        value = value.get("data") if isinstance(value, dict) else value
        try:
            return np.asarray(value, dtype=float)
        except (TypeError, ValueError):
            raise ReplayError(f"{where}: {key}.data must be a list of numbers") from None
    return _camera(doc["image_width"], doc["image_height"], data("camera_matrix"),
                   data("distortion_coefficients"), where)


def _opencv_calibration(path: str, where: str) -> CameraIntrinsics:
    try:
        fs = cv2.FileStorage(path, cv2.FILE_STORAGE_READ)
    except cv2.error as ex:
        raise ReplayError(f"{where}: not an OpenCV FileStorage YAML ({ex.err})") from None
    try:
        nodes = {k: fs.getNode(k) for k in ("camera_matrix", "distortion_coefficients", "image_width",
                                              "image_height")}
        for key in ("camera_matrix", "image_width", "image_height"):
            if nodes[key].empty():
                raise ReplayError(f"{where}: no '{key}' key (OpenCV's or ROS's camera calibration YAML)")
        K = nodes["camera_matrix"].mat()
        D = None if nodes["distortion_coefficients"].empty() else nodes["distortion_coefficients"].mat()
        if K is None:
            raise ReplayError(f"{where}: camera_matrix is not an !!opencv-matrix")
        return _camera(nodes["image_width"].real(), nodes["image_height"].real(), K, D, where)
    finally:
        fs.release()


# --- folder and video ------------------------------------------------------------------------------
def read_folder(path: str, camera: CameraIntrinsics, fps: float, calibration: str) -> Recording:
    """The images of folder ``path`` (png / jpg, sorted by name) at k / ``fps`` s."""
    names = sorted(n for n in os.listdir(path) if n.lower().endswith(IMAGE_SUFFIXES))
    if not names:
        raise ReplayError(f"{path}: no images in the folder (png or jpg)")
    frames = []
    for k, name in enumerate(names):
        image = cv2.imread(os.path.join(path, name), cv2.IMREAD_COLOR)
        if image is None:
            raise ReplayError(f"{os.path.join(path, name)}: cannot read the image (not a png / jpg, or corrupt)")
        frames.append((k / fps, cv2.cvtColor(image, cv2.COLOR_BGR2RGB)))
    check_size(frames, camera, path, f"--calibration {calibration}: image_width, image_height")
    return Recording("folder", path, frames, camera)


def read_video(path: str, camera: CameraIntrinsics, fps: float | None, calibration: str) -> Recording:
    """The frames of video file ``path`` at k / fps s (``fps``: the video's own when None)."""
    capture = cv2.VideoCapture(path)
    try:
        if not capture.isOpened():
            raise ReplayError(f"{path}: cannot open the video (not a video file OpenCV reads, or corrupt)")
        rate = fps or capture.get(cv2.CAP_PROP_FPS)
        if not rate or not np.isfinite(rate) or rate <= 0:
            raise ReplayError(f"{path}: the video does not say its frame rate; give --fps")
        frames = []
        while True:
            ok, image = capture.read()
            if not ok:
                break
            frames.append((len(frames) / rate, cv2.cvtColor(image, cv2.COLOR_BGR2RGB)))
    finally:
        capture.release()
    if not frames:
        raise ReplayError(f"{path}: the video holds no frame OpenCV can decode")
    check_size(frames, camera, path, f"--calibration {calibration}: image_width, image_height")
    return Recording("video", path, frames, camera)


# --- MCAP ------------------------------------------------------------------------------------------
def read_mcap(path: str, image_topic: str = "/camera/image",
              info_topic: str = "/camera/calibration") -> Recording:
    """The RawImage frames of ``image_topic`` (stamped with their ``timestamp``, the capture
    time) and the first CameraCalibration of ``info_topic`` in MCAP file ``path``."""
    try:
        from mcap.reader import make_reader
    except ImportError as ex:
        raise ReplayError(f"replay of an MCAP file needs the 'interop' extra (mcap: {ex}): {INSTALL}") from None
    images, calibrations, topics, schemas = [], [], set(), {}
    try:
        with open(path, "rb") as f:
            reader = make_reader(f)
            for schema, channel, message in reader.iter_messages(topics=None, log_time_order=False):
                topics.add(channel.topic)
                if channel.topic not in (image_topic, info_topic):
                    continue
                want = "foxglove.RawImage" if channel.topic == image_topic else "foxglove.CameraCalibration"
                if schema is None or schema.name != want or schema.encoding != "protobuf":
                    got = "no schema" if schema is None else f"{schema.name} ({schema.encoding})"
                    raise ReplayError(f"{path}: topic {channel.topic} carries {got}, not {want} (protobuf)")
                if schema.id not in schemas:
                    schemas[schema.id] = Schema(schema.data)
                value = schemas[schema.id].decode(want, message.data)
                (images if channel.topic == image_topic else calibrations).append((message.log_time, value))
    except OSError as ex:
        raise ReplayError(f"{path}: cannot read the file ({ex.strerror})") from None
    except ReplayError:
        raise
    except DecodeError as ex:
        raise ReplayError(f"{path}: a message does not decode ({ex}); the file is corrupt") from None
    except Exception as ex:     # noqa: BLE001 - the mcap reader's errors have no common base class
        raise ReplayError(f"{path}: not a readable MCAP file, truncated or corrupt "
                          f"({type(ex).__name__}: {ex})") from None
    for topic, found in ((image_topic, images), (info_topic, calibrations)):
        if not found:
            flag = "--image-topic" if topic == image_topic else "--info-topic"
            raise ReplayError(f"{path}: no messages on topic {topic} ({flag}); the file has "
                              f"{', '.join(sorted(topics)) or 'no topics'}")
    first_info, info = min(calibrations, key=lambda c: c[0])
    camera = _camera(info.get("width", 0), info.get("height", 0), info.get("K", []), info.get("D", []),
                     f"{path}: topic {info_topic}")
    stamped, delays = [], []
    for log_time, msg in images:
        stamped.append((_stamp(msg, log_time), _pixels(msg, path, image_topic)))
        delays.append(log_time * 1e-9 - stamped[-1][0])
    frames, late, dup = _sorted_frames(stamped)
    check_size(frames, camera, f"{path}: topic {image_topic}", f"topic {info_topic}: width, height")
    early = sum(1 for log_time, _ in images if log_time < first_info)
    delay = float(np.median(delays)) if delays else None
    return Recording("mcap", path, frames, camera, out_of_order=late, duplicates=dup,
                     without_calibration=early, delay=delay)


def _stamp(msg: dict, log_time: int) -> float:
    """The message's ``timestamp`` in s (its log time where it has none)."""
    t = msg.get("timestamp")
    if not t:
        return log_time * 1e-9
    return t.get("sec", t.get("seconds", 0)) + t.get("nsec", t.get("nanos", 0)) * 1e-9


def _pixels(msg: dict, path: str, topic: str) -> np.ndarray:
    """An RGB (H, W, 3) array of a RawImage / sensor_msgs Image dict, or ReplayError."""
    encoding = msg.get("encoding", "")
    if encoding not in ENCODINGS:
        raise ReplayError(f"{path}: topic {topic} has images in encoding '{encoding}'; replay reads "
                          f"{', '.join(ENCODINGS)}")
    channels, conversion = ENCODINGS[encoding]
    w, h = int(msg.get("width", 0)), int(msg.get("height", 0))
    step = int(msg.get("step", w * channels))
    data = msg.get("data", b"")
    if w <= 0 or h <= 0 or step < w * channels or len(data) < step * h:
        raise ReplayError(f"{path}: topic {topic} has a {w}x{h} {encoding} image with {len(data)} bytes "
                          f"(step {step}); the image is cut short")
    rows = np.frombuffer(bytes(data[:step * h]), dtype=np.uint8).reshape(h, step)
    image = rows[:, :w * channels].reshape(h, w, channels)
    if conversion is None:
        return image.copy()
    return cv2.cvtColor(np.ascontiguousarray(image.squeeze()), conversion)


# --- ROS 2 bag -------------------------------------------------------------------------------------
def read_rosbag(path: str, image_topic: str, info_topic: str) -> Recording:
    """The sensor_msgs/Image frames of ``image_topic`` (stamped with header.stamp) and the
    first sensor_msgs/CameraInfo of ``info_topic`` in the ROS 2 bag folder ``path``."""
    try:
        from rosbags.highlevel import AnyReader
    except ImportError as ex:
        raise ReplayError(f"replay of a ROS 2 bag needs the 'interop' extra (rosbags: {ex}): {INSTALL}") from None
    images, infos = [], []
    try:
        with AnyReader([Path(path)]) as reader:
            topics = {c.topic: c.msgtype for c in reader.connections}
            for topic, want, flag in ((image_topic, "sensor_msgs/msg/Image", "--image-topic"),
                                      (info_topic, "sensor_msgs/msg/CameraInfo", "--info-topic")):
                if topic not in topics:
                    raise ReplayError(f"{path}: no topic {topic} ({flag}); the bag has "
                                      f"{', '.join(sorted(topics)) or 'no topics'}")
                if topics[topic] != want:
                    raise ReplayError(f"{path}: topic {topic} carries {topics[topic]}, not {want}")
            wanted = [c for c in reader.connections if c.topic in (image_topic, info_topic)]
            for connection, log_time, raw in reader.messages(connections=wanted):
                msg = reader.deserialize(raw, connection.msgtype)
                (images if connection.topic == image_topic else infos).append((log_time, msg))
    except ReplayError:
        raise
    except Exception as ex:     # noqa: BLE001 - rosbags' errors: missing metadata, corrupt storage, ...
        raise ReplayError(f"{path}: not a readable ROS 2 bag ({type(ex).__name__}: {ex})") from None
    for topic, found, flag in ((image_topic, images, "--image-topic"), (info_topic, infos, "--info-topic")):
        if not found:
            raise ReplayError(f"{path}: no messages on topic {topic} ({flag})")
    first_info, info = min(infos, key=lambda c: c[0])
    camera = _camera(info.width, info.height, info.k, info.d, f"{path}: topic {info_topic}")
    stamped, delays = [], []
    for log_time, msg in images:
        t = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
        as_dict = dict(encoding=msg.encoding, width=msg.width, height=msg.height, step=msg.step,
                       data=msg.data.tobytes())
        stamped.append((t, _pixels(as_dict, path, image_topic)))
        delays.append(log_time * 1e-9 - t)
    frames, late, dup = _sorted_frames(stamped)
    check_size(frames, camera, f"{path}: topic {image_topic}", f"topic {info_topic}: width, height")
    early = sum(1 for log_time, _ in images if log_time < first_info)
    return Recording("rosbag", path, frames, camera, out_of_order=late, duplicates=dup,
                     without_calibration=early, delay=float(np.median(delays)))


__all__ = ["ReplayError", "Recording", "check_size", "read_calibration", "read_folder", "read_mcap",
           "read_rosbag", "read_video"]
