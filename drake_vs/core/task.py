"""The servo task: e = s - s*, v = -lambda(||L^+ e||_inf) L^+ e (+ continuity, feed-forward).

Feature-agnostic (ViSP's vpServo): the caller supplies the stacked feature vectors and
interaction matrices; :meth:`ServoLaw.compute` chooses L_hat (current, desired or mean),
inverts it (truncated SVD, damped least squares or Levenberg-Marquardt; on the 6x6 H = L^T L
above 512 rows), applies the gain, then the optional continuity, feed-forward and saturation
(one common factor: the twist keeps its direction).  Every scheme goes through it
(:mod:`drake_vs.core.schemes`); partitioned IBVS adds a :class:`Decoupling`.  The twist is the
camera twist (vx, vy, vz, wx, wy, wz) in the camera frame, m/s and rad/s.

Theory: docs/theory/conventions.md (the law, step by step)
"""
from __future__ import annotations

import dataclasses
import enum
import math
import typing

import cv2
import numpy as np

from drake_vs.core.gain import ConstantGain, Gain
from drake_vs.core.registry import bounded, check_fields
from drake_vs.core.linalg import Inverse, PseudoInverse


class InteractionChoice(str, enum.Enum):
    """Which L the law inverts: at the current features, the desired ones, or their mean."""
    CURRENT = "current"
    DESIRED = "desired"
    MEAN = "mean"


@dataclasses.dataclass(frozen=True)
class Saturation:
    """Per-component limits of the twist: |v_i| <= max_linear (m/s), |w_i| <= max_angular
    (rad/s); the twist is scaled by one common factor (the scenario's ``servo.saturation``)."""

    max_linear: float = bounded(math.inf, 0.0, 1e3, low_open=True, allow_inf=True)
    max_angular: float = bounded(math.inf, 0.0, 1e3, low_open=True, allow_inf=True)

    def __post_init__(self):
        check_fields(self)

    def scale(self, twist: np.ndarray) -> float:
        """The common factor (>= 1) the twist is divided by."""
        if type(twist) is np.ndarray and twist.shape == (6,):
            vx, vy, vz, wx, wy, wz = vl = twist.tolist()
            total = sum(vl)
            if total - total == 0.0:        # finite: Python floats give the same maxima
                return max(1.0, max(abs(vx), abs(vy), abs(vz)) / self.max_linear,
                           max(abs(wx), abs(wy), abs(wz)) / self.max_angular)
        return max(1.0, float(np.max(np.abs(twist[:3]))) / self.max_linear,
                   float(np.max(np.abs(twist[3:]))) / self.max_angular)


@dataclasses.dataclass(frozen=True)
class Decoupling:
    """Columns of the twist set from their own scalar features (partitioned IBVS).

    ``rows``: the error entries of those features; ``columns``: the twist entries they
    set; ``ratios``: e1[columns[i]] = ratios[i] * e[rows[i]] (signed; the decoupled
    twist is -lambda e1 like the rest).  The other rows are inverted for the other
    columns with the decoupled columns' flow removed.
    """
    rows: tuple[int, ...]
    columns: tuple[int, ...]
    ratios: tuple[float, ...]

    def __post_init__(self):
        if not len(self.rows) == len(self.columns) == len(self.ratios):
            raise ValueError("decoupling: rows, columns and ratios differ in length")
        if not all(math.isfinite(r) for r in self.ratios):
            raise ValueError(f"decoupling ratios must be finite, got {self.ratios}")


@dataclasses.dataclass
class ServoOutput:
    twist: np.ndarray            # (6,) commanded camera twist
    error: np.ndarray            # (m,) e = s - s*
    e1: np.ndarray               # (6,) L_hat^+ e
    gain: float                  # lambda used this step
    condition_number: float      # of L_hat
    saturation_scale: float = 1.0
    details: dict | None = None  # scheme-specific intermediate values


@dataclasses.dataclass(frozen=True)
class ServoLaw:
    """Stateless control law; the caller keeps t0 and e1(t0) (``e1_initial=None`` marks the
    first step): the continuity term and the Levenberg-Marquardt mu schedule run on t - t0."""

    interaction: InteractionChoice = InteractionChoice.CURRENT
    inverse: Inverse = PseudoInverse()
    gain: Gain = ConstantGain(0.5)
    continuity_mu: float | None = None       # 1/s; None: off
    saturation: Saturation | None = None

    def __post_init__(self):
        object.__setattr__(self, "interaction", InteractionChoice(self.interaction))
        if self.continuity_mu is not None and not self.continuity_mu > 0:
            raise ValueError(f"continuity mu must be positive, got {self.continuity_mu}")
        # Per-step constants (private, not fields): the step tests these plain values
        # instead of enums and types.  dataclasses.replace re-runs __post_init__.
        mode = {InteractionChoice.CURRENT: 0, InteractionChoice.DESIRED: 1,
                InteractionChoice.MEAN: 2}[self.interaction]
        inverse = self.inverse
        lm = inverse.damps_normal_equations
        fixed = {
            "_mode": mode,
            "_needs_current": mode != 1,
            "_needs_desired": mode != 0,
            "_lm": lm,
            # the pseudo-inverse may use cv2.SVBackSubst when sigma_min > this * sigma_max
            # (where the inverse's factors are exactly 1/sigma)
            "_backsubst_rcond": math.inf if lm else max(inverse.exact_above, _BACKSUBST_RCOND),
            # a constant gain does not need ||e1||_inf
            "_constant_gain": self.gain.value if type(self.gain) is ConstantGain else None,
            # -lambda as a 0-d array: e1 * it is (-lambda) * e1, without the scalar conversion
            "_neg_constant_gain": (np.array(-self.gain.value) if type(self.gain) is ConstantGain
                                   else None),
        }
        fixed["_fast"] = (mode, fixed["_backsubst_rcond"], fixed["_neg_constant_gain"],
                          self.continuity_mu, self.saturation)
        for k, v in fixed.items():
            object.__setattr__(self, k, v)

    def interaction_matrix(self, L: np.ndarray | None, L_star: np.ndarray | None) -> np.ndarray:
        if self.interaction is InteractionChoice.CURRENT:
            return L
        if self.interaction is InteractionChoice.DESIRED:
            return L_star
        return 0.5 * (L + L_star)

    @property
    def needs_current(self) -> bool:
        return self._needs_current

    @property
    def needs_desired(self) -> bool:
        return self._needs_desired

    def compute(self, s, s_star, L=None, L_star=None, *, t: float = 0.0, t0: float = 0.0,
                e1_initial: np.ndarray | None = None, de_dt: np.ndarray | None = None,
                decoupling: Decoupling | None = None) -> ServoOutput:
        """One servo step.  ``L`` is needed for current/mean (and with a decoupling),
        ``L_star`` for desired/mean."""
        return self._step(s, s_star, L, L_star, decoupling, None, None, None, t, t0, e1_initial, de_dt)


    def gram(self, L: np.ndarray):
        """(H = L^T L, its eigenvalues descending (clipped at 0), their eigenvectors) of a tall
        L: what the normal-equations path needs of L, for a task to compute once for a fixed
        L* and hand back in :class:`TaskTerms` ``gram``."""
        H = L.T @ L
        w, V = np.linalg.eigh(H)
        return H, np.maximum(w[::-1], 0.0), V[:, ::-1]

    def _step(self, s, s_star, L, L_star, decoupling, details, gram, error, t, t0, e1_initial, de_dt):
        """:meth:`compute` with positional arguments (a :class:`TaskTerms`, then the step's
        time arguments) and the output's ``details``."""
        mode, backsubst_rcond, neg_gain, mu, saturation = self._fast
        e = s - s_star if error is None else error
        L_hat = L if mode == 0 else L_star if mode == 1 else 0.5 * (L + L_star)
        f = None
        apply_inverse = None            # r -> L_hat^+ r on the normal-equations path
        if decoupling is None and (self._lm or L_hat.shape[0] > _NORMAL_ROWS):
            # the time since the servo's first valid step (the mu schedule's clock)
            elapsed = t - t0 if e1_initial is not None else 0.0
            e1, Sl, apply_inverse = self._normal_e1(L_hat, e, elapsed, gram if mode == 1 else None)
            ncols = L_hat.shape[1]
        elif decoupling is None:
            S, U, Vt = cv2.SVDecomp(L_hat)
            Sl = S.ravel().tolist()
            e1 = None
            if Sl[-1] > backsubst_rcond * Sl[0] and len(Sl) <= _BACKSUBST_MAX:
                # nothing truncated, by rcond nor by OpenCV's own 2 eps sum(S) cut: OpenCV's
                # back substitution is V diag(1/S) U^T e in one call
                try:
                    e1 = cv2.SVBackSubst(S, U, Vt, e[:, None]).ravel()
                except cv2.error:           # e.g. mixed dtypes: the general path below
                    pass
            if e1 is None:
                S = S.ravel()
                f = self.inverse.factors(S)
                e1 = np.dot(np.dot(e, U) * f, Vt)          # V diag(f) U^T e
            ncols = L_hat.shape[1]
        else:
            e1, (S, U, Vt, f), rest = self._decoupled_e1(e, L, L_hat, decoupling)
            Sl = S.tolist()
            ncols = len(rest)
        # linalg.condition_number on the list
        cond = math.inf if len(Sl) < ncols or Sl[-1] <= 0.0 else Sl[0] / Sl[-1]
        if neg_gain is None:
            lam = self.gain(_abs_max(e1))
            v = -lam * e1
        else:
            lam = self._constant_gain
            v = e1 * neg_gain
        if mu is not None:
            if e1_initial is None:          # the first step: it defines t0 and e1(t0)
                e1_initial, t0 = e1, t
            v += lam * math.exp(-mu * (t - t0)) * e1_initial
        if de_dt is not None:
            if decoupling is not None:
                raise ValueError("feed-forward with a decoupled task is not defined")
            if apply_inverse is not None:
                v -= apply_inverse(de_dt)
            else:
                if f is None:
                    f = 1.0 / S.ravel()
                v -= np.dot(np.dot(de_dt, U) * f, Vt)
        scale = 1.0
        if saturation is not None:
            scale = saturation.scale(v)
            if scale != 1.0:
                v /= scale
        return ServoOutput(v, e, e1, lam, cond, scale, details)

    def _normal_e1(self, L_hat, e, elapsed, gram=None):
        """e1 from H = L^T L (6x6) for a tall L (photometric: a row per pixel) or the
        Levenberg-Marquardt inverse: L = U S V^T gives L^T L = V S^2 V^T, so
        L^+ r = V diag(f(S) / S) V^T L^T r with the SVD path's factors f;
        Levenberg-Marquardt: (H + mu diag(H))^-1 L^T r.  Returns (e1, the singular values
        of L (descending, from H's eigenvalues), r -> L^+ r).  A singular H (no texture)
        gives zero in its null directions and an infinite condition number, never a
        solve of a singular system.  ``gram``: :meth:`gram` of L_hat when the task has it
        (a fixed L*), else computed here.  H squares the condition number: singular values
        below :data:`_NORMAL_RCOND` sigma_max are not resolved from it, so they are dropped
        (whatever rcond says) and the condition number is then reported infinite.
        ``elapsed``: s since the servo's first valid step, the mu schedule's clock."""
        H, w, V = gram if gram is not None else self.gram(L_hat)
        S = np.sqrt(w)
        if S[0] > 0.0 and S[-1] <= _NORMAL_RCOND * S[0]:
            S = np.where(S > _NORMAL_RCOND * S[0], S, 0.0)      # unresolved: null directions
        Sl = S.tolist()
        if self._lm:
            mu = self.inverse.normal_damping(elapsed)
            A = H + mu * np.diag(np.diag(H))
            wa, Va = np.linalg.eigh(A)
            keep = wa > _LM_RCOND * max(float(wa[-1]), 0.0)
            fa = np.zeros_like(wa)
            np.divide(1.0, wa, out=fa, where=keep)
            null = V[:, S == 0.0]     # H's unresolved directions stay null under the damping too

            def apply_inverse(r):
                x = Va @ (fa * (Va.T @ (L_hat.T @ r)))
                return x - null @ (null.T @ x) if null.shape[1] else x
        else:
            f = self.inverse.factors(S) if Sl[0] > 0.0 else np.zeros_like(S)
            fs = np.zeros_like(S)
            np.divide(f, S, out=fs, where=S > 0.0)

            def apply_inverse(r):
                return V @ (fs * (V.T @ (L_hat.T @ r)))
        return apply_inverse(e), Sl, apply_inverse

    def _decoupled_e1(self, e, L, L_hat, d: Decoupling):
        if L is None:
            raise ValueError("a decoupled task needs the current L (the flow it removes)")
        n = L_hat.shape[1]
        cols = list(d.columns)
        rest = [c for c in range(n) if c not in d.columns]
        rows = [r for r in range(e.size) if r not in d.rows and r - e.size not in d.rows]
        e1 = np.empty(n)
        e1[cols] = np.asarray(d.ratios) * e[list(d.rows)]
        rhs = e[rows] - L[np.ix_(rows, cols)] @ e1[cols]
        S, U, Vt = cv2.SVDecomp(np.ascontiguousarray(L_hat[np.ix_(rows, rest)]))
        S = S.ravel()
        f = self.inverse.factors(S)
        e1[rest] = Vt.T @ (f * (U.T @ rhs))
        return e1, (S, U, Vt, f), rest


# cv2.SVBackSubst drops sigma_i <= 2 DBL_EPSILON sum(sigma) (about 4.4e-16 k sigma_max for k
# singular values); below 1e-12 sigma_max, or with more than _BACKSUBST_MAX of them, the
# law uses its own product so that only rcond decides what is truncated.
_BACKSUBST_RCOND = 1e-12
_BACKSUBST_MAX = 64
# above this many rows the law factors the 6x6 H = L^T L instead of L itself (the same
# pseudo-inverse; H's eigen-decomposition is microseconds, an SVD of 70 000 rows is not)
_NORMAL_ROWS = 512
# Levenberg-Marquardt: eigenvalues of H + mu diag(H) below this times the largest are null
_LM_RCOND = 1e-12
# the normal path resolves singular values of L down to about sqrt(eps) sigma_max; below this
# ratio they are dropped and the condition number reported infinite
_NORMAL_RCOND = 1e-7


def _abs_max(x: np.ndarray) -> float:
    """float(abs(x).max()) of a small vector: in Python floats when they are finite."""
    xl = x.tolist()
    total = sum(xl)
    if total - total == 0.0:                  # all finite: no nan or inf to propagate
        return max(map(abs, xl))
    return float(abs(x).max())


class TaskTerms(typing.NamedTuple):
    """One evaluation of a task's features: what every scheme hands to the law."""
    s: np.ndarray                       # (m,) current features
    s_star: np.ndarray                  # (m,) desired features
    L: np.ndarray | None                # (m, 6) at the current features (None if not needed)
    L_star: np.ndarray | None           # (m, 6) at the desired features
    decoupling: Decoupling | None = None
    details: dict | None = None
    gram: tuple | None = None           # ServoLaw.gram(L_star) when the task keeps it (fixed L*)
    #: (m,) the error when it is not s - s* (angles: wrapped to (-pi, pi]), else None
    error: np.ndarray | None = None


class Task:
    """A scheme's task: subclasses give :meth:`terms` and a ``law``; :meth:`compute` runs
    the one law on them (ViSP's vpServo split: features supply (s, s*, L), the task
    owns the law).  ``inputs`` names what :meth:`terms` needs of ``xy`` (current
    normalised points (n, 2)), ``Z`` (their depths, m), ``X_CO`` (the pose cMo), ``s``
    (the task's own measured features, stacked: a measured FeatureTask), ``image`` and
    ``depth_image`` (the grey image and the depth image: a photometric task).
    ``extra_diagnostics`` names entries of the terms' ``details`` the servo system logs.

    A *stateful* task (uncalibrated VS: :class:`~drake_vs.core.broyden.BroydenTask`) defines
    ``initial_state()`` and ``step(state, ...)``, its ``period`` and its command's
    ``command_size`` (6: the camera twist; with ``joint_space``, a robot's joint velocities);
    ``optional_inputs`` names inputs it reads when connected."""

    extra_diagnostics: tuple[str, ...] = ()

    law: ServoLaw
    inputs: tuple[str, ...] = ()
    optional_inputs: tuple[str, ...] = ()
    #: a stateful task's ``initial_state()`` method; None: the task is stateless
    initial_state = None
    command_size: int = 6
    joint_space: bool = False

    def terms(self, *, xy=None, Z=None, X_CO=None) -> TaskTerms:
        raise NotImplementedError

    def compute(self, xy=None, Z=None, X_CO=None, *, t: float = 0.0, t0: float = 0.0,
                e1_initial: np.ndarray | None = None, de_dt: np.ndarray | None = None,
                **measured) -> ServoOutput:
        # ServoLaw.compute on (s, s*, L, L*, decoupling), with the terms' details in the output;
        # ``measured``: what a task's ``inputs`` name beyond xy / Z / X_CO -- ``s``, the measured
        # features of a measured FeatureTask; ``image`` / ``depth_image``, a photometric task's
        if measured:
            terms = self.terms(xy=xy, Z=Z, X_CO=X_CO, **{k: v for k, v in measured.items() if v is not None})
        else:                           # (the point tasks' step: no dict to build)
            terms = self.terms(xy=xy, Z=Z, X_CO=X_CO)
        return self.law._step(*terms, t, t0, e1_initial, de_dt)
