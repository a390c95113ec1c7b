"""``drake-vs run SCENARIO --record run.mcap``: the run as an MCAP file in Foxglove's
well-known schemas (written with foxglove-sdk, the ``interop`` extra), so Foxglove's image,
3D, plot and log panels open it with no set-up.

Written after the run from what the run has (its log, summary and the robot camera's
frames): it does not change the simulation.  Every message's log time is the simulation
time in ns (the epoch is the run's start, so Foxglove shows 1970-01-01); a message's own
``timestamp`` is the same instant except for images and annotations, stamped with the
frame's capture time (so the image panel matches the two).

=====================  =============================  =====================================
topic                  schema                         messages
=====================  =============================  =====================================
/camera/image          foxglove.RawImage (rgb8)       robot: one per kept frame, at the servo
                                                      step that used it (the camera's rate,
                                                      30 Hz in the shipped scenarios); the
                                                      free-flying camera renders no image:
                                                      no topic; photometric: no topic
/camera/calibration    foxglove.CameraCalibration     one, at the first step: K, P, R, D
                                                      (plumb_bob), the camera's size
/camera/annotations    foxglove.ImageAnnotations      one per log row: the current features
                                                      (green points; robot: detected, none
                                                      where not detected), the desired ones
                                                      (magenta) and a line between each pair;
                                                      not for photometric VS (no points)
/tf                    foxglove.FrameTransforms       one per log row: world->camera (the
                                                      log's X_WC), world->target (X_WO; a
                                                      moving target's log position); robot:
                                                      world->base, and world->flange (X_WC
                                                      X_FC^-1), flange->camera in place of
                                                      world->camera; eye-to-hand:
                                                      world->camera (fixed), world->flange,
                                                      flange->target (the tag)
/servo/twist           drake_vs.CameraTwist (JSON)    one per log row: vx..wz, camera frame,
                                                      m/s, rad/s; robot: cmd_vx..cmd_wz
/servo/error           drake_vs.ServoError (JSON)     one per log row: error_norm, the pixel
                                                      error norms, e0..e{m-1}
/robot/joint_states    foxglove.JointStates           robot: one per log row (the 1 kHz joint
                                                      loop decimated to the servo rate, as in
                                                      log.csv): q, qdot
/run/verdict           foxglove.Log                   one, at the last step: the summary's
                                                      message; INFO converged, WARNING not
                                                      converged / wall time, ERROR otherwise
=====================  =============================  =====================================

Not recorded: depth images (the frame recorder keeps colour only) and the arm's other links
(the log has q, not their poses).  The file's metadata record ``drake_vs`` holds
the scenario's name, the servo period, the frames' stride (1: every frame; a run longer than
:data:`RECORD_MAX_BYTES` of frames keeps every other one, then every fourth, ...).
"""
from __future__ import annotations

import contextlib
import dataclasses
import os

import numpy as np

from drake_vs.app.output import recorded_streams as streams
from drake_vs.app.output.recorded_streams import RecordError

#: bytes of camera frames a recorded run keeps in memory (the frame recorder's budget): 1 GiB
#: holds 1165 frames of 640 x 480 RGB, 38.8 s at 30 Hz, before it thins them
RECORD_MAX_BYTES = 2 ** 30

#: the first bytes of every MCAP file: an existing file is replaced only when it starts so
MCAP_MAGIC = b"\x89MCAP0\r\n"

INSTALL = 'pip install ".[interop]" (from the repository) or pip install "drake-vs[interop]"'

TOPICS = ("/camera/image", "/camera/calibration", "/camera/annotations", "/tf", "/servo/twist",
          "/servo/error", "/robot/joint_states", "/run/verdict")

_GREEN, _MAGENTA, _YELLOW = (0.1, 0.9, 0.2, 1.0), (1.0, 0.1, 0.9, 1.0), (1.0, 0.85, 0.1, 0.8)


@dataclasses.dataclass
class Recording:
    """A written recording: its ``path`` and the messages per topic."""
    path: str
    messages: dict[str, int]


def require_foxglove(flag: str = "--record"):
    """foxglove-sdk's ``foxglove``, ``foxglove.channels`` and ``foxglove.messages`` modules, or
    RecordError naming ``flag`` and the interop extra.  Imported when a run records (an optional
    dependency, like the campaign and learned extras' ones)."""
    try:
        import foxglove
        import foxglove.channels
        import foxglove.messages
        return foxglove, foxglove.channels, foxglove.messages
    except ImportError as ex:
        raise RecordError(f"{flag} needs the 'interop' extra (foxglove-sdk: {ex}): {INSTALL}") from None


def check_record_path(path: str, out_dir: str | None = None) -> str:
    """The absolute path of a usable ``--record`` file, or RecordError naming ``--record``: not a
    link, a folder or another file than an MCAP recording; not inside ``--out``.  (Whether its
    folder can be written: :func:`staged_file` creates the staged file.)"""
    full = streams.check_output_path(path, out_dir, "--record")
    if os.path.lexists(full):
        if os.path.isdir(full):
            raise RecordError(f"--record {path}: is a folder; give a file name (e.g. run.mcap)")
        if not os.path.isfile(full):
            raise RecordError(f"--record {path}: exists and is not a regular file")
        try:
            with open(full, "rb") as f:
                head = f.read(len(MCAP_MAGIC))
        except OSError as ex:
            raise RecordError(f"--record {path}: cannot read the file there ({ex.strerror})") from None
        if head != MCAP_MAGIC:
            raise RecordError(f"--record {path}: exists and is not an MCAP file; drake-vs replaces only "
                              "a recording (give a new name)")
    return full


@contextlib.contextmanager
def staged_file(path: str, out_dir: str | None = None):
    """Yield a fresh file beside ``path`` to write the recording into (created now, and the
    missing folders above it: enter before simulating); on success it replaces ``path``, on
    any exception it is removed and ``path`` is left as it was.  An OSError becomes a
    RecordError naming ``--record``, the file and the cause."""
    with streams.staged_output(check_record_path(path, out_dir), path, "--record") as stage:
        yield stage


class _Sink:
    """The file foxglove-sdk writes through: the first OSError is kept (and later writes
    dropped), to be raised after the writer closes (foxglove-sdk only prints it)."""

    def __init__(self, f):
        self._f, self.error = f, None

    def write(self, data) -> int:
        if self.error is None:
            try:
                self._f.write(data)
            except OSError as ex:
                self.error = ex
        return len(data)

    def seek(self, offset, whence=0) -> int:
        return self._f.seek(offset, whence) if self.error is None else 0

    def tell(self) -> int:
        return self._f.tell()

    def flush(self) -> None:
        if self.error is None:
            try:
                self._f.flush()
            except OSError as ex:
                self.error = ex


def write_mcap(path: str, scenario, log: dict, summary: dict, *, frames=None, desired_uv=None,
               joint_names=None, stream=None) -> Recording:
    """Write the run into the MCAP file ``path`` (topics: the module's table).

    ``scenario``: the :class:`~drake_vs.app.scenario.loader.Scenario` run (camera, target,
    platform); ``log``: the log.csv columns (name -> array, one row per servo step);
    ``summary``: the summary.json dict; ``frames``: the robot camera's
    :class:`~drake_vs.systems.frame_recorder.Frames` or None (no image topic);
    ``desired_uv``: (n, 2) desired pixels (OpenCV's convention) or None; ``joint_names``: the
    arm's joints in q's order (default ``q0``, ``q1``, ...).  ``stream``: a binary file to write
    into instead of ``path`` (tests).  OSError on a write failure."""
    modules = require_foxglove()
    with contextlib.ExitStack() as stack:
        f = stream if stream is not None else stack.enter_context(open(path, "wb"))
        sink = _Sink(f)
        counts = _write(modules, sink, scenario, log, summary, frames, desired_uv, joint_names)
        if sink.error is not None:
            raise sink.error
        f.flush()
    return Recording(path=path, messages=counts)


def _write(modules, sink, scenario, log, summary, frames, desired_uv, joint_names) -> dict[str, int]:
    foxglove, ch, m = modules
    ctx = foxglove.Context()             # this file's channels only (not the global context)
    writer = foxglove.open_mcap(sink, context=ctx)
    counts: dict[str, int] = {}
    try:
        t_ns = streams.log_times_ns(log)
        t0 = int(t_ns[0]) if len(t_ns) else 0
        layout = Layout.of(log, summary.get("error_rows"), desired_uv, joint_names)
        channels = Channels(modules, ctx, layout)
        writer.write_metadata("drake_vs", streams.run_metadata(scenario, summary, frames))
        channels.log("/camera/calibration", calibration_message(m, scenario.camera, t0), t0)
        for image, ti, tc in streams.image_frames(frames):
            channels.log("/camera/image", image_message(m, image, tc), ti)
        tf = streams.transforms(scenario, log)
        joints = streams.joint_states(log, layout.joint_names)
        for k in range(len(t_ns)):
            for topic, message in row_messages(m, layout, log, k, tf, joints):
                channels.log(topic, message, int(t_ns[k]))
        t_end = int(t_ns[-1]) if len(t_ns) else 0
        channels.log("/run/verdict", verdict_message(m, scenario, summary, t_end), t_end)
        counts = channels.counts
    finally:
        writer.close()
    return counts


@dataclasses.dataclass
class Layout:
    """What every row's messages share: the twist and error columns, the error rows' names,
    the number of points, the desired pixels (OpenCV's convention) and the joints' names."""
    twist_keys: list[str]
    error_keys: list[str]
    error_rows: list[str]
    n: int
    desired_uv: object
    joint_names: object

    @classmethod
    def of(cls, log: dict, error_rows=None, desired_uv=None, joint_names=None) -> "Layout":
        """The layout of ``log``'s columns (a log with no rows will do)."""
        error_keys = [k for k in ("error_norm", "pixel_error_norm", "true_pixel_error_norm",
                                  "law_pixel_error_norm", "image_error_rms") if k in log]
        error_keys += sorted((k for k in log if k[:1] == "e" and k[1:].isdigit()), key=lambda k: int(k[1:]))
        return cls(streams.twist_keys(log), error_keys, list(error_rows or []),
                   sum(1 for k in log if k[:1] == "u" and k[1:].isdigit()), desired_uv, joint_names)


class Channels:
    """foxglove-sdk channels in ``ctx``, made at a topic's first message (:meth:`log`) or
    ahead (:meth:`open`, e.g. for a live server to advertise them); ``counts``: messages per topic."""

    def __init__(self, modules, ctx, layout: Layout):
        self._modules, self._ctx, self._layout = modules, ctx, layout
        self._channels: dict[str, object] = {}
        self.counts: dict[str, int] = {}

    def open(self, topic: str):
        if topic not in self._channels:
            self._channels[topic] = self._make(topic)
            self.counts[topic] = 0
        return self._channels[topic]

    def log(self, topic: str, message, t_ns: int) -> None:
        self.open(topic).log(message, log_time=int(t_ns))
        self.counts[topic] += 1

    def _make(self, topic: str):
        foxglove, ch, _ = self._modules
        ctx, layout = self._ctx, self._layout
        kinds = {"/camera/image": ch.RawImageChannel, "/camera/calibration": ch.CameraCalibrationChannel,
                 "/camera/annotations": ch.ImageAnnotationsChannel, "/tf": ch.FrameTransformsChannel,
                 "/robot/joint_states": ch.JointStatesChannel, "/run/verdict": ch.LogChannel}
        if topic in kinds:
            return kinds[topic](topic, context=ctx)
        title, keys, metadata = {
            "/servo/twist": ("drake_vs.CameraTwist", layout.twist_keys,
                             {"frame": "camera", "units": "m/s (v*), rad/s (w*)",
                              "cmd": "cmd_*, robot: the twist the safety layer passes on"}),
            "/servo/error": ("drake_vs.ServoError", layout.error_keys,
                             {"units": "error_norm, e*: task units; *pixel*: px; image_error_rms: grey levels",
                              **{f"e{i}": name for i, name in enumerate(layout.error_rows)}})}[topic]
        schema = {"title": title, "type": "object",
                  "properties": {k: {"type": ["number", "null"]} for k in keys}}
        return foxglove.Channel(topic, schema=schema, context=ctx, metadata=metadata)


def row_messages(m, layout: Layout, log: dict, k: int, tf, joints):
    """(topic, message) of log row ``k``: annotations, transforms (``tf``: the
    :func:`~drake_vs.app.output.recorded_streams.transforms` of ``log``), twist, error, joint
    states (``joints``: :func:`~drake_vs.app.output.recorded_streams.joint_states` of ``log``)."""
    tk = streams.ns(log["t"][k])
    if layout.n and layout.desired_uv is not None:
        capture = log.get("capture_time", log["t"])
        yield "/camera/annotations", _annotations(m, log, k, layout.n, layout.desired_uv, streams.ns(capture[k]))
    yield "/tf", m.FrameTransforms(transforms=[m.FrameTransform(
        timestamp=_stamp(m, tk), parent_frame_id=parent, child_frame_id=child,
        translation=m.Vector3(x=p[0], y=p[1], z=p[2]),
        rotation=m.Quaternion(x=q[0], y=q[1], z=q[2], w=q[3]))
        for parent, child, p, q in ((x.parent, x.child, x.positions[k], x.quaternions[k]) for x in tf)])
    yield "/servo/twist", _values(log, layout.twist_keys, k)
    yield "/servo/error", _values(log, layout.error_keys, k)
    if joints is not None:
        names, q, qdot = joints
        yield "/robot/joint_states", m.JointStates(timestamp=_stamp(m, tk), joints=[
            m.JointState(name=name, position=streams.finite(q[k, i]),
                         velocity=None if qdot is None else streams.finite(qdot[k, i]))
            for i, name in enumerate(names)])


def verdict_message(m, scenario, summary: dict, t_ns: int):
    """The summary's message as a foxglove.Log at ``t_ns``."""
    return m.Log(timestamp=_stamp(m, t_ns), level=_level(m, summary), message=str(summary.get("message", "")),
                 name="drake-vs", file=str(scenario.name or ""))


def _stamp(m, ns: int):
    return m.Timestamp(sec=int(ns // 1_000_000_000), nsec=int(ns % 1_000_000_000))


def _values(log: dict, keys: list[str], k: int) -> dict:
    return {key: streams.finite(log[key][k]) for key in keys}


def calibration_message(m, cam, t_ns: int):
    return m.CameraCalibration(timestamp=_stamp(m, t_ns), frame_id="camera", **streams.calibration(cam))


def image_message(m, image: np.ndarray, stamp_ns: int):
    h, w = image.shape[:2]
    return m.RawImage(timestamp=_stamp(m, stamp_ns), frame_id="camera", width=w, height=h,
                      encoding="rgb8", step=3 * w, data=image.tobytes())


def _annotations(m, log: dict, k: int, n: int, desired_uv, stamp_ns: int):
    """Row ``k``'s current and desired points.  Foxglove's pixel origin is the top-left
    pixel's corner, OpenCV's its centre: + 0.5."""
    stamp = _stamp(m, stamp_ns)
    uv = np.array([[log[f"u{i}"][k], log[f"v{i}"][k]] for i in range(n)], dtype=float) + 0.5
    goal = np.asarray(desired_uv, dtype=float).reshape(-1, 2)[:n] + 0.5
    seen = np.isfinite(uv).all(axis=1)

    def points(kind, pts, color, thickness):
        return m.PointsAnnotation(timestamp=stamp, type=kind, thickness=thickness,
                                  points=[m.Point2(x=float(x), y=float(y)) for x, y in pts],
                                  outline_color=m.Color(r=color[0], g=color[1], b=color[2], a=color[3]))

    pairs = [p for i in range(len(goal)) if seen[i] for p in (uv[i], goal[i])]
    kinds = m.PointsAnnotationType
    return m.ImageAnnotations(timestamp=stamp, points=[
        points(kinds.LineList, pairs, _YELLOW, 1.0),
        points(kinds.Points, goal, _MAGENTA, 8.0),
        points(kinds.Points, uv[seen], _GREEN, 8.0)])


def _level(m, summary: dict):
    return {"info": m.LogLevel.Info, "warning": m.LogLevel.Warning,
            "error": m.LogLevel.Error}[streams.verdict_level(summary)]


__all__ = ["Channels", "Layout", "RECORD_MAX_BYTES", "RecordError", "Recording", "TOPICS", "calibration_message",
           "check_record_path", "image_message", "require_foxglove", "row_messages", "staged_file",
           "verdict_message", "write_mcap"]
