"""Inverses of an interaction matrix: truncated SVD pseudo-inverse, damped least squares
and Levenberg-Marquardt.

The first two come from one SVD (OpenCV's ``cv2.SVDecomp``, a few microseconds for an 8x6
matrix), which also gives the condition number reported every servo step; for a tall L
(photometric VS: one row per pixel) the law takes the same factors from the 6x6
H = L^T L instead (:mod:`drake_vs.core.task`).  Levenberg-Marquardt is
(H + mu diag(H))^-1 L^T, with mu by a schedule in time.

Each inverse is a scenario's ``servo.inverse`` block as it is, registered in
:data:`drake_vs.core.registry.INVERSES`: a frozen dataclass derived from
:class:`InverseConfig` that says what replaces 1/sigma in L+ = V diag(.) U^T
(:meth:`InverseConfig.factors`) -- or, for a damping of the normal equations, the mu of
(H + mu diag H) at a time (:meth:`InverseConfig.normal_damping`).
"""
from __future__ import annotations

import dataclasses

import cv2
import numpy as np

import math
import typing

from drake_vs.core.registry import INVERSES, bounded, check_fields
from drake_vs.core.schedule import value_at


@INVERSES.set_base
@dataclasses.dataclass(frozen=True)
class InverseConfig:
    """The base of an inverse's block.  :attr:`exact_above`: the relative singular value
    sigma / sigma_max above which :meth:`factors` is exactly 1/sigma (the law may then use
    OpenCV's back substitution; +inf: never)."""
    #: True for a damping of the normal equations (H + mu diag H): :meth:`normal_damping`
    #: gives mu and the law always works on H = L^T L
    damps_normal_equations: typing.ClassVar[bool] = False

    @property
    def exact_above(self) -> float:
        return math.inf

    def factors(self, S: np.ndarray) -> np.ndarray:
        """The diagonal that replaces 1/S in L+ = V diag(.) U^T (S descending, >= 0)."""
        raise NotImplementedError(f"{type(self).__name__}.factors")

    def normal_damping(self, t: float) -> float:
        """mu of (H + mu diag H)^-1 L^T at ``t`` s of servo time (only when
        :attr:`damps_normal_equations`)."""
        raise NotImplementedError(f"{type(self).__name__}.normal_damping")


@INVERSES.register
@dataclasses.dataclass(frozen=True)
class PseudoInverse(InverseConfig):
    """L+ by SVD; singular values below ``rcond * sigma_max`` are treated as zero."""

    rcond: float = bounded(1e-6, 0.0, 1.0, high_open=True)

    def __post_init__(self):
        check_fields(self)

    @property
    def exact_above(self) -> float:
        return self.rcond

    def factors(self, S):
        return truncated_inverse(S, self.rcond)


@INVERSES.register
@dataclasses.dataclass(frozen=True)
class DampedLeastSquares(InverseConfig):
    """(L^T L + mu^2 I)^-1 L^T, i.e. sum sigma_i / (sigma_i^2 + mu^2) v_i u_i^T."""

    damping: float = bounded(0.01, 0.0, 1e6)

    def __post_init__(self):
        check_fields(self)

    def factors(self, S):
        return S / (S * S + self.damping * self.damping + 1e-300)


@INVERSES.register
@dataclasses.dataclass(frozen=True)
class LevenbergMarquardt(InverseConfig):
    """(H + mu diag(H))^-1 L^T with H = L^T L (Collewet & Marchand 2011's law for
    photometric VS); mu = 0 is Gauss-Newton.  ``schedule``: ((t_1, mu_1), ...), t
    ascending (s of servo time): mu is ``mu`` before t_1, mu_i from t_i on (the reference
    example: 0.01, then 1e-4 after 90 iterations)."""

    damps_normal_equations = True
    mu: float = bounded(0.01, 0.0, 1e6)
    schedule: tuple[tuple[float, float], ...] = bounded((), 0.0, 1e6)

    def __post_init__(self):
        sched = tuple((float(t), float(m)) for t, m in self.schedule)
        object.__setattr__(self, "schedule", sched)
        check_fields(self)
        times = [t for t, _ in sched]
        if times != sorted(times):
            raise ValueError(f"schedule: [[t (s), mu], ...] with t ascending, got times {times}")

    def mu_at(self, t: float) -> float:
        return value_at(t, self.mu, self.schedule)

    def normal_damping(self, t):
        return self.mu_at(t)

    def factors(self, S):
        raise ValueError("the Levenberg-Marquardt inverse damps the normal equations (H + mu diag H); "
                         "it has no factors of L's singular values")


#: an inverse block (any registered :class:`InverseConfig`)
Inverse = InverseConfig


def svd(L: np.ndarray):
    """Thin SVD L = U diag(S) Vt, S descending: returns (U, S, Vt)."""
    S, U, Vt = cv2.SVDecomp(np.ascontiguousarray(L, dtype=float))
    return U, S.ravel(), Vt


def truncated_inverse(S: np.ndarray, rcond: float) -> np.ndarray:
    """1/S where S > rcond * S[0] (S descending), 0 elsewhere: the truncated-SVD diagonal."""
    if S.size == 0:
        return np.empty(0)
    threshold = rcond * S[0]
    if S[-1] > threshold:           # the usual case: nothing truncated, one division
        return 1.0 / S
    f = np.zeros(S.shape)
    keep = S > threshold
    np.divide(1.0, S, out=f, where=keep)
    return f


def condition_number(S: np.ndarray, ncols: int) -> float:
    """sigma_max / sigma_min of a matrix with ``ncols`` columns (inf if rank-deficient)."""
    if S.size < ncols or S[-1] <= 0.0:
        return float("inf")
    return float(S[0] / S[-1])


def solve(L: np.ndarray, e: np.ndarray, inverse: Inverse):
    """Return (L^+ e, L^+, condition number of L) for the chosen inverse."""
    U, S, Vt = svd(L)
    f = inverse.factors(S)
    Linv = (Vt.T * f) @ U.T
    return Linv @ e, Linv, condition_number(S, L.shape[1])


def pseudo_inverse(L: np.ndarray, inverse: Inverse = PseudoInverse()) -> np.ndarray:
    """The (truncated or damped) pseudo-inverse matrix of L."""
    U, S, Vt = svd(L)
    return (Vt.T * inverse.factors(S)) @ U.T
