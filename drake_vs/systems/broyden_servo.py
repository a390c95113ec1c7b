"""Uncalibrated (Broyden) visual servoing as a stateful servo system: exploration or a given
initial Jacobian, then u = -lambda J^+ (s - s*) with J updated from every measured motion."""
from __future__ import annotations

import dataclasses
import math

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import LeafSystem, ValueProducer

from drake_vs.core.broyden import BroydenEstimator, Exploration, broyden_command
from drake_vs.core.camera import CameraIntrinsics
from drake_vs.core.features.point import point_interaction_matrix
from drake_vs.core.task import ServoLaw
from drake_vs.systems.servo_controller import DIAGNOSTIC_NAMES

#: what the record adds after the ServoController's entries (depth_used: NaN, the law uses none)
BROYDEN_DIAGNOSTICS = ("broyden_updates", "broyden_phase", "jacobian_error")


@dataclasses.dataclass(frozen=True)
class BroydenConfig:
    """The estimator's settings (:class:`drake_vs.core.broyden.BroydenEstimator`) and its
    initialisation: ``initial_jacobian`` (m, n) px per input unit, or None to explore with
    ``explore_step`` (input units) and ``explore_settle`` still samples after each move."""
    beta: float = 1.0
    min_motion: float = 1e-6
    forgetting: float | None = None
    dynamic: bool = False
    initial_jacobian: np.ndarray | None = None
    explore_step: float = 0.01
    explore_settle: int = 0


class BroydenServo(LeafSystem):
    """The uncalibrated servo law, sampled at t_k = offset + k * period.

    .. code-block:: yaml

        name: servo
        input_ports:
        - features   # 2n normalised coordinates from the feature source, NaN when unseen
        - depths     # n, m: not used by the law (the true Jacobian of the diagnostics only)
        - visible    # n, 1.0 / 0.0
        - position   # n_u, the measured input position (robot: joint positions at the
                     #   image's capture time); unconnected: the commands integrated
        output_ports:
        - twist      # n_u, the command: the camera twist (6, m/s and rad/s, camera frame)
                     #   or the joint velocities (nq, rad/s)
        - valid      # 1, 1.0 when every feature was seen
        - error_norm # 1, ||s - s*|| in pixels
        - diagnostics  # the record of diagnostic_names()

    The law sees pixels only: s = ``pixel_camera``.unnormalize(features) undoes the feature
    source's conversion (the camera the measurements were normalised with: the measured
    pixels come back), and ``desired_uv`` (n, 2) px is the goal image.  No intrinsics, no
    hand-eye transform and no depth enter J or the command.

    State: the phase (exploring, servoing), the exploration's progress and measurements, J
    (and the drift d and the RLS covariance P), the previous sample's s and input position,
    and the previous command.  At each sample with every feature seen: in the servo phase
    the estimator is updated from (s_k - s_{k-1}, q_k - q_{k-1}, T) (skipped below
    ``min_motion``), then u_k = -lambda J^+ (s_k - s*) (- J^+ d with ``dynamic``); while
    exploring, the planned move (displacement / T over one period) or a still sample.  A
    sample with an unseen feature commands zero and breaks the motion history (the next
    sample does not update J).  ``truth_camera``: the true intrinsics; with it the record's
    ``jacobian_error`` is ||J - J_true||_F / ||J_true||_F, J_true = diag(fx, fy) L(x, Z) from
    the true features and depths (free-flying camera, twist inputs; diagnostics only).
    ``joint_space``: the inputs are a robot's joints (see :attr:`joint_space`).
    """

    def __init__(self, law: ServoLaw, config: BroydenConfig, *, period: float, desired_uv,
                 pixel_camera: CameraIntrinsics, num_inputs: int, offset: float = 0.0,
                 truth_camera: CameraIntrinsics | None = None, joint_space: bool = False):
        super().__init__()
        if not period > 0:
            raise ValueError(f"period must be positive, got {period}")
        self._law, self._cfg, self._T = law, config, float(period)
        self._uv_star = np.asarray(desired_uv, dtype=float).reshape(-1)
        self._cam, self._truth = pixel_camera, truth_camera
        self._joint_space = bool(joint_space)
        n = self._n = self._uv_star.size // 2
        m, nu = self._m, self._nu = 2 * n, int(num_inputs)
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
        self._state = self.DeclareDiscreteState(x0)
        self._features = self.DeclareVectorInputPort("features", m)
        self._depths = self.DeclareVectorInputPort("depths", n)
        self._visible = self.DeclareVectorInputPort("visible", n)
        self._position = self.DeclareVectorInputPort("position", nu)
        self._step = self.DeclareCacheEntry(
            "step", ValueProducer(allocate=AbstractValue.Make(object()).Clone, calc=self._CalcStep),
            {self.all_input_ports_ticket(), self.xd_ticket()})
        ticket = {self._step.ticket()}
        self.DeclareVectorOutputPort("twist", nu, self._CalcTwist, ticket)
        self.DeclareVectorOutputPort("valid", 1, self._CalcValid, ticket)
        self.DeclareVectorOutputPort("error_norm", 1, self._CalcErrorNorm, ticket)
        self.DeclareVectorOutputPort("diagnostics", len(DIAGNOSTIC_NAMES) + n + m + len(BROYDEN_DIAGNOSTICS),
                                     self._CalcDiagnostics, ticket)
        self.DeclarePeriodicDiscreteUpdateEvent(self._T, float(offset), self._Update)

    @property
    def num_inputs(self) -> int:
        return self._nu

    @property
    def joint_space(self) -> bool:
        """Whether the command is joint velocities (read by the eye-in-hand diagram, which then
        feeds them to the joint integrator and ``position`` the joints at capture time)."""
        return self._joint_space

    def diagnostic_names(self) -> list[str]:
        return (list(DIAGNOSTIC_NAMES) + [f"depth_used{i}" for i in range(self._n)]
                + [f"e{i}" for i in range(self._m)] + list(BROYDEN_DIAGNOSTICS))

    def exploration_samples(self) -> int:
        """Samples the exploration takes (0 with a given initial Jacobian)."""
        return 0 if self._cfg.initial_jacobian is not None else len(self._moves) * self._block + 1

    def _get(self, x, name):
        return x[self._slices[name]]

    def _estimator(self, x) -> BroydenEstimator:
        m, nu = self._m, self._nu
        k = nu + (1 if self._cfg.dynamic else 0)
        c = self._cfg
        return BroydenEstimator(self._get(x, "J").reshape(m, nu), beta=c.beta, min_motion=c.min_motion,
                                forgetting=c.forgetting, dynamic=c.dynamic,
                                drift=self._get(x, "drift").copy(), P=self._get(x, "P").reshape(k, k).copy(),
                                updates=int(round(self._get(x, "updates")[0])))

    # --- one sample ---------------------------------------------------------------------
    def _CalcStep(self, context, value):
        x = context.get_discrete_state(self._state).get_value().copy()
        features = self._features.Eval(context)
        xy = features.reshape(-1, 2)
        seen = bool(self._visible.Eval(context).min() > 0.5 and np.all(np.isfinite(features)))
        nu, T = self._nu, self._T
        q = (self._position.Eval(context).copy() if self._position.HasValue(context)
             else self._get(x, "q_int") + self._get(x, "u_prev") * T)
        u = np.zeros(nu)
        e = np.full(self._m, np.nan)
        cond, gain, scale = math.nan, 0.0, 1.0
        new = x.copy()
        new[self._slices["q_int"]] = q
        if not seen:
            new[self._slices["have_prev"]] = 0.0
        else:
            s = self._cam.unnormalize(xy).reshape(-1)
            e = s - self._uv_star
            j = int(round(self._get(x, "explore")[0]))
            if j >= 0:
                u, j = self._explore(x, new, j, s, q)
            if j < 0:                                          # servoing
                est = self._estimator(new)
                if self._get(new, "have_prev")[0] > 0.5:
                    est.update(s - self._get(x, "s_prev"), q - self._get(x, "q_prev"), T)
                out = broyden_command(self._law, est.J, s, self._uv_star,
                                      drift=est.drift if self._cfg.dynamic else None)
                u, cond, gain, scale = out.twist, out.condition_number, out.gain, out.saturation_scale
                new[self._slices["J"]] = est.J.reshape(-1)
                new[self._slices["drift"]] = est.drift
                new[self._slices["P"]] = est.P.reshape(-1)
                new[self._slices["updates"]] = est.updates
            new[self._slices["explore"]] = j
            new[self._slices["s_prev"]] = s
            new[self._slices["q_prev"]] = q
            new[self._slices["have_prev"]] = 1.0
        new[self._slices["u_prev"]] = u
        value.set_value((u, e, seen, cond, gain, scale, new))

    def _explore(self, x, new, j, s, q):
        """The exploration's command at its sample ``j`` (and the next j; -1 when done, J set)."""
        block, moves, nu = self._block, self._moves, self._nu
        m = self._m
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
        u = moves[j // block] / self._T if j % block == 0 else np.zeros(nu)
        return u, j + 1

    # --- outputs --------------------------------------------------------------------------
    def _CalcTwist(self, context, output):
        output.SetFromVector(self._step.Eval(context)[0])

    def _CalcValid(self, context, output):
        output.SetFromVector([1.0 if self._step.Eval(context)[2] else 0.0])

    def _CalcErrorNorm(self, context, output):
        e = self._step.Eval(context)[1]
        output.SetFromVector([float(np.linalg.norm(e))])

    def _CalcDiagnostics(self, context, output):
        u, e, seen, cond, gain, scale, new = self._step.Eval(context)
        k, n, m = len(DIAGNOSTIC_NAMES), self._n, self._m
        record = np.full(k + n + m + len(BROYDEN_DIAGNOSTICS), np.nan)
        record[:k] = (float(np.linalg.norm(e)), cond, gain, scale, 1.0 if seen else 0.0, 0.0, math.nan)
        record[k + n:k + n + m] = e
        phase = 1.0 if self._get(new, "explore")[0] < 0 else 0.0
        jerr = math.nan
        if self._truth is not None and seen and phase:
            uv = self._cam.unnormalize(self._features.Eval(context).reshape(-1, 2))
            Z = self._depths.Eval(context)
            if np.all(np.isfinite(Z)) and np.all(Z > 0):      # at the true normalised points
                J_true = point_interaction_matrix(self._truth.normalize(uv), Z, self._truth.fx,
                                                  self._truth.fy)
                J = self._get(new, "J").reshape(m, self._nu)
                jerr = float(np.linalg.norm(J - J_true) / np.linalg.norm(J_true))
        record[k + n + m:] = (self._get(new, "updates")[0], phase, jerr)
        output.SetFromVector(record)

    def _Update(self, context, discrete_state):
        discrete_state.set_value(self._state, self._step.Eval(context)[6])


__all__ = ["BroydenServo", "BroydenConfig", "BROYDEN_DIAGNOSTICS"]
