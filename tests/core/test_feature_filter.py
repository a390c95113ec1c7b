"""Feature filters (core/feature_filter.py): the Kalman filter against its closed forms and a
Monte Carlo check, the target-rate estimate, NaN measurements, the low-pass, the comparison
with the alpha filter of compensation.py, and pose jitter of a noisy free-flying IBVS."""
import math

import numpy as np
import pytest
import scipy.linalg

from drake_vs.core import se3
from drake_vs.core.feature_filter import (FeatureKalmanFilter, FeatureLowPass,
                                          camera_feature_rate)
from drake_vs.core.features.point import point_interaction_matrix
from drake_vs.core.gain import ConstantGain
from drake_vs.core.task import ServoLaw

FX = 800.0
T = 0.04
R = (1.0 / FX) ** 2                 # 1 px measurement noise, in normalised units squared


# --- the camera's own image motion ---------------------------------------------------------
def test_camera_feature_rate_is_the_exact_displacement_of_static_points():
    xy = np.array([[0.1, -0.05], [-0.2, 0.15], [0.0, 0.3]])
    Z = np.array([0.6, 0.9, 1.2])
    twist = np.array([0.05, -0.02, 0.08, 0.3, -0.2, 0.5])
    X = se3.se3_exp(twist, T).inverse()                      # X_C'C: the camera after T
    p = np.column_stack([xy * Z[:, None], Z]) @ X.rotation().matrix().T + X.translation()
    np.testing.assert_allclose(camera_feature_rate(xy, Z, twist, T),
                               ((p[:, :2] / p[:, 2:] - xy) / T).ravel(), atol=1e-12)
    # the first-order rate is L v, and the two agree to O(T)
    first = camera_feature_rate(xy, Z, twist, T, exact=False)
    np.testing.assert_allclose(first, point_interaction_matrix(xy, Z) @ twist)
    np.testing.assert_allclose(camera_feature_rate(xy, Z, twist, 1e-6), first, atol=1e-6)
    # unusable depths: the first-order rate, or zero
    bad = camera_feature_rate(xy, np.array([0.6, np.nan, 1.2]), twist, T)
    assert np.all(np.isfinite(bad)) and np.all(bad[2:4] == 0.0)


# --- the Kalman filter -----------------------------------------------------------------------
def test_filter_is_transparent_on_a_static_target_without_noise():
    """The camera's motion is predicted exactly, so noise-free static points are not delayed:
    the servo loop's own motion passes the filter unchanged, whatever the filter's bandwidth."""
    z, Zs = _scene(100, [0, 0, 0], 0.0, np.array([0.02, -0.01, 0.03, 0.2, -0.1, 0.3]), 0.0, 0)
    for kf in (FeatureKalmanFilter(T, 1e-10, R), FeatureLowPass(T, 5.0, use_camera_motion=True)):
        st = kf.initial_state(8)
        for k in range(len(z)):
            st = kf.update(st, z[k])
            np.testing.assert_allclose(kf.outputs(st)[0], z[k], atol=1e-12)
            np.testing.assert_allclose(kf.outputs(st)[1], 0.0, atol=1e-10)
            st = kf.predict(st, camera_feature_rate(kf.outputs(st)[0].reshape(-1, 2), Zs[k],
                                                    [0.02, -0.01, 0.03, 0.2, -0.1, 0.3], T))


def _run_filter(kf, z, u=None):
    """Filter a sequence z (steps, m) with inputs u (steps, m); the posterior states."""
    st = kf.initial_state(z.shape[1])
    out = []
    for k in range(z.shape[0]):
        st = kf.update(st, z[k])
        out.append(st)
        st = kf.predict(st, None if u is None else u[k])
    return out


def _simulate_model(kf, m, steps, rng, d0=0.0, u=None):
    """Truth from the filter's own model: (s, d) driven by Q, measured with variance r."""
    F, Q = kf.F, kf.Q
    Lq = np.linalg.cholesky(Q) if kf.q > 0 else np.zeros((2, 2))
    x = np.zeros((m, 2))
    x[:, 1] = d0
    s, d, z = [], [], []
    for k in range(steps):
        s.append(x[:, 0].copy())
        d.append(x[:, 1].copy())
        z.append(x[:, 0] + rng.normal(0, math.sqrt(kf.r), m))
        x = x @ F.T + rng.normal(size=(m, 2)) @ Lq.T
        if u is not None:
            x[:, 0] += T * u[k]
    return np.array(s), np.array(d), np.array(z)


def test_covariance_converges_to_the_riccati_solution():
    kf = FeatureKalmanFilter(T, q=1e-3, r=R)
    prior, post, K = kf.steady_state()
    # the DARE fixed point: prior = F post F^T + Q
    np.testing.assert_allclose(kf.F @ post @ kf.F.T + kf.Q, prior, rtol=1e-9)
    states = _run_filter(kf, np.zeros((400, 3)))
    np.testing.assert_allclose(states[-1].P[0], post, rtol=1e-6)
    assert 0 < K[0] < 1 and K[1] > 0


def test_steady_state_error_variance_monte_carlo():
    """Truth from the model itself: the error variance is the posterior P (Monte Carlo)."""
    kf = FeatureKalmanFilter(T, q=1e-3, r=R)
    _, post, _ = kf.steady_state()
    m = 4000
    s, d, z = _simulate_model(kf, m, 300, np.random.default_rng(3), d0=0.0)
    st = _run_filter(kf, z)[-1]
    err = np.column_stack([st.s - s[-1], st.rate - d[-1]])
    np.testing.assert_allclose(np.var(err, axis=0), np.diag(post), rtol=0.08)
    assert abs(np.mean(err[:, 0])) < 4 * math.sqrt(post[0, 0] / m)


def test_error_variance_with_measurement_noise_only_is_the_lyapunov_closed_form():
    """A constant-velocity target (no process noise) through the steady-state filter:
    e+ = A e + K n, A = (I - K H) F, so Sigma = A Sigma A^T + r K K^T."""
    kf = FeatureKalmanFilter(T, q=1e-3, r=R)
    _, _, K = kf.steady_state()
    A = (np.eye(2) - np.outer(K, [1.0, 0.0])) @ kf.F
    sigma = scipy.linalg.solve_discrete_lyapunov(A, kf.r * np.outer(K, K))
    m, steps = 4000, 300
    rng = np.random.default_rng(4)
    rate = 0.02                                              # 16 px/s
    truth = rate * T * np.arange(steps)
    z = truth[:, None] + rng.normal(0, math.sqrt(kf.r), (steps, m))
    st = _run_filter(kf, z)[-1]
    err = np.column_stack([st.s - truth[-1], st.rate - rate])
    np.testing.assert_allclose(np.var(err, axis=0), np.diag(sigma), rtol=0.08)
    # q = 1e-3, 1 px noise: the position error std is 0.62 px, the rate's 4.45 px/s (the rate
    # noise measured against the alpha filter below)
    assert math.sqrt(sigma[0, 0] / kf.r) == pytest.approx(0.62, abs=0.01)
    assert math.sqrt(sigma[1, 1]) * FX == pytest.approx(4.45, abs=0.01)


def test_target_rate_estimate_converges_to_the_true_target_velocity():
    """The camera's motion is a known input; the filter estimates the rest."""
    kf = FeatureKalmanFilter(T, q=1e-4, r=R)
    steps, m = 600, 200
    rng = np.random.default_rng(5)
    u = 0.05 * np.sin(0.7 * T * np.arange(steps))[:, None] * np.ones(m)   # the camera's part
    true_rate = np.linspace(-0.03, 0.03, m)
    s = np.zeros((steps, m))
    for k in range(1, steps):
        s[k] = s[k - 1] + T * (u[k - 1] + true_rate)
    clean = _run_filter(kf, s, u)
    np.testing.assert_allclose(clean[-1].rate, true_rate, atol=1e-9)     # noise-free: exact
    noisy = _run_filter(kf, s + rng.normal(0, math.sqrt(kf.r), s.shape), u)
    d = np.array([st.rate for st in noisy[-200:]])
    _, post, _ = kf.steady_state()
    assert np.abs(d.mean(axis=0) - true_rate).mean() < math.sqrt(post[1, 1])
    assert abs(np.mean(d - true_rate)) < 5 * math.sqrt(post[1, 1] / m)    # no bias


def test_nan_measurements_predict_only():
    kf = FeatureKalmanFilter(T, q=1e-4, r=R)
    rate = np.array([0.02, -0.01])
    steps = 200
    s = rate * T * np.arange(steps)[:, None]
    z = s.copy()
    z[100:130, 0] = np.nan                                    # coordinate 0 unseen for 1.2 s
    z[:10, 1] = np.nan                                        # coordinate 1 first seen at k = 10
    states = _run_filter(kf, z)
    assert np.isnan(states[5].s[1]) and not states[5].initialised[1]
    assert kf.outputs(states[5])[1][1] == 0.0                  # no rate before the first sample
    assert states[10].initialised[1] and states[10].s[1] == z[10, 1]
    gap = states[100:130]
    assert all(np.isfinite(st.s).all() for st in gap)
    # predicted through the gap: the coast at the estimated rate, growing covariance
    np.testing.assert_allclose([st.s[0] for st in gap], s[100:130, 0], atol=1e-9)
    assert all(b.P[0, 0, 0] > a.P[0, 0, 0] for a, b in zip(gap, gap[1:]))
    np.testing.assert_allclose(states[-1].rate, rate, atol=1e-9)
    # NaN camera input: treated as zero
    st = kf.predict(states[-1], np.array([np.nan, 0.0]))
    assert np.all(np.isfinite(st.s))


def test_state_vector_round_trip():
    kf = FeatureKalmanFilter(T, q=1e-4, r=R)
    st = kf.update(kf.initial_state(3), np.array([0.1, np.nan, -0.2]))
    st = kf.predict(st, np.array([0.5, 0.1, 0.0]))
    back = kf.from_vector(kf.to_vector(st), 3)
    assert kf.to_vector(st).size == kf.state_size(3) and np.all(np.isfinite(kf.to_vector(st)))
    for a, b in zip(st, back):
        np.testing.assert_array_equal(a, b)


def test_bad_parameters_are_refused():
    with pytest.raises(ValueError, match="period"):
        FeatureKalmanFilter(0.0, 1e-3, R)
    with pytest.raises(ValueError, match="r must"):
        FeatureKalmanFilter(T, 1e-3, 0.0)
    with pytest.raises(ValueError, match="q must"):
        FeatureKalmanFilter(T, -1.0, R)
    with pytest.raises(ValueError, match="time_constant"):
        FeatureLowPass(T, -1.0)


# --- the low-pass ----------------------------------------------------------------------------
def test_low_pass_closed_form():
    lp = FeatureLowPass(T, time_constant=0.2)
    a = 1 - math.exp(-T / 0.2)
    assert lp.alpha == pytest.approx(a)
    z = np.zeros((50, 1))
    z[0] = np.nan
    z[1] = 0.0
    z[2:] = 1.0                                              # a unit step at k = 2
    st = lp.initial_state(1)
    out = []
    for k in range(50):
        st = lp.update(st, z[k])
        out.append(lp.outputs(st)[0][0])
        st = lp.predict(st, np.array([5.0]))                 # ignored without use_camera_motion
    assert np.isnan(out[0]) and out[1] == 0.0
    np.testing.assert_allclose(out[2:], 1 - (1 - a) ** np.arange(1, 49), rtol=1e-12)
    # white noise: variance a / (2 - a) of the input's
    rng = np.random.default_rng(6)
    st = lp.initial_state(20000)
    for k in range(200):
        st = lp.update(st, rng.normal(size=20000))
    assert np.var(st.s) == pytest.approx(a / (2 - a), rel=0.05)
    assert FeatureLowPass(T, 0.0).alpha == 1.0


def test_low_pass_with_camera_motion_predicts_it():
    lp = FeatureLowPass(T, 1.0, use_camera_motion=True)
    st = lp.update(lp.initial_state(2), np.array([0.0, 0.0]))
    for k in range(1, 30):                                    # the camera moves s at 0.1 /s
        st = lp.predict(st, np.array([0.1, 0.1]))
        st = lp.update(st, np.array([0.1 * T * k, np.nan]))
    np.testing.assert_allclose(st.s, 0.1 * T * 29, atol=1e-12)
    back = lp.from_vector(lp.to_vector(st), 2)
    np.testing.assert_array_equal(back.s, st.s)


# --- against the alpha filter of compensation.py: a constant-velocity target ---------------
POINTS_O = np.array([[-0.05, -0.05, 0.0], [0.05, -0.05, 0.0], [0.05, 0.05, 0.0], [-0.05, 0.05, 0.0]])


def _scene(steps, target_velocity, t_start, twist, sigma, seed):
    """Measured points (steps + 1, 8) and depths of a camera moving with a constant twist and a
    target translating at ``target_velocity`` (object frame, m/s) from ``t_start``."""
    rng = np.random.default_rng(seed)
    X_CO = se3.pose([0.02, -0.01, 0.6], np.radians([3.0, -2.0, 5.0]))
    z, Zs = [], []
    for k in range(steps + 1):
        offset = np.asarray(target_velocity) * max(0.0, k * T - t_start)
        p = (POINTS_O + offset) @ X_CO.rotation().matrix().T + X_CO.translation()
        z.append((p[:, :2] / p[:, 2:]).ravel() + rng.normal(0, sigma, 8))
        Zs.append(p[:, 2])
        X_CO = se3.se3_exp(twist, T).inverse() @ X_CO
    return np.array(z), np.array(Zs)


def _alpha_filter(z, Zs, twist, alpha=0.3):
    """compensation.TargetMotionEstimator's estimate: (ds/dt - L(mid) v) low-passed."""
    est, out = np.zeros(z.shape[1]), []
    for k in range(len(z)):
        if k >= 1:
            mid = 0.5 * (z[k] + z[k - 1]).reshape(-1, 2)
            sample = (z[k] - z[k - 1]) / T - point_interaction_matrix(mid, Zs[k]) @ twist
            est = sample if k == 1 else (1 - alpha) * est + alpha * sample
        out.append(est.copy())
    return np.array(out)


def _kalman(z, Zs, twist, q=1e-3, exact=True):
    kf = FeatureKalmanFilter(T, q, R, rate_std0=0.01)
    st, out = kf.initial_state(z.shape[1]), []
    for k in range(len(z)):
        st = kf.update(st, z[k])
        s, d = kf.outputs(st)
        out.append(d)
        st = kf.predict(st, camera_feature_rate(s.reshape(-1, 2), Zs[k], twist, T, exact=exact))
    return np.array(out)


def _mean_lag(est, truth, k0, window=250):
    """The area between the true rate step (at k0) and the estimate, over the step: s."""
    return float(np.sum((truth - est)[k0:k0 + window]) * T / truth[-1])


def test_kalman_rate_against_the_alpha_filter():
    """Camera at rest, a target starting at 25 mm/s at t = 4 s (24 px/s in x): lag of the noise-free
    estimate, and its noise under 1 px measurement noise; a moving camera: the bias on a static
    target.  Measured (q = 1e-3 against alpha = 0.3): mean lag 0.089 s against 0.095 s, rate noise
    4.4 px/s against 8.1 px/s; bias with the camera moving 0.000 against 0.39 px/s (the alpha
    filter's L at the midpoint; the Kalman filter with the first-order L v: 2.2 px/s)."""
    still, moving = np.zeros(6), np.array([0.01, -0.005, 0.01, 0.02, 0.03, 0.05])
    vel, t0, steps = [0.02, 0.01, 0.0], 4.0, 500
    k0 = int(round(t0 / T))
    z, Zs = _scene(steps, vel, t0, still, 0.0, 0)
    truth = np.gradient(z, T, axis=0)[:, 0]
    truth[:k0 + 1] = 0.0
    lag_alpha = _mean_lag(_alpha_filter(z, Zs, still)[:, 0], truth, k0)
    lag_kf = _mean_lag(_kalman(z, Zs, still)[:, 0], truth, k0)
    assert lag_alpha == pytest.approx(0.095, abs=0.01) and lag_kf == pytest.approx(0.089, abs=0.01)
    noise_alpha, noise_kf = (np.std([f(*_scene(steps, [0, 0, 0], t0, still, 1 / FX, seed), still)[50:]
                                     for seed in range(3)]) * FX for f in (_alpha_filter, _kalman))
    assert noise_alpha == pytest.approx(8.1, rel=0.1) and noise_kf == pytest.approx(4.4, rel=0.1)
    z, Zs = _scene(steps, [0, 0, 0], t0, moving, 0.0, 0)
    bias_alpha = np.abs(_alpha_filter(z, Zs, moving)[50:]).max() * FX
    bias_kf = np.abs(_kalman(z, Zs, moving)[50:]).max() * FX
    bias_kf_first = np.abs(_kalman(z, Zs, moving, exact=False)[50:]).max() * FX
    assert bias_kf < 1e-6 < 0.2 < bias_alpha < 0.6 < bias_kf_first


# --- acceptance: pose jitter of noisy free-flying IBVS near the goal --------------------------
X_CdO = se3.pose([0.0, 0.0, 0.5])
X_CO0 = se3.pose([0.01, -0.01, 0.52], np.radians([1.0, 1.0, 2.0]))
JITTER_Q = 1e-10        # (normalised)^2 / s^3: a target taken as (nearly) static


def _project(X_CO):
    p = POINTS_O @ X_CO.rotation().matrix().T + X_CO.translation()
    return p[:, :2] / p[:, 2:], p[:, 2]


def _jitter(kf, seed, steps):
    """Camera position std (m, the norm of the per-axis std) over the last 100 steps of IBVS at
    gain 0.5 (current L at the used features, true depths) with 1 px noise on every point."""
    rng = np.random.default_rng(seed)
    law = ServoLaw(gain=ConstantGain(0.5))
    s_star = _project(X_CdO)[0].ravel()
    X_CO, st, positions = X_CO0, None if kf is None else kf.initial_state(8), []
    for _ in range(steps):
        xy, Z = _project(X_CO)
        s = xy.ravel() + rng.normal(0, 1 / FX, 8)
        if kf is not None:
            st = kf.update(st, s)
            s = kf.outputs(st)[0]
        v = law.compute(s, s_star, point_interaction_matrix(s.reshape(-1, 2), Z)).twist
        if kf is not None:
            st = kf.predict(st, camera_feature_rate(s.reshape(-1, 2), Z, v, T))
        X_CO = se3.se3_exp(v, T).inverse() @ X_CO
        positions.append(X_CO.inverse().translation())
    return math.sqrt(np.var(np.array(positions[-100:]), axis=0).sum())


def _jitter_ratio(q, steps, seeds=range(8)):
    kf = FeatureKalmanFilter(T, q, R, rate_std0=0.01)
    plain = [_jitter(None, s, steps) for s in seeds]
    filtered = [_jitter(kf, s, steps) for s in seeds]
    rms = lambda x: math.sqrt(np.mean(np.square(x)))   # noqa: E731
    return rms(plain), rms(filtered)


def test_kalman_filtered_ibvs_has_three_times_less_pose_jitter():
    """Measured over 8 seeds (RMS), 1000 steps (40 s): 3.09 mm unfiltered, 0.78 mm filtered, a
    ratio of 3.96.  The loop already averages over 1 / (lambda T) = 50 samples, so the filter
    helps only when it averages longer (here a bandwidth of 0.2 rad/s, against lambda = 0.5),
    and it settles with its own time constant (after 400 steps the ratio is 2.4).  The camera's
    own motion is the filter's known input, so the loop's convergence is not slowed."""
    plain, filtered = _jitter_ratio(JITTER_Q, 1000)
    assert plain == pytest.approx(3.09e-3, rel=0.05)
    assert plain / filtered >= 3.0, (plain, filtered)
