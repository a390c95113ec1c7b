"""Pose of the target in the camera, cMo = X_CO: from the image points (PnP) or the truth."""
from __future__ import annotations

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform
from pydrake.systems.framework import LeafSystem, ValueProducer

from drake_vs.core.camera import CameraIntrinsics
from drake_vs.perception.pnp import pose_from_points


class PnpPoseEstimator(LeafSystem):
    """``cv2.solvePnP`` on the image points (see :func:`drake_vs.core.schemes.pose_from_points`).

    Inputs ``features`` (2n normalised coordinates) and ``visible`` (n).  Outputs
    ``X_CO`` (RigidTransform; identity when not valid) and ``valid`` (1).
    """

    def __init__(self, camera: CameraIntrinsics, object_points, method: str = "auto"):
        super().__init__()
        self._camera = camera
        self._P = np.asarray(object_points, dtype=float).reshape(-1, 3)
        self._method = method
        n = self._P.shape[0]
        self._features = self.DeclareVectorInputPort("features", 2 * n)
        self._visible = self.DeclareVectorInputPort("visible", n)
        self._pnp = self.DeclareCacheEntry(
            "pnp", ValueProducer(allocate=AbstractValue.Make(object()).Clone, calc=self._CalcPnp),
            {self.all_input_ports_ticket()})
        ticket = {self._pnp.ticket()}
        self.DeclareAbstractOutputPort("X_CO", lambda: AbstractValue.Make(RigidTransform()), self._CalcPose,
                                       ticket)
        self.DeclareVectorOutputPort("valid", 1, self._CalcValid, ticket)

    def estimate(self, context):
        """X_CO, or None when the points are not all seen or PnP fails."""
        return self._pnp.Eval(context)[0]

    def _CalcPnp(self, context, value):
        value.set_value((self._solve(context),))

    def _solve(self, context):
        xy = self._features.Eval(context).reshape(-1, 2)
        if not (self._visible.Eval(context).min() > 0.5 and np.isfinite(xy).all()):
            return None
        try:
            return pose_from_points(self._camera, self._camera.unnormalize(xy), self._P, self._method)
        except (ValueError, RuntimeError):
            return None

    def _CalcPose(self, context, output):
        X = self.estimate(context)
        output.set_value(X if X is not None else RigidTransform())

    def _CalcValid(self, context, output):
        output.SetFromVector([0.0 if self.estimate(context) is None else 1.0])


class TruePose(LeafSystem):
    """X_CO = X_WC^-1 X_WO from the true camera pose (input ``X_WC``) and a fixed X_WO."""

    def __init__(self, X_WO: RigidTransform):
        super().__init__()
        self._X_WO = RigidTransform(X_WO)
        self._X_WC = self.DeclareAbstractInputPort("X_WC", AbstractValue.Make(RigidTransform()))
        self.DeclareAbstractOutputPort("X_CO", lambda: AbstractValue.Make(RigidTransform()), self._Calc,
                                       {self._X_WC.ticket()})
        self.DeclareVectorOutputPort("valid", 1, lambda c, o: o.SetFromVector([1.0]))

    def _Calc(self, context, output):
        output.set_value(self._X_WC.Eval(context).inverse() @ self._X_WO)
