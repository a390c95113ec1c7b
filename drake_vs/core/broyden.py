"""Uncalibrated visual servoing: a Broyden-updated image Jacobian (Jagersand 1997,
Hosoda & Asada 1994, Piepmeier, McMurray & Lipkin 2004).

The law knows no camera model: s are the measured features in pixels, q the inputs it
commands (the free-flying camera's body displacement, (v, w) T in the camera frame, m and
rad; or a robot's joint positions, rad), and J = ds/dq (m x n) is *estimated* from the
measured motion:

* Broyden's rank-one update (:func:`broyden_update`), after a motion dq that changed the
  features by ds:  J <- J + beta (ds - J dq) dq^T / (dq^T dq); skipped while |dq| is below
  ``min_motion`` (near convergence dq ~ 0 and the update would divide noise by it);
* recursive least squares with forgetting ``rho`` in (0, 1] (:class:`BroydenEstimator`,
  ``forgetting`` set): with P (n x n, the inverse of the exponentially weighted
  sum dq dq^T),  g = P dq / (rho + dq^T P dq),  J <- J + (ds - J dq) g^T,
  P <- (P - g dq^T P) / rho -- after n independent moves it is the least-squares fit of all
  past moves weighted by rho^age;
* the dynamic term (``dynamic``): a moving target adds ds_t = (ds/dt) dt, so
  ds = J dq + d dt with d (m,) the target's image drift (px/s); d is estimated as one more
  column of J whose input is dt (Piepmeier's dynamic Broyden), and the law subtracts its
  effect (u = -lambda J^+ e - J^+ d).

Initialisation: from exploratory motions (:class:`Exploration`: central differences one
input at a time, +h, -2h, +h back, J[:, i] = (s(+h) - s(-h)) / 2h, or the least-squares
J = dS dQ^+ of the measured displacements) or from a given model (e.g. a deliberately
wrong one).  The law itself is :class:`drake_vs.core.task.ServoLaw` on (s, s*, J):
u = -lambda J^+ e with its pseudo-inverse, gain, continuity and saturation machinery.
"""
from __future__ import annotations

import dataclasses

import numpy as np

from drake_vs.core import linalg
from drake_vs.core.task import ServoLaw, ServoOutput


def broyden_update(J: np.ndarray, ds: np.ndarray, dq: np.ndarray, beta: float = 1.0,
                   min_motion: float = 0.0) -> tuple[np.ndarray, bool]:
    """(J + beta (ds - J dq) dq^T / (dq^T dq), True), or (J, False) when |dq| <= min_motion
    (or dq, ds not finite).  ``J`` (m, n), ``ds`` (m,), ``dq`` (n,)."""
    dq = np.asarray(dq, dtype=float)
    ds = np.asarray(ds, dtype=float)
    norm2 = float(dq @ dq)
    if not (np.isfinite(norm2) and np.all(np.isfinite(ds))) or norm2 <= min_motion * min_motion \
            or norm2 == 0.0:
        return J, False
    return J + beta * np.outer(ds - J @ dq, dq) / norm2, True


@dataclasses.dataclass
class BroydenEstimator:
    """The estimate of J (m x n) and, with ``dynamic``, of the image drift d (m,, px/s).

    ``beta``: Broyden's step (0, 2) (1: the new J reproduces the last move exactly);
    ``min_motion``: no update while |dq| <= this (input units); ``forgetting``: None for
    plain Broyden, else rho in (0, 1] of the RLS form; ``initial_covariance``: P0 = this * I
    (RLS; large against 1/|dq|^2: the initial J is only a weak prior, the first moves count fully).  With ``dynamic`` the update runs on the
    augmented input (dq, dt) and Jacobian [J, d]; ``dt`` must then be given.
    """
    J: np.ndarray
    beta: float = 1.0
    min_motion: float = 1e-9
    forgetting: float | None = None
    dynamic: bool = False
    initial_covariance: float = 1e6
    drift: np.ndarray | None = None
    P: np.ndarray | None = None
    updates: int = 0

    def __post_init__(self):
        self.J = np.array(self.J, dtype=float)
        if self.J.ndim != 2 or not np.all(np.isfinite(self.J)):
            raise ValueError(f"the initial Jacobian must be a finite (m, n) matrix, got shape {self.J.shape}")
        if not 0.0 < self.beta < 2.0:
            raise ValueError(f"beta must be in (0, 2), got {self.beta}")
        if not self.min_motion >= 0.0:
            raise ValueError(f"min_motion must be >= 0, got {self.min_motion}")
        if self.forgetting is not None and not 0.0 < self.forgetting <= 1.0:
            raise ValueError(f"the forgetting factor must be in (0, 1], got {self.forgetting}")
        m, n = self.J.shape
        if self.drift is None:
            self.drift = np.zeros(m)
        self.drift = np.array(self.drift, dtype=float).reshape(m)
        if self.P is None:
            self.P = self.initial_covariance * np.eye(n + (1 if self.dynamic else 0))

    @property
    def shape(self) -> tuple[int, int]:
        return self.J.shape

    def update(self, ds, dq, dt: float | None = None) -> bool:
        """Update from one measured motion: the features changed by ``ds`` (m,) while the
        input moved by ``dq`` (n,) over ``dt`` s (needed with ``dynamic``).  Returns whether
        the estimate changed (not below ``min_motion``; with ``dynamic`` the drift is
        updated at every step, J by its share dq of the augmented input)."""
        ds = np.asarray(ds, dtype=float).reshape(-1)
        dq = np.asarray(dq, dtype=float).reshape(-1)
        if ds.size != self.J.shape[0] or dq.size != self.J.shape[1]:
            raise ValueError(f"ds has {ds.size} entries and dq {dq.size}; J is {self.J.shape}")
        if not (np.all(np.isfinite(ds)) and np.all(np.isfinite(dq))):
            return False
        if not self.dynamic and float(np.linalg.norm(dq)) <= self.min_motion:
            return False        # (dynamic: the input (dq, dt) is never small; J's share is)
        if self.dynamic:
            if dt is None or not dt > 0:
                raise ValueError("the dynamic term needs the time step dt > 0")
            A = np.column_stack([self.J, self.drift])
            x = np.concatenate([dq, [dt]])
        else:
            A, x = self.J, dq
        if self.forgetting is None:
            A, changed = broyden_update(A, ds, x, self.beta, 0.0)
        else:
            P, rho = self.P, self.forgetting
            Px = P @ x
            g = Px / (rho + x @ Px)
            A = A + np.outer(ds - A @ x, g)
            self.P = (P - np.outer(g, Px)) / rho
            self.P = 0.5 * (self.P + self.P.T)
            changed = True
        if self.dynamic:
            self.J, self.drift = A[:, :-1].copy(), A[:, -1].copy()
        else:
            self.J = A
        self.updates += int(changed)
        return changed


def broyden_command(law: ServoLaw, J: np.ndarray, s, s_star, drift=None, **time_args) -> ServoOutput:
    """u = -lambda J^+ (s - s*) (- J^+ drift, the dynamic term's feed-forward), through the
    servo law: ``J`` takes the place of the interaction matrix (current, desired and mean
    are the same estimate)."""
    return law.compute(np.asarray(s, dtype=float), np.asarray(s_star, dtype=float), J, J,
                       de_dt=None if drift is None else np.asarray(drift, dtype=float), **time_args)


@dataclasses.dataclass(frozen=True)
class Exploration:
    """Exploratory motions that measure J by central differences, one input at a time:
    for input i the moves +h e_i, -2h e_i, +h e_i (back to the start), the features measured
    after the first two.  ``n`` inputs, ``step`` h (input units: m / rad of the camera
    displacement, rad of a joint; a scalar or one per input)."""
    n: int
    step: float | tuple = 0.01

    def __post_init__(self):
        h = np.broadcast_to(np.asarray(self.step, dtype=float), (self.n,))
        if self.n < 1 or not np.all(np.isfinite(h)) or not np.all(h > 0):
            raise ValueError(f"exploration needs n >= 1 inputs and positive steps, got n={self.n}, step={self.step}")

    @property
    def steps(self) -> np.ndarray:
        return np.broadcast_to(np.asarray(self.step, dtype=float), (self.n,)).copy()

    def moves(self) -> np.ndarray:
        """(3n, n): the displacements to make, in order (+h e_i, -2h e_i, +h e_i for each i)."""
        out = []
        for i, h in enumerate(self.steps):
            e = np.zeros(self.n)
            e[i] = h
            out += [e, -2.0 * e, e]
        return np.array(out)

    def jacobian(self, s_plus, s_minus, dq=None) -> np.ndarray:
        """J (m, n) from the features measured after each input's +h move (``s_plus``,
        (n, m)) and its -h move (``s_minus``, (n, m)).  ``dq`` (n, n): the measured
        displacement between the two positions of each input (row i: q(+) - q(-)), when
        the input did not move exactly by the plan (a robot's joints): then
        J = dS dQ^+ (least squares); None: 2h e_i (central differences)."""
        dS = (np.asarray(s_plus, dtype=float) - np.asarray(s_minus, dtype=float)).T     # (m, n)
        if dq is None:
            return dS / (2.0 * self.steps)
        dQ = np.asarray(dq, dtype=float).T                                              # (n, n)
        return dS @ linalg.pseudo_inverse(dQ)


__all__ = ["broyden_update", "BroydenEstimator", "broyden_command", "Exploration"]
