"""How close the arm came to its limits: peak joint velocity, acceleration and torque as
ratios of their limits, and the smallest distance to each position limit."""
from __future__ import annotations

import math

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import LeafSystem


class JointLimitMonitor(LeafSystem):
    """Samples the arm every ``period`` (the plant's, 1 kHz; a publish event) and keeps, per joint, the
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
        self._lo = [float(v) for v in lower]
        self._hi = [float(v) for v in upper]
        n = self._n = len(self._lo)
        self._vmax = [float(v) for v in np.broadcast_to(np.asarray(velocity_limit, dtype=float), (n,))]
        self._amax = [float(v) for v in np.broadcast_to(np.asarray(acceleration_limit, dtype=float), (n,))]
        self._tmax = [float(v) for v in np.broadcast_to(np.asarray(effort_limit, dtype=float), (n,))]
        self._T = float(period)
        self._state = self.DeclareVectorInputPort("state", 2 * n)
        self._torque = self.DeclareVectorInputPort("torque", n)
        # the peaks live in a mutable record updated by a publish event (as the logger's
        # rows): no discrete-state copy every 1 ms tick
        self._record = self.DeclareAbstractState(AbstractValue.Make(_Peaks(n)))
        self.DeclarePeriodicPublishEvent(self._T, 0.0, self._Sample)

    def _Sample(self, context):
        rec = context.get_abstract_state(int(self._record)).get_value()
        n = self._n
        x = self._state.Eval(context).tolist()
        q, v = x[:n], x[n:]
        torque = self._torque.Eval(context).tolist() if self._torque.HasValue(context) else None
        for i in range(n):
            r = abs(v[i]) / self._vmax[i]
            if r > rec.v[i]:
                rec.v[i] = r
            if rec.previous is not None:
                r = abs(v[i] - rec.previous[i]) / self._T / self._amax[i]
                if r > rec.a[i]:
                    rec.a[i] = r
            if torque is not None:
                r = abs(torque[i]) / self._tmax[i]
                if r > rec.t[i]:
                    rec.t[i] = r
            m = min(q[i] - self._lo[i], self._hi[i] - q[i])
            if m < rec.margin[i]:
                rec.margin[i] = m
        rec.previous = v

    def report(self, context) -> dict:
        """Peak ratios (max over joints and per joint) and the smallest position margin (rad)."""
        rec = context.get_abstract_state(int(self._record)).get_value()
        return {"peak_velocity_ratio": max(rec.v), "peak_acceleration_ratio": max(rec.a),
                "peak_torque_ratio": max(rec.t), "min_position_margin_rad": min(rec.margin),
                "per_joint": {"velocity_ratio": list(rec.v), "acceleration_ratio": list(rec.a),
                              "torque_ratio": list(rec.t), "position_margin_rad": list(rec.margin)}}


class _Peaks:
    def __init__(self, n: int):
        self.v, self.a, self.t = [0.0] * n, [0.0] * n, [0.0] * n
        self.margin = [math.inf] * n
        self.previous = None

    def __copy__(self):            # a context clone gets its own record
        other = _Peaks(len(self.v))
        other.v, other.a, other.t, other.margin = list(self.v), list(self.a), list(self.t), list(self.margin)
        other.previous = None if self.previous is None else list(self.previous)
        return other

    __deepcopy__ = lambda self, memo: self.__copy__()  # noqa: E731
