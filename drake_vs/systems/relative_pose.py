"""Ground truth read from the robot's state: the pose of one frame of the arm's model in another."""
from __future__ import annotations

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform
from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.framework import LeafSystem

from drake_vs.core.se3 import pose_to_vector


class RelativePose(LeafSystem):
    """X_AB, the pose of frame ``frame_B`` in frame ``frame_A`` of ``plant`` (the arm's
    control model), from the arm state (e.g. the eye-to-hand camera C seen from the tag T
    on the flange: X_TC(q)).

    .. code-block:: yaml

        name: relative_pose
        input_ports:
        - state    # nq + nv: the arm's (q, v)
        output_ports:
        - X_AB     # RigidTransform
        - pose     # 7: (qw, qx, qy, qz, x, y, z) of X_AB, m
    """

    def __init__(self, plant: MultibodyPlant, frame_A: str, frame_B: str):
        super().__init__()
        self._plant = plant
        self._ctx = plant.CreateDefaultContext()
        self._A, self._B = plant.GetFrameByName(frame_A), plant.GetFrameByName(frame_B)
        self._nq = plant.num_positions()
        self._state = self.DeclareVectorInputPort("state", plant.num_positions() + plant.num_velocities())
        self.DeclareAbstractOutputPort("X_AB", lambda: AbstractValue.Make(RigidTransform()), self._CalcX,
                                       {self._state.ticket()})
        self.DeclareVectorOutputPort("pose", 7, self._CalcPose, {self._state.ticket()})

    def pose_at(self, q) -> RigidTransform:
        """X_AB at joint positions ``q``."""
        self._plant.SetPositions(self._ctx, np.asarray(q, dtype=float))
        return self._plant.CalcRelativeTransform(self._ctx, self._A, self._B)

    def _CalcX(self, context, output):
        output.set_value(self.pose_at(self._state.Eval(context)[:self._nq]))

    def _CalcPose(self, context, output):
        output.SetFromVector(pose_to_vector(self.pose_at(self._state.Eval(context)[:self._nq])))


__all__ = ["RelativePose"]
