"""A nonlinear observer of the inverse depth chi = 1/Z of point features (De Luca, Oriolo and
Robuffo Giordano 2008), an alternative to the window least squares of
:func:`drake_vs.core.depth.estimate_depth`.

Points in normalised coordinates s = (x, y), the camera body twist (v, w) in the camera frame
(m/s, rad/s), depths in m.  The observer copies the point's motion model and corrects it by the
measured image error with gains alpha (``gain``) and ``gamma``; the depth error decays only
while the camera translates across the point's ray.  Per point it reports ``ray_motion`` |a|
(normalised units / s) and ``excitation``, the accumulated number of error time constants;
:meth:`DepthObserver.converged` claims the depth only when that reaches ``min_time_constants``.
:meth:`DepthObserver.step` integrates between two samples with the commanded twist held and s
interpolated linearly (semi-implicit Euler substeps, as many as the gains need).

Theory: docs/theory/uncalibrated_depth.md
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np


@dataclasses.dataclass(frozen=True)
class DepthObserver:
    """``gain`` alpha (1/s) of the image error, ``gamma`` (the depth correction's gain,
    1/(normalised^2 s) scale: the depth error rate is about gamma |a|^2 / alpha),
    ``substeps`` per sample interval, ``min_time_constants`` (see the module doc),
    ``depth_range`` (m): the estimate is kept within it (chi in [1/max, 1/min])."""
    gain: float = 20.0
    gamma: float = 1e5
    substeps: int = 20
    min_time_constants: float = 5.0
    depth_range: tuple = (0.01, 100.0)

    def __post_init__(self):
        if not (math.isfinite(self.gain) and self.gain > 0):
            raise ValueError(f"observer gain must be positive, got {self.gain}")
        if not (math.isfinite(self.gamma) and self.gamma > 0):
            raise ValueError(f"observer gamma must be positive, got {self.gamma}")
        if self.substeps < 1:
            raise ValueError(f"observer substeps must be >= 1, got {self.substeps}")
        if not self.min_time_constants > 0:
            raise ValueError(f"min_time_constants must be positive, got {self.min_time_constants}")
        lo, hi = self.depth_range
        if not 0 < lo < hi < math.inf:
            raise ValueError(f"depth_range must be 0 < min < max < inf, got {self.depth_range}")

    def initial_state(self, xy, Z) -> dict:
        """State at the first sample: s_hat = the measured ``xy`` (n, 2), chi_hat = 1/``Z``."""
        xy = np.asarray(xy, dtype=float).reshape(-1, 2)
        Z = np.broadcast_to(np.asarray(Z, dtype=float), (xy.shape[0],))
        return {"s_hat": xy.copy(), "chi_hat": self._clip(1.0 / Z),
                "excitation": np.zeros(xy.shape[0]), "ray_motion": np.zeros(xy.shape[0])}

    def _clip(self, chi):
        lo, hi = self.depth_range
        return np.clip(chi, 1.0 / hi, 1.0 / lo)

    def step(self, state: dict, xy0, xy1, twist, dt: float) -> dict:
        """The state at the newer sample: the observer integrated over ``dt`` s from the
        sample of ``xy0`` (n, 2) to that of ``xy1`` under the camera ``twist`` (6) held over
        the interval."""
        xy0 = np.asarray(xy0, dtype=float).reshape(-1, 2)
        xy1 = np.asarray(xy1, dtype=float).reshape(-1, 2)
        v, w = np.asarray(twist, dtype=float)[:3], np.asarray(twist, dtype=float)[3:6]
        s_hat, chi = state["s_hat"].copy(), state["chi_hat"].copy()
        # the error dynamics' rates are at most alpha + sqrt(gamma) |a|: h times that <= 0.1
        a0 = np.hypot(-v[0] + xy0[:, 0] * v[2], -v[1] + xy0[:, 1] * v[2])
        rate = self.gain + math.sqrt(self.gamma) * float(np.max(a0, initial=0.0))
        substeps = max(self.substeps, math.ceil(dt * rate / 0.1))
        h = dt / substeps
        excitation = state["excitation"].copy()
        a_norm = np.zeros(len(chi))
        for k in range(substeps):
            start, mid, end = ((k + f) / substeps for f in (0.0, 0.5, 1.0))
            s = xy0 + mid * (xy1 - xy0)                       # measured s, interpolated
            x, y = s[:, 0], s[:, 1]
            a = np.column_stack([-v[0] + x * v[2], -v[1] + y * v[2]])
            b = np.column_stack([x * y * w[0] - (1 + x * x) * w[1] + y * w[2],
                                 (1 + y * y) * w[0] - x * y * w[1] - x * w[2]])
            # semi-implicit Euler: s_hat first (model flow at the midpoint, correction from
            # the error at the substep's start: no O(h) bias), then chi_hat from the error at
            # its end (stable for h sqrt(gamma) |a| < 2; explicit Euler grows when underdamped)
            s_hat = s_hat + h * (chi[:, None] * a + b + self.gain * (xy0 + start * (xy1 - xy0) - s_hat))
            e = xy0 + end * (xy1 - xy0) - s_hat
            chi_dot = chi * chi * v[2] + chi * (y * w[0] - x * w[1]) + self.gamma * np.sum(a * e, axis=1)
            chi = self._clip(chi + h * chi_dot)
            a2 = np.sum(a * a, axis=1)
            excitation += h * np.minimum(self.gamma * a2 / self.gain, 0.5 * self.gain)
            a_norm = np.sqrt(a2)
        return {"s_hat": s_hat, "chi_hat": chi, "excitation": excitation, "ray_motion": a_norm}

    def depth(self, state: dict) -> np.ndarray:
        """Z_hat = 1 / chi_hat (m), per point."""
        return 1.0 / state["chi_hat"]

    def converged(self, state: dict) -> np.ndarray:
        """Per point: whether the motion so far has excited the depth enough to claim it."""
        return state["excitation"] >= self.min_time_constants


__all__ = ["DepthObserver"]
