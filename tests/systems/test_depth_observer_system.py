"""DepthObserverSystem: the sampled core observer (same ports as the window estimator), its
outputs against the core observer stepped by hand on the exact projection of a translating
camera, the claim time, and the history break on an unseen sample."""
import numpy as np
import pytest

from drake_vs.core import se3
from drake_vs.core.depth_observer import DepthObserver
from drake_vs.systems.depth_observer import DepthObserverSystem

P_C0 = np.array([[0.0, 0.0, 1.0], [0.2, -0.1, 1.2], [-0.15, 0.1, 0.8], [0.1, 0.15, 1.0]])
T = 0.04
TWIST = np.array([0.1, -0.05, 0.02, 0.05, -0.04, 0.1])


def _move(p_C, twist, dt):
    X = se3.se3_exp(twist, dt).inverse()
    return p_C @ X.rotation().matrix().T + X.translation()


def _xy(p):
    return p[:, :2] / p[:, 2:3]


def _sample(system, context, p, twist, visible=True):
    system.GetInputPort("features").FixValue(context, _xy(p).reshape(-1))
    system.GetInputPort("visible").FixValue(context, np.full(len(p), 1.0 if visible else 0.0))
    system.GetInputPort("twist").FixValue(context, twist)
    depths = system.GetOutputPort("depths").Eval(context).copy()
    excitation = system.GetOutputPort("excitation").Eval(context).copy()
    context.SetDiscreteState(system.EvalUniquePeriodicDiscreteUpdate(context).get_vector().get_value().copy())
    context.SetTime(context.get_time() + T)
    return depths, excitation


def test_ports_and_bad_arguments():
    system = DepthObserverSystem(np.full(4, 2.0), T)
    assert [system.get_input_port(i).get_name() for i in range(3)] == ["features", "visible", "twist"]
    assert system.GetOutputPort("depths").size() == 4 and system.GetOutputPort("excitation").size() == 12
    for bad in (dict(initial=[1.0, -1.0], period=T), dict(initial=[1.0], period=0.0)):
        with pytest.raises(ValueError):
            DepthObserverSystem(**bad)


def test_matches_the_core_observer_and_claims_when_within_one_percent():
    obs = DepthObserver()
    system = DepthObserverSystem(2.0 * P_C0[:, 2], T, observer=obs)
    context = system.CreateDefaultContext()
    p = P_C0.copy()
    state = obs.initial_state(_xy(p), 2.0 * p[:, 2])
    prev = p
    claimed = np.full(4, np.nan)
    for k in range(40):
        depths, excitation = _sample(system, context, p, TWIST)
        if k > 0:
            state = obs.step(state, _xy(prev), _xy(p), TWIST, T)
        np.testing.assert_allclose(depths, obs.depth(state), rtol=1e-12)
        np.testing.assert_allclose(excitation[:4], state["excitation"], rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(excitation[8:], obs.converged(state).astype(float))
        err = np.abs(depths / p[:, 2] - 1.0)
        assert np.all(err[excitation[8:] > 0.5] < 0.01)       # no claim before 1 %
        claimed[np.isnan(claimed) & (excitation[8:] > 0.5)] = k * T
        prev, p = p, _move(p, TWIST, T)
    assert np.all(np.abs(depths / prev[:, 2] - 1.0) < 1e-3)
    report = system.report(context)
    assert report["converged"] == [True] * 4
    np.testing.assert_allclose(report["converged_at"], claimed, atol=1e-9)
    assert all(r > 0.05 for r in report["ray_motion"])


def test_an_unseen_sample_breaks_the_history_and_keeps_the_depth():
    system = DepthObserverSystem(np.full(4, 1.5), T)
    context = system.CreateDefaultContext()
    p = P_C0.copy()
    for _ in range(3):
        depths, _ = _sample(system, context, p, TWIST)
        p = _move(p, TWIST, T)
    depths, _ = _sample(system, context, p, TWIST)
    held, _ = _sample(system, context, _move(p, TWIST, T), np.zeros(6), visible=False)
    np.testing.assert_allclose(held, depths, rtol=1e-12)         # unseen: the last estimate held
    assert np.all(np.abs(depths / p[:, 2] - 1.0) > 1e-3)         # (not yet the truth: a real test)
    # the next seen sample restarts the image part from the measurement: no jump from the
    # motion made while unseen (the estimate is the one kept)
    after, _ = _sample(system, context, _move(_move(p, TWIST, T), TWIST, 5 * T), TWIST)
    np.testing.assert_allclose(after, held, rtol=1e-12)
