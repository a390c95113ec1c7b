"""Records named vector signals once per servo step."""
from __future__ import annotations

import numpy as np
from pydrake.systems.framework import LeafSystem


class ServoLogger(LeafSystem):
    """Periodic sink: at every t_k = offset + k * period (k = 0, 1, ...) it records each input.

    Drake publishes at t_k before the discrete updates at t_k, so a row holds the
    state a servo step saw and the command it issued; the first row (t = 0) is
    the initial state.  ``inputs`` maps port names to sizes.  Records are kept per
    context (as Drake's ``VectorLogSink`` does); read them with :meth:`records`.
    """

    def __init__(self, period: float, inputs: dict[str, int], offset: float = 0.0):
        super().__init__()
        if not period > 0:
            raise ValueError(f"period must be positive, got {period}")
        self._ports = {name: self.DeclareVectorInputPort(name, size) for name, size in inputs.items()}
        self._log = self.DeclareAbstractState(_new_log())
        self.DeclarePeriodicPublishEvent(period, offset, self._Record)

    def _Record(self, context):
        log = context.get_abstract_state(int(self._log)).get_value()
        log["t"].append(context.get_time())
        for name, port in self._ports.items():
            log[name].append(port.Eval(context).copy())

    def records(self, context) -> dict[str, np.ndarray]:
        """{"t": (N,), name: (N, size), ...} from this system's ``context``."""
        log = context.get_abstract_state(int(self._log)).get_value()
        out = {"t": np.asarray(log["t"])}
        for name, port in self._ports.items():
            rows = log[name]
            out[name] = np.asarray(rows) if rows else np.zeros((0, port.size()))
        return out

    def last_row(self, context) -> dict | None:
        """The newest record of every input, or None before the first."""
        log = context.get_abstract_state(int(self._log)).get_value()
        if not log["t"]:
            return None
        return {name: rows[-1] for name, rows in log.items()}

    def num_records(self, context) -> int:
        return len(context.get_abstract_state(int(self._log)).get_value()["t"])


def _new_log():
    from collections import defaultdict
    from pydrake.common.value import AbstractValue
    return AbstractValue.Make(defaultdict(list))
