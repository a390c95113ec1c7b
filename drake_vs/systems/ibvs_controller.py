"""IBVS servo law on point features, sampled every ``period`` seconds."""
from __future__ import annotations

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import LeafSystem, ValueProducer

from drake_vs.core.depth import DepthMode, estimate_depth
from drake_vs.core.ibvs import PointIbvs
from drake_vs.core.task import ServoOutput

#: Leading entries of the ``diagnostics`` output, then depth_used (n), then error (2n).
DIAGNOSTIC_NAMES = ("error_norm", "condition_number", "gain", "saturation_scale", "valid")


class IbvsController(LeafSystem):
    """Wraps :class:`drake_vs.core.ibvs.PointIbvs` as a periodic Drake system.

    Inputs: ``features`` (2n normalised coordinates), ``depths`` (n, m: the
    measured depth, used by the ``true`` depth policy), ``visible`` (n, 1.0/0.0),
    and the optional ``error_rate`` (2n, feed-forward de/dt from target motion;
    unconnected means zero).

    Outputs: ``twist`` (6, camera twist in the camera frame, m/s and rad/s) and
    ``diagnostics`` (see :data:`DIAGNOSTIC_NAMES`).  The output at a sample time
    t_k is computed from that sample's inputs (no added delay: a delay, when
    wanted, is a separate system in the diagram).  When a feature is invisible or
    its depth is unusable the twist is zero and ``valid`` is 0.

    State, updated at every sample t_k = offset + k * period: the first sample time
    and L^+e there (for the continuity term), and the depth estimator's history.
    """

    def __init__(self, task: PointIbvs, period: float, offset: float = 0.0):
        super().__init__()
        if not period > 0:
            raise ValueError(f"period must be positive, got {period}")
        if not offset >= 0:
            raise ValueError(f"offset must be >= 0, got {offset}")
        self._task = task
        self._period = float(period)
        n = task.num_points
        self._n = n
        self._W = task.depth.window if task.depth.mode is DepthMode.ESTIMATED else 0
        self._features = self.DeclareVectorInputPort("features", 2 * n)
        self._depths = self.DeclareVectorInputPort("depths", n)
        self._visible = self.DeclareVectorInputPort("visible", n)
        self._error_rate = self.DeclareVectorInputPort("error_rate", 2 * n)
        # [started, t0, e1_initial(6)]
        self._start = self.DeclareDiscreteState(8)
        # [count, Z_estimate(n), xy history (W, 2n), twist history (W, 6)]
        init = np.zeros(1 + n + self._W * (2 * n + 6))
        if self._W:
            init[1:1 + n] = task.initial_depth_estimate()
        self._history = self.DeclareDiscreteState(init)
        self._servo = self.DeclareCacheEntry(
            "servo", ValueProducer(allocate=AbstractValue.Make(object()).Clone, calc=self._CalcServo),
            {self.all_input_ports_ticket(), self.xd_ticket()})
        ticket = {self._servo.ticket()}
        self.DeclareVectorOutputPort("twist", 6, self._CalcTwist, ticket)
        self.DeclareVectorOutputPort("diagnostics", len(DIAGNOSTIC_NAMES) + 3 * n,
                                     self._CalcDiagnostics, ticket)
        self.DeclarePeriodicDiscreteUpdateEvent(self._period, offset, self._Update)

    @property
    def task(self) -> PointIbvs:
        return self._task

    def diagnostic_names(self) -> list[str]:
        n = self._n
        return (list(DIAGNOSTIC_NAMES) + [f"depth_used{i}" for i in range(n)]
                + [f"e{i}" for i in range(2 * n)])

    # --- calculations -----------------------------------------------------
    def _split_history(self, h: np.ndarray):
        n, W = self._n, self._W
        count = int(round(h[0]))
        Z_est = h[1:1 + n]
        xy_hist = h[1 + n:1 + n + W * 2 * n].reshape(W, n, 2)
        tw_hist = h[1 + n + W * 2 * n:].reshape(W, 6)
        return count, Z_est, xy_hist, tw_hist

    def _depth_estimate(self, context, xy: np.ndarray) -> np.ndarray | None:
        if not self._W:
            return None
        count, Z_est, xy_hist, tw_hist = self._split_history(
            context.get_discrete_state(self._history).value())
        if count == 0:
            return Z_est.copy()
        c = min(count, self._W)
        return estimate_depth(np.concatenate([xy_hist[-c:], xy[None]]), tw_hist[-c:],
                              self._period, Z_est, self._task.depth.min_excitation)

    def _CalcServo(self, context, value):
        task = self._task
        xy = self._features.Eval(context).reshape(-1, 2)
        measured = self._depths.Eval(context)
        visible = self._visible.Eval(context)
        Z = task.select_depth(measured, self._depth_estimate(context, xy))
        valid = bool(visible.min() > 0.5 and np.isfinite(xy).all() and Z.min() > 0
                     and np.isfinite(Z).all())
        start = context.get_discrete_state(self._start).value()
        e1_initial = start[2:8] if start[0] > 0.5 else None
        de_dt = self._error_rate.Eval(context) if self._error_rate.HasValue(context) else None
        if valid:
            out = task.compute(xy, Z, t=context.get_time(), t0=start[1],
                               e1_initial=e1_initial, de_dt=de_dt)
        else:
            e = task.features(xy) - task.s_star
            out = ServoOutput(twist=np.zeros(6), error=e, e1=np.zeros(6), gain=0.0,
                              condition_number=np.nan)
        value.set_value((out, Z, valid))

    def _CalcTwist(self, context, output):
        output.SetFromVector(self._servo.Eval(context)[0].twist)

    def _CalcDiagnostics(self, context, output):
        out, Z, valid = self._servo.Eval(context)
        head = [float(np.linalg.norm(out.error)), out.condition_number, out.gain,
                out.saturation_scale, 1.0 if valid else 0.0]
        output.SetFromVector(np.concatenate([head, Z, out.error]))

    def _Update(self, context, discrete_state):
        out, Z, valid = self._servo.Eval(context)
        start = context.get_discrete_state(self._start).value()
        if start[0] < 0.5 and valid:
            discrete_state.set_value(self._start, np.concatenate([[1.0, context.get_time()], out.e1]))
        if self._W:
            n, W = self._n, self._W
            count, _, xy_hist, tw_hist = self._split_history(
                context.get_discrete_state(self._history).value().copy())
            xy = self._features.Eval(context).reshape(1, n, 2)
            if valid:
                xy_hist = np.concatenate([xy_hist[1:], xy])
                tw_hist = np.concatenate([tw_hist[1:], out.twist[None]])
                count = min(count + 1, W)
            else:
                count = 0   # the history is broken; restart the estimate from the last value
            discrete_state.set_value(self._history, np.concatenate(
                [[count], Z, xy_hist.reshape(-1), tw_hist.reshape(-1)]))
