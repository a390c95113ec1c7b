"""The constrained QP law (drake_vs/core/constrained.py): the pseudo-inverse law when no row
is active, the rows held in closed loop, the softened problem, the joint rows, the refusals."""
import numpy as np
import pytest

from drake_vs.app.scenario import ScenarioError, load_scenario
from drake_vs.core import constrained, se3
from drake_vs.core.camera import CameraIntrinsics
from drake_vs.core.constrained import (FAILED, SOFTENED, SOLVED, JointModel, QpTask, Rows, depth_rows, image_bounds,
                                       joint_rows, solve_constrained, visibility_rows)
from drake_vs.core.feature_task import FeatureTask
from drake_vs.core.features.three_d import ThetaUFeature, TranslationFeature
from drake_vs.core.gain import ConstantGain
from drake_vs.core.ibvs import PointIbvs
from drake_vs.core.task import ServoLaw

from support import scenario_path

CAM = CameraIntrinsics(width=640, height=480, fx=800.0, fy=800.0, cx=319.5, cy=239.5)
SQUARE = np.array([[-0.1, -0.1, 0.0], [0.1, -0.1, 0.0], [0.1, 0.1, 0.0], [-0.1, 0.1, 0.0]])
GOAL = se3.pose([0.0, 0.0, 0.6])
T = 0.04


def _project(X_CO):
    P = X_CO.multiply(SQUARE.T).T
    return P[:, :2] / P[:, 2:3], P[:, 2]


def _ibvs(gain=0.5):
    xy, Z = _project(GOAL)
    return PointIbvs(CAM, xy, Z, law=ServoLaw(gain=ConstantGain(gain)))


def _run(task, X_CO, steps):
    """Closed loop of the free-flying camera: (border distances (steps, 4) px, depths, final pose)."""
    border, depth = [], []
    for _ in range(steps):
        xy, Z = _project(X_CO)
        border.append(CAM.border_distance(CAM.unnormalize(xy)))
        depth.append(Z)
        out = task.compute(xy, Z, X_CO) if "X_CO" in task.inputs else task.compute(xy, Z)
        assert np.all(np.isfinite(out.twist))
        X_CO = se3.se3_exp(out.twist, T).inverse() @ X_CO
    return np.array(border), np.array(depth), X_CO


@pytest.mark.parametrize("seed", range(4))
def test_inactive_rows_give_the_pseudo_inverse_law(seed):
    rng = np.random.default_rng(seed)
    X = se3.pose(GOAL.translation() + rng.uniform(-0.03, 0.03, 3), np.radians(rng.uniform(-10, 10, 3)))
    xy, Z = _project(X)
    task = _ibvs()
    plain = task.compute(xy, Z)
    for solver in ("osqp", "clarabel"):
        qp = QpTask(task, camera=CAM, period=T, object_points=SQUARE, margin_px=5.0, solver=solver)
        out = qp.compute(xy, Z)
        assert out.details["qp_status"] == SOLVED and out.details["qp_active"] == 0
        np.testing.assert_allclose(out.twist, plain.twist, atol=1e-7, rtol=0)
        np.testing.assert_array_equal(out.error, plain.error)


def _pbvs(gain=0.5):
    # PBVS as a feature task: the translation and theta u to the goal (a straight 3-D path)
    return FeatureTask([TranslationFeature(GOAL), ThetaUFeature(GOAL)], GOAL,
                       law=ServoLaw(gain=ConstantGain(gain)))


def test_visibility_holds_at_every_frame_where_the_plain_law_loses_a_point():
    # pbvs_leaves_view's start (seen off-centre, turned by 82 deg, tilted by 23 deg): the
    # plain PBVS law's straight 3-D path takes a corner out of the image
    start = se3.pose([-0.115, -0.064, 1.059], np.radians([-0.4, 22.7, -81.6]))
    plain, _, _ = _run(_pbvs(), start, 60)
    assert plain.min() < 0.0
    qp = QpTask(_pbvs(), camera=CAM, period=T, object_points=SQUARE, margin_px=30.0)
    assert qp.inputs == ("X_CO", "xy", "Z")
    border, _, X_end = _run(qp, start, 500)
    assert border.min() >= 30.0 - 0.5, border.min()
    assert np.linalg.norm((X_end.inverse() @ GOAL).translation()) < 1e-3       # and it converges


def test_depth_bound_stops_the_retreat_of_the_half_turn():
    start = se3.pose([0.0, 0.0, 0.6], np.radians([0.0, 0.0, 170.0]))
    _, plain_depth, _ = _run(_ibvs(), start, 150)
    assert plain_depth.max() > 3.0                              # the classic retreat
    qp = QpTask(_ibvs(), camera=CAM, period=T, object_points=SQUARE, margin_px=None, max_depth=0.8)
    _, depth, X_end = _run(qp, start, 600)
    assert depth.max() <= 0.8 + 1e-3, depth.max()
    assert np.linalg.norm((X_end.inverse() @ GOAL).translation()) < 1e-3


def test_twist_bounds_hold():
    X = se3.pose([0.1, 0.05, 1.0], np.radians([5.0, 0.0, 45.0]))
    xy, Z = _project(X)
    qp = QpTask(_ibvs(2.0), camera=CAM, period=T, object_points=SQUARE, margin_px=None, max_linear=0.002,
                max_angular=0.01)
    out = qp.compute(xy, Z)
    assert np.all(np.abs(out.twist[:3]) <= 0.002 + 1e-7) and np.all(np.abs(out.twist[3:]) <= 0.01 + 1e-7)
    assert out.details["qp_active"] > 0


def test_a_point_past_the_margin_softens_the_problem():
    X = se3.pose([-0.34, 0.0, 0.8])                      # a corner 5 px from the left border
    xy, Z = _project(X)
    assert CAM.border_distance(CAM.unnormalize(xy)).min() < 10.0
    qp = QpTask(_ibvs(), camera=CAM, period=T, object_points=SQUARE, margin_px=40.0, max_linear=0.01,
                max_angular=0.01)
    out = qp.compute(xy, Z)
    assert out.details["qp_status"] == SOFTENED and out.details["qp_slack"] > 0
    assert np.all(np.isfinite(out.twist))
    # the softened twist moves the points inwards (the +x image motion of the left corners)
    xy1 = xy + T * (constrained.point_interaction_matrix(xy, Z) @ out.twist).reshape(-1, 2)
    assert xy1[:, 0].min() > xy[:, 0].min()


def test_a_failed_solve_is_a_zero_command_not_a_nan(monkeypatch):
    class Failing:
        def Solve(self, prog, guess, options):
            class R:
                def is_success(self):
                    return False
            return R()
    monkeypatch.setitem(constrained.SOLVERS, "osqp", Failing)
    monkeypatch.setitem(constrained.SOLVERS, "clarabel", Failing)      # (the softened problem's)
    res = solve_constrained(np.eye(6), np.ones(6), [])
    assert res.status == FAILED and np.array_equal(res.u, np.zeros(6))


def test_joint_rows_hold_one_step_ahead():
    rng = np.random.default_rng(2)
    R = rng.normal(size=(6, 6))
    lower, upper = -np.ones(6), np.ones(6)
    q = np.array([0.93, 0.0, -0.5, 0.2, 0.0, -0.9])            # joint 0 near its upper limit
    qdot = np.zeros(6)
    velocity = np.full(6, 0.5)
    rows = joint_rows(R, q, qdot, lower=lower, upper=upper, velocity=velocity, acceleration=2.0,
                      margin=0.05, period=T)
    # a cost pulling joint 0 up hard: u that drives qdot_0 = +10
    target = np.linalg.solve(R, np.array([10.0, 0, 0, 0, 0, 0]))
    res = solve_constrained(2 * np.eye(6), -2 * target, rows)
    assert res.status == SOLVED
    qd = R @ res.u
    assert q[0] + T * qd[0] <= upper[0] - 0.05 + 1e-7
    assert np.all(np.abs(qd) <= velocity + 1e-7) and np.all(np.abs(qd - qdot) <= 2.0 * T + 1e-7)


def test_qp_task_joint_model_and_state():
    task = QpTask(_ibvs(), camera=CAM, period=T, object_points=SQUARE, margin_px=None, num_joints=6)
    assert task.inputs[-1] == "joint_state"
    xy, Z = _project(se3.pose([0.01, 0.0, 0.7]))
    with pytest.raises(ValueError, match="joint model and the joint state"):
        task.compute(xy, Z)
    with pytest.raises(ValueError, match="6 joints expected"):
        task.bind_joints(JointModel(lambda q: np.eye(6)[:5], np.zeros(5), np.ones(5), np.ones(5)))
    task.bind_joints(JointModel(lambda q: np.eye(6), -np.full(6, 3.0), np.full(6, 3.0), np.full(6, 1e-3)))
    out = task.compute(xy, Z, joint_state=np.zeros(12))
    assert np.all(np.abs(out.twist) <= 1e-3 + 1e-8)             # qdot = u: the velocity rows bind


def test_rows_and_bounds():
    lo, hi = image_bounds(CAM, 10.0)
    assert CAM.border_distance(CAM.unnormalize(np.array([lo, hi]))) == pytest.approx([10.0, 10.0])
    with pytest.raises(ValueError, match="no image"):
        image_bounds(CAM, 400.0)
    xy, Z = _project(GOAL)
    r = visibility_rows(xy, Z, (lo, hi), T)
    assert isinstance(r, Rows) and r.A.shape == (8, 6) and np.all(r.lb < 0) and np.all(r.ub > 0)
    d = depth_rows(xy, Z, 0.7, T)
    # vz = +1 m/s brings every point closer: dZ = -T
    np.testing.assert_allclose(d.A @ np.array([0, 0, 1.0, 0, 0, 0]), -T)


def _load(scheme, extra=()):
    return load_scenario(scenario_path("qp_pbvs_leaves_view.yaml"), overrides=[f"servo.scheme={scheme}", *extra])


@pytest.mark.parametrize("scheme, extra, key", [
    ("!QpServo {solver: gurobi}", (), "servo.scheme.solver"),
    ("!QpServo {margin_px: -1}", (), "servo.scheme.margin_px"),
    ("!QpServo {margin_px: 1000}", (), "servo.scheme.margin_px: 1000 px leaves no image inside it"),
    ("!QpServo {command: joints}", (), "servo.scheme.command: 'joints' is a robot's"),
    ("!QpServo {command: wrench}", (), "servo.scheme.command: joints or twist"),
    ("!PredictiveServo {margin_px: 239}", (), "servo.scheme.margin_px: 239 px leaves no image"),
    ("!QpServo {max_depth: 0}", (), "servo.scheme.max_depth"),
    ("!QpServo {}", ("servo.saturation={max_linear: 0.1}",), "servo.saturation"),
    ("!QpServo {}", ("servo.continuity_mu=2.0",), "servo.continuity_mu"),
    ("!QpServo {scheme: !Partitioned {}}", (), "servo.scheme"),
])
def test_scenario_keys_are_checked(scheme, extra, key):
    with pytest.raises(ScenarioError, match=key):
        _load(scheme, extra)


# --- the scheme blocks (!QpServo, !PredictiveServo) ----------------------------------------------

def test_the_blocks_build_their_tasks():
    from drake_vs.app import builders
    from drake_vs.core.predictive import PredictiveTask
    sc = load_scenario(scenario_path("qp_pbvs_leaves_view.yaml"))
    task = builders.make_servo_config(sc).tasks[0]
    assert isinstance(task, QpTask) and task.margin_px == 20 and task.num_joints is None
    assert task.inputs == ("X_CO", "xy", "Z")
    for model in ("local", "global"):
        sc = _load(f"!PredictiveServo {{scheme: !Pbvs {{form: cdtc, pose: pnp}}, horizon: 4, model: {model}}}")
        p = builders.make_servo_config(sc).tasks[0]
        assert isinstance(p, PredictiveTask) and p.horizon == 4 and p.model == model
    robot = load_scenario(scenario_path("qp_panda_joint_margin.yaml"))
    r = builders.make_servo_config(robot).tasks[0]
    assert r.num_joints == 7 and r.inputs[-1] == "joint_state"


@pytest.mark.parametrize("scheme, key", [
    ("!PredictiveServo {model: nonlinear}", "servo.scheme.model"),
    ("!PredictiveServo {horizon: 0}", "servo.scheme.horizon"),
    ("!PredictiveServo {max_depth: 1.0}", "servo.scheme.max_depth"),
    ("!PredictiveServo {damping: 0.1}", "servo.scheme.damping"),
    ("!PredictiveServo {acceleration_limit: 1.0}", "servo.scheme: joint_margin / acceleration_limit"),
])
def test_predictive_keys_are_checked(scheme, key):
    with pytest.raises(ScenarioError, match=key):
        _load(scheme)


def test_campaigns_take_the_diagram_path_for_a_constrained_law():
    from drake_vs.app.campaign.fast import eligible
    sc = load_scenario(scenario_path("qp_pbvs_leaves_view.yaml"))
    assert eligible(sc, [], []) == "the scheme is not !Ibvs"


def test_feed_forward_enters_the_cost_and_the_image_prediction():
    X = se3.pose([0.02, 0.01, 0.7], np.radians([2.0, -1.0, 10.0]))
    xy, Z = _project(X)
    task = _ibvs()
    de_dt = np.tile([0.03, -0.01], 4)                  # the target's own image motion (per s)
    plain = task.compute(xy, Z, de_dt=de_dt)
    qp = QpTask(task, camera=CAM, period=T, object_points=SQUARE, margin_px=5.0)
    out = qp.compute(xy, Z, de_dt=de_dt)
    assert out.details["qp_active"] == 0
    np.testing.assert_allclose(out.twist, plain.twist, atol=1e-7, rtol=0)
    # the rows predict x + T (L u + drift): a drift that carries the points past the margin
    # binds them, where the same twist without the drift would not
    lo, hi = image_bounds(CAM, 5.0)
    far = np.tile([(hi[0] - xy[:, 0].max()) / T * 1.5, 0.0], 4)
    r0 = visibility_rows(xy, Z, (lo, hi), T)
    r1 = visibility_rows(xy, Z, (lo, hi), T, drift=far)
    assert np.all(r0.ub[0::2] > 0) and np.any(r1.ub[0::2] < 0)


def test_joint_velocities_as_the_qp_variables():
    # command: joints -- the QP's variables are qdot, the camera twist J qdot; with J = I the
    # problem is the twist one, with the joint rows on qdot itself
    task = QpTask(_ibvs(), camera=CAM, period=T, object_points=SQUARE, margin_px=None, num_joints=6,
                  command="joints")
    assert task.joint_space and task.command_size == 6
    xy, Z = _project(se3.pose([0.01, 0.0, 0.7], np.radians([0.0, 0.0, 5.0])))
    J = np.diag([1.0, 1.0, 1.0, 2.0, 2.0, 2.0])       # qdot -> twist: the wrists turn half as fast
    task.bind_joints(JointModel(lambda q: np.linalg.inv(J), -np.full(6, 3.0), np.full(6, 3.0), np.full(6, 10.0),
                                camera_jacobian=lambda q: J))
    out = task.compute(xy, Z, joint_state=np.zeros(12))
    np.testing.assert_allclose(J @ out.twist, _ibvs().compute(xy, Z).twist, atol=1e-7)
    with pytest.raises(ValueError, match="robot's"):
        QpTask(_ibvs(), camera=CAM, period=T, object_points=SQUARE, command="joints")
    no_jacobian = QpTask(_ibvs(), camera=CAM, period=T, object_points=SQUARE, num_joints=6, command="joints")
    no_jacobian.bind_joints(JointModel(lambda q: np.eye(6), -np.ones(6), np.ones(6), np.ones(6)))
    with pytest.raises(ValueError, match="camera Jacobian"):
        no_jacobian.compute(xy, Z, joint_state=np.zeros(12))


@pytest.mark.slow
def test_the_arm_keeps_its_joint_margin():
    # qp_panda_joint_margin: every joint that starts outside the 1.2 rad margin stays outside
    # it (less 5 mrad) all run, where plain IBVS takes joint 4 to 1.147 rad
    from drake_vs.app import runner
    sc = load_scenario(scenario_path("qp_panda_joint_margin.yaml"))
    sc.platform.meshcat = False
    s = runner.run(scenario=sc, make_plots=False).summary
    assert s["converged"], s["message"]
    margins = s["limits"]["per_joint"]["position_margin_rad"]
    assert all(m >= 1.2 - 5e-3 for k, m in enumerate(margins) if k != 6), margins
    assert s["constrained"]["steps_failed"] == 0
