"""Tracking a moving target (drake_vs.core.tracking): the goal moves with the target, the
pose error is against it, and the lag is the delay of the camera's path behind it."""
import math

import numpy as np
import pytest
from pydrake.math import RigidTransform, RotationMatrix

from drake_vs.core import tracking
from drake_vs.core.motion import TargetTrajectory

GOAL0 = RigidTransform(RotationMatrix.MakeXRotation(math.pi), [0.5, 0.0, 0.6])


def test_the_goal_translates_with_the_target_and_keeps_its_orientation():
    motion = TargetTrajectory(velocity=(0.02, -0.01, 0.0))
    t = np.array([0.0, 1.0, 2.5])
    goals = tracking.goal_poses(t, GOAL0, motion)
    for tk, X in zip(t, goals):
        np.testing.assert_allclose(X.translation(), GOAL0.translation() + [0.02 * tk, -0.01 * tk, 0.0])
        np.testing.assert_allclose(X.rotation().matrix(), GOAL0.rotation().matrix())
    dp, dr = tracking.pose_errors([GOAL0] * 3, goals)
    np.testing.assert_allclose(dp, math.hypot(0.02, 0.01) * t, rtol=1e-12, atol=1e-15)   # |v| t: its travel
    np.testing.assert_allclose(dr, 0.0, atol=1e-12)


@pytest.mark.parametrize("motion, tau", [
    (TargetTrajectory(velocity=(0.02, 0.0, 0.0)), 0.5),                               # ramp
    (TargetTrajectory(amplitude=(0.0, 0.05, 0.0), frequency_hz=0.4), 0.3),            # sine
    (TargetTrajectory(velocity=(0.0, 0.01, 0.0), amplitude=(0.03, 0.0, 0.0), frequency_hz=0.25), 0.0),
])
def test_the_lag_of_a_camera_that_follows_the_goal_late_is_that_delay(motion, tau):
    t = np.arange(0.0, 6.0, 1 / 30)
    p = tracking.target_positions(t - tau, GOAL0.translation(), motion)
    pix = np.full(t.size, 0.5)
    f = tracking.tracking_figures(t, pix, p, GOAL0, motion, window=2.0)
    assert f.lag == pytest.approx(tau, abs=1e-3)
    assert f.samples == 61 and f.pixel_error_rms == pytest.approx(0.5)
    expected = np.linalg.norm(p - tracking.target_positions(t, GOAL0.translation(), motion), axis=1)[-61:]
    assert f.position_error_rms == pytest.approx(math.sqrt(np.mean(expected ** 2)))
    assert f.position_error_max == pytest.approx(expected.max())


def test_a_still_target_has_no_lag_and_nan_samples_are_skipped():
    t = np.arange(0.0, 3.0, 0.04)
    p = np.tile(GOAL0.translation() + [0.001, 0.0, 0.0], (t.size, 1))
    pix = np.full(t.size, 2.0)
    pix[-1] = np.nan                                       # a dropped last frame
    f = tracking.tracking_figures(t, pix, p, GOAL0, None, window=1.0)
    assert f.lag is None and f.pixel_error_rms == pytest.approx(2.0)
    assert f.position_error_rms == pytest.approx(0.001)
    with pytest.raises(ValueError, match="window"):
        tracking.tracking_figures(t, pix, p, GOAL0, None, window=0.0)
