"""Visual predictive control (drake_vs.core.predictive): the one-step law at N = 1, the global
model's SQP against a nonlinear least-squares solve of the same cost, its Jacobians against
finite differences, visibility over a closed loop, the softened and failed problems, a
robot's joint rows over the horizon."""
import dataclasses

import numpy as np
import pytest
from scipy.optimize import least_squares

from drake_vs.core import predictive
from drake_vs.core.broyden import BroydenTask
from drake_vs.core.camera import CameraIntrinsics
from drake_vs.app.scenario import ScenarioError, load_scenario
from drake_vs.core.constrained import (FAILED, SOFTENED, SOLVED, JointModel, QpResult, QpTask, image_bounds,
                                       joint_rows, solve_constrained)
from drake_vs.core.feature_task import FeatureTask
from drake_vs.core.features.point import point_interaction_matrix
from drake_vs.core.features.three_d import ThetaUFeature, TranslationFeature
from drake_vs.core.gain import ConstantGain
from drake_vs.core.ibvs import PointIbvs
from drake_vs.core.predictive import PredictiveTask, horizon_joint_rows, right_jacobian
from drake_vs.core.se3 import pose, se3_exp
from drake_vs.core.task import ServoLaw, Task
from support import scenario_path

CAMERA = CameraIntrinsics(width=640, height=480, fx=800, fy=800, cx=319.5, cy=239.5)
SQUARE = np.array([[-0.1, -0.1, 0.0], [0.1, -0.1, 0.0], [0.1, 0.1, 0.0], [-0.1, 0.1, 0.0]])
GOAL = pose([0.0, 0.0, 1.0])
T = 0.04
#: a start from which IBVS on L* (interaction: desired) takes a point ~56 px out of the image
#: (starting 16.9 px inside), while the error still converges
ESCAPE = pose([0.03, -0.106, 0.765], [0.191, 0.076, 1.549])
START = pose([0.05, 0.03, 0.8], [0.1, -0.1, 0.6])


def _project(X_CO):
    P = X_CO.multiply(SQUARE.T).T
    return P[:, :2] / P[:, 2:3], P[:, 2]


def _ibvs(interaction="current"):
    xy, Z = _project(GOAL)
    return PointIbvs(camera=CAMERA, desired_xy=xy, desired_depth=Z,
                     law=ServoLaw(interaction=interaction, gain=ConstantGain(0.5)))


def _mpc(inner=None, **kw):
    kw = {"camera": CAMERA, "period": T, "object_points": SQUARE, **kw}
    return PredictiveTask(_ibvs() if inner is None else inner, **kw)


def _border(xy):
    return float(CAMERA.border_distance(CAMERA.unnormalize(xy)).min())


def _true_residuals(inner, X_CO, N, lam=0.5, terminal_weight=1.0, rho=0.0):
    """The global model's cost as residuals (module docstring), through se3_exp and the
    task's own features: an independent evaluation."""
    w = np.ones(N)
    w[-1] += terminal_weight
    if isinstance(inner, FeatureTask):
        def err(X):
            return inner.error(inner.features_at(X))
    else:
        def err(X):
            return inner.features(_project(X)[0]) - inner.s_star
    e0 = err(X_CO)

    def residuals(U):
        X, out = X_CO, []
        for j in range(N):
            X = se3_exp(U[6 * j:6 * j + 6], T).inverse() @ X
            out.append(np.sqrt(w[j]) * (err(X) - (1 - lam * T) ** (j + 1) * e0) / T)
        out.append(np.sqrt(rho) * U)
        return np.concatenate(out)
    return residuals


# --- (1) the one-step law ---------------------------------------------------------------------

@pytest.mark.parametrize("horizon", [1, 4, 10])
def test_unconstrained_local_law_is_the_one_step_law(horizon):
    # N = 1 is the required case; for any N the reference is tracked exactly by
    # u_j = -lambda (1 - lambda T)^j L^+ e0, so u_0 is the same
    inner = _ibvs()
    xy, Z = _project(START)
    plain = inner.compute(xy, Z)
    out = _mpc(horizon=horizon, margin_px=None, input_weight=0.0).compute(xy, Z)
    np.testing.assert_allclose(out.twist, plain.twist, atol=1e-7)
    np.testing.assert_allclose(out.error, plain.error)
    assert out.gain == plain.gain and out.condition_number == plain.condition_number
    assert out.details["qp_status"] == SOLVED and out.details["qp_active"] == 0
    assert np.linalg.norm(plain.twist) > 0.1          # a real motion, not a trivial zero


def test_horizon_one_is_the_qp_law_with_its_damping_and_rows():
    # w_1 = 1 with terminal_weight 0: the problem of QpTask (damping rho), visibility rows active
    inner = _ibvs("desired")
    xy, Z = _project(ESCAPE)
    kw = {"camera": CAMERA, "period": T, "object_points": SQUARE, "margin_px": 60.0}
    qp = QpTask(inner, damping=0.02, **kw).compute(xy, Z)
    mpc = PredictiveTask(inner, horizon=1, input_weight=0.02, terminal_weight=0.0, **kw).compute(xy, Z)
    assert qp.details["qp_status"] == mpc.details["qp_status"]
    np.testing.assert_allclose(mpc.twist, qp.twist, atol=1e-6)


def _spy(monkeypatch):
    """The solutions (6N,) of every QP the predictive law solves, in order."""
    real, solutions = predictive.solve_constrained, []

    def spy(H, g, rows, **kw):
        res = real(H, g, rows, **kw)
        solutions.append(res.u)
        return res
    monkeypatch.setattr(predictive, "solve_constrained", spy)
    return solutions


def test_local_problem_is_the_weighted_least_squares_of_the_horizon(monkeypatch):
    # every twist of the horizon against numpy's least squares of the stacked residuals
    # sqrt(w_j) (e_0 + T L sum_{k<j} u_k - e_ref_j) / T and sqrt(rho) u
    N, rho, terminal = 3, 0.05, 4.0
    solutions = _spy(monkeypatch)
    inner = _ibvs()
    xy, Z = _project(START)
    out = _mpc(inner, horizon=N, margin_px=None, input_weight=rho, terminal_weight=terminal).compute(xy, Z)
    L, e0, lam = point_interaction_matrix(xy, Z), xy.reshape(-1) - inner.s_star, 0.5
    w = [1.0] * (N - 1) + [1.0 + terminal]
    A = [np.sqrt(w[j - 1]) * np.hstack([L] * j + [np.zeros_like(L)] * (N - j)) for j in range(1, N + 1)]
    b = [np.sqrt(w[j - 1]) * (1 - (1 - lam * T) ** j) * e0 / T for j in range(1, N + 1)]
    A.append(np.sqrt(rho) * np.eye(6 * N))
    b.append(np.zeros(6 * N))
    U = np.linalg.lstsq(np.vstack(A), -np.concatenate(b), rcond=None)[0]
    np.testing.assert_allclose(solutions[-1], U, atol=1e-7)
    np.testing.assert_allclose(out.twist, U[:6], atol=1e-7)
    assert np.abs(U[:6] - inner.compute(xy, Z).twist).max() > 1e-3       # not the one-step law


def test_local_visibility_rows_hold_at_every_step_of_the_horizon(monkeypatch):
    # from ESCAPE under L*, a 12 px margin binds from step 3 on, not at step 1
    N, margin = 10, 12.0
    solutions = _spy(monkeypatch)
    xy, Z = _project(ESCAPE)
    out = _mpc(_ibvs("desired"), horizon=N, margin_px=margin).compute(xy, Z)
    U = solutions[-1].reshape(N, 6)
    L_p = point_interaction_matrix(xy, Z)
    lo, hi = image_bounds(CAMERA, margin)
    slack = []
    for j in range(1, N + 1):
        x = (xy.reshape(-1) + T * L_p @ U[:j].sum(axis=0)).reshape(-1, 2)     # the local model
        slack.append(min((x - lo).min(), (hi - x).min()))
    assert min(slack) > -1e-7
    assert slack[0] > 1e-3 and min(slack[2:]) < 1e-7
    assert out.details["qp_status"] == SOLVED and out.details["qp_active"] >= 1
    np.testing.assert_allclose(out.twist, U[0])


# --- (2) the global model --------------------------------------------------------------------

def test_global_model_agrees_with_local_to_first_order():
    xy_star, _ = _project(GOAL)
    rel = []
    for scale in (0.1, 0.01):
        X = pose([0.2 * scale, -0.1 * scale, 1.0 - 0.5 * scale], [0.3 * scale, 0.2 * scale, 1.0 * scale])
        xy, Z = _project(X)
        loc = _mpc(horizon=1, margin_px=None, input_weight=0.0).compute(xy, Z).twist
        glo = _mpc(horizon=1, model="global", margin_px=None, input_weight=0.0).compute(xy, Z).twist
        rel.append(np.linalg.norm(glo - loc) / np.linalg.norm(loc))
    assert rel[0] < 1e-2
    assert rel[1] < 0.2 * rel[0]           # the difference is second order in the error


@pytest.mark.parametrize("horizon", [1, 5])
def test_global_sqp_reaches_the_nonlinear_optimum(horizon, monkeypatch):
    inner = _ibvs()
    xy, Z = _project(START)
    sol = least_squares(_true_residuals(inner, START, horizon), np.zeros(6 * horizon), method="lm",
                        xtol=1e-15, ftol=1e-15, gtol=1e-15)
    out = _mpc(horizon=horizon, model="global", margin_px=None, input_weight=0.0,
               sqp_iterations=4).compute(xy, Z)
    np.testing.assert_allclose(out.twist, sol.x[:6], atol=1e-6)
    # and the local model's optimum is not it (the test can tell them apart)
    local = _mpc(horizon=horizon, margin_px=None, input_weight=0.0).compute(xy, Z)
    assert np.abs(local.twist - sol.x[:6]).max() > 1e-4


def test_global_sqp_on_a_feature_task_reaches_the_nonlinear_optimum():
    inner = FeatureTask([ThetaUFeature(GOAL), TranslationFeature(GOAL)], GOAL,
                        law=ServoLaw(gain=ConstantGain(0.5)))
    N = 3
    sol = least_squares(_true_residuals(inner, START, N, rho=1e-3), np.zeros(6 * N), method="lm",
                        xtol=1e-15, ftol=1e-15, gtol=1e-15)
    task = _mpc(inner, horizon=N, model="global", margin_px=None, sqp_iterations=4)
    assert "X_CO" in task.inputs
    np.testing.assert_allclose(task.compute(X_CO=START).twist, sol.x[:6], atol=1e-6)


def test_global_model_is_matched_to_the_measured_error():
    # a measured feature task whose detector is biased: the model's error at j = 0 is not the
    # measured one; the offset held over the horizon keeps the law on the measured error
    inner = FeatureTask([ThetaUFeature(GOAL), TranslationFeature(GOAL)], GOAL, measured=True,
                        law=ServoLaw(gain=ConstantGain(0.5)))
    X = pose([0.01, -0.005, 1.01], [0.01, 0.02, 0.03])
    s = inner.features_at(X) + np.array([0.004, -0.003, 0.002, 0.003, 0.001, -0.002])
    kw = {"horizon": 1, "margin_px": None, "input_weight": 0.0}
    loc = _mpc(inner, **kw).compute(X_CO=X, s=s).twist
    glo = _mpc(inner, model="global", **kw).compute(X_CO=X, s=s).twist
    assert np.linalg.norm(glo - loc) < 1e-2 * np.linalg.norm(loc)


@pytest.mark.parametrize("kind", ["point", "feature"])
def test_global_jacobians_are_the_finite_differences(kind):
    N = 4
    if kind == "point":
        inner = _ibvs()
    else:
        inner = FeatureTask([ThetaUFeature(GOAL), TranslationFeature(GOAL)], GOAL,
                            law=ServoLaw(gain=ConstantGain(0.5)))
    task = _mpc(inner, horizon=N, model="global", margin_px=10.0)
    xy, Z = _project(START)
    e0 = inner.terms(xy=xy, Z=Z, X_CO=START).s - inner.s_star
    model = predictive._GlobalModel(task, (xy, Z), START, e0, None)
    U = np.random.default_rng(3).normal(size=6 * N) * 0.5
    E, G, points = model.linearise(U)
    P = np.vstack([p for _, p in points])
    h = 1e-6
    G_fd, P_fd = [], []
    for i in range(6 * N):
        d = np.zeros(6 * N)
        d[i] = h
        (Ep, _, pp), (Em, _, pm) = model.linearise(U + d), model.linearise(U - d)
        G_fd.append((Ep - Em) / (2 * h))
        P_fd.append(np.concatenate([(a[0] - b[0]).ravel() for (a, _), (b, _) in zip(pp, pm)]) / (2 * h))
    np.testing.assert_allclose(G, np.column_stack(G_fd), atol=1e-8)
    np.testing.assert_allclose(P, np.column_stack(P_fd), atol=1e-8)
    assert np.abs(G).max() > 1e-2


def test_right_jacobian_is_the_exponentials():
    xi = np.array([0.05, -0.02, 0.03, 0.04, 0.06, -0.05])
    d = np.array([1.0, -2.0, 0.5, 0.3, -0.7, 1.1]) * 1e-6
    # exp(xi + d) = exp(xi) exp(J_r d): compare through the poses
    lhs = se3_exp(xi + d)
    rhs = se3_exp(xi) @ se3_exp(right_jacobian(xi) @ d)
    wrong = se3_exp(xi) @ se3_exp(d)
    assert np.abs(lhs.GetAsMatrix4() - rhs.GetAsMatrix4()).max() < 1e-11
    assert np.abs(lhs.GetAsMatrix4() - wrong.GetAsMatrix4()).max() > 1e-8


# --- (3) visibility over a closed loop --------------------------------------------------------

def _closed_loop(task, X_CO, steps=200):
    """(the smallest border distance over the run (px), the final error norm, the statuses)."""
    worst, statuses = np.inf, []
    for _ in range(steps + 1):
        xy, Z = _project(X_CO)
        worst = min(worst, _border(xy))
        out = task.compute(xy, Z)
        assert np.all(np.isfinite(out.twist))
        statuses.append((out.details or {}).get("qp_status", SOLVED))
        X_CO = se3_exp(out.twist, T).inverse() @ X_CO
    return worst, float(np.linalg.norm(out.error)), statuses


@pytest.mark.parametrize("model,horizon", [("local", 10), ("global", 5)])
def test_closed_loop_keeps_the_points_in_the_margin_and_converges(model, horizon):
    inner = _ibvs("desired")
    xy0, _ = _project(ESCAPE)
    e0 = np.linalg.norm(xy0.reshape(-1) - inner.s_star)
    assert _border(xy0) > 15.0
    plain_worst, plain_e, _ = _closed_loop(inner, ESCAPE)
    assert plain_worst < 0.0 and plain_e < 0.05 * e0          # the plain law leaves the image
    task = _mpc(inner, horizon=horizon, model=model, margin_px=10.0)
    worst, e, statuses = _closed_loop(task, ESCAPE)
    assert worst >= 10.0 - 0.5, worst
    assert e < 0.05 * e0, e / e0
    assert set(statuses) == {SOLVED}


# --- (4) the softened and failed problems -----------------------------------------------------

@pytest.mark.parametrize("model", ["local", "global"])
def test_a_point_past_the_margin_gives_the_softened_problem(model):
    X = pose([0.02, 0.0, 1.0], [0.0, 0.0, 0.3])
    xy, Z = _project(X)
    assert 0.0 < _border(xy) < 158.0
    # past the margin, still in the image; the twist box keeps step 1 from reaching the band
    out = _mpc(horizon=5, model=model, margin_px=158.0, max_linear=0.05, max_angular=0.1).compute(xy, Z)
    assert out.details["qp_status"] == SOFTENED
    assert out.details["qp_slack"] > 0.0
    assert np.all(np.isfinite(out.twist)) and np.linalg.norm(out.twist) > 0.0


@pytest.mark.parametrize("model", ["local", "global"])
def test_a_failed_solve_gives_a_zero_twist(model, monkeypatch):
    real = predictive.solve_constrained
    calls = []

    def failing(H, g, rows, **kw):
        calls.append(1)
        res = real(H, g, rows, **kw)
        # the local solve succeeds, the global model's first SQP step fails
        return res if (model == "global" and len(calls) == 1) else dataclasses.replace(
            res, u=np.zeros_like(res.u), status=FAILED, slack=np.nan)
    monkeypatch.setattr(predictive, "solve_constrained", failing)
    xy, Z = _project(START)
    out = _mpc(horizon=3, model=model).compute(xy, Z)
    assert out.details["qp_status"] == FAILED
    np.testing.assert_array_equal(out.twist, np.zeros(6))
    assert len(calls) == (2 if model == "global" else 1)


def test_twist_box_holds_on_every_step():
    xy, Z = _project(ESCAPE)
    task = _mpc(horizon=4, max_linear=0.02, max_angular=0.05, input_weight=0.0)
    out = task.compute(xy, Z)
    assert np.abs(out.twist[:3]).max() <= 0.02 + 1e-7 and np.abs(out.twist[3:]).max() <= 0.05 + 1e-7
    assert np.isclose(np.abs(out.twist[3:]).max(), 0.05, atol=1e-6)        # it binds


# --- (5) bad arguments ------------------------------------------------------------------------

@pytest.mark.parametrize("kw,match", [
    ({"horizon": 0}, "horizon"), ({"horizon": 2.5}, "horizon"), ({"horizon": True}, "horizon"),
    ({"model": "nonlinear"}, "model"), ({"solver": "ipopt"}, "solver"),
    ({"model": "global", "solver": "knitro"}, "solver"),
    ({"period": 0.0}, "period"), ({"input_weight": -1.0}, "input_weight"),
    ({"terminal_weight": float("nan")}, "terminal_weight"), ({"slack_weight": 0.0}, "slack_weight"),
    ({"model": "global", "sqp_iterations": 0}, "sqp_iterations"),
    ({"margin_px": 300.0}, "margin"),
])
def test_bad_arguments_are_refused(kw, match):
    with pytest.raises(ValueError, match=match):
        _mpc(**kw)


def test_tasks_it_cannot_wrap_are_refused():
    broyden = BroydenTask.__new__(BroydenTask)       # a stateful task (its state is the point)
    with pytest.raises(ValueError, match="stateless"):
        _mpc(broyden)

    inner = _ibvs()

    class Opaque(Task):                               # (s, s*, L) but no model to predict
        law = inner.law
        inputs = ("xy", "Z")

        def terms(self, **kw):
            return inner.terms(**kw)
    opaque = Opaque()
    _mpc(opaque)                                     # the local model is fine
    with pytest.raises(ValueError, match="global model"):
        _mpc(opaque, model="global")


def test_a_decoupled_task_is_refused():
    from drake_vs.core.task import Decoupling, TaskTerms
    inner = _ibvs()

    class Decoupled(PointIbvs):
        def terms(self, **kw):
            return TaskTerms(*inner.terms(**kw)[:4], decoupling=Decoupling((7,), (5,), (1.0,)))
    task = _mpc(Decoupled(camera=CAMERA, desired_xy=inner.desired_xy, desired_depth=inner.desired_depth))
    xy, Z = _project(START)
    with pytest.raises(ValueError, match="decoupled"):
        task.compute(xy, Z)


def test_inputs_and_diagnostics_are_the_qp_laws():
    task = _mpc()
    assert task.inputs == ("xy", "Z")
    assert task.extra_diagnostics[-4:] == ("qp_status", "qp_time_ms", "qp_slack", "qp_active")
    inner = FeatureTask([ThetaUFeature(GOAL), TranslationFeature(GOAL)], GOAL)
    assert _mpc(inner, margin_px=None).inputs == ("X_CO",)
    assert _mpc(inner).inputs == ("X_CO", "xy", "Z")
    point = _ibvs()
    assert _mpc(point, margin_px=None).s_star is point.s_star       # the inner task's attributes


# --- (6) a robot's joint rows over the horizon ------------------------------------------------

#: a synthetic chain: qdot = R u, R a fixed well-conditioned 6 x 6 (condition 1.9); limits
#: +-1 rad, 0.5 rad/s
_Q = np.linalg.qr(np.random.default_rng(0).normal(size=(6, 6)))[0]
R_CHAIN = _Q @ np.diag([1.0, 1.2, 1.5, 0.8, 1.1, 0.9])
LIMIT, VELOCITY, MARGIN = 1.0, 0.5, 0.05
#: from START the predictive law moves joint 5 by +0.44 rad: from 0.7 it crosses 1 - MARGIN
Q_NEAR = np.array([0.3, -0.5, 0.2, 0.4, -0.2, 0.7])


def _chain(**kw):
    return JointModel(lambda q: R_CHAIN, -np.full(6, LIMIT), np.full(6, LIMIT), np.full(6, VELOCITY), **kw)


def _robot_mpc(chain=None, **kw):
    task = _mpc(margin_px=None, num_joints=6, joint_margin=MARGIN, **kw)
    task.bind_joints(_chain() if chain is None else chain)
    return task


def _joint_loop(task, q, X_CO=START, steps=100):
    """The camera moved by the law's twist, the joints integrated with qdot = R u (exactly
    the joint model): (the joint positions (steps + 1, 6), the final error norm)."""
    qdot, qs = np.zeros(6), [q]
    for _ in range(steps):
        xy, Z = _project(X_CO)
        kw = {"joint_state": np.concatenate([q, qdot])} if task.num_joints else {}
        out = task.compute(xy, Z, **kw)
        assert np.all(np.isfinite(out.twist))
        qdot = R_CHAIN @ out.twist
        q = q + T * qdot
        qs.append(q)
        X_CO = se3_exp(out.twist, T).inverse() @ X_CO
    return np.array(qs), float(np.linalg.norm(out.error))


@pytest.mark.parametrize("model,horizon,braking,acceleration", [
    ("local", 10, None, None), ("local", 5, 2.0, 1.0), ("global", 4, 2.0, None)])
def test_closed_loop_keeps_every_joint_inside_its_margin(model, horizon, braking, acceleration):
    plain = _mpc(horizon=horizon, model=model, margin_px=None)
    plain.num_joints = None
    qs, e_plain = _joint_loop(plain, Q_NEAR)
    assert qs[:, 5].max() > LIMIT - MARGIN + 0.1               # the free-flying law crosses it
    task = _robot_mpc(_chain(braking=braking), horizon=horizon, model=model, acceleration_limit=acceleration)
    qs, e = _joint_loop(task, Q_NEAR)
    assert np.abs(qs).max() <= LIMIT - MARGIN + 1e-6
    assert qs[:, 5].max() > LIMIT - MARGIN - 1e-3              # and the row binds
    assert np.abs(np.diff(qs, axis=0)).max() / T <= VELOCITY + 1e-6
    if acceleration is not None:
        qdot = np.vstack([np.zeros(6), np.diff(qs, axis=0) / T])
        assert np.abs(np.diff(qdot, axis=0)).max() <= acceleration * T + 1e-6
    assert e < 1.25 * e_plain                      # still servoing (the blocked joint costs little here)


def _plan(R, q0, qdot, d, target, N, rows):
    """The joint plan of the QP pulling the twists to ``target`` (6N,) under ``rows``:
    (qdot_j (N, 6), q_j (N + 1, 6)) through qdot_j = R u_j + d."""
    res = solve_constrained(2 * np.eye(6 * N), -2 * target, rows)
    assert res.status == SOLVED
    qd = (R @ res.u.reshape(N, 6).T).T + d
    return qd, q0 + T * np.vstack([np.zeros(6), np.cumsum(qd, axis=0)])


def test_horizon_rows_hold_at_every_step_and_brake_within_the_chain():
    # a cost pulling joint 0 up at 10 rad/s on every step, 0.2 rad below its margin, with a
    # drift d: positions, velocities, accelerations and the exact braking bound
    # sqrt(2 b (h - q_j)) at every predicted step (the chord rows are below it)
    N, b, a = 8, 0.5, 20.0         # (an acceleration limit well above the braking)
    R = np.random.default_rng(4).normal(size=(6, 6))
    hi = LIMIT - MARGIN
    q0 = np.array([hi - 0.2, 0.0, -0.5, 0.2, 0.0, -0.3])
    qdot = np.array([0.3, 0, 0, 0, 0, 0])
    d = np.array([0.01, -0.02, 0.0, 0.03, 0.0, 0.01])
    lim = dict(lower=-np.full(6, LIMIT), upper=np.full(6, LIMIT), velocity=np.full(6, VELOCITY), acceleration=a,
               margin=MARGIN, drift=d, braking=b)
    rows = horizon_joint_rows(R, q0, qdot, horizon=N, period=T, **lim)
    target = np.tile(np.linalg.solve(R, np.array([10.0, 0, 0, 0, 0, 0]) - d), N)
    qd, q = _plan(R, q0, qdot, d, target, N, rows)
    tol = 1e-7
    assert np.abs(q).max() <= hi + tol
    assert np.abs(qd).max() <= VELOCITY + tol
    assert np.abs(np.diff(np.vstack([qdot, qd]), axis=0)).max() <= a * T + tol
    assert np.all(q[:N, 0] >= q0[0] - tol)          # joint 0 only approaches the bound: the chord's range

    def braking_excess(qd, q):
        return qd[:, 0] - np.sqrt(2 * b * np.maximum(hi - q[:N, 0], 0.0))
    assert braking_excess(qd, q).max() <= tol
    assert abs(braking_excess(qd, q)[0]) < 1e-6                # step 0 binds at the exact bound
    # braking at step 0 only (no chord rows): the plan's later steps run faster than the
    # chain can stop; without braking rows, step 0 too
    qd1, q1 = _plan(R, q0, qdot, d, target, N, [r for r in rows if "braking_" not in r.name])
    assert braking_excess(qd1, q1)[1:].max() > 0.05
    qd2, q2 = _plan(R, q0, qdot, d, target, N, horizon_joint_rows(R, q0, qdot, horizon=N, period=T,
                                                                  **{**lim, "braking": None}))
    assert braking_excess(qd2, q2)[0] > 0.05
    # step 0's rows are joint_rows' (the one-step QP law's)
    one = joint_rows(R, q0, qdot, period=T, **lim)
    for r0, r in zip(one, rows, strict=False):
        np.testing.assert_allclose(r.A[:, 6:], 0.0)
        np.testing.assert_allclose(r.A[:, :6], r0.A)
        np.testing.assert_allclose(r.lb, r0.lb)
        np.testing.assert_allclose(r.ub, r0.ub)
    assert [r.name for r in rows[:4]] == [f"{r.name}[0]" for r in one]


def test_horizon_one_with_joint_rows_is_the_qp_law():
    # joint 5 near its margin, moving: position, velocity, acceleration, braking rows, from the
    # state the latency moves on to; QpTask's problem with damping rho at N = 1
    model = _chain(braking=2.0, latency=0.02, drift=lambda q: 0.01 * np.sin(q))
    xy, Z = _project(START)
    state = np.concatenate([[0.3, -0.5, 0.2, 0.4, -0.2, 0.945], [0.0, 0.1, 0, 0, 0.2, 0.0]])
    kw = {"camera": CAMERA, "period": T, "object_points": SQUARE, "margin_px": 20.0, "num_joints": 6,
          "joint_margin": MARGIN, "acceleration_limit": 3.0}
    qp = QpTask(_ibvs(), damping=0.01, **kw)
    qp.bind_joints(model)
    mpc = PredictiveTask(_ibvs(), horizon=1, input_weight=0.01, terminal_weight=0.0, **kw)
    mpc.bind_joints(model)
    a, b = qp.compute(xy, Z, joint_state=state), mpc.compute(xy, Z, joint_state=state)
    assert a.details["qp_status"] == b.details["qp_status"] == SOLVED
    assert b.details["qp_active"] >= 1
    np.testing.assert_allclose(b.twist, a.twist, atol=1e-6)
    free = PredictiveTask(_ibvs(), horizon=1, input_weight=0.01, terminal_weight=0.0,
                          **{k: v for k, v in kw.items() if k not in ("num_joints", "joint_margin",
                                                                      "acceleration_limit")}).compute(xy, Z)
    assert np.abs(free.twist - b.twist).max() > 1e-3           # the joint rows changed it


def test_horizon_one_with_inactive_joint_rows_is_the_free_flying_law():
    xy, Z = _project(START)
    free = _mpc(horizon=1, margin_px=None).compute(xy, Z)
    wide = JointModel(lambda q: R_CHAIN, -np.full(6, 10.0), np.full(6, 10.0), np.full(6, 10.0), braking=100.0)
    task = _robot_mpc(wide, horizon=1)
    out = task.compute(xy, Z, joint_state=np.zeros(12))
    assert out.details["qp_status"] == SOLVED and out.details["qp_active"] == 0
    np.testing.assert_allclose(out.twist, free.twist, atol=1e-7)


def test_the_latency_moves_the_start_of_the_joint_rows():
    xy, Z = _project(START)
    q, qdot = Q_NEAR + np.array([0, 0, 0, 0, 0, 0.245]), np.full(6, 0.1)      # joint 5's position row binds
    late = _robot_mpc(_chain(latency=0.05), horizon=4).compute(xy, Z, joint_state=np.concatenate([q, qdot]))
    moved = _robot_mpc(horizon=4).compute(xy, Z, joint_state=np.concatenate([q + 0.05 * qdot, qdot]))
    now = _robot_mpc(horizon=4).compute(xy, Z, joint_state=np.concatenate([q, qdot]))
    np.testing.assert_allclose(late.twist, moved.twist, atol=1e-7)
    assert np.abs(late.twist - now.twist).max() > 1e-4


@pytest.mark.parametrize("model", ["local", "global"])
def test_a_joint_past_its_margin_gives_the_softened_problem(model):
    xy, Z = _project(START)
    q = Q_NEAR.copy()
    q[5] = LIMIT - MARGIN / 2                      # inside the limit, past the margin
    out = _robot_mpc(horizon=5, model=model).compute(xy, Z, joint_state=np.concatenate([q, np.zeros(6)]))
    assert out.details["qp_status"] == SOFTENED and out.details["qp_slack"] > 0.0
    assert np.all(np.isfinite(out.twist)) and (R_CHAIN @ out.twist)[5] < 0.0      # back towards the margin


def test_the_joint_rows_need_the_model_and_the_state():
    xy, Z = _project(START)
    task = _mpc(margin_px=None, num_joints=6)
    assert task.inputs[-1] == "joint_state" and task.num_joints == 6
    with pytest.raises(ValueError, match="joint model"):          # unbound
        task.compute(xy, Z, joint_state=np.zeros(12))
    with pytest.raises(ValueError, match="6 joints expected"):
        task.bind_joints(JointModel(lambda q: R_CHAIN[:5], np.zeros(5), np.ones(5), np.ones(5)))
    task.bind_joints(_chain())
    with pytest.raises(ValueError, match="joint state"):          # bound, no state
        task.compute(xy, Z)
    with pytest.raises(ValueError, match="joint_state: 12 values"):
        task.compute(xy, Z, joint_state=np.zeros(7))
    free = _mpc()
    with pytest.raises(ValueError, match="None joints expected"):   # a free-flying camera has none
        free.bind_joints(_chain())
    assert "joint_state" not in free.inputs
    for kw, match in (({"joint_margin": -0.1}, "joint_margin"), ({"acceleration_limit": 0.0}, "acceleration_limit")):
        with pytest.raises(ValueError, match=match):
            _mpc(num_joints=6, **kw)


def test_the_block_builds_the_robots_joint_rows():
    from drake_vs.app import builders
    sc = load_scenario(scenario_path("qp_panda_joint_margin.yaml"), overrides=[
        "servo.scheme=!PredictiveServo {scheme: !Ibvs {}, joint_margin: 1.2, acceleration_limit: 2.0, horizon: 5}"])
    task = builders.make_servo_config(sc).tasks[0]
    assert isinstance(task, PredictiveTask) and task.num_joints == 7 and task.inputs[-1] == "joint_state"
    assert task.joint_margin == 1.2 and task.acceleration_limit == 2.0
    with pytest.raises(ScenarioError, match="servo.scheme: joint_margin / acceleration_limit"):
        load_scenario(scenario_path("predictive_pbvs_leaves_view.yaml"),
                      overrides=["servo.scheme=!PredictiveServo {joint_margin: 0.1}"])


# --- (7) the global model as a nonlinear program (IPOPT, SNOPT) --------------------------------

NLP = sorted(predictive.NLP_SOLVERS)


def test_the_nonlinear_solvers_are_drakes():
    assert "ipopt" in NLP                            # (snopt too where the build has it)


@pytest.mark.parametrize("solver", NLP)
@pytest.mark.parametrize("horizon", [1, 5])
def test_nlp_reaches_the_nonlinear_optimum(horizon, solver):
    # warm-started from ONE real-time iteration (9e-6 off the optimum at N = 5), the program
    # reaches scipy's optimum of the same cost and the SQP iterated to convergence
    inner = _ibvs()
    xy, Z = _project(START)
    sol = least_squares(_true_residuals(inner, START, horizon, rho=1e-3), np.zeros(6 * horizon), method="lm",
                        xtol=1e-15, ftol=1e-15, gtol=1e-15)
    kw = {"horizon": horizon, "model": "global", "margin_px": None}
    out = _mpc(solver=solver, sqp_iterations=1, **kw).compute(xy, Z)
    assert out.details["nlp_status"] == predictive.NLP_SOLVED and out.details["qp_status"] == SOLVED
    np.testing.assert_allclose(out.twist, sol.x[:6], atol=1e-6)
    converged = _mpc(sqp_iterations=20, **kw).compute(xy, Z)
    np.testing.assert_allclose(out.twist, converged.twist, atol=1e-6)
    if horizon > 1:
        one = _mpc(sqp_iterations=1, **kw).compute(xy, Z)
        assert np.abs(one.twist - sol.x[:6]).max() > 3e-6           # the program did the rest
    assert "nlp_status" in _mpc(solver=solver, **kw).extra_diagnostics
    assert "nlp_status" not in _mpc(**kw).extra_diagnostics


def _plans(monkeypatch):
    """The plans (6N,) of every QP and nonlinear program the law solves, in order."""
    solutions = _spy(monkeypatch)
    real = predictive._GlobalModel.nlp_solve

    def spy(self, *args, **kw):
        res = real(self, *args, **kw)
        solutions.append(res.u)
        return res
    monkeypatch.setattr(predictive._GlobalModel, "nlp_solve", spy)
    return solutions


def _margin_distance(U, X_CO, N, margin):
    """Per step j = 1..N the smallest distance (px) inside the margin of the target points
    re-projected along the plan ``U`` (se3_exp and the projection: independent of the law)."""
    lo, hi = image_bounds(CAMERA, margin)
    out = []
    for j in range(N):
        X_CO = se3_exp(U[6 * j:6 * j + 6], T).inverse() @ X_CO
        x = _project(X_CO)[0]
        out.append(CAMERA.fx * min((x - lo).min(), (hi - x).min()))
    return np.array(out)


def test_nlp_plan_keeps_the_nonlinear_visibility_at_every_step(monkeypatch):
    # from ESCAPE under L* with a 60 px margin (the point starts 16.7 px from the border): the
    # SQP's two real-time iterations satisfy their linearised rows, and the true re-projected
    # points break the margin by ~0.48 px at the later steps; the program's plan keeps them
    N, margin = 5, 60.0
    xy, Z = _project(ESCAPE)
    assert _border(xy) < margin
    plans = _plans(monkeypatch)
    out = _mpc(_ibvs("desired"), horizon=N, model="global", margin_px=margin, solver="ipopt").compute(xy, Z)
    assert out.details["nlp_status"] == predictive.NLP_SOLVED and out.details["qp_status"] == SOLVED
    sqp, nlp = plans[-2], plans[-1]
    d_sqp, d_nlp = _margin_distance(sqp, ESCAPE, N, margin), _margin_distance(nlp, ESCAPE, N, margin)
    assert d_nlp.min() > -1e-3, d_nlp                       # (1e-6 normalised: 8e-4 px)
    assert d_sqp.min() < -0.3, d_sqp                        # the linearisation's violation
    assert np.abs(d_nlp).min() < 1e-3 and out.details["qp_active"] >= 1        # it binds
    np.testing.assert_allclose(out.twist, nlp[:6])
    # the SQP iterated to convergence reaches the same plan (its linearisation exact there)
    plans.clear()
    _mpc(_ibvs("desired"), horizon=N, model="global", margin_px=margin, sqp_iterations=20).compute(xy, Z)
    np.testing.assert_allclose(nlp, plans[-1], atol=1e-5)


@pytest.mark.parametrize("solver", NLP)
def test_nlp_callbacks_give_floats_and_the_analytic_derivatives(solver, monkeypatch):
    # the program's cost and visibility constraint, evaluated on floats and on AutoDiffXd,
    # against their own central differences
    from pydrake.autodiffutils import ExtractGradient, ExtractValue, InitializeAutoDiff
    captured = []
    real = predictive.NLP_SOLVERS[solver]

    class Capture:
        def Solve(self, prog, *args):
            captured.append(prog)
            return real().Solve(prog, *args)
    monkeypatch.setitem(predictive.NLP_SOLVERS, solver, Capture)
    N = 3
    xy, Z = _project(START)
    _mpc(horizon=N, model="global", margin_px=10.0, solver=solver).compute(xy, Z)
    prog = captured[0]
    z = np.random.default_rng(5).normal(size=6 * N) * 0.3
    evaluators = [b.evaluator() for b in prog.GetAllCosts()] + [b.evaluator() for b in prog.generic_constraints()]
    assert len(evaluators) == 2 and evaluators[1].num_outputs() == 2 * 4 * N
    h = 1e-6
    for ev in evaluators:
        value = ev.Eval(z)
        assert value.dtype == float
        ad = ev.Eval(InitializeAutoDiff(z))
        np.testing.assert_allclose(ExtractValue(ad).reshape(-1), value)
        fd = np.column_stack([(ev.Eval(z + h * e) - ev.Eval(z - h * e)) / (2 * h) for e in np.eye(6 * N)])
        J = ExtractGradient(ad)
        np.testing.assert_allclose(J, fd, rtol=1e-5, atol=1e-7 * np.abs(J).max())


def test_a_failed_nlp_falls_back_to_the_sqp(monkeypatch):
    # IPOPT stopped at its iteration limit (a real solver failure): the SQP's result, status 0
    xy, Z = _project(ESCAPE)
    kw = {"horizon": 5, "model": "global", "margin_px": 10.0}
    sqp = _mpc(_ibvs("desired"), **kw).compute(xy, Z)
    real = predictive._nlp_options

    def one_iteration(solver):
        options = real(solver)
        options.SetOption(predictive.IpoptSolver.id(), "max_iter", 1)
        return options
    monkeypatch.setattr(predictive, "_nlp_options", one_iteration)
    out = _mpc(_ibvs("desired"), solver="ipopt", **kw).compute(xy, Z)
    assert out.details["nlp_status"] == predictive.NLP_FAILED and out.details["qp_status"] == SOLVED
    np.testing.assert_allclose(out.twist, sqp.twist, atol=1e-9)


@pytest.mark.parametrize("nlp_fails", [False, True])
def test_a_failed_sqp_step_leaves_the_nlp_or_a_zero_twist(nlp_fails, monkeypatch):
    # the first SQP QP fails: the program starts from the local solution and its optimum is
    # the command (status 0); if it fails too, everything failed: zero twist, status 2
    xy, Z = _project(START)
    kw = {"horizon": 3, "model": "global", "margin_px": None, "solver": "ipopt"}
    good = _mpc(**kw).compute(xy, Z)
    real, calls = predictive.solve_constrained, []

    def failing(H, g, rows, **k):
        calls.append(1)
        res = real(H, g, rows, **k)
        return res if len(calls) == 1 else dataclasses.replace(res, u=np.zeros_like(res.u), status=FAILED,
                                                                slack=np.nan)
    monkeypatch.setattr(predictive, "solve_constrained", failing)
    if nlp_fails:
        monkeypatch.setattr(predictive._GlobalModel, "nlp_solve",
                            lambda self, U, *a, **k: QpResult(np.zeros_like(U), FAILED, np.nan, 0.0, "ipopt", 0))
    out = _mpc(**kw).compute(xy, Z)
    assert len(calls) == 2
    if nlp_fails:
        assert out.details["qp_status"] == FAILED and out.details["nlp_status"] == predictive.NLP_FAILED
        np.testing.assert_array_equal(out.twist, np.zeros(6))
    else:
        assert out.details["qp_status"] == SOLVED and out.details["nlp_status"] == predictive.NLP_SOLVED
        np.testing.assert_allclose(out.twist, good.twist, atol=1e-6)


@pytest.mark.parametrize("solver", NLP)
def test_a_softened_sqp_skips_the_nlp(solver):
    # a point past the margin (test (4)'s case): the SQP's softened result, nlp_status 1
    X = pose([0.02, 0.0, 1.0], [0.0, 0.0, 0.3])
    xy, Z = _project(X)
    kw = {"horizon": 5, "model": "global", "margin_px": 158.0, "max_linear": 0.05, "max_angular": 0.1}
    sqp = _mpc(**kw).compute(xy, Z)
    out = _mpc(solver=solver, **kw).compute(xy, Z)
    assert out.details["qp_status"] == SOFTENED and out.details["nlp_status"] == predictive.NLP_SKIPPED
    np.testing.assert_allclose(out.twist, sqp.twist, atol=1e-9)


def test_nlp_plan_keeps_the_twist_box(monkeypatch):
    plans = _plans(monkeypatch)
    xy, Z = _project(ESCAPE)
    out = _mpc(horizon=4, model="global", max_linear=0.02, max_angular=0.05, input_weight=0.0,
               solver="ipopt").compute(xy, Z)
    assert out.details["nlp_status"] == predictive.NLP_SOLVED
    U = plans[-1].reshape(4, 6)
    assert np.abs(U[:, :3]).max() <= 0.02 + 1e-7 and np.abs(U[:, 3:]).max() <= 0.05 + 1e-7
    assert np.isclose(np.abs(U[:, 3:]).max(), 0.05, atol=1e-6)         # it binds


@pytest.mark.slow
def test_closed_loop_with_ipopt_keeps_the_margin_and_converges():
    inner = _ibvs("desired")
    xy0, _ = _project(ESCAPE)
    e0 = np.linalg.norm(xy0.reshape(-1) - inner.s_star)
    task = _mpc(inner, horizon=5, model="global", margin_px=10.0, solver="ipopt")
    nlp, compute = [], task.compute

    def recorded(*args, **kw):
        out = compute(*args, **kw)
        nlp.append(out.details["nlp_status"])
        return out
    task.compute = recorded
    worst, e, statuses = _closed_loop(task, ESCAPE)
    assert worst >= 10.0 - 0.5, worst
    assert e < 0.05 * e0, e / e0
    assert set(statuses) == {SOLVED} and set(nlp) == {predictive.NLP_SOLVED}


def test_the_block_accepts_ipopt_with_the_global_model_only():
    from drake_vs.app import builders
    block = "!PredictiveServo {scheme: !Pbvs {form: cdtc, pose: pnp}, margin_px: 20, horizon: 4"
    sc = load_scenario(scenario_path("predictive_pbvs_leaves_view.yaml"),
                       overrides=[f"servo.scheme={block}, model: global, solver: ipopt}}"])
    task = builders.make_servo_config(sc).tasks[0]
    assert isinstance(task, PredictiveTask) and task.solver == "ipopt" and task.qp_solver == "osqp"
    assert "nlp_status" in task.extra_diagnostics
    for override in (f"servo.scheme={block}, solver: ipopt}}",                    # model: local
                     "servo.scheme=!QpServo {scheme: !Pbvs {form: cdtc, pose: pnp}, solver: ipopt}"):
        with pytest.raises(ScenarioError, match="servo.scheme.solver") as err:
            load_scenario(scenario_path("predictive_pbvs_leaves_view.yaml"), overrides=[override])
        assert "ipopt" in str(err.value)
    with pytest.raises(ScenarioError, match="servo.scheme.solver"):
        load_scenario(scenario_path("predictive_pbvs_leaves_view.yaml"),
                      overrides=[f"servo.scheme={block}, model: global, solver: knitro}}"])
