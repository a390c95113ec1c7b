"""M-estimators (core/robust.py): weight functions, the MAD scale, IRLS, and the robust law
against one outlying point on a free-flying camera."""
import math

import numpy as np
import pytest

from drake_vs.core import se3
from drake_vs.core.features.point import point_interaction_matrix
from drake_vs.core.gain import ConstantGain
from drake_vs.core.robust import (CAUCHY_C, DEFAULT_MIN_SCALE, HUBER_C, TUKEY_C, MEstimator,
                                  cauchy, huber, irls_twist, mad_scale, tukey)
from drake_vs.core.task import ServoLaw


# --- weight functions ---------------------------------------------------------------------
U = np.array([0.0, 0.3, -1.0, 1.345, -2.0, 2.3849, 4.0, -4.6851, 5.0, 50.0])


@pytest.mark.parametrize("weight", [huber, tukey, cauchy], ids=["huber", "tukey", "cauchy"])
def test_standard_tuning_constants_give_95_percent_gaussian_efficiency(weight):
    """The constants are the ones with 95 % asymptotic efficiency at the normal law:
    eff = E[psi']^2 / E[psi^2], psi(u) = u w(u), u ~ N(0, 1) (numerical integration)."""
    from scipy import integrate, stats
    psi = lambda u: u * float(weight(np.array([u]))[0])                      # noqa: E731
    dpsi = lambda u, h=1e-6: (psi(u + h) - psi(u - h)) / (2 * h)               # noqa: E731
    pdf = stats.norm.pdf
    a = integrate.quad(lambda u: dpsi(u) * pdf(u), -12, 12, limit=400, points=[-4.6851, -1.345, 1.345, 4.6851])[0]
    b = integrate.quad(lambda u: psi(u) ** 2 * pdf(u), -12, 12, limit=400, points=[-4.6851, -1.345, 1.345, 4.6851])[0]
    assert a * a / b == pytest.approx(0.95, abs=2e-3)


def test_huber_closed_form():
    expected = [1.0 if abs(u) <= HUBER_C else HUBER_C / abs(u) for u in U]
    np.testing.assert_allclose(huber(U), expected, rtol=1e-15)
    assert huber(2.69) == pytest.approx(0.5)


def test_tukey_closed_form():
    expected = [(1 - (u / TUKEY_C) ** 2) ** 2 if abs(u) <= TUKEY_C else 0.0 for u in U]
    np.testing.assert_allclose(tukey(U), expected, rtol=1e-14, atol=1e-300)
    assert tukey(TUKEY_C / math.sqrt(2)) == pytest.approx(0.25)
    assert tukey(TUKEY_C * 1.0001) == 0.0


def test_cauchy_closed_form():
    np.testing.assert_allclose(cauchy(U), 1 / (1 + (U / CAUCHY_C) ** 2), rtol=1e-15)
    assert cauchy(CAUCHY_C) == pytest.approx(0.5)


@pytest.mark.parametrize("fn", [huber, tukey, cauchy])
def test_weights_are_even_in_unit_interval_and_one_at_zero(fn):
    u = np.linspace(0, 20, 201)
    w = fn(u)
    assert np.all((w >= 0) & (w <= 1)) and fn(0.0) == 1.0
    np.testing.assert_array_equal(fn(-u), w)
    assert np.all(np.diff(w) <= 0)                      # non-increasing in |u|


# --- the MAD scale --------------------------------------------------------------------------
def test_mad_scale_of_a_known_sample():
    r = np.array([1.0, 2.0, 3.0, 4.0, 100.0])         # median 3, |r - 3| = 2 1 0 1 97 -> MAD 1
    assert mad_scale(r, min_scale=1e-9) == pytest.approx(1.4826)
    assert mad_scale(r, min_scale=1e-9, center=False) == pytest.approx(1.4826 * 3)
    assert mad_scale(r, min_scale=10.0) == 10.0        # the floor


def test_mad_scale_is_the_gaussian_sigma():
    r = np.random.default_rng(0).normal(5.0, 0.3, 200_000)
    assert mad_scale(r) == pytest.approx(0.3, rel=0.01)


def test_all_zero_residual_gives_weight_one_not_nan():
    for kind in ("huber", "tukey", "cauchy"):
        for per in ("row", "point"):
            w = MEstimator(kind, per=per).weights(np.zeros(8))
            np.testing.assert_array_equal(w, np.ones(8))
    assert MEstimator().scale(np.zeros(8)) == DEFAULT_MIN_SCALE


def test_row_weights_reject_an_outlier():
    e = np.array([0.001, -0.002, 0.0015, 0.0, -0.001, 0.002, 0.0005, 0.5])
    est = MEstimator("tukey", min_scale=1e-6)
    w = est.weights(e)
    sigma = est.scale(e)
    med = np.median(e)
    np.testing.assert_allclose(w, tukey(np.abs(e - med) / sigma))
    assert w[-1] == 0.0 and w[:-1].min() > 0.5


def test_point_weights_share_the_norm_of_each_point():
    e = np.array([0.001, 0.0, 0.0, -0.001, 0.0007, 0.0007, 0.03, -0.04, 0.0, 0.0012])
    est = MEstimator("cauchy", per="point", min_scale=1e-6)
    norms = np.hypot(e[0::2], e[1::2])
    sigma = mad_scale(norms, 1e-6)
    expected = np.repeat(cauchy(np.abs(norms - np.median(norms)) / sigma), 2)
    np.testing.assert_allclose(est.weights(e), expected)
    assert est.weights(e)[6] == est.weights(e)[7] < 0.01


def test_non_finite_residual_gets_weight_zero():
    w = MEstimator("huber").weights(np.array([0.0, np.nan, 0.001, np.inf]))
    assert w[1] == w[3] == 0.0 and np.all(np.isfinite(w))


def test_bad_arguments_are_refused():
    with pytest.raises(ValueError, match="kind"):
        MEstimator("welsch")
    with pytest.raises(ValueError, match="per"):
        MEstimator(per="feature")
    with pytest.raises(ValueError, match="min_scale"):
        MEstimator(min_scale=0.0)
    with pytest.raises(ValueError, match="even"):
        MEstimator(per="point").weights(np.zeros(3))


# --- IRLS -----------------------------------------------------------------------------------
def _interaction(n=8, seed=1):
    rng = np.random.default_rng(seed)
    return point_interaction_matrix(rng.uniform(-0.3, 0.3, (n, 2)), rng.uniform(0.4, 1.0, n))


def test_irls_twist_is_the_weighted_law():
    L = _interaction()
    e = np.random.default_rng(2).normal(0, 0.01, 16)
    est = MEstimator("cauchy")
    r = irls_twist(L, e, 0.7, est)
    W = np.diag(est.weights(e))
    np.testing.assert_allclose(r.twist, -0.7 * np.linalg.pinv(W @ L) @ W @ e, atol=1e-12)
    np.testing.assert_allclose(r.weights, np.diag(W))
    # the same through a given law (its gain)
    r2 = irls_twist(L, e, None, est, law=ServoLaw(gain=ConstantGain(0.7)))
    np.testing.assert_allclose(r2.twist, r.twist, atol=1e-15)
    with pytest.raises(ValueError, match="current"):
        irls_twist(L, e, None, est, law=ServoLaw(interaction="desired"))


def test_irls_iterations_recover_a_regression_with_one_gross_outlier():
    """e = L x + one gross error: weighing the fit residual finds x exactly (Tukey)."""
    L = _interaction()
    x = np.array([0.02, -0.01, 0.03, 0.05, -0.02, 0.04])
    e = L @ x
    e[5] += 0.05
    plain = irls_twist(L, e, 1.0, MEstimator("tukey", min_scale=1e-9), iterations=1)
    robust = irls_twist(L, e, 1.0, MEstimator("tukey", min_scale=1e-9), iterations=10)
    assert np.linalg.norm(plain.twist + x) > 1e-3           # one pass on e: still biased
    np.testing.assert_allclose(-robust.twist, x, atol=1e-9)  # v = -lambda x
    assert robust.weights[5] == 0.0 and robust.weights[np.arange(16) != 5].min() > 0.99


# --- the acceptance experiment: one point displaced by 20 px -----------------------------
FX = 800.0
T, GAIN, STEPS = 0.04, 0.5, 400
# two 0.1 m squares side by side (0.02 m apart) on the plane z = 0 of the object
POINTS_O = np.array([[cx + dx, dy, 0.0] for cx in (-0.06, 0.06)
                     for dx, dy in [(-0.05, -0.05), (0.05, -0.05), (0.05, 0.05), (-0.05, 0.05)]])
X_CdO = se3.pose([0.0, 0.0, 0.5])
X_CO0 = se3.pose([0.1, 0.05, 0.7], np.radians([10.0, -8.0, 30.0]))
OUTLIER = 0
DISPLACEMENT = np.zeros(16)
DISPLACEMENT[2 * OUTLIER] = 20.0 / FX                    # 20 px = 0.025 normalised in x


def _project(X_CO):
    p = POINTS_O @ X_CO.rotation().matrix().T + X_CO.translation()
    return p[:, :2] / p[:, 2:], p[:, 2]


def _servo(estimator):
    """Free-flying IBVS (current L at the measured points, true depths), one point 20 px off."""
    law = ServoLaw(gain=ConstantGain(GAIN))
    s_star = _project(X_CdO)[0].ravel()
    X_CO = X_CO0
    for _ in range(STEPS):
        xy, Z = _project(X_CO)
        s = xy.ravel() + DISPLACEMENT
        L = point_interaction_matrix(s.reshape(-1, 2), Z)   # at the measured points
        if estimator is None:
            v = law.compute(s, s_star, L).twist
        else:
            w = estimator.weights(s - s_star)           # e_w = W e, L_w = W L: the one law
            v = law.compute(w * s, w * s_star, L * w[:, None]).twist
        X_CO = se3.se3_exp(v, T).inverse() @ X_CO
    xy, _ = _project(X_CO)
    inlier_px = np.delete(np.linalg.norm(xy - _project(X_CdO)[0], axis=1), OUTLIER) * FX
    position_m, angle_rad = se3.pose_error(X_CO.inverse(), X_CdO.inverse())   # camera pose
    return inlier_px.max(), position_m, math.degrees(angle_rad)


def test_plain_ibvs_is_biased_by_one_outlying_point():
    px, position, angle = _servo(None)
    # measured: 5.97 px on the worst true point, 118 mm and 13.5 deg from the goal pose
    assert px > 5.0 and position > 0.1 and angle > 10.0, (px, position, angle)


@pytest.mark.parametrize("per", ["row", "point"])
def test_tukey_weighted_law_reaches_the_true_goal(per):
    px, position, angle = _servo(MEstimator("tukey", per=per))
    # measured (row / point): 0.052 / 0.053 px, 0.25 / 0.48 mm after 400 steps (-> 0 with more)
    assert px < 0.5 and position < 2e-3, (px, position, angle)


def test_huber_only_reduces_the_bias():
    px, position, _ = _servo(MEstimator("huber"))
    # measured: 0.12 px, 3.9 mm: Huber's weight never reaches zero
    assert 2e-3 < position < 0.02


def test_m_estimator_is_the_robust_hook_of_a_feature_task():
    feature_task = pytest.importorskip("drake_vs.core.feature_task")
    three_d = pytest.importorskip("drake_vs.core.features.three_d")
    task = feature_task.FeatureTask([three_d.ImagePoints(POINTS_O)], X_CdO,
                                    robust=MEstimator("tukey", per="point"))
    terms = task.terms(X_CO=X_CO0)
    w = terms.details["weights"]
    assert w.shape == (16,) and np.all((w >= 0) & (w <= 1))
    np.testing.assert_array_equal(w[0::2], w[1::2])
    assert np.all(np.isfinite(task.compute(X_CO=X_CO0).twist))
