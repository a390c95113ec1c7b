"""Visual predictive control (Allibert, Courtial & Chaumette 2010): the law as a constrained
optimisation over a horizon of N periods, only the first twist applied.

:class:`PredictiveTask` chooses the camera twists u_0 .. u_{N-1} (camera frame, m/s and rad/s,
each held one period T) that drive the error along the reference (1 - lambda T)^j e_0 under the
visibility rows and the twist box at every step (and, bound to a robot chain by
:meth:`PredictiveTask.bind_joints`, the joint rows over the horizon), with the ``local`` model
(L_hat held: one QP) or the ``global`` one (the pose integrated, the target re-projected: SQP,
then optionally the exact program on IPOPT / SNOPT).  Every QP goes through
:func:`~drake_vs.core.constrained.solve_constrained`: softened when infeasible
(``qp_status`` 1), a zero twist and ``qp_status`` 2 when a solve fails, never a NaN.
``nlp_status``: 0 the program's optimum is the plan, 1 not tried (a QP was softened), 2 it
failed (the SQP's result is the command).  ``qp_time_ms`` adds up the step's solves,
``qp_slack`` is their largest slack, ``qp_active`` the rows active at the last one.  Not in the
problem: the wrapped law's continuity, feed-forward and saturation.

Theory: docs/theory/constrained_predictive.md
"""
from __future__ import annotations

import dataclasses
import math
import time

import numpy as np
from pydrake.autodiffutils import ExtractGradient, ExtractValue, InitializeAutoDiff
from pydrake.math import RigidTransform
from pydrake.solvers import IpoptSolver, MathematicalProgram, SnoptSolver, SolverOptions

from drake_vs.core.camera import CameraIntrinsics
from drake_vs.core.constrained import (FAILED, QP_DIAGNOSTICS, SOFTENED, SOLVED, SOLVERS, JointModel, QpResult,
                                       Rows, WrappedTask, active_rows, image_bounds, joint_rows, plain_step, solve_constrained,
                                       target_points, twist_bounds, visibility_rows)
from drake_vs.core.features.point import point_interaction_matrix
from drake_vs.core.se3 import se3_exp, skew
from drake_vs.core.task import ServoOutput, Task

#: the prediction models
MODELS = ("local", "global")
#: the nonlinear solvers of the global model (Drake's, those this build has), and the
#: diagnostic they add
NLP_SOLVERS = {name: cls for name, cls in (("ipopt", IpoptSolver), ("snopt", SnoptSolver)) if cls().available()}
NLP_DIAGNOSTICS = ("nlp_status",)
#: nlp_status: the NLP's optimum is the command; not tried (the local QP was softened); failed
#: (the SQP's result is the command)
NLP_SOLVED, NLP_SKIPPED, NLP_FAILED = 0, 1, 2
#: a predicted point closer to the camera plane than this (m) ends the SQP iterations
_MIN_DEPTH = 1e-3


def adjoint(X: RigidTransform) -> np.ndarray:
    """6 x 6 map of a twist (v, w) in frame B to frame A, X = X_AB: [[R, [p]x R], [0, R]]."""
    R = X.rotation().matrix()
    Ad = np.zeros((6, 6))
    Ad[:3, :3] = R
    Ad[3:, 3:] = R
    Ad[:3, 3:] = skew(X.translation()) @ R
    return Ad


def right_jacobian(xi, terms: int = 10) -> np.ndarray:
    """The right Jacobian of SE(3)'s exponential at the twist ``xi`` (v, w):
    exp(xi + d) = exp(xi) exp(J_r(xi) d) to first order; its series
    sum_k (-ad_xi)^k / (k + 1)!, ad_xi = [[w]x, [v]x; 0, [w]x] (for |xi| well below pi)."""
    xi = np.asarray(xi, dtype=float)
    ad = np.zeros((6, 6))
    ad[:3, :3] = ad[3:, 3:] = skew(xi[3:])
    ad[:3, 3:] = skew(xi[:3])
    J = np.eye(6)
    term = np.eye(6)
    for k in range(1, terms):
        term = term @ (-ad) / (k + 1)
        J = J + term
    return J


def _blocks(A, horizon: int, coefficients: dict) -> np.ndarray:
    """The (k, 6N) matrix of ``A`` (k, 6) placed at the horizon's twists: block j is
    ``coefficients[j]`` A (0 where absent)."""
    return np.hstack([coefficients.get(j, 0.0) * A for j in range(horizon)])


def horizon_joint_rows(R, q0, qdot, *, horizon: int, period: float, lower, upper, velocity,
                       acceleration: float | None, margin: float, drift=None, braking=None) -> list[Rows]:
    """The joint rows of the twists u_0..u_{N-1} (6N,) through qdot_j = R u_j + d held over
    the ``horizon`` (module docstring): from the joints at ``q0`` (rad, where the command
    finds them) moving at ``qdot`` (rad/s, measured); ``drift`` d (None: 0); ``braking``
    the chain's deceleration (rad/s^2, None: no braking rows)."""
    N, T = int(horizon), float(period)
    R = np.asarray(R, dtype=float)
    q0 = np.asarray(q0, dtype=float)
    d = np.zeros(q0.size) if drift is None else np.asarray(drift, dtype=float)
    limits = dict(lower=lower, upper=upper, velocity=velocity, acceleration=acceleration, margin=margin,
                  period=T, drift=d)
    rows = []
    for j in range(N):
        # joint_rows from the predicted drift-only position q_0 + j T d: its rows in u_j alone
        # (the twists before j move q_j by T R sum_{k<j} u_k, placed as further blocks)
        step = {r.name: r for r in joint_rows(R, q0 + j * T * d, qdot if j == 0 else d, **limits,
                                              braking=braking if j == 0 else None)}
        before = dict.fromkeys(range(j), 1.0)
        here = {j: 1.0}
        for name, blocks in (("joint_position", {**before, **here}), ("joint_velocity", here),
                             ("joint_acceleration", here if j == 0 else {j: 1.0, j - 1: -1.0}),
                             ("joint_braking", here)):
            if name in step:
                r = step[name]
                rows.append(Rows(_blocks(r.A, N, blocks), r.lb, r.ub, f"{name}[{j}]"))
        if braking is not None and j > 0:
            rows += _chord_braking(R, q0, d, j, N, T, np.asarray(lower, dtype=float) + margin,
                                   np.asarray(upper, dtype=float) - margin, braking)
    return rows


def _chord_braking(R, q0, d, j, N, T, lo, hi, braking) -> list[Rows]:
    """Step j's braking rows on the chord of sqrt(2 b (h - q)) from q_0 to each bound h:
    qdot_j <= k_up (hi - q_j), qdot_j >= -k_down (q_j - lo), q_j = q_0 + j T d + T R
    sum_{k<j} u_k."""
    b = np.broadcast_to(np.asarray(braking, dtype=float), q0.shape)
    rows = []
    for sign, room, name in ((1.0, hi - q0, "up"), (-1.0, q0 - lo, "down")):
        # the chord's slope sqrt(2 b / room); 0 at (or within 1e-9 rad of) the bound: qdot_j
        # towards it <= 0
        k = np.where(room > 1e-9, np.sqrt(2.0 * b / np.maximum(room, 1e-9)), 0.0)
        # sign qdot_j <= k (room - sign (q_j - q_0)), q_j - q_0 = j T d + T R sum_{k<j} u_k
        A = sign * (_blocks(R, N, {j: 1.0}) + k[:, None] * T * _blocks(R, N, dict.fromkeys(range(j), 1.0)))
        ub = k * (room - sign * j * T * d) - sign * d
        rows.append(Rows(A, np.full(q0.size, -np.inf), ub, f"joint_braking_{name}[{j}]"))
    return rows


class PredictiveTask(WrappedTask):
    """A scheme's stateless task (``inner``, which supplies (s, s*, L)) with its law solved
    as the predictive problem of the module docstring.  ``camera``: the law's intrinsics
    (the visibility bounds); ``period`` T (s); ``object_points`` (n, 3) in O: the target
    points kept in view (and, for a feature task's global model, re-projected);
    ``margin_px`` (None: no visibility rows); the twist bounds (m/s, rad/s; None:
    unbounded); ``input_weight`` rho; ``terminal_weight``; ``solver`` for the QPs
    (:data:`~drake_vs.core.constrained.SOLVERS`) or, global model, for its nonlinear program
    (:data:`NLP_SOLVERS`); ``sqp_iterations`` of the global model; ``num_joints`` for a robot (its joint rows, once
    :meth:`bind_joints` gave the model; None: a free-flying camera) with ``joint_margin``
    (rad) and ``acceleration_limit`` (rad/s^2, None: none)."""

    extra_diagnostics = QP_DIAGNOSTICS

    def __init__(self, inner: Task, *, camera: CameraIntrinsics, period: float, object_points,
                 horizon: int = 10, model: str = "local", margin_px: float | None = 10.0,
                 max_linear: float | None = None, max_angular: float | None = None,
                 input_weight: float = 1e-3, terminal_weight: float = 1.0, solver: str = "osqp",
                 sqp_iterations: int = 2, slack_weight: float = 1e6, num_joints: int | None = None,
                 joint_margin: float = 0.05, acceleration_limit: float | None = None):
        if inner.initial_state is not None or inner.joint_space:
            raise ValueError("the predictive law wraps a stateless task on the camera twist (not Broyden's)")
        if model not in MODELS:
            raise ValueError(f"model: one of {', '.join(MODELS)}, got {model!r}")
        if solver not in SOLVERS and not (solver in NLP_SOLVERS and model == "global"):
            raise ValueError(f"solver: one of {', '.join(SOLVERS)} (the QPs of either model) or, for the global "
                             f"model, {', '.join(NLP_SOLVERS)} (its nonlinear program), got {solver!r}")
        if isinstance(horizon, bool) or int(horizon) != horizon or horizon < 1:
            raise ValueError(f"horizon: a whole number of periods >= 1, got {horizon!r}")
        if isinstance(sqp_iterations, bool) or int(sqp_iterations) != sqp_iterations or sqp_iterations < 1:
            raise ValueError(f"sqp_iterations: a whole number >= 1, got {sqp_iterations!r}")
        for name, value, positive in (("period", period, True), ("slack_weight", slack_weight, True),
                                      ("input_weight", input_weight, False),
                                      ("terminal_weight", terminal_weight, False)):
            if not (math.isfinite(value) and (value > 0 if positive else value >= 0)):
                raise ValueError(f"{name}: a finite number {'> 0' if positive else '>= 0'}, got {value!r}")
        if not (math.isfinite(joint_margin) and joint_margin >= 0):
            raise ValueError(f"joint_margin: a finite number >= 0, got {joint_margin!r}")
        if acceleration_limit is not None and not (math.isfinite(acceleration_limit) and acceleration_limit > 0):
            raise ValueError(f"acceleration_limit: a finite number > 0 or None, got {acceleration_limit!r}")
        self.inner = inner
        self.law = inner.law
        self.camera = camera
        self.period = float(period)
        self.horizon = int(horizon)
        self.model = model
        self.object_points = np.asarray(object_points, dtype=float).reshape(-1, 3)
        self.margin_px = margin_px
        self.bounds = None if margin_px is None else image_bounds(camera, margin_px)
        lb, ub = twist_bounds(max_linear, max_angular)
        self.twist_box = (np.tile(lb, self.horizon), np.tile(ub, self.horizon))
        self.input_weight = float(input_weight)
        self.terminal_weight = float(terminal_weight)
        self.solver = solver
        #: the QPs' solver (the local model's and the SQP's; with a nonlinear solver, OSQP)
        self.qp_solver = solver if solver in SOLVERS else "osqp"
        self.sqp_iterations = int(sqp_iterations)
        self.slack_weight = float(slack_weight)
        #: w_j, j = 1..N
        self.stage_weights = np.ones(self.horizon)
        self.stage_weights[-1] += self.terminal_weight
        self.kind = None                 # the global model: "point", "feature" or "pose"
        extra = ("xy", "Z") if self.bounds is not None else ()
        if model == "global":
            if hasattr(inner, "features_at") and hasattr(inner, "error"):
                self.kind = "feature"
                extra += ("X_CO",)
            elif tuple(inner.inputs) == ("X_CO",):
                self.kind = "pose"               # PBVS: its terms at the predicted pose
                extra += ("X_CO",)
            elif callable(getattr(inner, "features", None)) and hasattr(inner, "s_star") \
                    and hasattr(inner, "interaction_matrix"):
                self.kind = "point"
                extra += ("xy", "Z")
            else:
                raise ValueError("the global model predicts a point task (features(xy), s*), a feature "
                                 "task (features_at, error) or a task of the pose alone; "
                                 f"{type(inner).__name__} is none of them: use model: local")
        #: a robot's joints (the rows read ``joint_state``, 2 num_joints: q, qdot); None: free-flying
        self.num_joints = None if num_joints is None else int(num_joints)
        if self.num_joints is not None:
            extra += ("joint_state",)
        self.joint_margin = float(joint_margin)
        self.acceleration_limit = None if acceleration_limit is None else float(acceleration_limit)
        self.joints: JointModel | None = None
        self.inputs = tuple(inner.inputs) + tuple(dict.fromkeys(i for i in extra if i not in inner.inputs))
        self.optional_inputs = tuple(inner.optional_inputs)
        self.extra_diagnostics = tuple(inner.extra_diagnostics) + QP_DIAGNOSTICS
        if solver in NLP_SOLVERS:
            self.extra_diagnostics += NLP_DIAGNOSTICS

    def compute(self, xy=None, Z=None, X_CO=None, *, t: float = 0.0, t0: float = 0.0,
                e1_initial=None, de_dt=None, joint_state=None, **measured) -> ServoOutput:
        """The wrapped law's step (error, gain, conditioning) with the twist u_0 of the
        horizon's optimum."""
        terms, plain, L_hat = plain_step(self, "predictive law", xy, Z, X_CO, measured, t, t0, e1_initial, de_dt)
        e0 = np.asarray(plain.error, dtype=float)
        lam = float(plain.gain)
        joints = self._joint_rows(joint_state)
        points = target_points(xy, Z, X_CO, self.object_points) if (self.bounds is not None or self.kind == "point") else None
        results = [self._local(L_hat, e0, lam, points, plain.twist, joints)]
        spent = results[0].time_s               # every solve's time, a failed NLP's too
        nlp_status = NLP_FAILED
        if self.kind is not None and results[-1].status != FAILED:
            weights = (terms.details or {}).get("weights")
            model = _GlobalModel(self, points, X_CO, e0, weights)
            for _ in range(self.sqp_iterations):
                res = model.sqp_step(results[-1].u, lam, joints)
                if res is None:         # a predicted point behind the camera: keep the iterate
                    break
                results.append(res)
                spent += res.time_s
                if res.status == FAILED:
                    break
            if self.solver in NLP_SOLVERS:
                nlp_status, results, spent = self._nlp(model, results, lam, joints, spent)
        last = results[-1]
        failed = last.status == FAILED
        u = np.zeros(6) if failed else last.u[:6]
        details = dict(plain.details or {})
        details.update(qp_status=float(max(r.status for r in results)), qp_time_ms=1e3 * spent,
                       qp_slack=math.nan if failed else max(r.slack for r in results),
                       qp_active=float(last.active))
        if self.solver in NLP_SOLVERS:
            details["nlp_status"] = float(nlp_status)
        return dataclasses.replace(plain, twist=u, saturation_scale=1.0, details=details)

    @staticmethod
    def _nlp(model, results, lam, joints, spent):
        """The nonlinear program after the SQP (module docstring): (nlp_status, the solves
        whose last is the command, their time)."""
        if any(r.status == SOFTENED for r in results):
            return NLP_SKIPPED, results, spent
        solved = [r for r in results if r.status == SOLVED]
        res = model.nlp_solve(solved[-1].u, lam, joints)
        spent += res.time_s
        if res.status != SOLVED:
            return NLP_FAILED, results, spent
        return NLP_SOLVED, solved + [res], spent

    def _joint_rows(self, joint_state) -> list[Rows]:
        """The robot's joint rows over the horizon (module docstring); [] on a free-flying
        camera; ValueError without the bound model or the joint state."""
        if self.num_joints is None:
            return []
        model = self.joints
        if model is None or joint_state is None:
            raise ValueError("the predictive law's joint rows need the joint model (bind_joints) and the joint state")
        state = np.asarray(joint_state, dtype=float).reshape(-1)
        nq = model.lower.size
        if state.size != 2 * nq:
            raise ValueError(f"joint_state: {2 * nq} values (q, qdot) expected, got {state.size}")
        qdot = state[nq:]
        q0 = state[:nq] + model.latency * qdot             # where the command finds the joints
        return horizon_joint_rows(model.resolution(q0), q0, qdot, horizon=self.horizon, period=self.period,
                                  lower=model.lower, upper=model.upper, velocity=model.velocity,
                                  acceleration=self.acceleration_limit, margin=self.joint_margin,
                                  drift=None if model.drift is None else model.drift(q0), braking=model.braking)

    # --- the local model ---------------------------------------------------------------------

    def _local(self, L_hat, e0, lam, points, guess_twist, joints=()):
        """The QP of the local model (module docstring)."""
        N, T, w = self.horizon, self.period, self.stage_weights
        decay = (1.0 - lam * T) ** np.arange(N + 1)            # e_ref_j / e_0, j = 0..N
        tail = np.cumsum(w[::-1])[::-1]                          # sum_{j > k} w_j, k = 0..N-1
        # u_k moves e_j for j > k: H_ab = 2 tail[max(a, b)] L^T L, g_a = 2 sum_{j>a} w_j c_j / T L^T e0
        idx = np.arange(N)
        Wm = tail[np.maximum.outer(idx, idx)]
        c = np.cumsum((w * (1.0 - decay[1:]) / T)[::-1])[::-1]
        M = L_hat.T @ L_hat
        H = 2.0 * (np.kron(Wm, M) + self.input_weight * np.eye(6 * N))
        g = 2.0 * np.kron(c, L_hat.T @ e0)
        rows = []
        if self.bounds is not None:
            step = visibility_rows(*points, self.bounds, T)     # x_1 - x_0 = T L_p u_0
            zero = np.zeros_like(step.A)
            for j in range(1, N + 1):
                rows.append(Rows(np.hstack([step.A] * j + [zero] * (N - j)), step.lb, step.ub,
                                 f"visibility[{j}]"))
        rows += joints
        guess = np.outer(decay[:N], guess_twist).reshape(-1)
        return solve_constrained(H, g, rows, bounds=self.twist_box, solver=self.qp_solver,
                                 slack_weight=self.slack_weight, initial_guess=guess)


class _GlobalModel:
    """The global model of one step: the pose integrated over the horizon, the target
    points and the task's error re-projected, and its linearisation (module docstring)."""

    def __init__(self, task: PredictiveTask, points, X_CO, e0, weights):
        self.task = task
        inner = task.inner
        if points is not None:
            xy, Z = points
            self.P0 = np.column_stack([xy * Z[:, None], Z])      # the points in C_0 (n, 3)
        else:
            self.P0 = None
        if task.kind in ("feature", "pose"):
            if X_CO is None:
                raise ValueError("the global model of a feature task needs the pose estimate X_CO")
            self.X_CO = X_CO
        self.weights = None if weights is None else np.asarray(weights, dtype=float)
        self.inner = inner
        self.e0 = e0
        self.offset = None          # measured e_0 - the model's e_0 (held over the horizon)
        self._cached = None         # (U's bytes, linearise(U)): the NLP's last evaluation

    def _error_and_L(self, X):
        """The model's error and its interaction matrix at the camera pose X = X_C0Cj, and
        the target points there ((xy, Z) or None)."""
        inner = self.inner
        pts = None
        if self.P0 is not None:
            p = X.inverse().multiply(self.P0.T).T
            pts = (p[:, :2] / p[:, 2:3], p[:, 2])
        if self.task.kind == "point":
            xy, Z = pts
            e = inner.features(xy) - inner.s_star
            L = inner.interaction_matrix(xy, Z)
        elif self.task.kind == "pose":
            terms = inner.terms(X_CO=X.inverse() @ self.X_CO)
            e = terms.s - terms.s_star if terms.error is None else terms.error
            L = terms.L
            if L is None:
                raise ValueError("the global model needs the task's current L at the predicted pose")
        else:
            X_CjO = X.inverse() @ self.X_CO
            s = inner.features_at(X_CjO)
            e = inner.error(s)
            L = inner._stack_L(s, X_CjO)
        if self.weights is not None:
            e = self.weights * e
            L = L * self.weights[:, None]
        return e, L, pts

    def linearise(self, U):
        """The predicted errors e_1..e_N (N m,) at the twists ``U`` (6N,) (with the held
        model-to-measurement offset), their Jacobian G (N m, 6N), and per step the target
        points (xy, Z) and their normalised image Jacobian (2n, 6N) (None without points);
        None when a predicted point is behind the camera."""
        task = self.task
        N, T = task.horizon, task.period
        us = np.asarray(U, dtype=float).reshape(N, 6)
        X = [RigidTransform()]
        D = []                                   # Ad(X_{k+1}) T J_r(T u_k), k = 0..N-1
        for k in range(N):
            X.append(X[k] @ se3_exp(us[k], T))
            D.append(adjoint(X[k + 1]) @ (T * right_jacobian(T * us[k])))
        D = np.hstack(D)
        if self.offset is None:
            self.offset = self.e0 - self._error_and_L(X[0])[0]
        m = self.e0.size
        E = np.empty(N * m)
        G = np.zeros((N * m, 6 * N))
        points = []
        for j in range(1, N + 1):
            e, L, pts = self._error_and_L(X[j])
            if pts is not None and not np.all(pts[1] > _MIN_DEPTH):
                return None
            B = adjoint(X[j].inverse()) @ D[:, :6 * j]           # du_k -> camera twist at C_j
            E[(j - 1) * m:j * m] = e + self.offset
            G[(j - 1) * m:j * m, :6 * j] = L @ B
            if pts is not None:
                P = np.zeros((pts[0].size, 6 * N))
                P[:, :6 * j] = point_interaction_matrix(*pts) @ B
                points.append((pts, P))
        return E, G, points

    def sqp_step(self, U, lam, joints=()):
        """The QP of the model linearised about the twists ``U`` (6N,), with the (linear)
        ``joints`` rows; None when a predicted point is behind the camera."""
        task = self.task
        N, T = task.horizon, task.period
        U = np.asarray(U, dtype=float)
        lin = self.linearise(U)
        if lin is None:
            return None
        E, G, points = lin
        e_ref = np.kron((1.0 - lam * T) ** np.arange(1, N + 1), self.e0)
        r = E - e_ref - G @ U                    # e(U') - e_ref ~ r + G U'
        wr = np.repeat(task.stage_weights, self.e0.size) / T ** 2
        H = 2.0 * ((G.T * wr) @ G + task.input_weight * np.eye(6 * N))
        g = 2.0 * (G.T @ (wr * r))
        rows = []
        if task.bounds is not None:
            lo, hi = task.bounds
            for j, ((xy, _), P) in enumerate(points, start=1):
                x = xy.reshape(-1) - P @ U       # x(U') ~ x + P U'
                n = xy.shape[0]
                rows.append(Rows(P, np.tile(lo, n) - x, np.tile(hi, n) - x, f"visibility[{j}]"))
        rows += joints
        return solve_constrained(H, g, rows, bounds=task.twist_box, solver=task.qp_solver,
                                 slack_weight=task.slack_weight, initial_guess=U)

    def _at(self, U):
        """:meth:`linearise` at ``U``, cached for the last point (an NLP's cost and
        constraints are evaluated at the same iterate)."""
        key = U.tobytes()
        if self._cached is None or self._cached[0] != key:
            self._cached = (key, self.linearise(U))
        return self._cached[1]

    def nlp_solve(self, U0, lam, joints=()) -> QpResult:
        """The global model's nonlinear program (module docstring) from the twists ``U0``
        (6N,) with the task's nonlinear solver: status SOLVED, or FAILED (zero twists) when
        the solver reports no solution, or one that is not finite or that breaks a constraint
        by more than 1e-6.  Its variables are z, U = U0 + S z with S S^T the inverse of the
        Gauss-Newton Hessian at U0 (the identity where that is singular)."""
        task = self.task
        N, T, m = task.horizon, task.period, self.e0.size
        n = 6 * N
        e_ref = np.kron((1.0 - lam * T) ** np.arange(1, N + 1), self.e0)
        wr = np.repeat(task.stage_weights, m) / T ** 2
        rho = task.input_weight
        U0 = np.asarray(U0, dtype=float)
        start = time.perf_counter()
        self._cached = None
        lin0 = self._at(U0)
        if lin0 is None:
            return QpResult(np.zeros(n), FAILED, math.nan, time.perf_counter() - start, task.solver, 0)
        try:                                    # S^T H S = I
            S = np.linalg.inv(np.linalg.cholesky(2.0 * ((lin0[1].T * wr) @ lin0[1] + rho * np.eye(n)))).T
        except np.linalg.LinAlgError:           # singular (rho = 0, a rank-deficient task): unscaled
            S = np.eye(n)

        if task.bounds is not None:             # the visibility of the 2n coordinates at every step
            lo, hi = task.bounds
            k = 2 * N * self.P0.shape[0]
            lb, ub = np.tile(lo, k // 2), np.tile(hi, k // 2)

        def cost(U):
            lin = self._at(U)
            if lin is None:                     # a point behind the camera: the solver backs off
                return np.array([np.nan]), np.full((1, n), np.nan)
            r = lin[0] - e_ref
            return np.array([r @ (wr * r) + rho * U @ U]), (2.0 * (lin[1].T @ (wr * r) + rho * U))[None]

        def visibility(U):
            lin = self._at(U)
            if lin is None:
                return np.full(k, np.nan), np.full((k, n), np.nan)
            return np.concatenate([xy.reshape(-1) for (xy, _), _ in lin[2]]), np.vstack([P for _, P in lin[2]])

        def evaluator(function):
            def f(z):                           # z -> U = U0 + S z, d/dz = d/dU S
                if z.dtype != object:
                    return function(U0 + S @ np.asarray(z, dtype=float))[0]
                value, J = function(U0 + S @ ExtractValue(z).reshape(-1))
                return InitializeAutoDiff(value, J @ S @ ExtractGradient(z)).reshape(-1)
            return f

        # the linear rows (twist box, joints) on U = U0 + S z: lb - A U0 <= A S z <= ub - A U0
        rows = [r for r in joints if r.A.shape[0]]
        box = Rows(np.eye(n), *task.twist_box, "bounds")
        prog = MathematicalProgram()
        z = prog.NewContinuousVariables(n, "z")
        cost_z = evaluator(cost)
        prog.AddCost(lambda x: cost_z(x)[0], z)
        if task.bounds is not None:
            prog.AddConstraint(evaluator(visibility), lb, ub, z)
        linear = rows + [box]
        for r in linear:
            finite = np.isfinite(r.lb) | np.isfinite(r.ub)
            if finite.any():
                A = r.A[finite]
                prog.AddLinearConstraint(A @ S, r.lb[finite] - A @ U0, r.ub[finite] - A @ U0, z)
        result = NLP_SOLVERS[task.solver]().Solve(prog, np.zeros(n), _nlp_options(task.solver))
        U = U0 + S @ np.asarray(result.GetSolution(z), dtype=float)
        ok = result.is_success() and np.all(np.isfinite(U)) and self._at(U) is not None
        active = 0
        if ok:
            worst = min([0.0] + [min((r.A @ U - r.lb).min(), (r.ub - r.A @ U).min()) for r in linear])
            if task.bounds is not None:
                x = visibility(U)[0]
                worst = min(worst, (x - lb).min(), (ub - x).min())
                active = int(np.sum((x - lb <= 1e-6) | (ub - x <= 1e-6)))
            ok = worst >= -1e-6
        elapsed = time.perf_counter() - start
        if not ok:
            return QpResult(np.zeros(n), FAILED, math.nan, elapsed, task.solver, 0)
        return QpResult(U, SOLVED, 0.0, elapsed, task.solver, active + active_rows(linear, U))


def _nlp_options(solver: str) -> SolverOptions:
    """Quiet; the optimum to ~1e-7 (the preconditioned problem's scale); at most 100
    iterations (a failure then falls back to the SQP)."""
    options = SolverOptions()
    if solver == "ipopt":
        sid = IpoptSolver.id()
        for name, value in (("print_level", 0), ("tol", 1e-8), ("constr_viol_tol", 1e-9), ("max_iter", 100)):
            options.SetOption(sid, name, value)
    else:
        sid = SnoptSolver.id()
        for name, value in (("Major optimality tolerance", 1e-10), ("Major feasibility tolerance", 1e-10),
                            ("Major iterations limit", 100)):
            options.SetOption(sid, name, value)
    return options


__all__ = ["PredictiveTask", "MODELS", "NLP_SOLVERS", "NLP_SOLVED", "NLP_SKIPPED", "NLP_FAILED", "adjoint", "right_jacobian", "horizon_joint_rows"]
