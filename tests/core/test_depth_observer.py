"""The inverse-depth observer on the exact projection of a moving camera (numpy simulation)."""
import numpy as np
import pytest

from drake_vs.core import se3
from drake_vs.core.depth_observer import DepthObserver
from drake_vs.core.features.point import point_interaction_matrix

P_C0 = np.array([[0.0, 0.0, 1.0], [0.2, -0.1, 1.2], [-0.15, 0.1, 0.8], [0.1, 0.15, 1.0]])


def _move(p_C, twist, T):
    """The static points in the camera frame after the camera moved by ``twist`` over T."""
    X = se3.se3_exp(twist, T).inverse()
    return p_C @ X.rotation().matrix().T + X.translation()


def _xy(p):
    return p[:, :2] / p[:, 2:3]


def test_converges_to_one_percent_while_translating():
    obs = DepthObserver()
    T, twist = 0.04, np.array([0.1, -0.05, 0.02, 0.05, -0.04, 0.1])
    p = P_C0.copy()
    state = obs.initial_state(_xy(p), 2.0 * p[:, 2])          # 100 % off at the start
    assert not obs.converged(state).any()
    claimed_at = np.full(4, -1)
    for k in range(40):
        q = _move(p, twist, T)
        state = obs.step(state, _xy(p), _xy(q), twist, T)
        p = q
        err = np.abs(obs.depth(state) / p[:, 2] - 1.0)
        ok = obs.converged(state)
        # a claim is never early: where it is made, the estimate is within 1 %
        assert np.all(err[ok] < 0.01), (k, err, ok)
        claimed_at[(claimed_at < 0) & ok] = k
        assert np.all(state["ray_motion"] > 0.05)
    assert np.all(np.abs(obs.depth(state) / p[:, 2] - 1.0) < 1e-3)
    assert np.all(obs.converged(state)) and np.all(claimed_at < 30)


def test_does_not_claim_convergence_translating_along_the_ray():
    """Forward motion along the optical axis: the centre point's ray (unobservable); the
    other points see the motion across their rays (x vz, y vz), which is observable."""
    obs = DepthObserver()
    T, twist = 0.04, np.array([0.0, 0.0, 0.1, 0.0, 0.0, 0.0])
    p = P_C0.copy()
    state = obs.initial_state(_xy(p), 2.0 * p[:, 2])
    for _ in range(60):
        q = _move(p, twist, T)
        state = obs.step(state, _xy(p), _xy(q), twist, T)
        p = q
    err = np.abs(obs.depth(state) / p[:, 2] - 1.0)
    assert state["ray_motion"][0] < 1e-12 and state["excitation"][0] == 0.0
    assert err[0] > 0.5                      # unobservable: the estimate is as wrong as it was
    ok = obs.converged(state)
    assert not ok[0]
    assert np.all(err[ok] < 0.01)            # a claim on the others is a true one


def test_closed_loop_ibvs_with_observed_depth():
    """IBVS whose interaction matrix uses the observer's depth, starting from 0.5x the true
    depths; the camera's own translation excites the observer, which is within 1 % while
    the camera still moves, and the servo converges."""
    obs = DepthObserver()
    T, lam = 0.04, 1.0
    X_CdC = se3.pose([0.08, -0.05, -0.15], [0.0, 0.0, 0.3])          # start offset from the goal
    p_star = P_C0 + [0.0, 0.0, 0.2]
    xy_star = _xy(p_star)
    X_CCd = X_CdC.inverse()
    p = p_star @ X_CCd.rotation().matrix().T + X_CCd.translation()
    state = obs.initial_state(_xy(p), 0.5 * p[:, 2])
    e0 = np.linalg.norm(_xy(p) - xy_star)
    within = None
    for k in range(150):
        xy = _xy(p)
        L = point_interaction_matrix(xy, obs.depth(state))
        e = (xy - xy_star).reshape(-1)
        twist = -lam * np.linalg.pinv(L) @ e
        q = _move(p, twist, T)
        state = obs.step(state, xy, _xy(q), twist, T)
        p = q
        err = np.abs(obs.depth(state) / p[:, 2] - 1.0)
        assert np.all(err[obs.converged(state)] < 0.01)
        if within is None and np.all(err < 0.01):
            within = (k, np.linalg.norm(twist[:3]))
    assert within is not None and within[1] > 1e-3          # reached while still translating
    assert np.linalg.norm(_xy(p) - xy_star) < 5e-3 * e0        # e^-(lambda t) = e^-6
    assert np.all(np.abs(obs.depth(state) / p[:, 2] - 1.0) < 0.01)


def test_stays_stable_with_fast_motion():
    obs = DepthObserver(substeps=1)          # the stability rule adds substeps
    T, twist = 0.1, np.array([1.5, 0.0, 0.0, 0.0, 0.0, 0.0])
    p = P_C0 + [0.0, 0.0, 1.0]
    state = obs.initial_state(_xy(p), 1.5 * p[:, 2])
    for _ in range(5):
        q = _move(p, twist, T)
        state = obs.step(state, _xy(p), _xy(q), twist, T)
        p = q
    np.testing.assert_allclose(obs.depth(state), p[:, 2], rtol=0.01)


def test_invalid_settings_are_refused():
    for kw in ({"gain": 0.0}, {"gamma": -1.0}, {"substeps": 0}, {"depth_range": (1.0, 0.5)},
               {"min_time_constants": 0.0}):
        with pytest.raises(ValueError):
            DepthObserver(**kw)
