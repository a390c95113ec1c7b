"""The calibration scene: the station (arm, workcell, tag, plate, occluders) and its true camera,
rendered at given joint positions without simulating -- the images a hand-eye calibration
detects the tag in (``drake-vs calibrate hand-eye``)."""
from __future__ import annotations

from typing import Optional

import numpy as np
from pydrake.math import RigidTransform
from pydrake.systems.framework import DiagramBuilder

from drake_vs.core.camera import CameraIntrinsics
from drake_vs.diagrams import station
from drake_vs.systems.frame_capture import RoiRenderer


class CalibrationScene:
    """:func:`~drake_vs.diagrams.station.MakeStation`'s scene for ``robot`` at joint positions
    ``q0``: the camera with intrinsics ``camera`` (its lens distortion included), ``sensor`` a
    :class:`~drake_vs.diagrams.station.SensorConfig` (or anything with its attributes), ``tag``
    a :class:`~drake_vs.diagrams.station.TagConfig` (``id``, ``size``) at ``X_WO``,
    ``occluders`` and ``plate`` as MakeStation takes them.  :meth:`render` draws the true
    camera's full frame (no region of interest, no image noise)."""

    def __init__(self, robot: station.RobotConfig, q0, camera: CameraIntrinsics, sensor, *, tag,
                 X_WO: RigidTransform, occluders=(), plate: Optional[station.PlateConfig] = None):
        builder = DiagramBuilder()
        self.camera = camera
        st = station.MakeStation(builder, robot, np.asarray(q0, dtype=float), camera, sensor, tag=tag,
                                 X_WO=X_WO, occluders=tuple(occluders), plate=plate)
        self.plant, self.scene_graph, self.arm = st.plant, st.scene_graph, st.arm
        self.diagram = builder.Build()
        self.context = self.diagram.CreateDefaultContext()
        frame = self.plant.GetFrameByName(station.CAMERA_FRAME, self.arm)
        self.renderer = RoiRenderer(camera, self.plant.GetBodyFrameIdOrThrow(frame.body().index()),
                                    frame.GetFixedPoseInBodyFrame(), station.RENDERER, roi_margin=None)

    def render(self, q) -> np.ndarray:
        """The colour image the camera sees with the arm at joint positions ``q``."""
        plant_ctx = self.plant.GetMyMutableContextFromRoot(self.context)
        self.plant.SetPositions(plant_ctx, self.arm, q)
        sg_ctx = self.scene_graph.GetMyContextFromRoot(self.context)
        return self.renderer.render(self.scene_graph.get_query_output_port().Eval(sg_ctx))[0]


__all__ = ["CalibrationScene"]
