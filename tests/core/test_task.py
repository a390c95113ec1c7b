"""The servo law: inverses, gains, continuity, feed-forward, saturation (closed-form truths)."""
import math

import numpy as np
import pytest

from drake_vs.core import linalg
from drake_vs.core.features.point import point_interaction_matrix
from drake_vs.core.gain import AdaptiveGain, ConstantGain
from drake_vs.core.linalg import DampedLeastSquares, PseudoInverse
from drake_vs.core.task import Saturation, ServoLaw


def _setup(seed=0, n=4):
    rng = np.random.default_rng(seed)
    xy = rng.uniform(-0.3, 0.3, (n, 2))
    xy_star = rng.uniform(-0.3, 0.3, (n, 2))
    Z = rng.uniform(0.5, 1.5, n)
    Z_star = rng.uniform(0.5, 1.5, n)
    return (xy.reshape(-1), xy_star.reshape(-1), point_interaction_matrix(xy, Z),
            point_interaction_matrix(xy_star, Z_star))


@pytest.mark.parametrize("seed", range(5))
def test_pinv_law_matches_numpy(seed):
    s, s_star, L, L_star = _setup(seed)
    out = ServoLaw(gain=ConstantGain(0.7)).compute(s, s_star, L, L_star)
    np.testing.assert_allclose(out.twist, -0.7 * np.linalg.pinv(L) @ (s - s_star), rtol=1e-10, atol=1e-13)
    assert out.condition_number == pytest.approx(np.linalg.cond(L), rel=1e-10)


def test_desired_and_mean_interaction_matrices():
    s, s_star, L, L_star = _setup(3)
    e = s - s_star
    d = ServoLaw(interaction="desired", gain=ConstantGain(1.0)).compute(s, s_star, None, L_star)
    np.testing.assert_allclose(d.twist, -np.linalg.pinv(L_star) @ e, rtol=1e-10, atol=1e-13)
    m = ServoLaw(interaction="mean", gain=ConstantGain(1.0)).compute(s, s_star, L, L_star)
    np.testing.assert_allclose(m.twist, -np.linalg.pinv(0.5 * (L + L_star)) @ e, rtol=1e-10, atol=1e-13)


def test_truncated_pinv_drops_small_singular_values():
    rng = np.random.default_rng(4)
    U, _ = np.linalg.qr(rng.normal(size=(8, 6)))
    V, _ = np.linalg.qr(rng.normal(size=(6, 6)))
    S = np.array([3.0, 2.0, 1.0, 0.5, 1e-3, 1e-9])
    L = U @ np.diag(S) @ V.T
    e = rng.normal(size=8)
    for rcond, kept in [(1e-6, 5), (1e-2, 4)]:
        expected = V[:, :kept] @ ((U[:, :kept].T @ e) / S[:kept])
        got, _, cond = linalg.solve(L, e, PseudoInverse(rcond))
        np.testing.assert_allclose(got, expected, rtol=1e-7, atol=1e-9)
        assert cond == pytest.approx(3.0 / 1e-9, rel=1e-5)


def test_damped_least_squares_closed_form():
    s, s_star, L, L_star = _setup(5)
    mu = 0.3
    e = s - s_star
    expected = -np.linalg.solve(L.T @ L + mu * mu * np.eye(6), L.T @ e)
    out = ServoLaw(inverse=DampedLeastSquares(mu), gain=ConstantGain(1.0)).compute(s, s_star, L, L_star)
    np.testing.assert_allclose(out.twist, expected, rtol=1e-10, atol=1e-13)
    # damping shrinks the step
    plain = ServoLaw(gain=ConstantGain(1.0)).compute(s, s_star, L, L_star)
    assert np.linalg.norm(out.twist) < np.linalg.norm(plain.twist)


def test_adaptive_gain_parametrisation():
    g = AdaptiveGain(gain_at_zero=4.0, gain_at_infinity=0.4, slope_at_zero=30.0)
    assert g(0.0) == pytest.approx(4.0)
    assert g(1e6) == pytest.approx(0.4)
    h = 1e-7
    assert (g(h) - g(0.0)) / h == pytest.approx(-30.0, rel=1e-5)
    with pytest.raises(ValueError):
        AdaptiveGain(0.4, 4.0, 30.0)


def test_adaptive_gain_is_evaluated_on_inf_norm_of_L_pinv_e():
    s, s_star, L, L_star = _setup(6)
    g = AdaptiveGain(4.0, 0.4, 30.0)
    out = ServoLaw(gain=g).compute(s, s_star, L, L_star)
    e1 = np.linalg.pinv(L) @ (s - s_star)
    lam = g(np.max(np.abs(e1)))
    assert out.gain == pytest.approx(lam)
    np.testing.assert_allclose(out.twist, -lam * e1, rtol=1e-10, atol=1e-13)


def test_continuity_term_zero_at_start_and_fades():
    s, s_star, L, L_star = _setup(7)
    law = ServoLaw(gain=ConstantGain(0.5), continuity_mu=4.0)
    first = law.compute(s, s_star, L, L_star, t=0.0)
    at_t0 = law.compute(s, s_star, L, L_star, t=0.0, t0=0.0, e1_initial=first.e1)
    np.testing.assert_allclose(at_t0.twist, 0.0, atol=1e-15)
    later = law.compute(s, s_star, L, L_star, t=1.0, t0=0.0, e1_initial=first.e1)
    expected = -0.5 * first.e1 * (1 - math.exp(-4.0))
    np.testing.assert_allclose(later.twist, expected, rtol=1e-10)


def test_feed_forward_cancels_target_motion():
    s, s_star, L, L_star = _setup(8)
    law = ServoLaw(gain=ConstantGain(0.5))
    # target motion producing de/dt = L w0 (e.g. the target moving): the law must add -w0
    w0 = np.array([0.01, -0.02, 0.03, 0.1, 0.0, -0.05])
    with_ff = law.compute(s, s_star, L, L_star, de_dt=L @ w0)
    without = law.compute(s, s_star, L, L_star)
    np.testing.assert_allclose(with_ff.twist - without.twist, -w0, rtol=1e-9, atol=1e-12)


def test_saturation_keeps_direction_and_limits():
    s, s_star, L, L_star = _setup(9)
    plain = ServoLaw(gain=ConstantGain(5.0)).compute(s, s_star, L, L_star)
    sat = ServoLaw(gain=ConstantGain(5.0), saturation=Saturation(0.05, 0.2)).compute(s, s_star, L, L_star)
    assert np.max(np.abs(sat.twist[:3])) <= 0.05 + 1e-15
    assert np.max(np.abs(sat.twist[3:])) <= 0.2 + 1e-15
    assert sat.saturation_scale > 1
    # one common factor: the same direction, and one limit is active
    np.testing.assert_allclose(sat.twist * sat.saturation_scale, plain.twist, rtol=1e-12)
    assert (math.isclose(np.max(np.abs(sat.twist[:3])), 0.05)
            or math.isclose(np.max(np.abs(sat.twist[3:])), 0.2))


@pytest.mark.parametrize("bad", [dict(continuity_mu=-1.0), dict(interaction="median")])
def test_bad_law_settings_rejected(bad):
    with pytest.raises(ValueError):
        ServoLaw(**bad)
