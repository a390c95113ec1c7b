"""A camera that captures at a fixed rate and delivers each frame a fixed delay later.

The discrete equivalent of Drake's ``RgbdSensorAsync``: a Drake ``RgbdSensor``
renders on demand, and this system samples its images at the capture times
t_k = capture_offset + k / fps and presents frame k on its outputs from
t_k + output_delay on (until frame k+1 replaces it).  Rendering runs inline in
the simulation thread, once per frame.

Outputs: ``color_image`` (ImageRgba8U), ``depth_image`` (ImageDepth32F) and
``image_time`` (1: the capture time of the frame on the outputs, s; NaN before
the first frame arrives).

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
from pydrake.systems.framework import LeafSystem
from pydrake.systems.sensors import ImageDepth32F, ImageRgba8U


class _Frame:
    """One captured frame; immutable, so copies of the state share it (no deep copy)."""

    __slots__ = ("time", "color", "depth")

    def __init__(self, time: float, color, depth):
        self.time, self.color, self.depth = time, color, depth
        color.setflags(write=False)
        depth.setflags(write=False)

    def __deepcopy__(self, memo):
        return self


class FrameCapture(LeafSystem):
    def __init__(self, *, width: int, height: int, fps: float, capture_offset: float = 0.0,
                 output_delay: float = 0.0, image_noise: float = 0.0, depth_noise: float = 0.0,
                 dropouts: list | None = None, seed: int = 0):
        super().__init__()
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
        self._color_in = self.DeclareAbstractInputPort("color_image", AbstractValue.Make(ImageRgba8U(width, height)))
        self._depth_in = self.DeclareAbstractInputPort("depth_image", AbstractValue.Make(ImageDepth32F(width, height)))
        # pending frames [_Frame, ...] and the delivered one (None before the first);
        # numpy arrays, as Drake images cannot be deep-copied as Python state values
        self._w, self._h = int(width), int(height)
        self._pending = self.DeclareAbstractState(AbstractValue.Make([]))
        self._out = self.DeclareAbstractState(AbstractValue.Make(None))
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

    @property
    def fps(self) -> float:
        return self._fps

    def _delivered(self, context):
        return context.get_abstract_state(self._out).get_value()

    def _CalcTime(self, context, output):
        frame = self._delivered(context)
        output.SetFromVector([math.nan if frame is None else frame.time])

    def _CalcColor(self, context, output):
        frame = self._delivered(context)
        output.get_mutable_value().mutable_data[:] = 0 if frame is None else frame.color

    def _CalcDepth(self, context, output):
        frame = self._delivered(context)
        output.get_mutable_value().mutable_data[:] = float("inf") if frame is None else frame.depth

    def _capture(self, t: float, context) -> _Frame:
        if any(a <= t < b for a, b in self._dropouts):
            color = np.full((self._h, self._w, 4), 128, dtype=np.uint8)
            color[..., 3] = 255
            return _Frame(t, color, np.full((self._h, self._w, 1), np.inf, dtype=np.float32))
        color = self._color_in.Eval(context).data.copy()
        depth = self._depth_in.Eval(context).data.copy()
        if self._image_noise > 0 or self._depth_noise > 0:
            k = int(round((t - self._offset) * self._fps))
            rng = np.random.default_rng([self._seed, k])
            if self._image_noise > 0:
                noisy = color[..., :3] + rng.normal(0.0, self._image_noise, color[..., :3].shape)
                color[..., :3] = np.clip(np.rint(noisy), 0, 255).astype(np.uint8)
            if self._depth_noise > 0:
                finite = np.isfinite(depth)
                depth[finite] += rng.normal(0.0, self._depth_noise, int(finite.sum())).astype(np.float32)
        return _Frame(t, color, depth)

    def _is_capture_time(self, t: float) -> bool:
        k = (t - self._offset) * self._fps
        return k > -1e-9 and abs(k - round(k)) < 1e-6

    def _Tick(self, context, state):
        t = context.get_time()
        pending = list(context.get_abstract_state(self._pending).get_value())
        if self._is_capture_time(t):
            pending.append(self._capture(t, context))
        due = [f for f in pending if f.time + self._delay <= t + 1e-9]
        if due:
            state.get_mutable_abstract_state(self._out).set_value(due[-1])
        state.get_mutable_abstract_state(self._pending).set_value(
            [f for f in pending if f.time + self._delay > t + 1e-9])
