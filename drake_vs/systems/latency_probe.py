"""Measures, in simulation, when each camera frame's command reaches the arm."""
from __future__ import annotations

import math

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import LeafSystem


class LatencyProbe(LeafSystem):
    """At every joint-loop tick, records the capture time stamp of the command the
    safety layer holds (input ``capture_time``) and the joint integrator's desired
    velocity (input ``desired_state``, (q_d, qdot_d)).  :meth:`latencies` returns, for
    each new stamp, the time from capture until the desired velocity first changed,
    plus one tick for the plant to act on it (the plant reads the desired state at
    its next step)."""

    def __init__(self, nq: int, period: float):
        super().__init__()
        self._nq = nq
        self._T = float(period)
        self._stamp = self.DeclareVectorInputPort("capture_time", 1)
        self._desired = self.DeclareVectorInputPort("desired_state", 2 * nq)
        self._log = self.DeclareAbstractState(_new())
        self.DeclarePeriodicPublishEvent(period, 0.0, self._Record)

    def _Record(self, context):
        log = context.get_abstract_state(int(self._log)).get_value()
        log.append((context.get_time(), float(self._stamp.Eval(context)[0]),
                    self._desired.Eval(context)[self._nq:].copy()))

    def latencies(self, context) -> np.ndarray:
        """(capture time, measured latency in s) for each command that reached the arm."""
        log = context.get_abstract_state(int(self._log)).get_value()
        out = []
        pending = None          # (stamp, qdot when the stamp appeared)
        for t, stamp, qdot in log:
            if math.isfinite(stamp) and (pending is None or stamp > pending[0]) and \
                    not any(stamp == o[0] for o in out):
                pending = (stamp, qdot)
                continue
            if pending is not None and not np.array_equal(qdot, pending[1]):
                out.append((pending[0], t + self._T - pending[0]))
                pending = None
        return np.array(out).reshape(-1, 2)


def _new():
    return AbstractValue.Make([])
