"""Ground truth read from the robot's state: the pose of a frame, gravity torques."""
from __future__ import annotations

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform
from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.framework import LeafSystem

from drake_vs.core.se3 import pose_to_vector


class FramePose(LeafSystem):
    """Pose X_WF of a frame of ``plant`` (the arm's control model) from the arm state.

    Input ``state`` (q, v).  Outputs ``X_WF`` (RigidTransform) and ``pose``
    (qw, qx, qy, qz, x, y, z).
    """

    def __init__(self, plant: MultibodyPlant, frame_name: str):
        super().__init__()
        self._plant = plant
        self._ctx = plant.CreateDefaultContext()
        self._frame = plant.GetFrameByName(frame_name)
        self._nq = plant.num_positions()
        self._state = self.DeclareVectorInputPort("state", plant.num_positions() + plant.num_velocities())
        self.DeclareAbstractOutputPort("X_WF", lambda: AbstractValue.Make(RigidTransform()), self._CalcX,
                                       {self._state.ticket()})
        self.DeclareVectorOutputPort("pose", 7, self._CalcPose, {self._state.ticket()})

    def num_positions(self) -> int:
        return self._nq

    def pose_at(self, q) -> RigidTransform:
        """X_WF at joint positions ``q`` (forward kinematics of the plant)."""
        self._plant.SetPositions(self._ctx, np.asarray(q, dtype=float))
        return self._frame.CalcPoseInWorld(self._ctx)

    def _CalcX(self, context, output):
        output.set_value(self.pose_at(self._state.Eval(context)[:self._nq]))

    def _CalcPose(self, context, output):
        output.SetFromVector(pose_to_vector(self.pose_at(self._state.Eval(context)[:self._nq])))


class GravityCompensation(LeafSystem):
    """Joint torques that cancel gravity, tau = -tau_g(q), from the arm state."""

    def __init__(self, plant: MultibodyPlant):
        super().__init__()
        self._plant = plant
        self._ctx = plant.CreateDefaultContext()
        self._nq = plant.num_positions()
        self._state = self.DeclareVectorInputPort("state", plant.num_positions() + plant.num_velocities())
        self.DeclareVectorOutputPort("torque", plant.num_actuators(), self._Calc)

    def _Calc(self, context, output):
        self._plant.SetPositions(self._ctx, self._state.Eval(context)[:self._nq])
        output.SetFromVector(-self._plant.CalcGravityGeneralizedForces(self._ctx))
