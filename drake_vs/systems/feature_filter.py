"""Filtered image features and the target's image motion (its own small system)."""
from __future__ import annotations

import numpy as np
from pydrake.systems.framework import LeafSystem

from drake_vs.core.feature_filter import FeatureFilter as CoreFeatureFilter
from drake_vs.core.feature_filter import camera_feature_rate


class FeatureFilter(LeafSystem):
    """Filters the point features with :mod:`drake_vs.core.feature_filter` (a
    :class:`~drake_vs.core.feature_filter.FeatureKalmanFilter` or a
    :class:`~drake_vs.core.feature_filter.FeatureLowPass`), sampled at t_k = offset + k *
    period, ``period`` the filter's.

    .. code-block:: yaml

        name: feature_filter
        input_ports:
        - features      # 2n normalised image coordinates (x1, y1, ...), NaN when unseen
        - visible       # n, 1.0 / 0.0
        - twist         # 6, the camera twist commanded at this sample (applied over the next period)
        - depths        # n, m: the points' depths (the camera's own image motion)
        output_ports:
        - features      # 2n, filtered (an unseen point: its prediction; NaN until first seen)
        - target_rate   # 2n, normalised units per second: the image motion not caused by the camera

    The outputs at t_k are the filter's update with that sample's measurement (a point with
    ``visible`` < 0.5 or a non-finite coordinate is not measured: predict only).  They depend
    on ``features``, ``visible`` and the state only: the update event records the twist of
    this sample, and predicts over the next period with the camera's image rate
    (:func:`~drake_vs.core.feature_filter.camera_feature_rate` at the filtered points and
    ``depths``, exact for a constant twist unless ``exact_camera_motion`` is False), so the
    filter can feed the servo law whose twist it reads.  ``target_rate`` is the Kalman
    filter's estimate of the target's part of the motion (the feed-forward's error rate;
    zero for the low-pass, and for a coordinate never seen).
    """

    def __init__(self, feature_filter: CoreFeatureFilter, num_points: int, offset: float = 0.0,
                 exact_camera_motion: bool = True):
        super().__init__()
        if num_points < 1:
            raise ValueError(f"the feature filter needs at least one point, got {num_points}")
        if not offset >= 0:
            raise ValueError(f"offset must be >= 0, got {offset}")
        n = self._n = int(num_points)
        self._filter, self._exact = feature_filter, bool(exact_camera_motion)
        self._T = float(feature_filter.period)
        self._features = self.DeclareVectorInputPort("features", 2 * n)
        self._visible = self.DeclareVectorInputPort("visible", n)
        self._twist = self.DeclareVectorInputPort("twist", 6)
        self._depths = self.DeclareVectorInputPort("depths", n)
        # the filter's prior at the next sample (core to_vector layout)
        self._state = self.DeclareDiscreteState(feature_filter.to_vector(feature_filter.initial_state(2 * n)))
        tickets = {self._features.ticket(), self._visible.ticket(), self.xd_ticket()}
        self.DeclareVectorOutputPort("features", 2 * n, self._CalcFeatures, tickets)
        self.DeclareVectorOutputPort("target_rate", 2 * n, self._CalcRate, tickets)
        self.DeclarePeriodicDiscreteUpdateEvent(self._T, float(offset), self._Update)

    @property
    def feature_filter(self) -> CoreFeatureFilter:
        return self._filter

    def _posterior(self, context):
        prior = self._filter.from_vector(context.get_discrete_state(self._state).get_value(), 2 * self._n)
        z = np.array(self._features.Eval(context), dtype=float)
        unseen = np.repeat(self._visible.Eval(context) < 0.5, 2)
        z[unseen] = np.nan
        return self._filter.update(prior, z)

    def _CalcFeatures(self, context, output):
        output.SetFromVector(self._filter.outputs(self._posterior(context))[0])

    def _CalcRate(self, context, output):
        output.SetFromVector(self._filter.outputs(self._posterior(context))[1])

    def _Update(self, context, discrete_state):
        post = self._posterior(context)
        s = self._filter.outputs(post)[0].reshape(-1, 2)
        u = camera_feature_rate(s, self._depths.Eval(context), self._twist.Eval(context), self._T,
                                exact=self._exact)
        discrete_state.set_value(self._state, self._filter.to_vector(self._filter.predict(post, u)))


__all__ = ["FeatureFilter"]
