"""How close the arm came to its limits: peak joint velocity, acceleration and torque as
ratios of their limits, and the smallest distance to each position limit."""
from __future__ import annotations

import numpy as np
from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.systems.primitives import VectorLogSink


class JointLimitMonitor(Diagram):
    """Samples the arm every ``period`` (the plant's, 1 kHz) into Drake's C++ log sinks, so no
    Python runs at that rate; :meth:`report` computes, per joint, the peaks of |v| / v_max,
    |dv/dt| / a_max (finite difference over one period) and |tau| / tau_max, and the smallest
    distance to the nearer position limit (rad), from the logs after the run.

    .. code-block:: yaml

        name: joint_limit_monitor
        input_ports:
        - state    # 2n: q (rad), v (rad/s) of the arm
        - torque   # n: the actuation applied (N m)

    Read the result with :meth:`report` from the system's own context after a run.  Memory: the
    logs hold 3n numbers a sample (an hour simulated at 1 kHz with 6 joints: 0.5 GB).
    """

    def __init__(self, lower, upper, velocity_limit, acceleration_limit, effort_limit, period: float):
        super().__init__()
        self._lo = np.asarray(lower, dtype=float)
        self._hi = np.asarray(upper, dtype=float)
        n = self._n = self._lo.size
        self._vmax = np.broadcast_to(np.asarray(velocity_limit, dtype=float), (n,))
        self._amax = np.broadcast_to(np.asarray(acceleration_limit, dtype=float), (n,))
        self._tmax = np.broadcast_to(np.asarray(effort_limit, dtype=float), (n,))
        self._T = float(period)
        builder = DiagramBuilder()
        self._state_log = builder.AddNamedSystem("state_log", VectorLogSink(2 * n, self._T))
        self._torque_log = builder.AddNamedSystem("torque_log", VectorLogSink(n, self._T))
        builder.ExportInput(self._state_log.get_input_port(), "state")
        builder.ExportInput(self._torque_log.get_input_port(), "torque")
        builder.BuildInto(self)

    def report(self, context) -> dict:
        """Peak ratios (max over joints and per joint) and the smallest position margin (rad)."""
        n = self._n
        x = self._state_log.GetLog(self.GetSubsystemContext(self._state_log, context)).data()
        tau = self._torque_log.GetLog(self.GetSubsystemContext(self._torque_log, context)).data()
        q, v = x[:n], x[n:]
        zeros = np.zeros(n)
        vr = np.abs(v) / self._vmax[:, None]
        ar = np.abs(np.diff(v, axis=1)) / self._T / self._amax[:, None]
        tr = np.abs(tau) / self._tmax[:, None]
        margin = np.minimum(q - self._lo[:, None], self._hi[:, None] - q)
        # a peak of no samples is 0 (the margin +inf), as before the first sample
        v_peak = vr.max(axis=1, initial=0.0) if vr.size else zeros
        a_peak = ar.max(axis=1, initial=0.0) if ar.size else zeros
        t_peak = tr.max(axis=1, initial=0.0) if tr.size else zeros
        m_min = margin.min(axis=1, initial=np.inf) if margin.size else np.full(n, np.inf)
        per = {"velocity_ratio": v_peak.tolist(), "acceleration_ratio": a_peak.tolist(),
               "torque_ratio": t_peak.tolist(), "position_margin_rad": m_min.tolist()}
        return {"peak_velocity_ratio": max(per["velocity_ratio"]),
                "peak_acceleration_ratio": max(per["acceleration_ratio"]),
                "peak_torque_ratio": max(per["torque_ratio"]),
                "min_position_margin_rad": min(per["position_margin_rad"]), "per_joint": per}


__all__ = ["JointLimitMonitor"]
