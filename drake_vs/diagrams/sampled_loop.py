"""The free-flying loop as a map from one servo sample to the next, through the Simulator: the
empirical linearisation the latency analysis compares with its sampled-loop model
(:func:`drake_vs.core.stability.eigenvalues_of_sampled_map`)."""
from __future__ import annotations

import numpy as np
from pydrake.math import RigidTransform
from pydrake.systems.analysis import Simulator

from drake_vs.core import se3
from drake_vs.diagrams.free_flying import FreeFlyingDiagram


class SampledLoopMap:
    """The loop of a built free-flying diagram ``system`` around the goal camera pose ``X_goal``.

    State x = (delta, u): delta (6) the camera pose relative to the goal, X_WC =
    X_goal * X(delta) with delta = (translation, theta u) of X_goal^-1 X_WC (a local
    chart, enough for eigenvalues at the fixed point), and u the commands held in
    the delay system (6 per delayed sample, :meth:`FreeFlyingDiagram.delay_state`).
    ``step(x)`` simulates one period T; ``size`` is the length of x.
    """

    def __init__(self, system: FreeFlyingDiagram, X_goal: RigidTransform):
        self.system = system
        self.X_goal = X_goal
        self.simulator = Simulator(system.diagram)
        self.context = self.simulator.get_mutable_context()
        self.size = 6 + system.delay_state(self.context).size

    def _pose(self, delta):
        return self.X_goal @ se3.pose(delta[:3], delta[3:])

    def _delta(self, X):
        dX = self.X_goal.inverse() @ X
        return np.concatenate([dX.translation(), se3.theta_u(dX.rotation())])

    def step(self, x: np.ndarray) -> np.ndarray:
        x = np.asarray(x, dtype=float)
        ctx = self.context
        ctx.SetTime(0.0)
        cam_ctx = self.system.camera.GetMyMutableContextFromRoot(ctx)
        self.system.camera.set_pose(cam_ctx, self._pose(x[:6]))
        self.system.set_delay_state(ctx, x[6:])
        self.simulator.Initialize()
        self.simulator.AdvanceTo(self.system.period * 0.5)      # the events at t = 0 have run
        return np.concatenate([self._delta(self.system.camera.get_pose(cam_ctx)), self.system.delay_state(ctx)])


__all__ = ["SampledLoopMap"]
