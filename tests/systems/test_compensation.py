"""Moving targets and latency compensation: feed-forward and the Smith-style predictor."""

import numpy as np
import pytest

from drake_vs.app import scenario as S
from drake_vs.app import runner
from drake_vs.core import se3
from drake_vs.core.camera import CameraIntrinsics
from drake_vs.app.scenario import Motion, load_scenario
from drake_vs.systems import PointFeatureProjector

from support import scenario_path

pytestmark = pytest.mark.slow     # whole-diagram runs


@pytest.fixture
def moving():
    return load_scenario(scenario_path("moving_target.yaml"))


def _steady_error(sc):
    r = runner.run(scenario=sc)
    return float(np.mean(r.log["pixel_error_norm"][-100:])), r


def test_target_rate_is_the_time_derivative_of_the_projection():
    cam = CameraIntrinsics(640, 480, 800.0, 800.0, 319.5, 239.5)
    p = np.array([[0.1, -0.05, 0.8], [-0.2, 0.1, 1.1], [0.0, 0.2, 0.9]])
    motion = Motion(velocity=[0.03, -0.02, 0.05], amplitude=[0.01, 0.02, 0.0], frequency_hz=0.7)
    proj = PointFeatureProjector(cam, p, motion)
    ctx = proj.CreateDefaultContext()
    proj.GetInputPort("X_WC").FixValue(ctx, se3.pose([0.01, 0.02, -0.1], [0.1, -0.05, 0.2]))
    t, h = 0.3, 1e-6
    ctx.SetTime(t)
    rate = proj.GetOutputPort("target_rate").Eval(ctx)
    ctx.SetTime(t + h)
    plus = proj.GetOutputPort("features").Eval(ctx)
    ctx.SetTime(t - h)
    minus = proj.GetOutputPort("features").Eval(ctx)
    np.testing.assert_allclose(rate, (plus - minus) / (2 * h), rtol=1e-6, atol=1e-9)


@pytest.mark.parametrize("mode", [S.GivenFeedforward(), S.EstimatedFeedforward()])
def test_feedforward_cuts_constant_velocity_tracking_error_tenfold(moving, mode):
    plain, r0 = _steady_error(moving)
    assert plain > 10.0                              # IBVS lags a moving target (~ v / lambda)
    moving.servo.feedforward = mode
    ff, r1 = _steady_error(moving)
    assert ff * 10 < plain, (plain, ff)
    assert r1.summary["converged"]
    # the pose error is against the goal that moved with the target (the target travelled
    # 0.02 m/s x 16 s = 319 mm).  Per step the camera closes lambda T of the gap, so a
    # ramp v t is followed at a distance d with lambda T d = v T: a lag d / v = 1 / lambda
    assert r0.summary["tracking"]["lag"] == pytest.approx(1 / moving.servo.gain.value, rel=0.01)
    assert r1.summary["final_position_error"] < 2e-3
    assert r1.summary["tracking"]["position_error_rms"] < 2e-3


def test_feedforward_on_a_sinusoidal_target(moving):
    moving.target.motion = Motion(velocity=[0.0, 0.0, 0.0], amplitude=[0.03, 0.02, 0.0], frequency_hz=0.2)
    plain, _ = _steady_error(moving)
    moving.servo.feedforward = S.GivenFeedforward()
    given, _ = _steady_error(moving)
    moving.servo.feedforward = S.EstimatedFeedforward()
    estimated, _ = _steady_error(moving)
    assert given * 10 < plain
    assert estimated < 0.5 * plain                   # the estimate lags: it helps, less


@pytest.mark.parametrize("d, g", [(2, 0.8), (3, 0.6)])
def test_predictor_stabilises_a_gain_the_delayed_loop_cannot_take(d, g):
    sc = load_scenario(scenario_path("latency_free_flying.yaml"))
    sc.platform.delay_steps = d
    sc.servo.gain = type(sc.servo.gain)(value=g / sc.platform.period)              # above 2 sin(pi / (2 (2d + 1)))
    sc.stop.stop_at_threshold = False
    sc.stop.max_steps = 300
    plain = runner.run(scenario=sc)
    assert not plain.summary["converged"]
    sc.platform.predictor = True
    pred = runner.run(scenario=sc)
    assert pred.summary["converged"], pred.summary["message"]
    assert pred.log["pixel_error_norm"][-1] < 1e-6 * pred.log["pixel_error_norm"][0] + 1e-9


def test_the_kalman_filters_target_rate_is_a_feedforward(moving):
    """servo.feedforward: !KalmanFeedforward -- the feature filter's own estimate of the
    target's image motion (its rate state) replaces the alpha filter."""
    plain, _ = _steady_error(moving)
    moving.servo.feature_filter = S.Kalman(q=1e-3, noise_px=0.1)
    moving.servo.feedforward = S.KalmanFeedforward()
    ff, r = _steady_error(moving)
    assert ff * 10 < plain, (plain, ff)
    assert r.summary["converged"] and r.summary["tracking"]["lag"] < 0.05
    moving.servo.feature_filter = None
    with pytest.raises(ValueError, match="Kalman"):
        S.validate(moving)
