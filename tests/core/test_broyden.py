"""Broyden-estimated image Jacobian: exact on linear maps, skipped below the motion threshold,
RLS with forgetting, the dynamic (moving-target) term, exploration, and the law in closed loop."""
import numpy as np
import pytest

from drake_vs.core import se3
from drake_vs.core.broyden import BroydenEstimator, Exploration, broyden_command, broyden_update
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
