"""The servo task: e = s - s*, v = -lambda(||L^+ e||_inf) L^+ e (+ continuity, feed-forward).

Feature-agnostic (ViSP's vpServo): the caller supplies the stacked feature
vectors and interaction matrices; this module stacks, inverts and applies the
gain.  The twist is the camera twist (vx, vy, vz, wx, wy, wz) in the camera
frame, m/s and rad/s.

Order of operations in :meth:`ServoLaw.compute`:

1. e = s - s*;  L_hat = L (current), L* (desired) or (L + L*)/2 (mean);
2. e1 = L_hat^+ e (truncated SVD or damped least squares), cond(L_hat);
3. v = -lambda(||e1||_inf) e1;
4. continuity (optional): v += lambda e1(t0) exp(-mu (t - t0)), so v(t0) = 0;
5. feed-forward (optional): v -= L_hat^+ de/dt, with de/dt the part of the error
   rate not caused by the camera (target motion; for a moving goal, -ds*/dt);
6. saturation (optional): v /= max(1, max|v_lin|/v_max, max|w|/w_max), one
   common factor, so the direction of the twist is kept.
"""
from __future__ import annotations

import dataclasses
import enum
import math

import cv2
import numpy as np

from drake_vs.core import linalg
from drake_vs.core.gain import ConstantGain, Gain
from drake_vs.core.linalg import Inverse, PseudoInverse


class InteractionChoice(str, enum.Enum):
    CURRENT = "current"
    DESIRED = "desired"
    MEAN = "mean"


@dataclasses.dataclass(frozen=True)
class Saturation:
    """Per-component limits of the twist: |v_i| <= max_linear (m/s), |w_i| <= max_angular (rad/s)."""

    max_linear: float = math.inf
    max_angular: float = math.inf

    def __post_init__(self):
        if not (self.max_linear > 0 and self.max_angular > 0):
            raise ValueError("saturation limits must be positive")

    def scale(self, twist: np.ndarray) -> float:
        """The common factor (>= 1) the twist is divided by."""
        return max(1.0, float(np.max(np.abs(twist[:3]))) / self.max_linear,
                   float(np.max(np.abs(twist[3:]))) / self.max_angular)


@dataclasses.dataclass
class ServoOutput:
    twist: np.ndarray            # (6,) commanded camera twist
    error: np.ndarray            # (m,) e = s - s*
    e1: np.ndarray               # (6,) L_hat^+ e
    gain: float                  # lambda used this step
    condition_number: float      # of L_hat
    saturation_scale: float = 1.0


@dataclasses.dataclass(frozen=True)
class ServoLaw:
    """Stateless control law; the caller keeps t0 and e1(t0) when continuity is on
    (``e1_initial=None`` marks the first step)."""

    interaction: InteractionChoice = InteractionChoice.CURRENT
    inverse: Inverse = PseudoInverse()
    gain: Gain = ConstantGain(0.5)
    continuity_mu: float | None = None       # 1/s; None: off
    saturation: Saturation | None = None

    def __post_init__(self):
        object.__setattr__(self, "interaction", InteractionChoice(self.interaction))
        if self.continuity_mu is not None and not self.continuity_mu > 0:
            raise ValueError(f"continuity mu must be positive, got {self.continuity_mu}")

    def interaction_matrix(self, L: np.ndarray | None, L_star: np.ndarray | None) -> np.ndarray:
        if self.interaction is InteractionChoice.CURRENT:
            return L
        if self.interaction is InteractionChoice.DESIRED:
            return L_star
        return 0.5 * (L + L_star)

    def compute(self, s, s_star, L=None, L_star=None, *, t: float = 0.0, t0: float = 0.0,
                e1_initial: np.ndarray | None = None, de_dt: np.ndarray | None = None) -> ServoOutput:
        """One servo step.  ``L`` is needed for current/mean, ``L_star`` for desired/mean."""
        e = s - s_star
        L_hat = self.interaction_matrix(L, L_star)
        S, U, Vt = cv2.SVDecomp(L_hat)
        S = S.ravel()
        f = linalg.inverse_factors(S, self.inverse)
        e1 = Vt.T @ (f * (U.T @ e))
        lam = self.gain(float(abs(e1).max()))
        v = -lam * e1
        if self.continuity_mu is not None:
            if e1_initial is None:          # the first step: it defines t0 and e1(t0)
                e1_initial, t0 = e1, t
            v += lam * math.exp(-self.continuity_mu * (t - t0)) * e1_initial
        if de_dt is not None:
            v -= Vt.T @ (f * (U.T @ de_dt))
        scale = 1.0
        if self.saturation is not None:
            scale = self.saturation.scale(v)
            v /= scale
        return ServoOutput(twist=v, error=e, e1=e1, gain=lam,
                           condition_number=linalg.condition_number(S, L_hat.shape[1]),
                           saturation_scale=scale)
