"""Uncalibrated visual servoing: a Broyden-updated image Jacobian (Jagersand 1997,
Hosoda & Asada 1994, Piepmeier, McMurray & Lipkin 2004).

The law knows no camera model: s are the measured features in pixels, q the inputs it commands
(the free-flying camera's body displacement, (v, w) T in the camera frame, m and rad; or a
robot's joint positions, rad), and J = ds/dq (m x n) is estimated from the measured motion --
Broyden's rank-one update (:func:`broyden_update`, skipped below ``min_motion``), recursive
least squares with forgetting (:class:`BroydenEstimator`), and the dynamic term (the target's
image drift d, px/s, as one more column).  J starts from exploratory moves
(:class:`Exploration`) or a given model.  The law is :class:`drake_vs.core.task.ServoLaw` on
(s, s*, J): u = -lambda J^+ e (- J^+ d).  :class:`BroydenTask` is all of it as a stateful task
(its state a flat vector: J, d, P, the exploration and the previous sample).

Theory: docs/theory/uncalibrated_depth.md
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np

from drake_vs.core import linalg
from drake_vs.core.camera import CameraIntrinsics
from drake_vs.core.features.point import point_interaction_matrix
from drake_vs.core.task import ServoLaw, ServoOutput, Task

#: what the servo system's record adds after the error for a Broyden task
BROYDEN_DIAGNOSTICS = ("broyden_updates", "broyden_phase", "jacobian_error")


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


@dataclasses.dataclass(frozen=True)
class BroydenConfig:
    """The estimator's settings (:class:`BroydenEstimator`) and its initialisation:
    ``initial_jacobian`` (m, n) px per input unit, or None to explore with ``explore_step``
    (input units) and ``explore_settle`` still samples after each move."""
    beta: float = 1.0
    min_motion: float = 1e-6
    forgetting: float | None = None
    dynamic: bool = False
    initial_jacobian: np.ndarray | None = None
    explore_step: float = 0.01
    explore_settle: int = 0


class BroydenTask(Task):
    """Uncalibrated IBVS as a stateful task, sampled every ``period`` s: exploration or a given
    initial Jacobian, then u = -lambda J^+ (s - s*) with J updated from every measured motion.

    The law sees pixels only: s = ``pixel_camera``.unnormalize(xy) undoes the feature source's
    conversion, and ``desired_uv`` (n, 2) px is the goal image; no intrinsics, hand-eye
    transform or depth enter J or the command.  The command u (``command_size`` inputs: the
    camera twist (6, m/s and rad/s, camera frame), or with ``joint_space`` a robot's joint
    velocities (nq, rad/s)) drives the input position q (m and rad of the camera's body
    displacement, or the joints), measured (``position``) or integrated from the commands.

    :meth:`step` takes the state (a flat vector, :meth:`initial_state`: the exploration's
    progress and measurements, J, the drift d and the RLS covariance P, the previous
    sample's s and q, the previous command and the integrated q) and returns the sample's
    output and the new state.  At a valid sample: in the servo phase the estimator is
    updated from (s_k - s_{k-1}, q_k - q_{k-1}, T) (skipped below ``min_motion``), then
    u_k = -lambda J^+ (s_k - s*) (- J^+ d with ``dynamic``); while exploring, the planned
    move (displacement / T over one period) or a still sample.  An invalid sample (a point
    unseen) commands zero and breaks the motion history (the next sample does not update J).
    ``truth_camera``: the true intrinsics; with it the ``jacobian_error`` diagnostic is
    ||J - J_true||_F / ||J_true||_F, J_true = diag(fx, fy) L(x, Z) from the true features
    and depths Z (the free-flying camera's twist inputs; diagnostics only).
    """

    inputs = ()                         # the points only: no depth, no pose
    optional_inputs = ("position",)     # the measured input position q (else integrated)
    extra_diagnostics = BROYDEN_DIAGNOSTICS

    def __init__(self, law: ServoLaw, config: BroydenConfig, *, period: float, desired_uv,
                 pixel_camera: CameraIntrinsics, command_size: int = 6,
                 truth_camera: CameraIntrinsics | None = None, joint_space: bool = False):
        if not period > 0:
            raise ValueError(f"period must be positive, got {period}")
        self.law, self.config, self.period = law, config, float(period)
        self._uv_star = np.asarray(desired_uv, dtype=float).reshape(-1)
        self._cam, self._truth = pixel_camera, truth_camera
        self.joint_space = bool(joint_space)
        m, nu = self.size, self.command_size = self._uv_star.size, int(command_size)
        self._plan = Exploration(nu, config.explore_step)
        self._moves = self._plan.moves()
        self._block = 1 + int(config.explore_settle)
        J0 = config.initial_jacobian
        if J0 is not None:
            J0 = np.asarray(J0, dtype=float)
            if J0.shape != (m, nu):
                raise ValueError(f"the initial Jacobian must be {m} x {nu}, got {J0.shape}")
        prototype = BroydenEstimator(np.zeros((m, nu)) if J0 is None else J0, beta=config.beta,
                                     min_motion=config.min_motion, forgetting=config.forgetting,
                                     dynamic=config.dynamic)
        k = nu + (1 if config.dynamic else 0)
        # state layout: name -> slice
        sizes = [("explore", 1), ("updates", 1), ("have_prev", 1), ("J", m * nu), ("drift", m),
                 ("P", k * k), ("s_prev", m), ("q_prev", nu), ("u_prev", nu), ("q_int", nu),
                 ("s_plus", nu * m), ("s_minus", nu * m), ("q_plus", nu * nu), ("q_minus", nu * nu)]
        self._slices, start = {}, 0
        for name, size in sizes:
            self._slices[name] = slice(start, start + size)
            start += size
        x0 = np.zeros(start)
        x0[self._slices["explore"]] = 0.0 if J0 is None else -1.0     # -1: servoing
        x0[self._slices["J"]] = prototype.J.reshape(-1)
        x0[self._slices["P"]] = prototype.P.reshape(-1)
        self._x0 = x0

    def initial_state(self) -> np.ndarray:
        """The state before the first sample (exploring, or servoing from the given J)."""
        return self._x0.copy()

    def exploration_samples(self) -> int:
        """Samples the exploration takes (0 with a given initial Jacobian)."""
        return 0 if self.config.initial_jacobian is not None else len(self._moves) * self._block + 1

    def jacobian(self, state) -> np.ndarray:
        """The estimate J (m, command_size) held in ``state``."""
        return np.asarray(state)[self._slices["J"]].reshape(self.size, self.command_size)

    def _get(self, x, name):
        return x[self._slices[name]]

    def _estimator(self, x) -> BroydenEstimator:
        m, nu = self.size, self.command_size
        c = self.config
        k = nu + (1 if c.dynamic else 0)
        return BroydenEstimator(self._get(x, "J").reshape(m, nu), beta=c.beta, min_motion=c.min_motion,
                                forgetting=c.forgetting, dynamic=c.dynamic,
                                drift=self._get(x, "drift").copy(), P=self._get(x, "P").reshape(k, k).copy(),
                                updates=int(round(self._get(x, "updates")[0])))

    def compute(self, xy=None, Z=None, X_CO=None, *, state=None, position=None, **time_args) -> ServoOutput:
        """The output of :meth:`step` from ``state`` (default the initial one); the law runs
        without the time arguments (no continuity term, no feed-forward)."""
        return self.step(self.initial_state() if state is None else state, xy, Z, position=position)[0]

    def step(self, state, xy, Z=None, *, valid: bool = True, position=None) -> tuple[ServoOutput, np.ndarray]:
        """One sample: (the output, the new state) from ``state``, the points ``xy`` (n, 2)
        normalised, their depths ``Z`` (n,) m (the ``jacobian_error`` diagnostic only),
        ``valid`` (every point seen) and the measured input position (None: integrated).
        The output's twist is u (``command_size``), its error s - s* in pixels (NaN when
        invalid), its details the :data:`BROYDEN_DIAGNOSTICS`."""
        x = np.asarray(state, dtype=float)
        nu, T = self.command_size, self.period
        q = (np.array(position, dtype=float) if position is not None
             else self._get(x, "q_int") + self._get(x, "u_prev") * T)
        u = np.zeros(nu)
        e1 = np.zeros(nu)
        e = np.full(self.size, np.nan)
        cond, gain, scale = math.nan, 0.0, 1.0
        new = x.copy()
        new[self._slices["q_int"]] = q
        s = None
        if not valid:
            new[self._slices["have_prev"]] = 0.0
        else:
            s = self._cam.unnormalize(xy).reshape(-1)
            e = s - self._uv_star
            j = int(round(self._get(x, "explore")[0]))
            if j >= 0:
                u, j = self._explore(new, j, s, q)
            if j < 0:                                          # servoing
                est = self._estimator(new)
                if self._get(new, "have_prev")[0] > 0.5:
                    est.update(s - self._get(x, "s_prev"), q - self._get(x, "q_prev"), T)
                out = broyden_command(self.law, est.J, s, self._uv_star,
                                      drift=est.drift if self.config.dynamic else None)
                u, e1, cond, gain, scale = out.twist, out.e1, out.condition_number, out.gain, out.saturation_scale
                new[self._slices["J"]] = est.J.reshape(-1)
                new[self._slices["drift"]] = est.drift
                new[self._slices["P"]] = est.P.reshape(-1)
                new[self._slices["updates"]] = est.updates
            new[self._slices["explore"]] = j
            new[self._slices["s_prev"]] = s
            new[self._slices["q_prev"]] = q
            new[self._slices["have_prev"]] = 1.0
        new[self._slices["u_prev"]] = u
        phase = 1.0 if self._get(new, "explore")[0] < 0 else 0.0
        details = {"broyden_updates": self._get(new, "updates")[0], "broyden_phase": phase,
                   "jacobian_error": self._jacobian_error(new, s, Z) if phase else math.nan}
        return ServoOutput(twist=u, error=e, e1=e1, gain=gain, condition_number=cond,
                           saturation_scale=scale, details=details), new

    def _jacobian_error(self, x, s, Z) -> float:
        """||J - J_true||_F / ||J_true||_F at the pixels ``s`` and true depths ``Z`` (NaN
        without the truth camera, the pixels or usable depths)."""
        if self._truth is None or s is None or Z is None or not (np.all(np.isfinite(Z)) and np.all(Z > 0)):
            return math.nan
        uv = s.reshape(-1, 2)                              # at the true normalised points
        J_true = point_interaction_matrix(self._truth.normalize(uv), Z, self._truth.fx, self._truth.fy)
        J = self.jacobian(x)
        return float(np.linalg.norm(J - J_true) / np.linalg.norm(J_true))

    def _explore(self, new, j, s, q):
        """The exploration's command at its sample ``j`` (and the next j; -1 when done, J set
        in ``new``)."""
        block, moves, nu, m = self._block, self._moves, self.command_size, self.size
        if j % block == 0 and j > 0:            # the position after move j // block - 1
            done = j // block - 1
            i, kind = divmod(done, 3)
            if kind in (0, 1):
                name_s, name_q = ("s_plus", "q_plus") if kind == 0 else ("s_minus", "q_minus")
                S = new[self._slices[name_s]].reshape(nu, m)
                Q = new[self._slices[name_q]].reshape(nu, nu)
                S[i], Q[i] = s, q
                new[self._slices[name_s]] = S.reshape(-1)
                new[self._slices[name_q]] = Q.reshape(-1)
        if j >= len(moves) * block:             # every move made and measured: J
            S_plus = new[self._slices["s_plus"]].reshape(nu, m)
            S_minus = new[self._slices["s_minus"]].reshape(nu, m)
            # measured q(+) - q(-) (integrated commands: exactly 2h e_i)
            dQ = (new[self._slices["q_plus"]].reshape(nu, nu) - new[self._slices["q_minus"]].reshape(nu, nu))
            J = self._plan.jacobian(S_plus, S_minus, dq=dQ)
            new[self._slices["J"]] = J.reshape(-1)
            new[self._slices["have_prev"]] = 0.0      # the exploration's last move is not a servo move
            return np.zeros(nu), -1
        u = moves[j // block] / self.period if j % block == 0 else np.zeros(nu)
        return u, j + 1


__all__ = ["broyden_update", "BroydenEstimator", "broyden_command", "Exploration", "BroydenConfig",
           "BroydenTask", "BROYDEN_DIAGNOSTICS"]
