"""Detected corner pixels -> the point features the IBVS controller takes; the true
camera's features as the law's camera model reads them."""
from __future__ import annotations

import numpy as np
from pydrake.systems.framework import LeafSystem

from drake_vs.core.camera import CameraIntrinsics


class PixelsToFeatures(LeafSystem):
    """Inputs ``corners`` (2n px, OpenCV convention), ``corner_valid`` (n),
    ``corner_depths`` (n, m).  Outputs ``features`` (2n normalised coordinates,
    NaN where invalid), ``depths`` (n, m) and ``visible`` (n, 1.0/0.0)."""

    def __init__(self, camera: CameraIntrinsics, num_points: int):
        super().__init__()
        self._camera = camera
        n = num_points
        self._corners = self.DeclareVectorInputPort("corners", 2 * n)
        self._valid = self.DeclareVectorInputPort("corner_valid", n)
        self._depths = self.DeclareVectorInputPort("corner_depths", n)
        self.DeclareVectorOutputPort("features", 2 * n, self._CalcFeatures,
                                     {self._corners.ticket(), self._valid.ticket()})
        self.DeclareVectorOutputPort("depths", n, self._CalcDepths, {self._depths.ticket()})
        self.DeclareVectorOutputPort("visible", n, self._CalcVisible,
                                     {self._valid.ticket(), self._corners.ticket()})

    def _CalcFeatures(self, context, output):
        uv = self._corners.Eval(context).reshape(-1, 2)
        xy = self._camera.normalize(uv)
        xy[self._valid.Eval(context) < 0.5] = np.nan
        output.SetFromVector(xy.reshape(-1))

    def _CalcDepths(self, context, output):
        output.SetFromVector(self._depths.Eval(context))

    def _CalcVisible(self, context, output):
        uv = self._corners.Eval(context).reshape(-1, 2)
        ok = (self._valid.Eval(context) > 0.5) & np.isfinite(uv).all(axis=1)
        output.SetFromVector(ok.astype(float))


class ModelFeatures(LeafSystem):
    """The law's reading of the true image: normalised features of the true camera ->
    its pixels (with its distortion) -> normalised coordinates through the law's model
    ``model`` (``servo.camera_model``).  With model == camera the output is the input.

    .. code-block:: yaml

        name: model_features
        input_ports:
        - features      # 2n, normalised coordinates in the true camera (NaN: unseen)
        output_ports:
        - features      # 2n, normalised coordinates through the model (NaN: unseen)
    """

    def __init__(self, camera: CameraIntrinsics, model: CameraIntrinsics, num_points: int):
        super().__init__()
        self._camera, self._model = camera, model
        self._in = self.DeclareVectorInputPort("features", 2 * num_points)
        self.DeclareVectorOutputPort("features", 2 * num_points, self._CalcFeatures,
                                     {self._in.ticket()})

    def _CalcFeatures(self, context, output):
        xy = self._in.Eval(context).reshape(-1, 2)
        output.SetFromVector(self._model.normalize(self._camera.unnormalize(xy)).reshape(-1))
