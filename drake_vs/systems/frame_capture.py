"""A camera that captures at a fixed rate and delivers each frame a fixed delay later.

The discrete equivalent of Drake's ``RgbdSensorAsync``: at the capture times
t_k = capture_offset + k / fps a :class:`RoiRenderer` renders colour and depth from
the ``query`` input (SceneGraph's QueryObject), optionally only a region of interest
around the ``roi_hint`` input (the newest detected corners, px; read only at capture
times), and frame k is presented on the outputs from t_k + output_delay on (until
frame k+1 replaces it).  Rendering runs inline in the simulation thread, once per
frame.

Outputs: ``color_image`` (ImageRgba8U), ``depth_image`` (ImageDepth32F),
``image_time`` (1: the capture time of the frame on the outputs, s; NaN before
the first frame arrives) and ``window`` (4: x0, y0, w, h px of the colour window the frame
rendered; the full frame without a region of interest, or before the first frame).

Options: Gaussian ``image_noise`` (std, grey levels, on R, G, B) and
``depth_noise`` (std, m), drawn from a generator seeded by ``seed`` and the frame
index, so a run is repeatable; ``dropouts``, a list of [start, end] capture-time
windows (s) in which the camera sees nothing of the scene (a blank grey image and
no depth return) -- an occlusion, to test what the loop does without detections.
"""
from __future__ import annotations

import math

import numpy as np

from pydrake.common.value import AbstractValue
from pydrake.geometry import (ClippingRange, ColorRenderCamera, DepthRange, DepthRenderCamera, QueryObject,
                              RenderCameraCore)
from pydrake.math import RigidTransform
from pydrake.systems.framework import LeafSystem
from pydrake.systems.sensors import CameraInfo, ImageDepth32F, ImageRgba8U

from drake_vs.perception.lens import LensWarp


def _blank(width: int, height: int):
    """A frame that saw nothing: grey colour, no depth return."""
    color = np.full((height, width, 4), 128, dtype=np.uint8)
    color[..., 3] = 255
    return color, np.full((height, width, 1), np.inf, dtype=np.float32)


class _Frame:
    """One captured frame; immutable, so copies of the state share it (no deep copy)."""

    __slots__ = ("time", "color", "depth", "window")

    def __init__(self, time: float, color, depth, window=None):
        self.time, self.color, self.depth = time, color, depth
        h, w = color.shape[:2]
        self.window = (0, 0, w, h) if window is None else tuple(window)
        color.setflags(write=False)
        depth.setflags(write=False)

    def __deepcopy__(self, memo):
        return self


#: px around the predicted corners that the depth window keeps: the depth is sampled just
#: inside the tag's corners (drake_vs.perception.detection.sample_depth, 7 px windows)
DEPTH_MARGIN = 8.0


class RoiRenderer:
    """Renders the camera's images itself, through SceneGraph's ``QueryObject``, and
    optionally only a region of interest (a camera's window readout).

    ``camera``: the full image's intrinsics (OpenCV convention); ``parent_id``: the
    FrameId the camera is fixed to, at ``X_PC``.  With ``roi_margin`` (px) set, a
    capture renders only a window around where the tag is predicted, and leaves the rest
    of the frame blank (grey, no depth return); without a hint it renders the full frame
    (the fallback while the tag is not detected).  The prediction: the hint corners (the
    newest detection) moved on by their motion since the previous capture's hint (one
    frame: the hint is the previous frame's detection).  The colour window is the bounding
    box of the hint and the predicted corners grown by ``max(roi_margin, roi_share x the
    tag's size) + 2 |motion|`` (the safety margin: the detector's quiet zone, and a motion
    that reverses at up to twice its speed, as an exploration's +h, -2h, +h moves do); the
    depth window the same box grown by :data:`DEPTH_MARGIN` + 2 |motion| only (the depth is
    sampled at the corners).  Both are extended to contain the principal point (Drake's
    CameraInfo requires it inside the image).  A crop renders the same pixels as the full image (checked in
    tests/systems/test_frame_capture.py) at a cost that scales with its area.

    A ``camera`` with lens distortion renders a pinhole image large enough to hold every ray
    of the distorted image and warps it (:class:`drake_vs.perception.lens.LensWarp`: colour
    bilinear, depth nearest); it always renders the full frame (no region of interest: a
    window of the distorted image is not a window of the pinhole render).
    """

    def __init__(self, camera, parent_id, X_PC, renderer: str = "vtk", roi_margin: float | None = 30.0,
                 clipping=(0.01, 10.0), roi_share: float = 0.15):
        self.camera, self.parent_id, self.X_PC = camera, parent_id, X_PC
        self.renderer, self.roi_margin, self.clipping = renderer, roi_margin, clipping
        self.roi_share = float(roi_share)
        self._window = (0, 0, camera.width, camera.height)
        self._lens = None
        if camera.distorted:
            self._lens = LensWarp.of(camera)

    def roi(self, hint, previous=None) -> tuple[int, int, int, int]:
        """(x0, y0, w, h) in pixels: the colour window to render for corner hint (n, 2) or
        None, with ``previous`` the hint of the capture before (or None: no motion known)."""
        return self.windows(hint, previous)[0]

    def windows(self, hint, previous=None):
        """(colour window, depth window), each (x0, y0, w, h) px (see the class docstring)."""
        cam = self.camera
        full = (0, 0, cam.width, cam.height)
        if self.roi_margin is None or hint is None or self._lens is not None:
            return full, full
        uv = np.asarray(hint, dtype=float).reshape(-1, 2)
        if uv.size == 0 or not np.isfinite(uv).all():
            return full, full
        motion = np.zeros_like(uv)
        if previous is not None:
            before = np.asarray(previous, dtype=float).reshape(-1, 2)
            if before.shape == uv.shape and np.isfinite(before).all():
                motion = uv - before
        pts = np.vstack([uv, uv + motion])
        speed = float(np.max(np.abs(motion)))
        size = float(np.max(np.ptp(uv, axis=0)))
        return (self._box(pts, max(self.roi_margin, self.roi_share * size) + 2.0 * speed),
                self._box(pts, DEPTH_MARGIN + 2.0 * speed))

    def _box(self, pts, m: float) -> tuple[int, int, int, int]:
        cam = self.camera
        lo = np.minimum(pts.min(axis=0) - m, [cam.cx - 1.0, cam.cy - 1.0])
        hi = np.maximum(pts.max(axis=0) + m, [cam.cx + 1.0, cam.cy + 1.0])
        x0, y0 = int(max(0, np.floor(lo[0]))), int(max(0, np.floor(lo[1])))
        x1, y1 = int(min(cam.width, np.ceil(hi[0]) + 1)), int(min(cam.height, np.ceil(hi[1]) + 1))
        return x0, y0, x1 - x0, y1 - y0

    def _cameras(self, x0: int, y0: int, w: int, h: int, c=None):
        c = self.camera if c is None else c
        info = CameraInfo(w, h, c.fx, c.fy, c.cx + 0.5 - x0, c.cy + 0.5 - y0)   # Drake's half pixel
        core = RenderCameraCore(self.renderer, info, ClippingRange(*self.clipping), RigidTransform())
        return ColorRenderCamera(core, False), DepthRenderCamera(core, DepthRange(*self.clipping))

    def render(self, query, hint=None, previous=None):
        """(color (H, W, 4) uint8, depth (H, W, 1) float32) of the full frame (blank outside
        the windows of ``hint`` and ``previous``, :meth:`windows`)."""
        return self.render_at(query, query.GetPoseInWorld(self.parent_id) @ self.X_PC, hint, previous)

    def last_window(self) -> tuple[int, int, int, int]:
        """The colour window of the newest render (x0, y0, w, h) px."""
        return self._window

    def render_at(self, query, X_WC, hint=None, previous=None):
        """:meth:`render` from the camera pose X_WC (a camera on no frame: free-flying)."""
        if self._lens is not None:                 # pinhole render, then the lens
            self._window = (0, 0, self.camera.width, self.camera.height)
            pin = self._lens.render
            color_cam, depth_cam = self._cameras(0, 0, pin.width, pin.height, pin)
            world = query.inspector().world_frame_id()
            return self._lens.apply(query.RenderColorImage(color_cam, world, X_WC).data,
                                    query.RenderDepthImage(depth_cam, world, X_WC).data)
        (x0, y0, w, h), (dx0, dy0, dw, dh) = self.windows(hint, previous)
        self._window = (x0, y0, w, h)
        world = query.inspector().world_frame_id()
        color_crop = query.RenderColorImage(self._cameras(x0, y0, w, h)[0], world, X_WC).data
        depth_crop = query.RenderDepthImage(self._cameras(dx0, dy0, dw, dh)[1], world, X_WC).data
        full = (self.camera.width, self.camera.height)
        if (w, h) == full and (dw, dh) == full:
            return color_crop.copy(), depth_crop.copy()
        color, depth = _blank(*full)
        color[y0:y0 + h, x0:x0 + w] = color_crop
        depth[dy0:dy0 + dh, dx0:dx0 + dw] = depth_crop
        return color, depth


class FrameCapture(LeafSystem):
    def __init__(self, *, renderer: RoiRenderer, fps: float, capture_offset: float = 0.0,
                 output_delay: float = 0.0, image_noise: float = 0.0, depth_noise: float = 0.0,
                 dropouts: list | None = None, seed: int = 0, num_hint_points: int = 4):
        super().__init__()
        self._renderer = renderer
        if image_noise < 0 or depth_noise < 0:
            raise ValueError("noise levels must be >= 0")
        self._image_noise, self._depth_noise, self._seed = float(image_noise), float(depth_noise), int(seed)
        self._dropouts = [(float(a), float(b)) for a, b in (dropouts or [])]
        for a, b in self._dropouts:
            if not b > a:
                raise ValueError(f"a dropout window needs end > start, got [{a}, {b}]")
        if not fps > 0:
            raise ValueError(f"fps must be positive, got {fps}")
        if not 0 <= capture_offset < 1.0 / fps:
            raise ValueError(f"capture_offset must be in [0, 1/fps), got {capture_offset}")
        if not output_delay >= 0:
            raise ValueError(f"output_delay must be >= 0, got {output_delay}")
        self._fps, self._offset, self._delay = float(fps), float(capture_offset), float(output_delay)
        self._query = self.DeclareAbstractInputPort("query", AbstractValue.Make(QueryObject()))
        self._hint = self.DeclareVectorInputPort("roi_hint", 2 * num_hint_points)
        # pending frames [_Frame, ...] and the delivered one (None before the first);
        # numpy arrays, as Drake images cannot be deep-copied as Python state values
        width, height = renderer.camera.width, renderer.camera.height
        self._w, self._h = int(width), int(height)
        self._pending = self.DeclareAbstractState(AbstractValue.Make([]))
        self._out = self.DeclareAbstractState(AbstractValue.Make(None))
        # (capture time, the roi_hint read then) of the newest capture: the tag's motion
        self._last_hint = self.DeclareAbstractState(AbstractValue.Make((math.nan, None)))
        period = 1.0 / self._fps
        # one handler for both events: it rebuilds the whole state from the context,
        # so running it twice at a time when both events fire gives the same result
        self.DeclarePeriodicUnrestrictedUpdateEvent(period, self._offset, self._Tick)
        if self._delay > 0:
            self.DeclarePeriodicUnrestrictedUpdateEvent(period, self._offset + self._delay, self._Tick)
        ticket = {self.abstract_state_ticket(self._out)}
        self.DeclareAbstractOutputPort("color_image", lambda: AbstractValue.Make(ImageRgba8U(width, height)),
                                       self._CalcColor, ticket)
        self.DeclareAbstractOutputPort("depth_image", lambda: AbstractValue.Make(ImageDepth32F(width, height)),
                                       self._CalcDepth, ticket)
        self.DeclareVectorOutputPort("image_time", 1, self._CalcTime, ticket)
        self.DeclareVectorOutputPort("window", 4, self._CalcWindow, ticket)

    @property
    def fps(self) -> float:
        return self._fps

    def _delivered(self, context):
        return context.get_abstract_state(self._out).get_value()

    def _CalcTime(self, context, output):
        frame = self._delivered(context)
        output.SetFromVector([math.nan if frame is None else frame.time])

    def _CalcWindow(self, context, output):
        frame = self._delivered(context)
        output.SetFromVector((0, 0, self._w, self._h) if frame is None else frame.window)

    def _CalcColor(self, context, output):
        frame = self._delivered(context)
        output.get_mutable_value().mutable_data[:] = 0 if frame is None else frame.color

    def _CalcDepth(self, context, output):
        frame = self._delivered(context)
        output.get_mutable_value().mutable_data[:] = float("inf") if frame is None else frame.depth

    def _capture(self, t: float, context, previous) -> _Frame:
        if any(a <= t < b for a, b in self._dropouts):
            return _Frame(t, *_blank(self._w, self._h))
        hint = self._hint.Eval(context) if self._hint.HasValue(context) else None
        color, depth = self._renderer.render(self._query.Eval(context), hint, previous)
        window = self._renderer.last_window()
        if self._image_noise > 0 or self._depth_noise > 0:
            k = int(round((t - self._offset) * self._fps))
            rng = np.random.default_rng([self._seed, k])
            if self._image_noise > 0:
                noisy = color[..., :3] + rng.normal(0.0, self._image_noise, color[..., :3].shape)
                color[..., :3] = np.clip(np.rint(noisy), 0, 255).astype(np.uint8)
            if self._depth_noise > 0:
                finite = np.isfinite(depth)
                depth[finite] += rng.normal(0.0, self._depth_noise, int(finite.sum())).astype(np.float32)
        return _Frame(t, color, depth, window)

    def _is_capture_time(self, t: float) -> bool:
        k = (t - self._offset) * self._fps
        return k > -1e-9 and abs(k - round(k)) < 1e-6

    def _Tick(self, context, state):
        t = context.get_time()
        pending = list(context.get_abstract_state(self._pending).get_value())
        if self._is_capture_time(t):
            time, previous = context.get_abstract_state(self._last_hint).get_value()
            if not time < t:             # this capture's own entry (the handler run again at t)
                previous = None
            pending.append(self._capture(t, context, previous))
            if self._hint.HasValue(context):
                hint = np.array(self._hint.Eval(context))
                state.get_mutable_abstract_state(self._last_hint).set_value(
                    (t, hint if np.isfinite(hint).all() else None))
        due = [f for f in pending if f.time + self._delay <= t + 1e-9]
        if due:
            state.get_mutable_abstract_state(self._out).set_value(due[-1])
        state.get_mutable_abstract_state(self._pending).set_value(
            [f for f in pending if f.time + self._delay > t + 1e-9])
