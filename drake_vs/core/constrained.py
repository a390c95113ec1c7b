"""Constrained visual servoing: the law as a quadratic program each frame, on Drake's solvers.

Each frame :class:`QpTask` solves min ||L_hat u + lambda e||^2 + rho ||u||^2 over the command u
(the camera twist, m/s and rad/s in the camera frame; or a robot's joint velocities, rad/s,
``command="joints"``) subject to the rows the scenario selects, linearised one servo period T
ahead: visibility (every target point ``margin`` px inside the image, OpenCV's pixel-centre
convention), depth (at most ``max_depth`` m), the twist box, and a robot's joint position,
velocity, acceleration and braking rows.  L_hat and lambda are the wrapped law's; with rho = 0,
full column rank and no active row it is the pseudo-inverse law.  Rows the zero command already
violates are softened with slacks and solved by Clarabel (``status`` 1); a solver failure gives
a zero command and ``status`` 2, never a NaN.

:func:`solve_constrained` is the step, shared with the predictive law
(:mod:`drake_vs.core.predictive`); :class:`QpTask` wraps a scheme's task.

Theory: docs/theory/constrained_predictive.md
"""
from __future__ import annotations

import dataclasses
import math
import time
import typing

import numpy as np
from pydrake.solvers import ClarabelSolver, MathematicalProgram, OsqpSolver, SolverOptions

from drake_vs.core.camera import CameraIntrinsics
from drake_vs.core.features.point import point_interaction_matrix
from drake_vs.core.task import ServoOutput, Task

#: the QP solvers a scenario may name (Drake's)
SOLVERS = {"osqp": OsqpSolver, "clarabel": ClarabelSolver}
#: status of a step: the problem as posed, the softened problem, no solution (zero command)
SOLVED, SOFTENED, FAILED = 0, 1, 2


@dataclasses.dataclass(frozen=True)
class Rows:
    """Linear rows lb <= A u <= ub (A (k, nu)); ``soft``: may be relaxed by a slack when the
    problem is infeasible; ``name`` for the report."""
    A: np.ndarray
    lb: np.ndarray
    ub: np.ndarray
    name: str
    soft: bool = True


def image_bounds(camera: CameraIntrinsics, margin_px: float) -> tuple[np.ndarray, np.ndarray]:
    """(lo (2,), hi (2,)): the normalised (x, y) whose pixel is ``margin_px`` inside the image
    (border distance >= margin_px)."""
    m = float(margin_px)
    lo = np.array([(m - 0.5 - camera.cx) / camera.fx, (m - 0.5 - camera.cy) / camera.fy])
    hi = np.array([(camera.width - 0.5 - m - camera.cx) / camera.fx,
                   (camera.height - 0.5 - m - camera.cy) / camera.fy])
    if not np.all(lo < hi):
        raise ValueError(f"a margin of {margin_px} px leaves no image inside it")
    return lo, hi


def visibility_rows(xy, Z, bounds, period: float, transform: np.ndarray | None = None, drift=None) -> Rows:
    """Rows keeping the points ``xy`` (n, 2) at depths ``Z`` (n,) inside ``bounds`` one
    ``period`` ahead: x + T (L u + drift) in [lo, hi].  ``transform`` (6, nu): u -> camera
    twist (None: u is the twist); ``drift`` (2n,): the points' image motion not due to the
    camera (a moving target's, per s), None: 0."""
    xy = np.asarray(xy, dtype=float).reshape(-1, 2)
    L = point_interaction_matrix(xy, np.asarray(Z, dtype=float).reshape(-1))
    A = period * (L if transform is None else L @ transform)
    lo, hi = bounds
    x = xy.reshape(-1)
    if drift is not None:
        x = x + period * np.asarray(drift, dtype=float).reshape(-1)
    return Rows(A, np.tile(lo, len(xy)) - x, np.tile(hi, len(xy)) - x, "visibility")


def depth_rows(xy, Z, max_depth: float, period: float, transform: np.ndarray | None = None) -> Rows:
    """Rows keeping every point's depth at most ``max_depth`` (m) one ``period`` ahead:
    Z + T (dZ/dt) u <= Z_max, with dZ/dt = -vz - y Z wx + x Z wy for a still point (the
    camera-frame motion P' = -v - w x P)."""
    xy = np.asarray(xy, dtype=float).reshape(-1, 2)
    Z = np.asarray(Z, dtype=float).reshape(-1)
    x, y = xy[:, 0], xy[:, 1]
    zero = np.zeros_like(Z)
    LZ = np.column_stack([zero, zero, -np.ones_like(Z), -y * Z, x * Z, zero])
    A = period * (LZ if transform is None else LZ @ transform)
    return Rows(A, np.full(Z.size, -np.inf), float(max_depth) - Z, "depth")


def twist_bounds(max_linear: float | None, max_angular: float | None) -> tuple[np.ndarray, np.ndarray]:
    """(lb, ub) per twist component (inf where unbounded)."""
    lin = math.inf if max_linear is None else float(max_linear)
    ang = math.inf if max_angular is None else float(max_angular)
    ub = np.array([lin] * 3 + [ang] * 3)
    return -ub, ub


def joint_rows(R, q, qdot, *, lower, upper, velocity, acceleration: float | None, margin: float,
               period: float, drift=None, braking=None) -> list[Rows]:
    """The joint rows of a twist u through the chain's qdot = R u + d (R (nq, 6); ``drift``
    d, e.g. a redundant arm's null-space centering, None: 0): positions one ``period`` ahead
    inside the limits less ``margin`` (rad), |qdot| <= ``velocity``, and |qdot - qdot_now| <=
    ``acceleration`` T (None: no acceleration rows)."""
    R = np.asarray(R, dtype=float)
    q, qdot = np.asarray(q, dtype=float), np.asarray(qdot, dtype=float)
    d = np.zeros(q.size) if drift is None else np.asarray(drift, dtype=float)
    lo = np.asarray(lower, dtype=float) + margin
    hi = np.asarray(upper, dtype=float) - margin
    v = np.asarray(velocity, dtype=float)
    rows = [Rows(period * R, lo - q - period * d, hi - q - period * d, "joint_position"),
            Rows(R, -v - d, v - d, "joint_velocity")]
    if acceleration is not None:
        a = float(acceleration) * period
        rows.append(Rows(R, qdot - d - a, qdot - d + a, "joint_acceleration"))
    if braking is not None:
        # no faster towards a bound than the chain's deceleration ``braking`` (rad/s^2) can
        # stop before it: |qdot| <= sqrt(2 a_b distance); 0 past the bound
        b = np.broadcast_to(np.asarray(braking, dtype=float), q.shape)
        up = np.sqrt(2.0 * b * np.maximum(hi - q, 0.0))
        down = np.sqrt(2.0 * b * np.maximum(q - lo, 0.0))
        rows.append(Rows(R, -down - d, up - d, "joint_braking"))
    return rows


@dataclasses.dataclass(frozen=True)
class QpResult:
    """One solve: the command ``u``, ``status`` (:data:`SOLVED`, :data:`SOFTENED`,
    :data:`FAILED`), the largest slack, the solver's wall time (s), its name, and the
    number of rows (and twist bounds) active at the solution (within ``1e-6`` of a bound)."""
    u: np.ndarray
    status: int
    slack: float
    time_s: float
    solver: str
    active: int


def _options(solver: str) -> SolverOptions:
    """Quiet, and tight enough that an inactive problem is the closed-form law to ~1e-9."""
    options = SolverOptions()
    if solver == "osqp":
        sid = OsqpSolver.id()
        for name, value in (("verbose", 0), ("eps_abs", 1e-9), ("eps_rel", 1e-9), ("polishing", 0),
                            ("max_iter", 20000)):
            options.SetOption(sid, name, value)
    else:
        options.SetOption(ClarabelSolver.id(), "verbose", False)
    return options


def active_rows(rows, u) -> int:
    """How many of ``rows`` (:class:`Rows`) are within 1e-6 (relative) of a bound at ``u``."""
    n = 0
    for r in rows:
        y = r.A @ u
        tol = 1e-6 * (1.0 + np.abs(y))
        n += int(np.sum((y - r.lb <= tol) | (r.ub - y <= tol)))
    return n


def solve_constrained(H, g, rows: typing.Sequence[Rows], *, bounds=None, solver: str = "osqp",
                      slack_weight: float = 1e6, initial_guess=None) -> QpResult:
    """min 1/2 u^T H u + g^T u subject to ``rows`` and the hard box ``bounds`` (lb, ub) on u;
    when that is infeasible, the softened problem (module docstring).  ``initial_guess``:
    a warm start (e.g. the last command)."""
    H = np.asarray(H, dtype=float)
    g = np.asarray(g, dtype=float)
    nu = g.size
    start = time.perf_counter()
    for softened in (False, True):
        # the softened problem (slacks weighted by slack_weight: badly scaled for a first-order
        # method) goes to the interior-point solver
        name = "clarabel" if softened else solver
        prog = MathematicalProgram()
        u = prog.NewContinuousVariables(nu, "u")
        prog.AddQuadraticCost(H, g, u, is_convex=True)
        if bounds is not None:
            prog.AddBoundingBoxConstraint(bounds[0], bounds[1], u)
        slacks = []
        for r in rows:
            k = r.A.shape[0]
            if k == 0:
                continue
            # softened: a slack t >= 0 per row that u = 0 violates (lb <= A u + t, A u - t <= ub);
            # the rows u = 0 meets stay hard, so the problem is feasible (u = 0, t large enough)
            # and a violation is never traded against a row that can be met
            broken = (r.lb > 0) | (r.ub < 0) if softened and r.soft else np.zeros(k, bool)
            if (~broken).any():
                prog.AddLinearConstraint(r.A[~broken], r.lb[~broken], r.ub[~broken], u)
            if broken.any():
                A, lb, ub = r.A[broken], r.lb[broken], r.ub[broken]
                m = A.shape[0]
                t = prog.NewContinuousVariables(m, f"t_{r.name}")
                I = np.eye(m)
                prog.AddLinearConstraint(np.hstack([A, I]), lb, np.full(m, np.inf), np.concatenate([u, t]))
                prog.AddLinearConstraint(np.hstack([A, -I]), np.full(m, -np.inf), ub, np.concatenate([u, t]))
                prog.AddBoundingBoxConstraint(0.0, np.inf, t)
                prog.AddQuadraticCost(2.0 * slack_weight * I, np.zeros(m), t, is_convex=True)
                slacks.append(t)
        guess = None
        if initial_guess is not None and not softened:
            guess = np.asarray(initial_guess, dtype=float)
        result = SOLVERS[name]().Solve(prog, guess, _options(name))
        if result.is_success():
            x = np.asarray(result.GetSolution(u), dtype=float)
            if np.all(np.isfinite(x)):
                slack = max([float(np.max(result.GetSolution(t))) for t in slacks] + [0.0])
                box = [] if bounds is None else [Rows(np.eye(nu), bounds[0], bounds[1], "bounds")]
                return QpResult(x, SOFTENED if softened else SOLVED, slack,
                                time.perf_counter() - start, name, active_rows(list(rows) + box, x))
    return QpResult(np.zeros(nu), FAILED, math.nan, time.perf_counter() - start, solver, 0)


# --- the task wrapper --------------------------------------------------------------------------

def plain_step(task, who: str, xy, Z, X_CO, measured: dict, t, t0, e1_initial, de_dt):
    """What a constrained law starts from: (the inner task's terms, the wrapped law's own
    step on them -- error, gain, conditioning --, L_hat) of ``task`` (a wrapper holding
    ``inner`` and ``law``); ValueError naming ``who`` for a decoupled task."""
    terms = task.inner.terms(xy=xy, Z=Z, X_CO=X_CO, **{k: v for k, v in measured.items() if v is not None})
    if terms.decoupling is not None:
        raise ValueError(f"the {who} needs a task of (s, s*, L); a decoupled law (partitioned) is not")
    plain = task.law._step(*terms, t, t0, e1_initial, de_dt)
    return terms, plain, task.law.interaction_matrix(terms.L, terms.L_star)


def target_points(xy, Z, X_CO, object_points) -> tuple[np.ndarray, np.ndarray]:
    """The target points (normalised (n, 2), depths (n,)) the visibility rows keep in view:
    the measured ones with their depths when all are finite, else ``object_points`` (n, 3, in
    O) projected at the pose X_CO; ValueError without either."""
    if xy is not None and Z is not None:
        xy = np.asarray(xy, dtype=float).reshape(-1, 2)
        Z = np.asarray(Z, dtype=float).reshape(-1)
        if xy.shape[0] == Z.size and np.all(np.isfinite(xy)) and np.all(np.isfinite(Z)) and np.all(Z > 0):
            return xy, Z
    if X_CO is None:
        raise ValueError("the visibility rows need the target points' image and depths (or the pose)")
    P = X_CO.multiply(np.asarray(object_points, dtype=float).T).T
    if not np.all(P[:, 2] > 0):
        raise ValueError("a target point is behind the camera")
    return P[:, :2] / P[:, 2:3], P[:, 2]


@dataclasses.dataclass
class JointModel:
    """What the joint rows need of a robot, bound when its diagram is built: ``resolution(q)``
    -> R (nq, 6), the chain's camera twist -> joint velocities at q; the limits (rad, rad/s);
    ``drift(q)``: what the chain adds to R u while commanding (a redundant arm's null-space
    centering), None: nothing."""
    resolution: typing.Callable[[np.ndarray], np.ndarray]
    lower: np.ndarray
    upper: np.ndarray
    velocity: np.ndarray
    drift: typing.Callable[[np.ndarray], np.ndarray] | None = None
    #: the deceleration (rad/s^2) the chain can give a joint (its desired-acceleration
    #: limit): the braking rows keep each joint able to stop at its margin; None: none
    braking: np.ndarray | float | None = None
    #: the time (s) from the joint state's capture to the command taking effect: the joints
    #: move on at their measured velocities meanwhile, and the rows start from there
    latency: float = 0.0
    #: ``camera_jacobian(q)`` -> J (6, nq): the camera twist (in the camera frame) of joint
    #: velocities at q, for a law whose variables are the joint velocities; None: not given
    camera_jacobian: typing.Callable[[np.ndarray], np.ndarray] | None = None


QP_DIAGNOSTICS = ("qp_status", "qp_time_ms", "qp_slack", "qp_active")


class WrappedTask(Task):
    """What a constrained law around a scheme's task (``inner``) shares: the inner task's own
    attributes (features, s*, ...), its terms (the law's ``joint_state`` dropped), and a
    robot's joint model, bound once the arm's chain is built (``num_joints``)."""

    inner: Task
    num_joints: int | None = None
    joints: JointModel | None = None

    def bind_joints(self, model: JointModel) -> None:
        """The robot's joint model (its diagram binds it, once the arm's chain is built)."""
        if self.num_joints is None or model.lower.size != self.num_joints:
            raise ValueError(f"a joint model of {self.num_joints} joints expected, got {model.lower.size}")
        self.joints = model

    def __getattr__(self, name):                # the inner task's own attributes (features, ...)
        if name == "inner":
            raise AttributeError(name)
        return getattr(self.inner, name)

    def terms(self, **kwargs):
        return self.inner.terms(**{k: v for k, v in kwargs.items() if k != "joint_state"})


class QpTask(WrappedTask):
    """A scheme's task (``inner``, which supplies (s, s*, L)) with its law solved as the
    constrained QP of the module docstring.  ``camera``: the law's intrinsics (the
    visibility bounds); ``object_points`` (n, 3) in O: the target points the visibility
    rows keep in view; ``margin_px`` (None: no visibility rows); the twist bounds;
    ``damping`` rho; ``solver``; for a robot (:meth:`bind_joints`) the joint margin (rad)
    and acceleration limit (rad/s^2, None: none), and ``command``: ``twist`` (the QP's
    variables are the camera twist, the joints following through the chain's map) or
    ``joints`` (the joint velocities: L J_c u with J_c the camera Jacobian, the command a
    joint-space one -- a redundant arm's null space is the QP's to use)."""

    extra_diagnostics = QP_DIAGNOSTICS

    def __init__(self, inner: Task, *, camera: CameraIntrinsics, period: float, object_points,
                 margin_px: float | None = 10.0, max_linear: float | None = None,
                 max_angular: float | None = None, damping: float = 0.0, solver: str = "osqp",
                 slack_weight: float = 1e6, joint_margin: float = 0.05,
                 acceleration_limit: float | None = None, num_joints: int | None = None,
                 max_depth: float | None = None, command: str = "twist"):
        if inner.initial_state is not None or inner.joint_space:
            raise ValueError("the QP law wraps a stateless task on the camera twist (not Broyden's)")
        if solver not in SOLVERS:
            raise ValueError(f"solver: one of {', '.join(SOLVERS)}, got {solver!r}")
        if not (period > 0 and damping >= 0 and slack_weight > 0):
            raise ValueError("the QP law needs a positive period and slack weight, damping >= 0")
        self.inner = inner
        self.law = inner.law
        self.camera = camera
        self.period = float(period)
        self.object_points = np.asarray(object_points, dtype=float).reshape(-1, 3)
        self.bounds = None if margin_px is None else image_bounds(camera, margin_px)
        if max_depth is not None and not max_depth > 0:
            raise ValueError(f"max_depth must be positive, got {max_depth}")
        self.max_depth = max_depth
        self.margin_px = margin_px
        self.twist_box = twist_bounds(max_linear, max_angular)
        self.damping = float(damping)
        self.solver = solver
        self.slack_weight = float(slack_weight)
        self.joint_margin = float(joint_margin)
        self.acceleration_limit = acceleration_limit
        self.joints: JointModel | None = None
        extra = ("xy", "Z") if self.bounds is not None or max_depth is not None else ()
        self.inputs = tuple(inner.inputs) + tuple(i for i in extra if i not in inner.inputs)
        #: a robot's joints (the joint rows read the ``joint_state`` input, 2 num_joints, once
        #: :meth:`bind_joints` gave the model); None: a free-flying camera
        self.num_joints = None if num_joints is None else int(num_joints)
        if self.num_joints is not None:
            self.inputs += ("joint_state",)
        if command not in ("twist", "joints"):
            raise ValueError(f"command: twist or joints, got {command!r}")
        if command == "joints" and self.num_joints is None:
            raise ValueError("command: joints is a robot's (give num_joints)")
        #: the QP's variables are the joint velocities (the command is then nq joint
        #: velocities: a joint-space law) rather than the camera twist
        self.joint_command = command == "joints"
        if self.joint_command:
            self.joint_space = True
            self.command_size = self.num_joints
        self.optional_inputs = tuple(inner.optional_inputs)
        self.extra_diagnostics = tuple(inner.extra_diagnostics) + QP_DIAGNOSTICS
        # (the inner task's point rows, for a caller that reads them)
        for name in ("s_star", "num_points"):
            if hasattr(inner, name):
                setattr(self, name, getattr(inner, name))

    def compute(self, xy=None, Z=None, X_CO=None, *, t: float = 0.0, t0: float = 0.0,
                e1_initial=None, de_dt=None, joint_state=None, **measured) -> ServoOutput:
        """The wrapped law's step (error, gain, conditioning) with the twist from the QP."""
        terms, plain, L_hat = plain_step(self, "QP law", xy, Z, X_CO, measured, t, t0, e1_initial, de_dt)
        e = plain.error
        lam = plain.gain
        # feed-forward (de_dt: the error's rate from the target's own motion): the cost's
        # residual L u + lambda e + de/dt, as the plain law's v = -L^+ (lambda e + de/dt), and
        # the points' predicted image motion includes it (a point task's rows)
        r = lam * e if de_dt is None else lam * e + np.asarray(de_dt, dtype=float)
        q = qdot = J = None
        if self.num_joints is not None:
            if self.joints is None or joint_state is None:
                raise ValueError("the QP law's joint rows need the joint model and the joint state")
            x = np.asarray(joint_state, dtype=float)
            nq = self.joints.lower.size
            q, qdot = x[:nq], x[nq:2 * nq]
            q = q + self.joints.latency * qdot             # where the command finds the joints
            if self.joint_command:
                if self.joints.camera_jacobian is None:
                    raise ValueError("command: joints needs the joint model's camera Jacobian")
                J = np.asarray(self.joints.camera_jacobian(q), dtype=float)
        # u: the camera twist, or (J given) the joint velocities with the camera twist J u
        L_u = L_hat if J is None else L_hat @ J
        nu = L_u.shape[1]
        H = 2.0 * (L_u.T @ L_u + self.damping * np.eye(nu))
        g = 2.0 * (L_u.T @ r)
        rows = []
        if self.bounds is not None or self.max_depth is not None:
            xy_v, Z_v = target_points(xy, Z, X_CO, self.object_points)
            if self.bounds is not None:
                rows.append(visibility_rows(xy_v, Z_v, self.bounds, self.period, transform=J,
                                            drift=self._image_drift(de_dt, xy_v)))
            if self.max_depth is not None:
                rows.append(depth_rows(xy_v, Z_v, self.max_depth, self.period, transform=J))
        box, guess = self.twist_box, plain.twist
        if J is not None:
            bounded_rows = np.isfinite(self.twist_box[1])
            if bounded_rows.any():          # the camera twist's bounds: hard rows on J u
                rows.append(Rows(J[bounded_rows], self.twist_box[0][bounded_rows], self.twist_box[1][bounded_rows],
                                 "twist", soft=False))
            box, guess = None, np.linalg.lstsq(J, plain.twist, rcond=None)[0]
        if q is not None:
            R = np.eye(q.size) if J is not None else self.joints.resolution(q)
            drift = None if J is not None or self.joints.drift is None else self.joints.drift(q)
            rows += joint_rows(R, q, qdot, lower=self.joints.lower, upper=self.joints.upper,
                               velocity=self.joints.velocity, acceleration=self.acceleration_limit,
                               margin=self.joint_margin, period=self.period, drift=drift,
                               braking=self.joints.braking)
        res = solve_constrained(H, g, rows, bounds=box, solver=self.solver,
                                slack_weight=self.slack_weight, initial_guess=guess)
        details = dict(plain.details or {})
        details.update(qp_status=float(res.status), qp_time_ms=1e3 * res.time_s, qp_slack=res.slack,
                       qp_active=float(res.active))
        return dataclasses.replace(plain, twist=res.u, saturation_scale=1.0, details=details)

    def _image_drift(self, de_dt, xy) -> np.ndarray | None:
        """The target points' image motion (normalised per s, (2n,)) a point task's
        feed-forward rate gives, or None."""
        if de_dt is None:
            return None
        rate = np.asarray(de_dt, dtype=float).reshape(-1)
        if rate.size != 2 * len(xy):
            return None
        scale = getattr(self.inner, "_scale", None)
        return rate if scale is None else rate / scale


__all__ = ["plain_step", "target_points", "Rows", "image_bounds", "visibility_rows", "depth_rows", "twist_bounds",
           "joint_rows", "QpResult", "active_rows", "solve_constrained", "JointModel", "WrappedTask", "QpTask", "QP_DIAGNOSTICS", "SOLVERS", "SOLVED", "SOFTENED",
           "FAILED"]
