"""What the run's recorders (``--record`` MCAP, ``--rosbag`` ROS 2 bag) take from a finished
run, in the writers' common terms, and the checks and staging of their output paths.

Times are the simulation clock in ns (the run starts at 0); poses are positions (N, 3) in m
and quaternions (N, 4) x, y, z, w, one row per log row (servo step).
"""
from __future__ import annotations

import contextlib
import dataclasses
import math
import os
import secrets

import numpy as np
from scipy.spatial.transform import Rotation

from drake_vs.app import builders as setup
from drake_vs.app.output import folder, provenance
from drake_vs.app.output.folder import OutputError

#: the twist columns a recorder copies: the law's camera twist, and the robot's command (cmd_*)
TWIST = ("vx", "vy", "vz", "wx", "wy", "wz")
COMMAND = tuple(f"cmd_{c}" for c in TWIST)


class RecordError(OutputError):
    """``--record`` / ``--rosbag`` cannot be written (the path, the interop extra, the disk); the
    message says why."""


@dataclasses.dataclass
class Transform:
    """``parent`` -> ``child`` per log row; ``fixed``: the same every row (a mount, a base)."""
    parent: str
    child: str
    positions: np.ndarray
    quaternions: np.ndarray
    fixed: bool


# --- the streams -----------------------------------------------------------------------------------
def ns(seconds) -> int:
    return int(np.rint(float(seconds) * 1e9))


def log_times_ns(log: dict) -> np.ndarray:
    """The log rows' simulation times t, in ns (int64)."""
    return np.rint(np.asarray(log.get("t", np.zeros(0)), dtype=float) * 1e9).astype(np.int64)


def finite(v):
    """A float, None for NaN or inf."""
    v = float(v)
    return v if math.isfinite(v) else None


def twist_keys(log: dict) -> list[str]:
    """The log's twist columns: vx..wz, and the robot's cmd_vx..cmd_wz (m/s, rad/s, camera frame)."""
    return [k for k in TWIST + COMMAND if k in log]


def twists(log: dict, keys=TWIST) -> np.ndarray | None:
    """(N, 6) of the columns ``keys`` (vx..wz or cmd_vx..cmd_wz), None when the log has not them."""
    if not all(k in log for k in keys):
        return None
    return np.column_stack([np.asarray(log[k], dtype=float) for k in keys])


def joint_states(log: dict, joint_names=None):
    """(names, q (N, nq), qdot (N, nq) or None) of the arm, or None for no joints; the names are
    ``joint_names`` when they fit q, else ``q0``, ``q1``, ..."""
    nq = sum(1 for k in log if k[:1] == "q" and k[1:].isdigit())
    if not nq:
        return None
    names = list(joint_names) if joint_names is not None and len(joint_names) == nq else \
        [f"q{i}" for i in range(nq)]
    q = np.column_stack([np.asarray(log[f"q{i}"], dtype=float) for i in range(nq)])
    qdot = (np.column_stack([np.asarray(log[f"qdot{i}"], dtype=float) for i in range(nq)])
            if all(f"qdot{i}" in log for i in range(nq)) else None)
    return names, q, qdot


def image_frames(frames):
    """(image (H, W, 3) uint8 rgb, log time ns: the servo step that used it, capture time ns) per
    kept frame of a :class:`~drake_vs.systems.frame_recorder.Frames` (none for None)."""
    if frames is None:
        return
    for image, ti, tc in zip(frames.images, frames.times, frames.image_times):
        yield np.ascontiguousarray(image, dtype=np.uint8), ns(ti), ns(tc)


def calibration(cam) -> dict:
    """The camera's K (3x3), P (3x4), R (3x3) row-major, D (plumb_bob), width, height (px)."""
    fx, fy, cx, cy = float(cam.fx), float(cam.fy), float(cam.cx), float(cam.cy)
    return dict(width=int(cam.width), height=int(cam.height), distortion_model="plumb_bob",
                D=[float(d) for d in cam.distortion], K=[fx, 0.0, cx, 0.0, fy, cy, 0.0, 0.0, 1.0],
                R=[1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
                P=[fx, 0.0, cx, 0.0, 0.0, fy, cy, 0.0, 0.0, 0.0, 1.0, 0.0])


def verdict_level(summary: dict) -> str:
    """"info" converged, "warning" not converged / wall time, "error" otherwise (limits exceeded too)."""
    if summary.get("limits_exceeded"):
        return "error"
    status = summary.get("status")
    if status == "converged":
        return "info"
    return "warning" if status in ("not_converged", "wall_time_exceeded") else "error"


def run_metadata(scenario, summary: dict, frames) -> dict[str, str]:
    """The recording's description: scenario, version, servo period, status, clock, frames kept."""
    meta = {"scenario": str(scenario.name or ""), "drake_vs_version": provenance.version(),
            "servo_period_s": repr(float(scenario.servo_period)), "status": str(summary.get("status")),
            "clock": "simulation time, ns (log time = the servo step's t)"}
    if frames is not None:
        meta.update(frames_kept=str(len(frames)), frames_seen=str(frames.frames_seen),
                    frame_stride=str(frames.stride))
    return meta


def _quaternions(rotvec: np.ndarray) -> np.ndarray:
    """(N, 3) angle-axis vectors -> (N, 4) quaternions (x, y, z, w)."""
    return Rotation.from_rotvec(np.asarray(rotvec, dtype=float).reshape(-1, 3)).as_quat()


def _static(X, count: int):
    """A fixed RigidTransform as (count, 3) positions, (count, 4) quaternions."""
    q = X.rotation().ToQuaternion()
    return (np.tile(X.translation(), (count, 1)), np.tile([q.x(), q.y(), q.z(), q.w()], (count, 1)))


def _compose(pa, qa, pb, qb):
    """X_a X_b per row, each as (positions, quaternions xyzw)."""
    Ra, Rb = Rotation.from_quat(qa), Rotation.from_quat(qb)
    return pa + Ra.apply(pb), (Ra * Rb).as_quat()


def _inverse(p, q):
    R = Rotation.from_quat(q).inv()
    return -R.apply(p), R.as_quat()


def transforms(scenario, log: dict) -> list[Transform]:
    """The transform tree per log row: world->camera (the log's X_WC), world->target (X_WO; a
    moving target's logged origin); robot: world->base, world->flange (X_WC X_FC^-1) and
    flange->camera in place of world->camera; eye-to-hand: world->camera (fixed),
    world->flange, flange->target (the tag).  None without a logged pose."""
    N = len(log.get("t", ()))
    if N == 0 or "X_WC_x" not in log:
        return []
    p_log = np.column_stack([log[f"X_WC_{c}"] for c in "xyz"])
    q_log = _quaternions(np.column_stack([log[f"X_WC_r{c}"] for c in "xyz"]))
    p_WO, q_WO = _static(setup.make_pose(scenario.target.X_WO), N)
    moving = all(f"X_WO_{c}" in log for c in "xyz")
    if moving:                                          # a moving target: its logged origin
        p_WO = np.column_stack([log[f"X_WO_{c}"] for c in "xyz"])
    target = Transform("world", "target", p_WO, q_WO, not moving)
    if not scenario.is_robot:
        return [Transform("world", "camera", p_log, q_log, False), target]
    robot = setup.robot_config(scenario)
    out = [Transform("world", "base", *_static(setup.make_pose(scenario.platform.base_pose), N), True)]
    if setup.is_eye_to_hand(scenario):     # the log's pose is X_TC: the fixed camera in the tag frame
        p_WC, q_WC = _static(setup.eye_to_hand_camera_pose(scenario), N)
        p_FT, q_FT = _static(robot.eye_to_hand.tag_mount.transform(), N)
        p_WT, q_WT = _compose(p_WC, q_WC, *_inverse(p_log, q_log))
        p_WF, q_WF = _compose(p_WT, q_WT, *_inverse(p_FT, q_FT))
        return out + [Transform("world", "camera", p_WC, q_WC, True),
                      Transform("world", "flange", p_WF, q_WF, False),
                      Transform("flange", "target", p_FT, q_FT, True)]
    p_FC, q_FC = _static(robot.camera_mount.transform(), N)
    p_WF, q_WF = _compose(p_log, q_log, *_inverse(p_FC, q_FC))
    return out + [Transform("world", "flange", p_WF, q_WF, False),
                  Transform("flange", "camera", p_FC, q_FC, True), target]


# --- the output paths --------------------------------------------------------------------------------
def check_output_path(path: str, out_dir: str | None, flag: str, noun: str = "file name") -> str:
    """The absolute path of ``path`` (given with ``flag``), or RecordError naming ``flag``: not
    empty, not a link, not inside ``--out``.  (What may already be there: the writer's check.)"""
    if not isinstance(path, str) or not path.strip():
        raise RecordError(f"{flag}: give a {noun} (got an empty string)")
    full = os.path.abspath(path)
    if os.path.islink(full):
        raise RecordError(f"{flag} {path}: is a symbolic link (to '{os.readlink(full)}'); give the "
                          "file's own path")
    if out_dir is not None:
        out = folder.resolve_link(out_dir)
        if os.path.commonpath([out, full]) == out:
            raise RecordError(f"{flag} {path}: is inside --out {out_dir}, which the run replaces whole; "
                              "give a path outside it")
    return full


@contextlib.contextmanager
def staged_output(full: str, path: str, flag: str, *, is_folder: bool = False):
    """Yield a fresh place beside ``full`` to write the recording into, created now with the
    missing folders above it (enter before simulating): a file, or (``is_folder``) a path not
    yet there inside a fresh hidden folder, for a writer that makes its own folder.  On success
    it replaces ``full``; on any exception it is removed and ``full`` is left as it was.  An
    OSError becomes a RecordError naming ``flag``, the path and the cause."""
    parent, name = os.path.split(full)
    try:
        os.makedirs(parent, exist_ok=True)
        folder.remove_abandoned(parent, name)
        stage = os.path.join(parent, f".{name}.partial-{os.getpid()}-{secrets.token_hex(4)}")
        if is_folder:
            os.mkdir(stage)
        else:
            os.close(os.open(stage, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666))    # the umask's mode
    except OSError as ex:
        why = ("a part of the path is a file, not a folder" if isinstance(ex, (FileExistsError, NotADirectoryError))
               else ex.strerror)
        raise RecordError(f"{flag} {path}: cannot create a file there ({why})") from None
    old = None
    try:
        if not is_folder:
            yield stage
            os.replace(stage, full)
            return
        yield os.path.join(stage, name)
        if os.path.lexists(full):
            old = f"{stage}.old"
            os.rename(full, old)
        os.rename(os.path.join(stage, name), full)
    except BaseException as ex:
        folder.remove_path(stage)
        if old is not None and not os.path.lexists(full):
            os.rename(old, full)                       # the earlier recording back in place
        if isinstance(ex, OSError):
            where = f" {ex.filename}" if ex.filename else ""
            raise RecordError(f"{flag} {path}: could not write the recording ({ex.strerror or ex}{where}); "
                              "an earlier file there is untouched") from None
        raise
    folder.remove_path(stage)
    if old is not None:
        folder.remove_path(old)


