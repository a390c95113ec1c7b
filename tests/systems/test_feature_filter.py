"""The FeatureFilter system in isolation: fixed inputs, Drake's Simulator, against the core filter."""
import numpy as np
import pytest
from pydrake.systems.analysis import Simulator

from drake_vs.core import se3
from drake_vs.core.feature_filter import FeatureKalmanFilter, FeatureLowPass, camera_feature_rate
from drake_vs.systems.feature_filter import FeatureFilter

T = 0.04
R = (1 / 800.0) ** 2
POINTS = np.array([[-0.05, -0.05, 0.0], [0.05, -0.05, 0.0], [0.05, 0.05, 0.0]])
TWIST = np.array([0.01, -0.02, 0.015, 0.05, -0.03, 0.08])


def _measurements(steps, seed=0):
    """Points (steps, 6) of a camera moving with TWIST and a target drifting in x, with noise;
    their depths (steps, 3)."""
    rng = np.random.default_rng(seed)
    X_CO = se3.pose([0.01, 0.02, 0.6], np.radians([2.0, -3.0, 10.0]))
    z, Z = [], []
    for k in range(steps):
        p = (POINTS + [0.02 * k * T, 0.0, 0.0]) @ X_CO.rotation().matrix().T + X_CO.translation()
        z.append((p[:, :2] / p[:, 2:]).ravel() + rng.normal(0, 1 / 800.0, 6))
        Z.append(p[:, 2])
        X_CO = se3.se3_exp(TWIST, T).inverse() @ X_CO
    return np.array(z), np.array(Z)


def _simulate(system, z, Z, visible, offset=0.0):
    """Fix the inputs of sample k, read the outputs at t_k, advance to t_{k+1} (the update at
    t_k runs at the start of that advance, with sample k's inputs)."""
    sim = Simulator(system)
    ctx = sim.get_mutable_context()
    system.GetInputPort("twist").FixValue(ctx, TWIST)
    out_s, out_rate = [], []
    for k in range(len(z)):
        system.GetInputPort("features").FixValue(ctx, z[k])
        system.GetInputPort("depths").FixValue(ctx, Z[k])
        system.GetInputPort("visible").FixValue(ctx, visible[k])
        if k == 0:
            sim.Initialize()
            if offset > 0:
                sim.AdvanceTo(offset)                     # no update before the first sample
        assert ctx.get_time() == pytest.approx(offset + k * T)
        out_s.append(system.GetOutputPort("features").Eval(ctx).copy())
        out_rate.append(system.GetOutputPort("target_rate").Eval(ctx).copy())
        sim.AdvanceTo(offset + (k + 1) * T)
    return np.array(out_s), np.array(out_rate)


def _core(filt, z, Z, visible):
    st, out_s, out_rate = filt.initial_state(z.shape[1]), [], []
    for k in range(len(z)):
        zk = np.where(np.repeat(visible[k] > 0.5, 2), z[k], np.nan)
        st = filt.update(st, zk)
        s, d = filt.outputs(st)
        out_s.append(s)
        out_rate.append(d)
        st = filt.predict(st, camera_feature_rate(s.reshape(-1, 2), Z[k], TWIST, T))
    return np.array(out_s), np.array(out_rate)


def test_ports_and_sizes():
    system = FeatureFilter(FeatureKalmanFilter(T, 1e-3, R), 3)
    assert [system.get_input_port(i).get_name() for i in range(system.num_input_ports())] == \
        ["features", "visible", "twist", "depths"]
    assert [system.get_output_port(i).get_name() for i in range(system.num_output_ports())] == \
        ["features", "target_rate"]
    assert system.GetInputPort("features").size() == 6 and system.GetInputPort("visible").size() == 3
    assert system.GetOutputPort("target_rate").size() == 6
    with pytest.raises(ValueError, match="at least one point"):
        FeatureFilter(FeatureKalmanFilter(T, 1e-3, R), 0)
    with pytest.raises(ValueError, match="offset"):
        FeatureFilter(FeatureKalmanFilter(T, 1e-3, R), 3, offset=-1.0)


@pytest.mark.parametrize("offset", [0.0, 0.015])
def test_kalman_system_matches_the_core_filter(offset):
    z, Z = _measurements(60)
    visible = np.ones((60, 3))
    visible[20:30, 1] = 0.0                                   # point 1 unseen for 10 samples
    kf = FeatureKalmanFilter(T, 1e-3, R, rate_std0=0.01)
    s, rate = _simulate(FeatureFilter(kf, 3, offset=offset), z, Z, visible, offset)
    s_ref, rate_ref = _core(kf, z, Z, visible)
    np.testing.assert_allclose(s, s_ref, rtol=0, atol=1e-12)
    np.testing.assert_allclose(rate, rate_ref, rtol=0, atol=1e-10)
    assert np.all(np.isfinite(s)) and np.all(np.isfinite(rate))
    # the target drifts at 20 mm/s in x: the estimate sees it (about 0.033 /s at 0.6 m), and it
    # is not the camera's motion (the camera's image rate is removed)
    assert 0.02 < rate[-1, 0] < 0.05 and np.abs(s[-1] - z[-1]).max() < 5e-3


def test_output_depends_on_this_sample_and_the_prior_only():
    """The twist and the depths act in the update (no direct feedthrough: no algebraic loop)."""
    system = FeatureFilter(FeatureKalmanFilter(T, 1e-3, R), 3)
    for out in ("features", "target_rate"):
        port = system.GetOutputPort(out).get_index()
        assert system.HasDirectFeedthrough(system.GetInputPort("features").get_index(), port)
        assert not system.HasDirectFeedthrough(system.GetInputPort("twist").get_index(), port)
        assert not system.HasDirectFeedthrough(system.GetInputPort("depths").get_index(), port)


def test_never_seen_point_is_nan_until_seen():
    z, Z = _measurements(5)
    visible = np.ones((5, 3))
    visible[:3, 2] = 0.0
    s, rate = _simulate(FeatureFilter(FeatureKalmanFilter(T, 1e-3, R), 3), z, Z, visible)
    assert np.isnan(s[:3, 4:]).all() and np.isfinite(s[:3, :4]).all()
    assert np.all(rate[:3, 4:] == 0.0)
    np.testing.assert_array_equal(s[3, 4:], z[3, 4:])          # initialised at its first sample


def test_low_pass_system():
    z, Z = _measurements(30)
    visible = np.ones((30, 3))
    lp = FeatureLowPass(T, 0.1, use_camera_motion=True)
    s, rate = _simulate(FeatureFilter(lp, 3), z, Z, visible)
    s_ref, _ = _core(lp, z, Z, visible)
    np.testing.assert_allclose(s, s_ref, atol=1e-12)
    assert np.all(rate == 0.0)
