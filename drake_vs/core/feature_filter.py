"""Filtering image features: a Kalman filter per coordinate with the camera's own motion as a
known input (:class:`FeatureKalmanFilter`), and a plain first-order low-pass
(:class:`FeatureLowPass`).

Each coordinate s (normalised x or y) has the state (s, d), d the image rate the target causes
(normalised units per second): s_{k+1} = s_k + T (u_k + d_k), d a random walk driven by a white
target acceleration of spectral density ``q`` ((normalised units)^2 / s^3), measured with white
noise of variance ``r`` ((normalised units)^2; a sigma_px pixel noise is (sigma_px / fx)^2);
u_k is the image rate of the commanded twist (:func:`camera_feature_rate`).  One sample:
:meth:`~FeatureKalmanFilter.update` with the measurement (a NaN coordinate: no update), then
:meth:`~FeatureKalmanFilter.predict` with the commanded twist's u_k; d is the feed-forward the
law needs (``ServoLaw.compute(de_dt=d)``).  The low-pass has ``time_constant`` tau (s) and,
with ``use_camera_motion``, predicts by T u_k between samples.  Both are stateless objects on a
state record (:class:`KalmanState`, :class:`LowPassState`), with ``to_vector`` /
``from_vector`` for a Drake discrete state.

Theory: docs/theory/robust_filtering.md
"""
from __future__ import annotations

import dataclasses
import math
import typing

import numpy as np
import scipy.linalg

from drake_vs.core import se3
from drake_vs.core.features.point import point_interaction_matrix


def camera_feature_rate(xy, Z, twist, period: float, *, exact: bool = True) -> np.ndarray:
    """The image rate (2n,) of n static points caused by the camera twist ``twist`` (6,)
    held for ``period`` s: (s(t + T) - s(t)) / T, normalised units per second.

    ``exact``: the points (x Z, y Z, Z) moved by se3_exp(twist, T)^-1 and reprojected;
    else the first-order L(xy, Z) twist.  A point with a non-finite depth or coordinate,
    or which the motion would take behind the camera, gets the first-order rate, or 0 when
    that is not finite either.
    """
    xy = np.asarray(xy, dtype=float).reshape(-1, 2)
    Z = np.broadcast_to(np.asarray(Z, dtype=float), (xy.shape[0],))
    twist = np.asarray(twist, dtype=float).reshape(6)
    with np.errstate(invalid="ignore", divide="ignore"):
        first = (point_interaction_matrix(xy, Z) @ twist).reshape(-1, 2)
    first[~np.isfinite(first)] = 0.0
    if not exact:
        return first.reshape(-1)
    X = se3.se3_exp(twist, period).inverse()
    p = np.column_stack([xy * Z[:, None], Z])
    with np.errstate(invalid="ignore", divide="ignore"):
        q = p @ X.rotation().matrix().T + X.translation()
        rate = (q[:, :2] / q[:, 2:] - xy) / period
    good = np.isfinite(rate).all(axis=1) & (q[:, 2] > 0)
    rate[~good] = first[~good]
    return rate.reshape(-1)


class KalmanState(typing.NamedTuple):
    s: np.ndarray              # (m,) feature estimate (NaN until initialised)
    rate: np.ndarray           # (m,) target-rate estimate d, normalised units per second
    P: np.ndarray              # (m, 2, 2) covariance of (s, d)
    initialised: np.ndarray    # (m,) bool


@dataclasses.dataclass(frozen=True)
class FeatureKalmanFilter:
    """Constant-velocity Kalman filter of each feature coordinate with the camera's motion as
    the known input (module docstring): ``period`` T (s), ``q`` ((normalised)^2 / s^3),
    ``r`` ((normalised)^2), ``rate_std0`` (normalised / s)."""
    period: float
    q: float
    r: float
    rate_std0: float = 0.1

    def __post_init__(self):
        for name in ("period", "r"):
            if not (math.isfinite(getattr(self, name)) and getattr(self, name) > 0):
                raise ValueError(f"{name} must be positive and finite, got {getattr(self, name)}")
        for name in ("q", "rate_std0"):
            if not (math.isfinite(getattr(self, name)) and getattr(self, name) >= 0):
                raise ValueError(f"{name} must be >= 0 and finite, got {getattr(self, name)}")

    @property
    def F(self) -> np.ndarray:
        return np.array([[1.0, self.period], [0.0, 1.0]])

    @property
    def Q(self) -> np.ndarray:
        T = self.period
        return self.q * np.array([[T ** 3 / 3, T ** 2 / 2], [T ** 2 / 2, T]])

    def initial_state(self, m: int) -> KalmanState:
        P0 = np.diag([self.r, self.rate_std0 ** 2])
        return KalmanState(np.full(m, np.nan), np.zeros(m), np.broadcast_to(P0, (m, 2, 2)).copy(),
                           np.zeros(m, dtype=bool))

    def update(self, state: KalmanState, z) -> KalmanState:
        """The measurement update with z (m,); NaN coordinates keep the prediction, the
        first finite measurement of a coordinate initialises it (s = z, d = 0)."""
        z = np.asarray(z, dtype=float).reshape(-1)
        s, d, P, init = (a.copy() for a in state)
        seen = np.isfinite(z)
        fresh = seen & ~init
        if fresh.any():
            s[fresh], d[fresh] = z[fresh], 0.0
            P[fresh] = np.diag([self.r, self.rate_std0 ** 2])
            init[fresh] = True
        upd = seen & ~fresh
        if upd.any():
            Pu = P[upd]
            S = Pu[:, 0, 0] + self.r
            K = Pu[:, :, 0] / S[:, None]                       # (k, 2): P H^T / S
            innov = z[upd] - s[upd]
            s[upd] += K[:, 0] * innov
            d[upd] += K[:, 1] * innov
            # Joseph form (I - K H) P (I - K H)^T + K r K^T, symmetric and positive
            IKH = np.zeros_like(Pu)
            IKH[:, 0, 0] = 1.0 - K[:, 0]
            IKH[:, 1, 0] = -K[:, 1]
            IKH[:, 1, 1] = 1.0
            P[upd] = IKH @ Pu @ IKH.transpose(0, 2, 1) + self.r * K[:, :, None] * K[:, None, :]
        return KalmanState(s, d, P, init)

    def predict(self, state: KalmanState, camera_rate=None) -> KalmanState:
        """The prediction over one period with the camera's image rate u (m,) (None or NaN
        entries: 0): s += T (u + d), P = F P F^T + Q."""
        s, d, P, init = state
        T = self.period
        u = np.zeros_like(s) if camera_rate is None else np.asarray(camera_rate, dtype=float).reshape(-1)
        u = np.where(np.isfinite(u), u, 0.0)
        F = self.F
        return KalmanState(s + T * (u + d), d.copy(), F @ P @ F.T + self.Q, init.copy())

    @staticmethod
    def outputs(state: KalmanState) -> tuple[np.ndarray, np.ndarray]:
        """(filtered features, target-rate estimate), each (m,)."""
        return state.s.copy(), np.where(state.initialised, state.rate, 0.0)

    def steady_state(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(prior P, posterior P, gain K (2,)) of a coordinate measured at every sample, from
        the discrete algebraic Riccati equation (needs q > 0)."""
        H = np.array([[1.0, 0.0]])
        prior = scipy.linalg.solve_discrete_are(self.F.T, H.T, self.Q, np.array([[self.r]]))
        K = prior[:, 0] / (prior[0, 0] + self.r)
        post = prior - np.outer(K, prior[0])
        return prior, post, K

    # --- a Drake discrete state -----------------------------------------------------------
    @staticmethod
    def state_size(m: int) -> int:
        return 7 * m

    @staticmethod
    def to_vector(state: KalmanState) -> np.ndarray:
        return np.concatenate([state.initialised.astype(float), np.where(state.initialised, state.s, 0.0),
                               state.rate, state.P.reshape(-1)])

    @staticmethod
    def from_vector(x, m: int) -> KalmanState:
        x = np.asarray(x, dtype=float)
        init = x[:m] > 0.5
        return KalmanState(np.where(init, x[m:2 * m], np.nan), x[2 * m:3 * m].copy(),
                           x[3 * m:7 * m].reshape(m, 2, 2).copy(), init)


class LowPassState(typing.NamedTuple):
    s: np.ndarray              # (m,) filtered features (NaN until initialised)
    initialised: np.ndarray    # (m,) bool


@dataclasses.dataclass(frozen=True)
class FeatureLowPass:
    """First-order low-pass s_f <- s_f + a (z - s_f), a = 1 - exp(-T / tau): ``period`` T (s),
    ``time_constant`` tau (s, 0: no filtering); ``use_camera_motion``: predict s_f by T u
    between samples.  Same interface as :class:`FeatureKalmanFilter`; its rate is zero."""
    period: float
    time_constant: float
    use_camera_motion: bool = False

    def __post_init__(self):
        if not (math.isfinite(self.period) and self.period > 0):
            raise ValueError(f"period must be positive and finite, got {self.period}")
        if not (math.isfinite(self.time_constant) and self.time_constant >= 0):
            raise ValueError(f"time_constant must be >= 0 and finite, got {self.time_constant}")

    @property
    def alpha(self) -> float:
        """The weight of the newest sample."""
        return 1.0 - math.exp(-self.period / self.time_constant) if self.time_constant > 0 else 1.0

    def initial_state(self, m: int) -> LowPassState:
        return LowPassState(np.full(m, np.nan), np.zeros(m, dtype=bool))

    def update(self, state: LowPassState, z) -> LowPassState:
        z = np.asarray(z, dtype=float).reshape(-1)
        s, init = state.s.copy(), state.initialised.copy()
        seen = np.isfinite(z)
        fresh = seen & ~init
        s[fresh], init[fresh] = z[fresh], True
        upd = seen & ~fresh
        s[upd] += self.alpha * (z[upd] - s[upd])
        return LowPassState(s, init)

    def predict(self, state: LowPassState, camera_rate=None) -> LowPassState:
        if not self.use_camera_motion or camera_rate is None:
            return LowPassState(state.s.copy(), state.initialised.copy())
        u = np.asarray(camera_rate, dtype=float).reshape(-1)
        return LowPassState(state.s + self.period * np.where(np.isfinite(u), u, 0.0),
                            state.initialised.copy())

    @staticmethod
    def outputs(state: LowPassState) -> tuple[np.ndarray, np.ndarray]:
        return state.s.copy(), np.zeros_like(state.s)

    @staticmethod
    def state_size(m: int) -> int:
        return 2 * m

    @staticmethod
    def to_vector(state: LowPassState) -> np.ndarray:
        return np.concatenate([state.initialised.astype(float), np.where(state.initialised, state.s, 0.0)])

    @staticmethod
    def from_vector(x, m: int) -> LowPassState:
        x = np.asarray(x, dtype=float)
        init = x[:m] > 0.5
        return LowPassState(np.where(init, x[m:2 * m], np.nan), init)


FeatureFilter = typing.Union[FeatureKalmanFilter, FeatureLowPass]

__all__ = ["camera_feature_rate", "KalmanState", "FeatureKalmanFilter", "LowPassState",
           "FeatureLowPass", "FeatureFilter"]
