"""A target that moves on its own: the pose of its SceneGraph frame as a function of time."""
from __future__ import annotations

from pydrake.common.value import AbstractValue
from pydrake.geometry import FramePoseVector
from pydrake.math import RigidTransform
from pydrake.systems.framework import LeafSystem

from drake_vs.core.motion import TargetTrajectory


class TargetMotion(LeafSystem):
    """Output ``geometry_pose`` (FramePoseVector): X_WO(t) of one SceneGraph frame,
    X_WO(0) translated by :class:`drake_vs.core.motion.TargetTrajectory` ``motion``.
    Connect it to the frame's source pose port."""

    def __init__(self, frame_id, X_WO0: RigidTransform, motion):
        super().__init__()
        self._frame_id = frame_id
        self._X0 = RigidTransform(X_WO0)
        self._motion = TargetTrajectory.of(motion)
        self.DeclareAbstractOutputPort("geometry_pose", lambda: AbstractValue.Make(FramePoseVector()),
                                       self._Calc, {self.time_ticket()})

    def pose(self, t: float) -> RigidTransform:
        offset = self._motion.offset(t)
        return RigidTransform(self._X0.rotation(), self._X0.translation() + offset)

    def _Calc(self, context, output):
        poses = output.get_mutable_value()
        poses.clear()
        poses.set_value(self._frame_id, self.pose(context.get_time()))
