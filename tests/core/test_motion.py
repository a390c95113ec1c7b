"""The target trajectory: offset and rate against their closed form and a finite difference."""
import math

import numpy as np
import pytest

from drake_vs.core.motion import TargetTrajectory


def test_offset_and_rate():
    m = TargetTrajectory((0.01, -0.02, 0.0), (0.03, 0.0, 0.01), 0.2)
    for t in (0.0, 0.7, 3.1):
        w = 2 * math.pi * 0.2
        np.testing.assert_allclose(m.offset(t), [0.01 * t + 0.03 * math.sin(w * t), -0.02 * t,
                                                 0.01 * math.sin(w * t)], atol=1e-15)
        h = 1e-6
        np.testing.assert_allclose(m.rate(t), (m.offset(t + h) - m.offset(t - h)) / (2 * h), atol=1e-8)
    assert TargetTrajectory.of(None) is None
    assert TargetTrajectory.of(m) is m


def test_from_a_config_block():
    class Block:
        velocity, amplitude, frequency_hz = [0.1, 0.0, 0.0], [0.0, 0.0, 0.0], 0.0
    m = TargetTrajectory.of(Block())
    assert m.offset(2.0) == pytest.approx([0.2, 0.0, 0.0])
