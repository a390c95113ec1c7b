"""Latency compensation for IBVS: a target-motion estimate (feed-forward) and a
Smith-style predictor of the features at the time the command will act."""
from __future__ import annotations

import numpy as np
from pydrake.systems.framework import LeafSystem

from drake_vs.core.features.point import point_interaction_matrix


class TargetMotionEstimator(LeafSystem):
    """Estimates the image motion caused by the target, for the feed-forward term.

    Every ``period``: ds/dt measured from the last two samples minus the part the
    camera caused, L(s, Z) v, with v the twist the camera actually applied over that
    interval (input ``applied_twist``, held from the previous sample); low-pass
    filtered with weight ``alpha`` on the newest sample.  Inputs ``features`` (2n),
    ``depths`` (n), ``applied_twist`` (6); output ``target_rate`` (2n, 1/s), in
    normalised coordinates, zero until two samples have been seen.
    """

    def __init__(self, num_points: int, period: float, alpha: float = 0.3):
        super().__init__()
        if not 0 < alpha <= 1:
            raise ValueError(f"alpha must be in (0, 1], got {alpha}")
        n = num_points
        self._n, self._T, self._alpha = n, float(period), float(alpha)
        self._features, self._depths, self._twist = _declare_point_inputs(self, n, "applied_twist")
        # [count, previous s (2n), previous twist (6), estimate (2n)]
        self._state = self.DeclareDiscreteState(1 + 2 * n + 6 + 2 * n)
        self.DeclarePeriodicDiscreteUpdateEvent(self._T, 0.0, self._Update)
        self.DeclareVectorOutputPort("target_rate", 2 * n, self._Calc, {self.xd_ticket()})

    def _split(self, x):
        n = self._n
        return x[0], x[1:1 + 2 * n], x[1 + 2 * n:7 + 2 * n], x[7 + 2 * n:]

    def _Calc(self, context, output):
        output.SetFromVector(self._split(context.get_discrete_state(self._state).value())[3])

    def _Update(self, context, discrete_state):
        count, s_prev, v_prev, est = self._split(context.get_discrete_state(self._state).value())
        s = self._features.Eval(context)
        v = self._twist.Eval(context)
        if count >= 1 and np.isfinite(s).all() and np.isfinite(s_prev).all():
            mid = 0.5 * (s + s_prev).reshape(-1, 2)
            L = point_interaction_matrix(mid, self._depths.Eval(context))
            sample = (s - s_prev) / self._T - L @ v_prev
            est = sample if count == 1 else (1 - self._alpha) * est + self._alpha * sample
        discrete_state.set_value(self._state, np.concatenate([[min(count + 1, 2)], s, v, est]))


class SmithPredictor(LeafSystem):
    """Predicts the features d samples ahead from the commands already issued.

    With a command acting ``delay_steps`` = d samples late, the commands v_{k-d} ..
    v_{k-1} are issued but still to act; the features when v_k starts acting are,
    to first order, s_k + L(s_k, Z_k) T sum_j v_{k-j}.  Inputs ``features`` (2n),
    ``depths`` (n), ``twist`` (6: the controller's command, stored at every sample);
    output ``features`` (2n) predicted.  The output does not depend on the current
    twist, so the loop controller -> predictor -> controller has no algebraic loop.
    """

    def __init__(self, num_points: int, period: float, delay_steps: int):
        super().__init__()
        if delay_steps < 1:
            raise ValueError(f"the predictor needs a delay of at least one sample, got {delay_steps}")
        n = num_points
        self._n, self._T, self._d = n, float(period), int(delay_steps)
        self._features, self._depths, self._twist = _declare_point_inputs(self, n, "twist")
        self._state = self.DeclareDiscreteState(6 * self._d)      # v_{k-d} .. v_{k-1}
        self.DeclarePeriodicDiscreteUpdateEvent(self._T, 0.0, self._Update)
        self.DeclareVectorOutputPort("features", 2 * n, self._Calc,
                                     {self._features.ticket(), self._depths.ticket(), self.xd_ticket()})

    def _Calc(self, context, output):
        s = self._features.Eval(context)
        pending = context.get_discrete_state(self._state).value().reshape(self._d, 6).sum(axis=0)
        if not np.isfinite(s).all():
            output.SetFromVector(s)
            return
        L = point_interaction_matrix(s.reshape(-1, 2), self._depths.Eval(context))
        output.SetFromVector(s + L @ pending * self._T)

    def _Update(self, context, discrete_state):
        past = context.get_discrete_state(self._state).value().reshape(self._d, 6)
        discrete_state.set_value(self._state, np.concatenate([past[1:], self._twist.Eval(context)[None]]).ravel())


def _declare_point_inputs(system: LeafSystem, n: int, twist_name: str):
    """The ``features`` (2n), ``depths`` (n) and camera-twist (6) inputs both systems read."""
    return (system.DeclareVectorInputPort("features", 2 * n), system.DeclareVectorInputPort("depths", n),
            system.DeclareVectorInputPort(twist_name, 6))
