"""Recorded camera frames as a Drake system: what a camera's ports give, from a list of frames."""
from __future__ import annotations

import math

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import BasicVector, LeafSystem
from pydrake.systems.sensors import ImageRgba8U


class ImageSource(LeafSystem):
    """Plays ``frames``, a list of (capture time s, RGB uint8 (H, W, 3) array), sorted by time.

    Periodic at the frames' times: every ``period`` s from ``offset`` (default: the first
    frame's time) it shows the newest frame whose time is at most half a period after the
    tick (a frame off the grid snaps to its nearest tick; of two frames in one tick, the
    later is shown).  A tick with no new frame (a gap in the recording) keeps the previous
    frame, as a camera's held output does.

    .. code-block:: yaml

        name: image_source
        output_ports:
        - color_image   # abstract ImageRgba8U (W x H; alpha 255): the frame shown; 0 x 0 before the first
        - image_time    # 1: the shown frame's capture time, s; NaN before the first
    """

    def __init__(self, frames, period: float, offset: float | None = None):
        super().__init__()
        times = np.array([float(t) for t, _ in frames], dtype=float)
        if not len(frames):
            raise ValueError("ImageSource needs at least one frame")
        if not (math.isfinite(period) and period > 0):
            raise ValueError(f"period must be a positive number of seconds, got {period}")
        if not np.isfinite(times).all() or np.any(np.diff(times) < 0):
            raise ValueError("the frames' times must be finite and sorted")
        shapes = {np.shape(image) for _, image in frames}
        if len(shapes) != 1 or len(next(iter(shapes))) != 3 or next(iter(shapes))[2] != 3:
            raise ValueError(f"the frames must be RGB (H, W, 3) arrays of one size, got {sorted(shapes)}")
        self._images = [np.asarray(image, dtype=np.uint8) for _, image in frames]
        self._times = times
        self._period = float(period)
        self.height, self.width = next(iter(shapes))[:2]
        self._index = self.DeclareAbstractState(AbstractValue.Make(-1))
        self.DeclarePeriodicUnrestrictedUpdateEvent(self._period, float(times[0] if offset is None else offset),
                                                    self._Advance)
        state = {self.abstract_state_ticket(self._index)}
        self.DeclareAbstractOutputPort("color_image", lambda: AbstractValue.Make(ImageRgba8U(0, 0)),
                                       self._CalcImage, state)
        self.DeclareVectorOutputPort("image_time", 1, self._CalcTime, state)

    @property
    def times(self) -> np.ndarray:
        """The frames' capture times, s (a copy)."""
        return self._times.copy()

    def frame_index(self, context) -> int:
        """The shown frame's index, -1 before the first."""
        return int(context.get_abstract_state(int(self._index)).get_value())

    def _Advance(self, context, state):
        t = context.get_time() + 0.5 * self._period
        k = int(np.searchsorted(self._times, t, side="right")) - 1
        state.get_mutable_abstract_state(int(self._index)).set_value(max(k, self.frame_index(context)))

    def _CalcImage(self, context, output):
        k = self.frame_index(context)
        if k < 0:
            output.set_value(ImageRgba8U(0, 0))
            return
        image = ImageRgba8U(self.width, self.height)
        image.mutable_data[:, :, :3] = self._images[k]
        image.mutable_data[:, :, 3] = 255
        output.set_value(image)

    def _CalcTime(self, context, output: BasicVector):
        k = self.frame_index(context)
        output.SetFromVector([self._times[k] if k >= 0 else math.nan])


__all__ = ["ImageSource"]
