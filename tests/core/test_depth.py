"""Depth from feature motion, on exact synthetic motion."""
import numpy as np
import pytest

from drake_vs.core import se3
from drake_vs.core.depth import DepthPolicy, estimate_depth


def _simulate_points(p_C, twist, dt, steps):
    """Normalised coordinates and depths of fixed points seen by a camera moving at ``twist``."""
    X = se3.se3_exp(twist, dt).inverse()
    xy, Z = [], []
    p = p_C.copy()
    for _ in range(steps + 1):
        xy.append(p[:, :2] / p[:, 2:3])
        Z.append(p[:, 2].copy())
        p = p @ X.rotation().matrix().T + X.translation()
    return np.array(xy), np.array(Z)


@pytest.mark.parametrize("window", [1, 3, 5])
def test_estimate_recovers_depth_when_translating(window):
    rng = np.random.default_rng(0)
    p_C = np.column_stack([rng.uniform(-0.3, 0.3, (4, 2)), rng.uniform(0.6, 1.2, 4)])
    twist = np.array([0.05, -0.03, 0.02, 0.05, -0.04, 0.1])
    dt = 0.04
    xy, Z = _simulate_points(p_C, twist, dt, window)
    est = estimate_depth(xy, np.tile(twist, (window, 1)), dt, previous=np.full(4, 5.0))
    np.testing.assert_allclose(est, Z[-1], rtol=0.01)


def test_estimate_keeps_previous_without_translation():
    p_C = np.array([[0.1, 0.0, 1.0], [0.0, 0.1, 1.0], [-0.1, 0.0, 1.0]])
    twist = np.array([0.0, 0.0, 0.0, 0.1, 0.0, 0.0])   # pure rotation: depth unobservable
    xy, _ = _simulate_points(p_C, twist, 0.04, 3)
    prev = np.array([0.7, 0.8, 0.9])
    np.testing.assert_allclose(estimate_depth(xy, np.tile(twist, (3, 1)), 0.04, prev), prev)


def test_policy_validation():
    assert DepthPolicy(mode="constant").needs_desired_depth
    assert not DepthPolicy(mode="constant", value=1.0).needs_desired_depth
    with pytest.raises(ValueError):
        DepthPolicy(mode="guess")
    with pytest.raises(ValueError):
        DepthPolicy(mode="constant", value=-1.0)
