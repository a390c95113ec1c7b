"""How close the arm came to its limits: peak joint velocity, acceleration and torque as
ratios of their limits, and the smallest distance to each position limit."""
from __future__ import annotations

import numpy as np
from pydrake.systems.framework import LeafSystem


class JointLimitMonitor(LeafSystem):
    """Samples the arm every ``period`` (the plant's, 1 kHz) and keeps, per joint, the
    peaks of |v| / v_max, |dv/dt| / a_max (finite difference over one period) and
    |tau| / tau_max, and the smallest distance to the nearer position limit (rad).

    .. code-block:: yaml

        name: joint_limit_monitor
        input_ports:
        - state    # 2n: q (rad), v (rad/s) of the arm
        - torque   # n: the actuation applied (N m); unconnected: not monitored

    Read the result with :meth:`report` from the system's context after a run.
    """

    def __init__(self, lower, upper, velocity_limit, acceleration_limit, effort_limit, period: float):
        super().__init__()
        self._lo, self._hi = np.asarray(lower, dtype=float), np.asarray(upper, dtype=float)
        n = self._n = self._lo.size
        self._vmax = np.broadcast_to(np.asarray(velocity_limit, dtype=float), (n,)).copy()
        self._amax = np.broadcast_to(np.asarray(acceleration_limit, dtype=float), (n,)).copy()
        self._tmax = np.broadcast_to(np.asarray(effort_limit, dtype=float), (n,)).copy()
        self._T = float(period)
        self._state = self.DeclareVectorInputPort("state", 2 * n)
        self._torque = self.DeclareVectorInputPort("torque", n)
        # [started, previous v (n), peak v ratio (n), peak a ratio (n), peak tau ratio (n), min margin (n)]
        init = np.concatenate([[0.0], np.zeros(4 * n), np.full(n, np.inf)])
        self._x = self.DeclareDiscreteState(init)
        self.DeclarePeriodicDiscreteUpdateEvent(self._T, 0.0, self._Update)

    def _Update(self, context, discrete_state):
        n = self._n
        x = context.get_discrete_state(self._x).get_value().copy()
        state = self._state.Eval(context)
        q, v = state[:n], state[n:]
        peaks_v, peaks_a, peaks_t, margin = (x[1 + n * k:1 + n * (k + 1)] for k in range(1, 5))
        np.maximum(peaks_v, np.abs(v) / self._vmax, out=peaks_v)
        if x[0] > 0.5:
            np.maximum(peaks_a, np.abs(v - x[1:1 + n]) / self._T / self._amax, out=peaks_a)
        if self._torque.HasValue(context):
            np.maximum(peaks_t, np.abs(self._torque.Eval(context)) / self._tmax, out=peaks_t)
        np.minimum(margin, np.minimum(q - self._lo, self._hi - q), out=margin)
        x[0] = 1.0
        x[1:1 + n] = v
        discrete_state.set_value(self._x, x)

    def report(self, context) -> dict:
        """Peak ratios (max over joints and per joint) and the smallest position margin (rad)."""
        n = self._n
        x = context.get_discrete_state(self._x).get_value()
        v, a, t, m = (x[1 + n * k:1 + n * (k + 1)] for k in range(1, 5))
        return {"peak_velocity_ratio": float(v.max()), "peak_acceleration_ratio": float(a.max()),
                "peak_torque_ratio": float(t.max()), "min_position_margin_rad": float(m.min()),
                "per_joint": {"velocity_ratio": v.tolist(), "acceleration_ratio": a.tolist(),
                              "torque_ratio": t.tolist(), "position_margin_rad": m.tolist()}}
