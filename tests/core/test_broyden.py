"""Broyden-estimated image Jacobian: exact on linear maps, skipped below the motion threshold,
RLS with forgetting, the dynamic (moving-target) term, exploration, the law in closed loop,
and the stateful task (one sample and one Broyden update checked against the formulas by
hand, the integrated input without a measured position, the exploration measuring a linear
map exactly, the Jacobian error against the true interaction matrix)."""
import numpy as np
import pytest

from drake_vs.core import se3
from drake_vs.core.broyden import (BROYDEN_DIAGNOSTICS, BroydenConfig, BroydenEstimator, BroydenTask,
                                   Exploration, broyden_command, broyden_update)
from drake_vs.core.camera import CameraIntrinsics
from drake_vs.core.features.point import point_interaction_matrix_pixels
from drake_vs.core.gain import ConstantGain
from drake_vs.core.task import ServoLaw


def _random_map(seed=0, m=8, n=6):
    rng = np.random.default_rng(seed)
    return rng, rng.normal(size=(m, n)) * 100.0


def test_broyden_equals_the_linear_map_after_n_orthogonal_moves():
    rng, A = _random_map()
    J = rng.normal(size=A.shape)                      # a wrong start
    Q, _ = np.linalg.qr(rng.normal(size=(6, 6)))      # n orthogonal moves
    for k in range(6):
        dq = 0.01 * (k + 1) * Q[:, k]                 # orthogonal, any lengths
        assert not np.allclose(J, A, atol=1e-9)       # not there before the n-th move
        J, changed = broyden_update(J, A @ dq, dq, beta=1.0)
        assert changed
        # every move made so far is reproduced exactly
        np.testing.assert_allclose(J @ Q[:, :k + 1], A @ Q[:, :k + 1], rtol=0, atol=1e-9)
    np.testing.assert_allclose(J, A, rtol=0, atol=1e-9)


def test_estimator_reaches_the_map_after_n_orthogonal_moves():
    rng, A = _random_map(1, m=8, n=3)
    est = BroydenEstimator(0.7 * A, beta=1.0, min_motion=1e-6)
    for dq in 0.02 * np.eye(3):
        assert est.update(A @ dq, dq)
    assert est.updates == 3
    np.testing.assert_allclose(est.J, A, atol=1e-9)


def test_update_is_skipped_below_the_motion_threshold():
    rng, A = _random_map(2)
    J0 = 0.5 * A
    dq = rng.normal(size=6)
    dq *= 1e-4 / np.linalg.norm(dq)
    est = BroydenEstimator(J0, min_motion=2e-4)
    assert not est.update(A @ dq + 1e-3, dq)         # noise over a tiny motion: ignored
    np.testing.assert_array_equal(est.J, J0)
    assert est.updates == 0
    assert est.update(A @ (3 * dq), 3 * dq)          # above it: updated
    assert est.updates == 1 and not np.allclose(est.J, J0)
    J, changed = broyden_update(J0, A @ dq, dq, min_motion=2e-4)
    assert not changed and J is J0
    J, changed = broyden_update(J0, A @ dq, np.zeros(6))     # no motion at all
    assert not changed


def test_rls_with_forgetting_converges_on_a_linear_map():
    rng, A = _random_map(3)
    rho, J0 = 0.9, np.zeros_like(A)
    est = BroydenEstimator(J0, forgetting=rho)
    errors, moves = [], []
    for _ in range(40):
        dq = 0.01 * rng.normal(size=6)               # random, not orthogonal
        est.update(A @ dq, dq)
        moves.append(dq)
        errors.append(np.linalg.norm(est.J - A) / np.linalg.norm(A))
    # the recursion is the exponentially weighted least squares with the prior J0 / P0
    k = len(moves)
    w = rho ** np.arange(k - 1, -1, -1)
    Q = np.array(moves)
    prior = rho ** k / est.initial_covariance
    H = prior * np.eye(6) + (Q.T * w) @ Q
    G = prior * J0 + (A @ Q.T * w) @ Q
    np.testing.assert_allclose(est.J, G @ np.linalg.inv(H), rtol=1e-7, atol=1e-7 * np.abs(A).max())
    assert errors[-1] < 1e-4 and errors[-1] < 1e-3 * errors[5]
    # plain Broyden from the same moves is much farther: RLS uses all of them
    J = J0
    for dq in moves:
        J, _ = broyden_update(J, A @ dq, dq)
    assert np.linalg.norm(J - A) / np.linalg.norm(A) > 100 * errors[-1]


def test_rls_forgetting_tracks_a_changing_map():
    rng, A = _random_map(4, m=4, n=2)
    B = A + rng.normal(size=A.shape) * 20.0
    for rho, should_track in ((0.8, True), (1.0, False)):
        est = BroydenEstimator(np.zeros_like(A), forgetting=rho)
        for k in range(200):
            M = A if k < 100 else B
            dq = 0.01 * rng.normal(size=2)
            est.update(M @ dq, dq)
        err = np.linalg.norm(est.J - B) / np.linalg.norm(B)
        assert (err < 1e-3) == should_track, (rho, err)


@pytest.mark.parametrize("forgetting", [0.95, None])
def test_dynamic_term_estimates_a_constant_target_drift(forgetting):
    rng, A = _random_map(5, m=8, n=6)
    d = rng.normal(size=8) * 30.0                    # px/s
    dt = 0.04
    est = BroydenEstimator(0.7 * A, forgetting=forgetting, dynamic=True)
    steps = 60 if forgetting else 400
    for _ in range(steps):
        dq = 0.01 * rng.normal(size=6)
        est.update(A @ dq + d * dt, dq, dt)
    tol = 1e-4 if forgetting else 1e-2
    np.testing.assert_allclose(est.drift, d, rtol=0, atol=tol * np.linalg.norm(d))
    np.testing.assert_allclose(est.J, A, rtol=0, atol=tol * np.linalg.norm(A))
    # without the dynamic term the drift is blamed on J
    plain = BroydenEstimator(0.7 * A, forgetting=forgetting)
    for _ in range(steps):
        dq = 0.01 * rng.normal(size=6)
        plain.update(A @ dq + d * dt, dq)
    assert np.linalg.norm(plain.J - A) > 10 * np.linalg.norm(est.J - A)
    with pytest.raises(ValueError, match="dt"):
        est.update(np.zeros(8), np.ones(6) * 0.01)


def _pixels(camera_K, X_CW, P_W):
    p = P_W @ X_CW.rotation().matrix().T + X_CW.translation()
    fx, fy, cx, cy = camera_K
    return np.column_stack([fx * p[:, 0] / p[:, 2] + cx, fy * p[:, 1] / p[:, 2] + cy]).reshape(-1), p


def test_exploration_recovers_the_pixel_interaction_matrix():
    """Central differences of the true projection under small body displacements of the
    camera give fx/fy-scaled L(x, Z) (the analytic interaction matrix) to O(h^2)."""
    K = (800.0, 780.0, 320.0, 240.0)
    P_W = np.array([[-0.1, -0.1, 1.0], [0.1, -0.1, 1.1], [0.1, 0.1, 0.9], [-0.1, 0.1, 1.0]])
    X_WC = se3.pose([0.02, -0.01, 0.0], [0.05, -0.03, 0.1])
    plan = Exploration(6, 1e-4)
    moves = plan.moves()
    assert moves.shape == (18, 6)
    np.testing.assert_allclose(moves.reshape(6, 3, 6).sum(axis=1), 0.0)     # back to the start
    s_plus, s_minus = [], []
    X = X_WC
    for k, dq in enumerate(moves):
        X = X @ se3.se3_exp(dq)
        s, _ = _pixels(K, X.inverse(), P_W)
        if k % 3 == 0:
            s_plus.append(s)
        elif k % 3 == 1:
            s_minus.append(s)
    J = plan.jacobian(s_plus, s_minus)
    s0, p_C = _pixels(K, X_WC.inverse(), P_W)
    xy = p_C[:, :2] / p_C[:, 2:3]
    L = point_interaction_matrix_pixels(xy, p_C[:, 2], K[0], K[1])
    np.testing.assert_allclose(J, L, rtol=0, atol=1e-4 * np.abs(L).max())


def test_exploration_with_measured_displacements_is_least_squares():
    rng, A = _random_map(6, m=8, n=4)
    plan = Exploration(4, 0.02)
    # the inputs did not move exactly as planned (a joint loop): measured q(+) - q(-)
    dQ = 2 * 0.02 * (np.eye(4) + 0.05 * rng.normal(size=(4, 4)))
    q_minus = rng.normal(size=(4, 4))
    q_plus = q_minus + dQ
    J = plan.jacobian([A @ q for q in q_plus], [A @ q for q in q_minus], dq=dQ)
    np.testing.assert_allclose(J, A, atol=1e-9)
    # the plan's nominal steps would be off by the 5 % coupling
    assert np.linalg.norm(plan.jacobian([A @ q for q in q_plus], [A @ q for q in q_minus]) - A) > 1.0


def test_command_is_the_law_on_the_estimate():
    rng, A = _random_map(7)
    law = ServoLaw(gain=ConstantGain(0.5))
    s, s_star = rng.normal(size=8) * 50, rng.normal(size=8) * 50
    out = broyden_command(law, A, s, s_star)
    np.testing.assert_allclose(out.twist, -0.5 * np.linalg.pinv(A) @ (s - s_star), atol=1e-9)
    d = rng.normal(size=8)
    out = broyden_command(law, A, s, s_star, drift=d)
    np.testing.assert_allclose(out.twist, -np.linalg.pinv(A) @ (0.5 * (s - s_star) + d), atol=1e-9)


def test_closed_loop_on_a_linear_plant_from_a_wrong_jacobian():
    """s_{k+1} = s_k + A u T: from J0 = 0.7 A the Broyden loop converges, and the
    estimate moves toward A along the directions travelled."""
    rng, A = _random_map(8, m=6, n=6)
    T, law = 0.1, ServoLaw(gain=ConstantGain(2.0))
    est = BroydenEstimator(0.7 * A, min_motion=1e-12)
    s_star = np.zeros(6)
    s = rng.normal(size=6) * 50
    e0 = np.linalg.norm(s)
    for k in range(100):
        u = broyden_command(law, est.J, s, s_star).twist
        s_next = s + A @ (u * T)
        est.update(s_next - s, u * T)
        s = s_next
        if k == 0:      # after the first move J reproduces it (beta = 1): the rate is lambda T
            np.testing.assert_allclose(est.J @ u, A @ u, rtol=1e-9)
    assert np.linalg.norm(s) < 1e-6 * e0


def test_invalid_settings_are_refused():
    with pytest.raises(ValueError, match="beta"):
        BroydenEstimator(np.eye(2), beta=0.0)
    with pytest.raises(ValueError, match="forgetting"):
        BroydenEstimator(np.eye(2), forgetting=1.5)
    with pytest.raises(ValueError, match="finite"):
        BroydenEstimator(np.full((2, 2), np.nan))
    with pytest.raises(ValueError, match="positive"):
        Exploration(3, 0.0)


# --- the stateful task ------------------------------------------------------------------------

CAM = CameraIntrinsics(640, 480, 800.0, 780.0, 319.5, 239.5)
UV_STAR = np.array([[280.0, 200.0], [360.0, 200.0], [360.0, 280.0], [280.0, 280.0]])
LAMBDA, T = 2.0, 0.05


def _task(J0=None, nu=6, truth=None, **cfg):
    law = ServoLaw(gain=ConstantGain(LAMBDA))
    return BroydenTask(law, BroydenConfig(initial_jacobian=J0, **cfg), period=T, desired_uv=UV_STAR,
                       pixel_camera=CAM, command_size=nu, truth_camera=truth)


def _step(task, state, uv, q=None, visible=True, Z=None):
    """One sample at the pixels ``uv`` (the points as the feature source normalises them)."""
    return task.step(state, CAM.normalize(uv.reshape(-1, 2)), Z, valid=visible, position=q)


def _pinv_command(J, s):
    return -LAMBDA * np.linalg.pinv(J) @ (s - UV_STAR.reshape(-1))


def _start(seed):
    """(rng, a random J0, the task servoing from it, start pixels)."""
    rng = np.random.default_rng(seed)
    J0 = rng.normal(size=(8, 6)) * 400.0
    return rng, J0, _task(J0), UV_STAR + rng.normal(size=(4, 2)) * 20.0


def test_task_shape_and_its_refusals():
    task = _task(np.zeros((8, 6)))
    assert (task.size, task.command_size, task.inputs, task.optional_inputs) == (8, 6, (), ("position",))
    assert task.extra_diagnostics == BROYDEN_DIAGNOSTICS == ("broyden_updates", "broyden_phase",
                                                            "jacobian_error")
    assert task.exploration_samples() == 0 and not task.joint_space
    np.testing.assert_array_equal(task.jacobian(task.initial_state()), 0.0)
    with pytest.raises(ValueError, match="8 x 6"):
        _task(np.zeros((6, 8)))
    with pytest.raises(ValueError, match="period"):
        BroydenTask(ServoLaw(), BroydenConfig(), period=0.0, desired_uv=UV_STAR, pixel_camera=CAM)
    joints = _task(np.ones((8, 7)), nu=7)
    assert joints.command_size == 7
    np.testing.assert_array_equal(joints.jacobian(joints.initial_state()), 1.0)


def test_one_sample_and_one_broyden_update_by_hand():
    rng, J0, task, uv0 = _start(2)
    x0 = task.initial_state()
    q0 = rng.normal(size=6) * 0.1
    s0 = uv0.reshape(-1)
    # the first sample: no previous one, J0 as given
    out, x1 = _step(task, x0, uv0, q0)
    np.testing.assert_allclose(out.twist, _pinv_command(J0, s0), rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(out.error, s0 - UV_STAR.reshape(-1), atol=1e-9)
    assert out.gain == LAMBDA and out.condition_number == pytest.approx(np.linalg.cond(J0))
    assert out.details["broyden_updates"] == 0 and out.details["broyden_phase"] == 1.0
    assert np.isnan(out.details["jacobian_error"])                 # no truth camera
    np.testing.assert_array_equal(x0, task.initial_state())        # the state given is not changed
    np.testing.assert_array_equal(task.compute(CAM.normalize(uv0), position=q0).twist, out.twist)
    # the second sample: the measured motion (ds, dq) corrects J by the rank-one update
    uv1 = uv0 + rng.normal(size=(4, 2)) * 3.0
    q1 = q0 + rng.normal(size=6) * 0.01
    out, x2 = _step(task, x1, uv1, q1)
    ds, dq = (uv1 - uv0).reshape(-1), q1 - q0
    J1 = J0 + np.outer(ds - J0 @ dq, dq) / (dq @ dq)            # beta = 1
    np.testing.assert_allclose(J1 @ dq, ds, atol=1e-9)          # the secant condition
    np.testing.assert_allclose(out.twist, _pinv_command(J1, uv1.reshape(-1)), rtol=1e-8, atol=1e-10)
    np.testing.assert_allclose(task.jacobian(x2), J1, rtol=1e-12, atol=1e-9)
    assert out.details["broyden_updates"] == 1
    # a move below min_motion leaves J as it was
    out, _ = _step(task, x2, uv1 + 1.0, q1 + 1e-8)
    np.testing.assert_allclose(out.twist, _pinv_command(J1, (uv1 + 1.0).reshape(-1)), rtol=1e-8, atol=1e-10)
    assert out.details["broyden_updates"] == 1


def test_without_a_position_the_commands_are_integrated_and_an_unseen_sample_breaks_the_history():
    rng, J0, task, uv0 = _start(3)
    out, x = _step(task, task.initial_state(), uv0)
    u0 = out.twist.copy()
    uv1 = uv0 + rng.normal(size=(4, 2)) * 3.0
    out, x = _step(task, x, uv1)
    ds, dq = (uv1 - uv0).reshape(-1), u0 * T                   # the command applied over T
    J1 = J0 + np.outer(ds - J0 @ dq, dq) / (dq @ dq)
    np.testing.assert_allclose(out.twist, _pinv_command(J1, uv1.reshape(-1)), rtol=1e-8, atol=1e-10)
    out, x = _step(task, x, uv1, visible=False)                # unseen: zero command, no update
    np.testing.assert_allclose(out.twist, 0.0)
    assert np.all(np.isnan(out.error)) and out.gain == 0.0
    uv2 = uv1 + 5.0
    out, x = _step(task, x, uv2)
    np.testing.assert_allclose(out.twist, _pinv_command(J1, uv2.reshape(-1)), rtol=1e-8, atol=1e-10)


@pytest.mark.parametrize("settle", [0, 2])
def test_exploration_measures_a_linear_map_then_servos_it(settle):
    """Pixels linear in the input, s = s0 + A q: central differences give A exactly, then
    J = A and e_{k+1} = (1 - lambda T) e_k."""
    rng = np.random.default_rng(4)
    A = rng.normal(size=(8, 6)) * 300.0
    s0 = UV_STAR.reshape(-1) + A @ (rng.normal(size=6) * 0.03)     # the goal is reachable
    task = _task(None, explore_step=0.02, explore_settle=settle)
    samples = task.exploration_samples()
    assert samples == 18 * (1 + settle) + 1
    x = task.initial_state()
    q = np.zeros(6)
    phases, errors = [], []
    for k in range(samples + 5):
        out, x = _step(task, x, (s0 + A @ q).reshape(-1, 2))
        phases.append(out.details["broyden_phase"])
        errors.append(np.linalg.norm(s0 + A @ q - UV_STAR.reshape(-1)))
        q = q + out.twist * T
        if k == samples - 2:        # the moves ended where they started
            np.testing.assert_allclose(q, 0.0, atol=1e-12)
    assert phases[:samples - 1] == [0.0] * (samples - 1)
    assert phases[-5:] == [1.0] * 5
    np.testing.assert_allclose(task.jacobian(x), A, rtol=1e-9, atol=1e-6)
    ratios = np.array(errors[-4:]) / np.array(errors[-5:-1])
    np.testing.assert_allclose(ratios, 1.0 - LAMBDA * T, rtol=1e-8)


def test_jacobian_error_is_against_the_true_pixel_interaction_matrix():
    """With the truth camera: ||J - J_true|| / ||J_true||, J_true = diag(fx, fy) L(x, Z) at
    the true normalised points; NaN without usable depths."""
    true = CameraIntrinsics(640, 480, 700.0, 710.0, 330.0, 250.0)
    rng = np.random.default_rng(5)
    uv = UV_STAR + rng.normal(size=(4, 2)) * 10.0
    Z = np.array([0.8, 0.9, 0.85, 0.75])
    xy = (uv - [true.cx, true.cy]) / [true.fx, true.fy]
    L = point_interaction_matrix_pixels(xy, Z, true.fx, true.fy)
    task = _task(0.7 * L, truth=true)
    out, _ = _step(task, task.initial_state(), uv, Z=Z)
    assert out.details["jacobian_error"] == pytest.approx(0.3, rel=1e-9)
    out, _ = _step(task, task.initial_state(), uv, Z=np.array([0.8, np.nan, 0.85, 0.75]))
    assert np.isnan(out.details["jacobian_error"])
