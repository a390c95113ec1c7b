"""Projects target points into a camera: normalised coordinates, depths, visibility."""
from __future__ import annotations

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform
from pydrake.systems.framework import LeafSystem, ValueProducer

from drake_vs.camera import CameraIntrinsics, project_points


class PointFeatureProjector(LeafSystem):
    """Ideal point-feature "sensor".

    Parameters: the camera intrinsics and the points p_WP (n, 3) in the world (m).
    Input ``X_WC`` (RigidTransform).  Outputs (each evaluated from X_WC):

    * ``features`` (2n): (x1, y1, ..., xn, yn) normalised coordinates; NaN for a
      point at or behind the camera plane (never silently projected);
    * ``depths`` (n): Z of each point in the camera frame (m), negative behind;
    * ``visible`` (n): 1.0 if the point is in front of the camera and inside the
      image, else 0.0.
    """

    def __init__(self, camera: CameraIntrinsics, p_WP):
        super().__init__()
        self._camera = camera
        self._p_WP = np.asarray(p_WP, dtype=float).reshape(-1, 3)
        n = self._p_WP.shape[0]
        self._X_WC = self.DeclareAbstractInputPort("X_WC", AbstractValue.Make(RigidTransform()))
        ticket = {self.input_port_ticket(self._X_WC.get_index())}
        self._projection = self.DeclareCacheEntry(
            "projection", ValueProducer(allocate=AbstractValue.Make(object()).Clone,
                                        calc=self._CalcProjection), ticket)
        cache_ticket = {self._projection.ticket()}
        self.DeclareVectorOutputPort("features", 2 * n, self._CalcFeatures, cache_ticket)
        self.DeclareVectorOutputPort("depths", n, self._CalcDepths, cache_ticket)
        self.DeclareVectorOutputPort("visible", n, self._CalcVisible, cache_ticket)

    @property
    def num_points(self) -> int:
        return self._p_WP.shape[0]

    def project(self, context):
        """The :class:`drake_vs.camera.Projection` of the points at this context's X_WC."""
        return self._projection.Eval(context)

    def _CalcProjection(self, context, value):
        X_CW = self._X_WC.Eval(context).inverse()
        p_C = self._p_WP @ X_CW.rotation().matrix().T + X_CW.translation()
        value.set_value(project_points(self._camera, p_C))

    def _CalcFeatures(self, context, output):
        output.SetFromVector(self.project(context).xy.reshape(-1))

    def _CalcDepths(self, context, output):
        output.SetFromVector(self.project(context).depth)

    def _CalcVisible(self, context, output):
        output.SetFromVector(self.project(context).visible.astype(float))
