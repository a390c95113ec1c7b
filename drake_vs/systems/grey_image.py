"""Camera images to the grey float image (and depth) a photometric servo reads."""
from __future__ import annotations

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import LeafSystem
from pydrake.systems.sensors import ImageDepth32F, ImageRgba8U

from drake_vs.core.features.luminance import grey
from drake_vs.core.schedule import value_at


class GreyImage(LeafSystem):
    """The colour image in grey levels (float32 (H, W), [0, 255]: ITU-R 601 luma, converted
    once here) and the depth image as a float32 (H, W) array (m).

    .. code-block:: yaml

        name: grey_image
        input_ports:
        - color_image   # ImageRgba8U
        - depth_image   # ImageDepth32F (unconnected: the depth output is not available)
        output_ports:
        - image         # abstract numpy float32 (H, W), grey levels
        - depth         # abstract numpy float32 (H, W), m

    ``light_changes``: [(t, scale), ...] -- from simulated time t (s) on the scene's light
    is ``scale`` times the renderer's (the last change at or before the time applies):
    the grey levels are multiplied by it and clipped to 255, which is what a brighter or
    dimmer light does to a Lambertian surface lit by one light without ambient term (the
    renderer's default headlight).  Photometric VS assumes constant brightness; this is
    the classic way to break it.  ``occlusion``: (start (s), area share in (0, 1), grey
    level) -- from ``start`` on, a box of that grey level over ``area`` of the image at its
    bottom-right corner (sides sqrt(area) times the image's), after the light change.
    """

    def __init__(self, width: int, height: int, light_changes=(), occlusion=None):
        super().__init__()
        self._occlusion = None
        if occlusion is not None:
            start, area, level = (float(v) for v in occlusion)
            if not (start >= 0.0 and 0.0 < area < 1.0 and 0.0 <= level <= 255.0):
                raise ValueError(f"an occlusion needs start >= 0, area in (0, 1) and a grey level in [0, 255], "
                                 f"got {occlusion}")
            side = np.sqrt(area)
            self._occlusion = (start, height - int(round(side * height)), width - int(round(side * width)),
                               np.float32(level))
        self._changes = sorted((float(t), float(s)) for t, s in light_changes)
        for t, s in self._changes:
            if not (0.0 <= s < 100.0) or not t >= 0.0:
                raise ValueError(f"a light change needs time >= 0 and scale in [0, 100), got ({t}, {s})")
        self._color = self.DeclareAbstractInputPort("color_image", AbstractValue.Make(ImageRgba8U(width, height)))
        self._depth = self.DeclareAbstractInputPort("depth_image", AbstractValue.Make(ImageDepth32F(width, height)))
        blank = np.zeros((height, width), np.float32)
        # the grey image depends on time only through a light change
        timed = bool(self._changes) or self._occlusion is not None
        image_ticket = {self._color.ticket()} | ({self.time_ticket()} if timed else set())
        self.DeclareAbstractOutputPort("image", lambda: AbstractValue.Make(blank.copy()), self._CalcImage,
                                       image_ticket)
        self.DeclareAbstractOutputPort("depth", lambda: AbstractValue.Make(blank.copy()), self._CalcDepth,
                                       {self._depth.ticket()})

    def light_scale(self, t: float) -> float:
        return value_at(t, 1.0, self._changes)

    def _CalcImage(self, context, output):
        I = grey(self._color.Eval(context).data)
        scale = self.light_scale(context.get_time())
        if scale != 1.0:
            I = np.minimum(I * np.float32(scale), np.float32(255.0))
        if self._occlusion is not None and context.get_time() >= self._occlusion[0]:
            _, row, col, level = self._occlusion
            I = I.copy() if scale == 1.0 else I
            I[row:, col:] = level
        output.set_value(I)

    def _CalcDepth(self, context, output):
        output.set_value(np.ascontiguousarray(self._depth.Eval(context).data[..., 0], dtype=np.float32))


__all__ = ["GreyImage"]
