"""The run as a video: the camera's frames with the detected and the desired features drawn.

Robot runs: the frames a :class:`drake_vs.systems.frame_recorder.FrameRecorder` kept (the
rendered images).  Free-flying runs render no image: the projected points of ``log.csv``
(u0, v0, ...) are drawn on a plain canvas of the camera's size, one frame per servo step.

Drawn on each frame: each point's path so far (thin grey), a line from each detected point
to its desired pixel (yellow), the detected points (green circles, numbered 1..n as in the plots), the
desired points (magenta crosses) and, top left, the time and the pixel error norm.

Written with OpenCV's ``VideoWriter`` as ``camera.mp4`` (fourcc ``mp4v``: MPEG-4 part 2,
which the opencv-python-headless wheels' FFmpeg encodes; H.264 ``avc1`` does not open in
them).  Which format is used is decided when writing: the mp4 file is read back with
``VideoCapture`` and must have every frame; if no codec works the frames are written as an
animated GIF (``camera.gif``, Pillow).
"""
from __future__ import annotations

import math
import os
from collections.abc import Callable, Iterable, Iterator

import cv2
import numpy as np
from PIL import Image, ImageSequence

from drake_vs.app.output import formatting
from drake_vs.core.camera import CameraIntrinsics

#: colours (BGR, as OpenCV draws)
DETECTED_BGR = (0, 200, 0)
DESIRED_BGR = (255, 0, 255)
PAIR_LINE_BGR = (0, 220, 255)
TRAIL_BGR = (150, 150, 150)
TEXT_BGR = (255, 255, 255)
CANVAS_BGR = (40, 40, 40)
#: (file name, fourcc) tried in this order; the GIF fallback comes after
VIDEO_FORMATS = (("camera.mp4", "mp4v"),)
GIF_NAME = "camera.gif"
#: frame rates outside this range are clamped (a free-flying run at a 1 ms period plays at 120 fps)
FPS_RANGE = (1.0, 120.0)
#: the GIF fallback's bounds (a GIF holds every frame in memory while it is written)
GIF_MAX_FRAMES = 600
GIF_MAX_WIDTH = 320


def draw_features(image_bgr: np.ndarray, detected_uv, desired_uv, *, text: str = "",
                  trail: np.ndarray | None = None) -> np.ndarray:
    """Draw on ``image_bgr`` (changed in place and returned) in its own pixel coordinates.

    ``detected_uv``, ``desired_uv``: (n, 2) px (a NaN row: not drawn); ``trail``: (k, n, 2)
    the points' earlier positions (px) or None; ``text``: top left.
    """
    h, w = image_bgr.shape[:2]
    size = max(w, h)
    thick = max(1, int(round(size / 320)))
    marker = max(7, int(round(size / 40)))
    det = np.asarray(detected_uv, dtype=float).reshape(-1, 2)
    des = np.asarray(desired_uv, dtype=float).reshape(-1, 2)
    if trail is not None and len(trail) > 1:
        for i in range(trail.shape[1]):
            pts = trail[:, i]
            pts = pts[np.all(np.isfinite(pts), axis=1)]
            if len(pts) > 1:
                cv2.polylines(image_bgr, [_px(pts).reshape(-1, 1, 2)], False, TRAIL_BGR, 1, cv2.LINE_AA)
    for i in range(min(len(det), len(des))):
        if np.all(np.isfinite(det[i])) and np.all(np.isfinite(des[i])):
            cv2.line(image_bgr, _pt(det[i]), _pt(des[i]), PAIR_LINE_BGR, thick, cv2.LINE_AA)
    font = cv2.FONT_HERSHEY_SIMPLEX
    font_scale = size / 1280
    for i, p in enumerate(det):
        if np.all(np.isfinite(p)):
            cv2.circle(image_bgr, _pt(p), marker // 2 + 1, DETECTED_BGR, thick, cv2.LINE_AA)
            cv2.putText(image_bgr, formatting.point_label(i), _pt(p + marker * 0.6), font, font_scale, DETECTED_BGR,
                        thick, cv2.LINE_AA)
    for p in des:   # last: the desired pixel shows the cross's colour
        if np.all(np.isfinite(p)):
            cv2.drawMarker(image_bgr, _pt(p), DESIRED_BGR, cv2.MARKER_CROSS, marker, thick, cv2.LINE_8)
    if text:
        (tw, th), base = cv2.getTextSize(text, font, font_scale, thick)
        pad = max(2, th // 3)
        cv2.rectangle(image_bgr, (0, 0), (tw + 2 * pad, th + base + 2 * pad), (0, 0, 0), cv2.FILLED)
        cv2.putText(image_bgr, text, (pad, th + pad), font, font_scale, TEXT_BGR, thick, cv2.LINE_AA)
    return image_bgr


def caption(t: float, pixel_error: float) -> str:
    """A frame's caption: the clock and the pixel error norm (px; the console's and the
    summary's quantity, written by :mod:`drake_vs.app.output.formatting`)."""
    e = "no detection" if not math.isfinite(pixel_error) else f"|e| = {formatting.measured(pixel_error)} px"
    return f"t = {formatting.clock(t)} s  {e}"


def pixel_error_norm(detected_uv, desired_uv) -> float:
    d = np.asarray(detected_uv, dtype=float).reshape(-1) - np.asarray(desired_uv, dtype=float).reshape(-1)
    return float(np.linalg.norm(d)) if np.all(np.isfinite(d)) else math.nan


def robot_frames(frames, desired_uv, *, trail: bool = True) -> Iterator[np.ndarray]:
    """Drawn BGR frames from a recorder's :class:`~drake_vs.systems.frame_recorder.Frames`
    (``desired_uv``: (n, 2) px), one per kept frame, at the camera's size (a downscaled
    recording is scaled back up, the features drawn at full resolution)."""
    des = np.asarray(desired_uv, dtype=float).reshape(-1, 2)
    corners = frames.corners.reshape(len(frames), len(des), 2)
    for k in range(len(frames)):
        text = caption(frames.image_times[k], pixel_error_norm(corners[k], des))
        yield draw_features(camera_image(frames, k), corners[k], des, text=text,
                            trail=corners[:k + 1] if trail else None)


def camera_image(frames, k: int) -> np.ndarray:
    """Kept frame ``k`` as a BGR image of the camera's size."""
    bgr = cv2.cvtColor(frames.images[k], cv2.COLOR_RGB2BGR)
    if (bgr.shape[1], bgr.shape[0]) != tuple(frames.camera_size):
        bgr = cv2.resize(bgr, tuple(frames.camera_size), interpolation=cv2.INTER_LINEAR)
    return bgr


def end_images(frames, desired_uv, log: dict | None = None) -> list[tuple[str, np.ndarray]]:
    """[("first", image), ("last", image)]: the first and the last kept frame, drawn (BGR),
    the points' paths taken from ``log``'s u0, v0, ... up to each frame's time when given;
    [] without frames."""
    if frames is None or not len(frames):
        return []
    des_full = np.asarray(desired_uv, dtype=float).reshape(-1, 2)
    n = len(des_full)
    corners = frames.corners.reshape(len(frames), n, 2)
    uv_log = None if log is None or not len(log.get("t", ())) else log_points(log, n)
    out = []
    for name, k in (("first", 0), ("last", len(frames) - 1)):
        if name == "last" and k == 0:
            break
        trail = None
        if uv_log is not None:
            trail = uv_log[np.asarray(log["t"]) <= frames.times[k] + 1e-9]
        text = f"{name}: " + caption(frames.image_times[k], pixel_error_norm(corners[k], des_full))
        out.append((name, draw_features(camera_image(frames, k), corners[k], des_full,
                                        text=text, trail=trail)))
    return out


def log_points(log: dict, n: int | None = None) -> np.ndarray:
    """(N, n, 2) the points' pixels from a log's u0, v0, ... columns."""
    if n is None:
        n = sum(1 for k in log if k.startswith("u") and k[1:].isdigit())
    return np.stack([np.column_stack([log[f"u{i}"], log[f"v{i}"]]) for i in range(n)], axis=1)


def canvas_frames(log: dict, camera: CameraIntrinsics, desired_uv, *,
                  trail: bool = True) -> Iterator[np.ndarray]:
    """Free-flying runs: one drawn frame per log row on a plain canvas of the camera's size."""
    des = np.asarray(desired_uv, dtype=float).reshape(-1, 2)
    uv = log_points(log, len(des))
    for k in range(len(uv)):
        canvas = np.full((camera.height, camera.width, 3), CANVAS_BGR, np.uint8)
        text = caption(float(log["t"][k]), pixel_error_norm(uv[k], des))
        yield draw_features(canvas, uv[k], des, text=text, trail=uv[:k + 1] if trail else None)


def write_video(out_dir: str, make_frames: Callable[[], Iterable[np.ndarray]], fps: float, *,
                formats=VIDEO_FORMATS) -> str:
    """Write the BGR frames (all one size) that ``make_frames()`` yields into ``out_dir``;
    returns the file's path.

    Tries each (name, fourcc) of ``formats``: the file counts when the writer opens and the
    file reads back with every frame; else the next (the frames are drawn again: they are
    streamed, never all in memory), and last an animated GIF (at most :data:`GIF_MAX_FRAMES`
    frames, every k-th, and at most :data:`GIF_MAX_WIDTH` px wide).
    """
    fps = float(min(max(fps, FPS_RANGE[0]), FPS_RANGE[1]))
    for name, fourcc in formats:
        path = os.path.join(out_dir, name)
        writer, count = None, 0
        try:
            for frame in make_frames():
                if writer is None:
                    h, w = frame.shape[:2]
                    writer = cv2.VideoWriter(path, cv2.VideoWriter_fourcc(*fourcc), fps, (w, h))
                    if not writer.isOpened():
                        break
                writer.write(frame)
                count += 1
        finally:
            if writer is not None:
                writer.release()
        if writer is None:
            raise ValueError("no frames to write")
        if count and count_frames(path) == count:
            return path
        _remove(path)
    return _write_gif(os.path.join(out_dir, GIF_NAME), make_frames, fps)


def count_frames(path: str) -> int:
    """Frames that ``cv2.VideoCapture`` decodes from ``path`` (0 if it does not open)."""
    cap = cv2.VideoCapture(path)
    if not cap.isOpened():
        return 0
    n = 0
    while cap.grab():
        n += 1
    cap.release()
    return n


def read_frames(path: str) -> list[np.ndarray]:
    """The BGR frames of a video file (mp4 via OpenCV, GIF via Pillow)."""
    if path.endswith(".gif"):
        with Image.open(path) as im:
            return [cv2.cvtColor(np.array(f.convert("RGB")), cv2.COLOR_RGB2BGR)
                    for f in ImageSequence.Iterator(im)]
    cap = cv2.VideoCapture(path)
    out = []
    while True:
        ok, frame = cap.read()
        if not ok:
            break
        out.append(frame)
    cap.release()
    return out


def _write_gif(path: str, make_frames, fps: float) -> str:
    frames = list(make_frames())
    step = max(1, math.ceil(len(frames) / GIF_MAX_FRAMES))
    frames = frames[::step]
    h, w = frames[0].shape[:2]
    scale = min(1.0, GIF_MAX_WIDTH / w)
    size = (max(1, int(round(w * scale))), max(1, int(round(h * scale))))
    images = [Image.fromarray(cv2.cvtColor(f if scale == 1.0 else cv2.resize(f, size, interpolation=cv2.INTER_AREA),
                                           cv2.COLOR_BGR2RGB)) for f in frames]
    images[0].save(path, save_all=True, append_images=images[1:],
                   duration=int(round(1000 * step / fps)), loop=0, optimize=False)
    return path


def _remove(path: str) -> None:
    if os.path.exists(path):
        os.remove(path)


def write_robot_video(out_dir: str, frames, desired_uv, camera_fps: float) -> str | None:
    """``camera.mp4`` (or ``.gif``) of a robot run's recorded frames; None without frames."""
    if frames is None or not len(frames):
        return None
    return write_video(out_dir, lambda: robot_frames(frames, desired_uv), camera_fps / frames.stride)


def write_free_flying_video(out_dir: str, log: dict, camera: CameraIntrinsics, desired_uv,
                            period: float) -> str | None:
    """``camera.mp4`` (or ``.gif``) of a free-flying run's log, played in real time."""
    if not len(log["t"]):
        return None
    return write_video(out_dir, lambda: canvas_frames(log, camera, desired_uv), 1.0 / period)


def _pt(p) -> tuple[int, int]:
    return int(round(float(p[0]))), int(round(float(p[1])))


def _px(pts: np.ndarray) -> np.ndarray:
    return np.round(pts).astype(np.int32)
