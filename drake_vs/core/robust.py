"""M-estimators for the servo law: weights by iteratively reweighted least squares (IRLS).

As ViSP's ``vpRobust`` and Comport, Marchand & Chaumette (2006): each residual gets a weight in
[0, 1] (Huber, Tukey or Cauchy, standard tuning constants) from its distance to the median over
the robust scale sigma = max(1.4826 MAD, ``min_scale``); ``min_scale`` is in the residual's
units (normalised by default: multiply by fx for pixels) and keeps an all-equal residual at
weight 1, never NaN.  ``per="point"``: the two rows of a point share the weight of its norm.
The weights are computed from the task error e itself (:func:`irls_twist`, further iterations
on the regression residual) and enter the one law as e_w = W e, L_w = W L:
v = -lambda (W L)^+ W e.  An :class:`MEstimator` is the ``robust`` callable of
:class:`drake_vs.core.feature_task.FeatureTask`.

Theory: docs/theory/robust_filtering.md
"""
from __future__ import annotations

import dataclasses
import math
import typing

import numpy as np

from drake_vs.core.gain import ConstantGain
from drake_vs.core.task import ServoLaw, ServoOutput

HUBER_C = 1.345
TUKEY_C = 4.6851
CAUCHY_C = 2.3849
MAD_TO_SIGMA = 1.4826
DEFAULT_MIN_SCALE = 0.0017      # ViSP vpRobust's minimum MAD, in the residual's units


def huber(u, c: float = HUBER_C) -> np.ndarray:
    """Huber's weight: 1 for |u| <= c, c / |u| beyond (u scaled by sigma)."""
    a = np.abs(np.asarray(u, dtype=float))
    with np.errstate(divide="ignore"):
        return np.where(a <= c, 1.0, c / np.maximum(a, c))


def tukey(u, c: float = TUKEY_C) -> np.ndarray:
    """Tukey's biweight: (1 - (u/c)^2)^2 for |u| <= c, 0 beyond."""
    z = (np.asarray(u, dtype=float) / c) ** 2
    return np.where(z <= 1.0, (1.0 - np.minimum(z, 1.0)) ** 2, 0.0)


def cauchy(u, c: float = CAUCHY_C) -> np.ndarray:
    """Cauchy's weight: 1 / (1 + (u/c)^2)."""
    return 1.0 / (1.0 + (np.asarray(u, dtype=float) / c) ** 2)


WEIGHT_FUNCTIONS: dict[str, tuple[typing.Callable, float]] = {
    "huber": (huber, HUBER_C), "tukey": (tukey, TUKEY_C), "cauchy": (cauchy, CAUCHY_C)}


def mad_scale(r, min_scale: float = DEFAULT_MIN_SCALE, center: bool = True) -> float:
    """The robust scale max(1.4826 median|r - median(r)|, min_scale) of the residuals ``r``
    (``center=False``: median|r|)."""
    r = np.asarray(r, dtype=float).reshape(-1)
    if r.size == 0:
        return float(min_scale)
    dev = np.abs(r - np.median(r)) if center else np.abs(r)
    return max(MAD_TO_SIGMA * float(np.median(dev)), float(min_scale))


@dataclasses.dataclass(frozen=True)
class MEstimator:
    """Robust weights of a residual: ``weights(e) -> (m,)`` in [0, 1].

    ``kind``: ``huber``, ``tukey`` or ``cauchy``; ``c``: the tuning constant (default the
    standard one of the kind); ``per``: ``row`` or ``point`` (pairs of rows share the weight
    of their norm); ``min_scale``: the floor of sigma, in the residual's units; ``center``:
    the residuals are taken about their median (ViSP), else about zero.
    """
    kind: str = "tukey"
    c: float | None = None
    per: str = "row"
    min_scale: float = DEFAULT_MIN_SCALE
    center: bool = True

    def __post_init__(self):
        if self.kind not in WEIGHT_FUNCTIONS:
            raise ValueError(f"M-estimator kind must be one of {sorted(WEIGHT_FUNCTIONS)}, got {self.kind!r}")
        if self.per not in ("row", "point"):
            raise ValueError(f"per must be 'row' or 'point', got {self.per!r}")
        c = WEIGHT_FUNCTIONS[self.kind][1] if self.c is None else float(self.c)
        if not (math.isfinite(c) and c > 0):
            raise ValueError(f"tuning constant must be positive and finite, got {self.c}")
        if not (math.isfinite(self.min_scale) and self.min_scale > 0):
            raise ValueError(f"min_scale must be positive and finite, got {self.min_scale}")
        object.__setattr__(self, "c", c)

    def residuals(self, e) -> np.ndarray:
        """What is weighed: the entries of ``e`` (row) or the points' norms (point)."""
        e = np.asarray(e, dtype=float).reshape(-1)
        if self.per == "point":
            if e.size % 2:
                raise ValueError(f"per-point weights need an even residual size, got {e.size}")
            return np.hypot(e[0::2], e[1::2])
        return e

    def scale(self, e) -> float:
        """sigma of ``e`` (of its point norms with ``per="point"``)."""
        return mad_scale(self.residuals(e), self.min_scale, self.center)

    def weights(self, e) -> np.ndarray:
        """Weights (m,) of the residual ``e`` (m,); a non-finite entry gets weight 0."""
        r = self.residuals(e)
        finite = np.isfinite(r)
        w = np.zeros(r.shape)
        if finite.any():
            rf = r[finite]
            sigma = mad_scale(rf, self.min_scale, self.center)
            u = np.abs(rf - np.median(rf)) if self.center else np.abs(rf)
            w[finite] = WEIGHT_FUNCTIONS[self.kind][0](u / sigma, self.c)
        return np.repeat(w, 2) if self.per == "point" else w

    __call__ = weights


class RobustTwist(typing.NamedTuple):
    twist: np.ndarray           # (6,) v = -lambda (W L)^+ W e
    weights: np.ndarray         # (m,) the diagonal of W of the last iteration
    output: ServoOutput         # the law's output on (W e, W L)


def irls_twist(L, e, lam: float | None, estimator: MEstimator, iterations: int = 1, *,
               law: ServoLaw | None = None) -> RobustTwist:
    """v = -lambda (W L)^+ W e through the one law (``ServoLaw.compute(W e, 0, W L)``).

    Iteration 1 weighs the error ``e`` itself (robust visual servoing); each further
    iteration re-weighs the residual r = e - L x of the weighted fit x = (W L)^+ W e.
    ``law``: the law to use (its gain; the current interaction matrix is W L); else a
    constant gain ``lam`` with the plain pseudo-inverse.
    """
    if iterations < 1:
        raise ValueError(f"iterations must be >= 1, got {iterations}")
    L = np.asarray(L, dtype=float)
    e = np.asarray(e, dtype=float).reshape(-1)
    if law is None:
        if lam is None:
            raise ValueError("irls_twist needs a gain lam or a law")
        law = ServoLaw(gain=ConstantGain(float(lam)))
    if not law.needs_current or law.needs_desired:
        raise ValueError("irls_twist weighs the current interaction matrix: use a law with "
                         "interaction='current'")
    residual = e
    zero = np.zeros_like(e)
    for _ in range(iterations):
        w = estimator.weights(residual)
        out = law.compute(w * e, zero, np.ascontiguousarray(L * w[:, None]))
        residual = e - L @ out.e1
    return RobustTwist(out.twist, w, out)


__all__ = ["HUBER_C", "TUKEY_C", "CAUCHY_C", "MAD_TO_SIGMA", "DEFAULT_MIN_SCALE", "huber",
           "tukey", "cauchy", "mad_scale", "MEstimator", "RobustTwist", "irls_twist"]
