"""The inverse-depth observer of point features as a sampled system (the alternative to
:class:`drake_vs.systems.depth_estimator.DepthEstimator`, same ports)."""
from __future__ import annotations

import math

import numpy as np
from pydrake.systems.framework import LeafSystem

from drake_vs.core.depth_observer import DepthObserver


class DepthObserverSystem(LeafSystem):
    """:class:`drake_vs.core.depth_observer.DepthObserver` sampled at t_k = offset + k * period.

    .. code-block:: yaml

        name: depth_observer
        input_ports:
        - features   # 2n normalised image coordinates
        - visible    # n, 1.0 / 0.0
        - twist      # 6, the camera twist commanded at this sample (applied over the next period)
        output_ports:
        - depths     # n, m: the estimate at this sample (``initial`` until the first motion)
        - excitation # 3n: per point the accumulated decay exponent (error time constants the
                     #   motion gave), |a| (the translation across the ray, normalised / s, of
                     #   the last interval) and 1.0 once the depth is claimed observed

    At sample k the observer is integrated from sample k-1 to k under the twist commanded at
    k-1 (held), the features interpolated between the two measurements; the output depends on
    ``features`` and the state only, so it can feed the servo law whose twist it reads.  A
    sample with an unseen point or non-finite features breaks the history: the next valid
    sample restarts the image part from the measurement, the depth from the last estimate (the
    excitation already counted is kept).  :meth:`report` gives the convergence condition at a
    context (the run's summary).
    """

    def __init__(self, initial, period: float, offset: float = 0.0,
                 observer: DepthObserver | None = None):
        super().__init__()
        initial = np.asarray(initial, dtype=float).reshape(-1)
        if not (np.all(np.isfinite(initial)) and np.all(initial > 0)):
            raise ValueError(f"initial depths must be positive and finite, got {initial}")
        if not period > 0:
            raise ValueError(f"period must be positive, got {period}")
        self._obs = observer or DepthObserver()
        n = self._n = initial.size
        self._T = float(period)
        # [have_prev, s_hat (2n), chi_hat (n), excitation (n), ray_motion (n), xy_prev (2n),
        #  twist_prev (6), claimed_time (n, NaN: not yet)]
        sizes = (("have", 1), ("s_hat", 2 * n), ("chi", n), ("excitation", n), ("ray", n),
                 ("xy_prev", 2 * n), ("twist_prev", 6), ("claimed", n))
        self._sl, start = {}, 0
        for name, size in sizes:
            self._sl[name] = slice(start, start + size)
            start += size
        x0 = np.zeros(start)
        x0[self._sl["chi"]] = self._obs._clip(1.0 / initial)
        x0[self._sl["claimed"]] = np.nan
        self._xd = self.DeclareDiscreteState(x0)
        self._features = self.DeclareVectorInputPort("features", 2 * n)
        self._visible = self.DeclareVectorInputPort("visible", n)
        self._twist = self.DeclareVectorInputPort("twist", 6)
        deps = {self.input_port_ticket(self._features.get_index()), self.xd_ticket()}
        self.DeclareVectorOutputPort("depths", n, self._CalcDepths, deps)
        self.DeclareVectorOutputPort("excitation", 3 * n, self._CalcExcitation, deps)
        self.DeclarePeriodicDiscreteUpdateEvent(self._T, float(offset), self._Update)

    @property
    def observer(self) -> DepthObserver:
        return self._obs

    def _advance(self, context) -> tuple[np.ndarray, bool]:
        """(the state at this sample, whether this sample's features are usable)."""
        x = context.get_discrete_state(self._xd).get_value().copy()
        xy = self._features.Eval(context).reshape(-1, 2)
        seen = bool(self._visible.Eval(context).min() > 0.5 and np.all(np.isfinite(xy)))
        if not seen:
            return x, False
        sl = self._sl
        if x[sl["have"]][0] > 0.5:
            state = {"s_hat": x[sl["s_hat"]].reshape(-1, 2), "chi_hat": x[sl["chi"]],
                     "excitation": x[sl["excitation"]], "ray_motion": x[sl["ray"]]}
            state = self._obs.step(state, x[sl["xy_prev"]].reshape(-1, 2), xy, x[sl["twist_prev"]], self._T)
        else:                                  # the first sample (or after a break)
            state = {"s_hat": xy.copy(), "chi_hat": x[sl["chi"]], "excitation": x[sl["excitation"]],
                     "ray_motion": np.zeros(self._n)}
        x[sl["s_hat"]] = state["s_hat"].reshape(-1)
        x[sl["chi"]] = state["chi_hat"]
        x[sl["excitation"]] = state["excitation"]
        x[sl["ray"]] = state["ray_motion"]
        claimed = x[sl["claimed"]]
        new = np.isnan(claimed) & self._obs.converged(state)
        claimed[new] = context.get_time()
        x[sl["claimed"]] = claimed
        return x, True

    def _CalcDepths(self, context, output):
        x, _ = self._advance(context)
        output.SetFromVector(1.0 / x[self._sl["chi"]])

    def _CalcExcitation(self, context, output):
        x, _ = self._advance(context)
        output.SetFromVector(np.concatenate([x[self._sl["excitation"]], x[self._sl["ray"]],
                                             (~np.isnan(x[self._sl["claimed"]])).astype(float)]))

    def _Update(self, context, discrete_state):
        x, seen = self._advance(context)
        sl = self._sl
        if seen:
            x[sl["have"]] = 1.0
            x[sl["xy_prev"]] = self._features.Eval(context)
            x[sl["twist_prev"]] = self._twist.Eval(context)
        else:
            x[sl["have"]] = 0.0
        discrete_state.set_value(self._xd, x)

    def report(self, context) -> dict:
        """The convergence condition at the root ``context`` (the diagram's, or this system's
        own when it is the root): per point the depth estimate (m), the excitation (error time
        constants the motion provided), the last |a| (translation across the ray, normalised
        units / s), whether the depth is claimed observed and when (s; None: never), and the
        claim's threshold."""
        context = self.GetMyContextFromRoot(context)
        x = context.get_discrete_state(self._xd).get_value()
        sl = self._sl
        claimed = x[sl["claimed"]]
        return {"depth": (1.0 / x[sl["chi"]]).tolist(),
                "excitation": x[sl["excitation"]].tolist(),
                "ray_motion": x[sl["ray"]].tolist(),
                "converged": [bool(not math.isnan(c)) for c in claimed],
                "converged_at": [None if math.isnan(c) else float(c) for c in claimed],
                "min_time_constants": self._obs.min_time_constants,
                "condition": "the camera translates across each point's ray (|a| > 0; "
                             "not along the ray)"}


__all__ = ["DepthObserverSystem"]
