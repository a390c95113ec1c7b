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


# --- the optimised law against straightforward computations ---------------------------------
#
# ``_reference`` is the law written the plain way (np.linalg.pinv with a relative rcond,
# np.linalg.solve for damped least squares, np.linalg.cond); ``_previous_law`` is the
# ServoLaw step as it was before it was optimised (commit 3367931: cv2.SVDecomp, a Python
# loop for the inverse factors, V diag(f) U^T e), kept here verbatim so the optimised step is
# checked against both to 1e-12.

import cv2  # noqa: E402

from drake_vs.core.ibvs import PointIbvs  # noqa: E402
from drake_vs.core.camera import CameraIntrinsics  # noqa: E402
from drake_vs.core.task import Decoupling, InteractionChoice  # noqa: E402


def _reference(law, s, s_star, L, L_star, *, t=0.0, t0=0.0, e1_initial=None, de_dt=None):
    e = s - s_star
    L_hat = {InteractionChoice.CURRENT: L, InteractionChoice.DESIRED: L_star,
             InteractionChoice.MEAN: None if L is None or L_star is None else (L + L_star) / 2}[law.interaction]
    if isinstance(law.inverse, DampedLeastSquares):
        mu = law.inverse.damping
        Linv = np.linalg.solve(L_hat.T @ L_hat + mu * mu * np.eye(6), L_hat.T)
    else:
        Linv = np.linalg.pinv(L_hat, rcond=law.inverse.rcond)
    e1 = Linv @ e
    lam = law.gain(np.max(np.abs(e1)))
    v = -lam * e1
    if law.continuity_mu is not None:
        if e1_initial is None:
            e1_initial, t0 = e1, t
        v = v + lam * np.exp(-law.continuity_mu * (t - t0)) * e1_initial
    if de_dt is not None:
        v = v - Linv @ de_dt
    scale = 1.0
    if law.saturation is not None:
        scale = max(1.0, np.max(np.abs(v[:3])) / law.saturation.max_linear,
                    np.max(np.abs(v[3:])) / law.saturation.max_angular)
        v = v / scale
    return dict(twist=v, error=e, e1=e1, gain=lam, condition_number=np.linalg.cond(L_hat),
                saturation_scale=scale)


def _previous_factors(S, inverse):
    if type(inverse) is DampedLeastSquares:
        return S / (S * S + inverse.damping * inverse.damping + 1e-300)
    Sl = S.tolist()
    threshold = inverse.rcond * Sl[0]
    return np.array([1.0 / s if s > threshold else 0.0 for s in Sl])


def _previous_cond(S, ncols):
    if S.size < ncols or S[-1] <= 0.0:
        return float("inf")
    return float(S[0] / S[-1])


def _previous_law(law, s, s_star, L=None, L_star=None, *, t=0.0, t0=0.0, e1_initial=None,
                  de_dt=None, decoupling=None):
    """ServoLaw.compute of commit 3367931, verbatim but for names."""
    e = s - s_star
    if law.interaction is InteractionChoice.CURRENT:
        L_hat = L
    elif law.interaction is InteractionChoice.DESIRED:
        L_hat = L_star
    else:
        L_hat = 0.5 * (L + L_star)
    if decoupling is None:
        S, U, Vt = cv2.SVDecomp(L_hat)
        S = S.ravel()
        f = _previous_factors(S, law.inverse)
        e1 = Vt.T @ (f * (U.T @ e))
        cond = _previous_cond(S, L_hat.shape[1])
    else:
        d = decoupling
        n = L_hat.shape[1]
        cols = list(d.columns)
        rest = [c for c in range(n) if c not in d.columns]
        rows = [r for r in range(e.size) if r not in d.rows and r - e.size not in d.rows]
        e1 = np.empty(n)
        e1[cols] = np.asarray(d.ratios) * e[list(d.rows)]
        rhs = e[rows] - L[np.ix_(rows, cols)] @ e1[cols]
        S, U, Vt = cv2.SVDecomp(np.ascontiguousarray(L_hat[np.ix_(rows, rest)]))
        S = S.ravel()
        f = _previous_factors(S, law.inverse)
        e1[rest] = Vt.T @ (f * (U.T @ rhs))
        cond = _previous_cond(S, len(rest))
    lam = law.gain(float(abs(e1).max()))
    v = -lam * e1
    if law.continuity_mu is not None:
        if e1_initial is None:
            e1_initial, t0 = e1, t
        v += lam * math.exp(-law.continuity_mu * (t - t0)) * e1_initial
    if de_dt is not None:
        v -= Vt.T @ (f * (U.T @ de_dt))
    scale = 1.0
    if law.saturation is not None:
        scale = law.saturation.scale(v)
        v /= scale
    return dict(twist=v, error=e, e1=e1, gain=lam, condition_number=cond, saturation_scale=scale)


_FIELDS = ("twist", "error", "e1", "gain", "condition_number", "saturation_scale")


def _assert_same(out, expected, rtol=1e-12):
    """Every ServoOutput field equal to ``expected`` to rtol, relative to the vector's size."""
    for name in _FIELDS:
        got, want = np.asarray(getattr(out, name), dtype=float), np.asarray(expected[name], dtype=float)
        assert got.shape == want.shape, name
        scale = max(1.0, float(np.max(np.abs(want)))) if want.size else 1.0
        if np.isinf(want).any():
            assert np.array_equal(got, want), name
        else:
            np.testing.assert_allclose(got, want, rtol=rtol, atol=rtol * scale, err_msg=name)


_LAWS = {
    "pinv": dict(),
    "pinv-truncating": dict(inverse=PseudoInverse(0.2)),
    "dls": dict(inverse=DampedLeastSquares(0.05)),
    "adaptive": dict(gain=AdaptiveGain(4.0, 0.4, 30.0)),
    "adaptive-dls-saturated": dict(gain=AdaptiveGain(4.0, 0.4, 30.0), inverse=DampedLeastSquares(0.1),
                                   saturation=Saturation(0.02, 0.1)),
    "saturated": dict(gain=ConstantGain(3.0), saturation=Saturation(0.05, 0.2)),
    "continuity": dict(gain=AdaptiveGain(2.0, 0.2, 10.0), continuity_mu=3.0),
    "everything": dict(gain=AdaptiveGain(2.0, 0.2, 10.0), continuity_mu=3.0, inverse=PseudoInverse(1e-3),
                       saturation=Saturation(0.03, 0.3)),
}


@pytest.mark.parametrize("interaction", ["current", "desired", "mean"])
@pytest.mark.parametrize("name", sorted(_LAWS))
@pytest.mark.parametrize("seed", range(8))
def test_law_matches_plain_numpy_and_previous_code(seed, name, interaction):
    s, s_star, L, L_star = _setup(100 + seed)
    law = ServoLaw(interaction=interaction, **_LAWS[name])
    Ls = dict(current=(L, None), desired=(None, L_star), mean=(L, L_star))[interaction]
    rng = np.random.default_rng(seed)
    de_dt = rng.normal(scale=0.05, size=8)
    e1_0 = rng.normal(scale=0.1, size=6)
    cases = [dict(), dict(de_dt=de_dt), dict(t=0.4, t0=0.1, e1_initial=e1_0), dict(t=0.3)]
    for kw in cases:
        out = law.compute(s, s_star, *Ls, **kw)
        _assert_same(out, _previous_law(law, s, s_star, *Ls, **kw))
        _assert_same(out, _reference(law, s, s_star, *Ls, **kw), rtol=1e-11)
        assert out.details is None


def test_truncation_and_rank_deficiency_match_previous_code():
    """Singular values around the truncation threshold, OpenCV's back-substitution cut
    (2 eps sum(sigma)) and exact rank deficiency: the same e1 and condition number."""
    rng = np.random.default_rng(11)
    U, _ = np.linalg.qr(rng.normal(size=(8, 6)))
    V, _ = np.linalg.qr(rng.normal(size=(6, 6)))
    e = rng.normal(size=8)
    z = np.zeros(8)
    for smin in [1e-3, 2e-6, 1e-6, 5e-7, 1e-11, 1e-13, 1e-15, 0.0]:
        L = U @ np.diag([3.0, 2.0, 1.0, 0.5, 0.1, smin]) @ V.T
        for inverse in [PseudoInverse(0.0), PseudoInverse(1e-6), PseudoInverse(1e-12), DampedLeastSquares(0.01)]:
            law = ServoLaw(inverse=inverse, gain=AdaptiveGain(4.0, 0.4, 30.0))
            out = law.compute(e, z, L, de_dt=0.1 * e)
            want = _previous_law(law, e, z, L, de_dt=0.1 * e)
            _assert_same(out, want, rtol=1e-12)


def test_law_with_fewer_rows_than_columns():
    """2 points (4 x 6 L): four singular values, the condition number is infinite."""
    s, s_star, L, L_star = _setup(3, n=2)
    for inverse in [PseudoInverse(), DampedLeastSquares(0.1)]:
        law = ServoLaw(inverse=inverse)
        out = law.compute(s, s_star, L, L_star)
        assert out.condition_number == math.inf
        _assert_same(out, _previous_law(law, s, s_star, L, L_star))
        np.testing.assert_allclose(out.e1, _reference(law, s, s_star, L, L_star)["e1"], rtol=1e-11, atol=1e-12)


@pytest.mark.parametrize("seed", range(6))
def test_decoupled_law_matches_previous_code(seed):
    """The partitioned-IBVS path: 4 points + 2 scalar features setting vz and wz."""
    rng = np.random.default_rng(200 + seed)
    s, s_star, L, L_star = _setup(200 + seed)
    s = np.concatenate([s, rng.normal(size=2)])
    s_star = np.concatenate([s_star, rng.normal(size=2)])
    extra = rng.normal(size=(2, 6))
    L = np.vstack([L, extra])
    L_star = np.vstack([L_star, extra + 0.1])
    d = Decoupling(rows=(8, 9), columns=(2, 5), ratios=(1.3, -0.7))
    for interaction in ["current", "mean"]:
        for extra_kw in [dict(), dict(gain=AdaptiveGain(4.0, 0.4, 30.0), saturation=Saturation(0.01, 0.05)),
                         dict(inverse=DampedLeastSquares(0.05), continuity_mu=2.0)]:
            law = ServoLaw(interaction=interaction, **extra_kw)
            out = law.compute(s, s_star, L, L_star, decoupling=d, t=0.2)
            _assert_same(out, _previous_law(law, s, s_star, L, L_star, decoupling=d, t=0.2))
    with pytest.raises(ValueError):
        ServoLaw().compute(s, s_star, L, L_star, decoupling=d, de_dt=np.zeros(10))


@pytest.mark.parametrize("units", ["normalized", "pixels"])
@pytest.mark.parametrize("interaction", ["current", "desired", "mean"])
def test_point_ibvs_compute_matches_plain_numpy(units, interaction):
    """The whole PointIbvs.compute step (features, L, law) against the formulas written out."""
    rng = np.random.default_rng(5)
    cam = CameraIntrinsics(width=640, height=480, fx=800.0, fy=760.0, cx=319.5, cy=239.5)
    xy_star = rng.uniform(-0.2, 0.2, (4, 2))
    Z_star = rng.uniform(0.6, 0.9, 4)
    law = ServoLaw(interaction=interaction, gain=AdaptiveGain(4.0, 0.4, 30.0), saturation=Saturation(0.5, 1.0))
    task = PointIbvs(camera=cam, desired_xy=xy_star, desired_depth=Z_star, law=law, units=units)
    k = np.array([cam.fx, cam.fy]) if units == "pixels" else np.ones(2)

    def plain_L(xy, Z):
        rows = []
        for (x, y), z in zip(xy, Z):
            rows.append(k[0] * np.array([-1 / z, 0, x / z, x * y, -(1 + x * x), y]))
            rows.append(k[1] * np.array([0, -1 / z, y / z, 1 + y * y, -x * y, -x]))
        return np.array(rows)

    for _ in range(5):
        xy = xy_star + rng.uniform(-0.1, 0.1, (4, 2))
        Z = rng.uniform(0.5, 1.5, 4)
        out = task.compute(xy, Z)
        s, s_star = (xy * k).reshape(-1), (xy_star * k).reshape(-1)
        _assert_same(out, _reference(law, s, s_star, plain_L(xy, Z), plain_L(xy_star, Z_star)), rtol=1e-11)
        _assert_same(out, _previous_law(law, s, s_star, task.interaction_matrix(xy, Z), task.L_star))


def test_law_flags_follow_the_settings():
    """The per-step constants precomputed in __post_init__ and dataclasses.replace."""
    import dataclasses
    law = ServoLaw(interaction="mean", gain=ConstantGain(0.7))
    assert law.needs_current and law.needs_desired
    assert not ServoLaw(interaction="desired").needs_current
    assert not ServoLaw().needs_desired
    s, s_star, L, L_star = _setup(1)
    other = dataclasses.replace(law, interaction="current", gain=AdaptiveGain(4.0, 0.4, 30.0),
                                inverse=DampedLeastSquares(0.2))
    _assert_same(other.compute(s, s_star, L, L_star), _previous_law(other, s, s_star, L, L_star))
    assert law == ServoLaw(interaction="mean", gain=ConstantGain(0.7))
    assert "_mode" not in repr(law)
