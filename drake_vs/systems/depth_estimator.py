"""Online depth estimate of point features from their motion (its own small system)."""
from __future__ import annotations

import numpy as np
from pydrake.systems.framework import LeafSystem

from drake_vs.core.depth import estimate_depth


class DepthEstimator(LeafSystem):
    """Least-squares depth of each point from the last ``window`` sample intervals
    (:func:`drake_vs.core.depth.estimate_depth`, Papanikolopoulos), sampled at
    t_k = offset + k * period.

    .. code-block:: yaml

        name: depth_estimator
        input_ports:
        - features   # 2n normalised image coordinates
        - visible    # n, 1.0 / 0.0
        - twist      # 6, the camera twist commanded at this sample (applied over the next period)
        output_ports:
        - depths     # n, m: the estimate at this sample (``initial`` until there is one)

    The output depends on ``features`` and the state only (the twist of this sample
    is recorded by the update), so it can feed the servo law whose twist it reads.
    A sample with an unseen point or a non-finite depth breaks the history: the
    estimate restarts from the last value.
    """

    def __init__(self, initial, window: int, period: float, offset: float = 0.0,
                 min_excitation: float = 1e-10):
        super().__init__()
        initial = np.asarray(initial, dtype=float).reshape(-1)
        if not (np.all(np.isfinite(initial)) and np.all(initial > 0)):
            raise ValueError(f"initial depths must be positive and finite, got {initial}")
        if window < 1:
            raise ValueError(f"depth window must be >= 1, got {window}")
        if not period > 0:
            raise ValueError(f"period must be positive, got {period}")
        n = self._n = initial.size
        self._W, self._T, self._min_excitation = int(window), float(period), float(min_excitation)
        self._features = self.DeclareVectorInputPort("features", 2 * n)
        self._visible = self.DeclareVectorInputPort("visible", n)
        self._twist = self.DeclareVectorInputPort("twist", 6)
        # [count, Z_estimate(n), xy history (W, 2n), twist history (W, 6)]
        state = np.zeros(1 + n + self._W * (2 * n + 6))
        state[1:1 + n] = initial
        self._history = self.DeclareDiscreteState(state)
        self.DeclareVectorOutputPort(
            "depths", n, self._CalcDepths,
            {self.input_port_ticket(self._features.get_index()), self.xd_ticket()})
        self.DeclarePeriodicDiscreteUpdateEvent(self._T, float(offset), self._Update)

    def _split(self, h: np.ndarray):
        n, W = self._n, self._W
        return (int(round(h[0])), h[1:1 + n], h[1 + n:1 + n + W * 2 * n].reshape(W, n, 2),
                h[1 + n + W * 2 * n:].reshape(W, 6))

    def _estimate(self, context) -> np.ndarray:
        count, Z, xy_hist, tw_hist = self._split(context.get_discrete_state(self._history).get_value())
        if count == 0:
            return Z.copy()
        xy = self._features.Eval(context).reshape(1, -1, 2)
        c = min(count, self._W)
        return estimate_depth(np.concatenate([xy_hist[-c:], xy]), tw_hist[-c:], self._T, Z,
                              self._min_excitation)

    def _CalcDepths(self, context, output):
        output.SetFromVector(self._estimate(context))

    def _Update(self, context, discrete_state):
        Z = self._estimate(context)
        count, _, xy_hist, tw_hist = self._split(
            context.get_discrete_state(self._history).get_value().copy())
        xy = self._features.Eval(context).reshape(1, self._n, 2)
        valid = bool(self._visible.Eval(context).min() > 0.5 and np.isfinite(xy).all()
                     and np.isfinite(Z).all() and Z.min() > 0)
        if valid:
            xy_hist = np.concatenate([xy_hist[1:], xy])
            tw_hist = np.concatenate([tw_hist[1:], self._twist.Eval(context)[None]])
            count = min(count + 1, self._W)
        else:
            count = 0   # the history is broken; restart the estimate from the last value
        discrete_state.set_value(self._history, np.concatenate(
            [[count], Z, xy_hist.reshape(-1), tw_hist.reshape(-1)]))
