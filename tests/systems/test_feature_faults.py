"""FeatureFaults (drake_vs.systems.feature_faults): seeded noise and an outlier, in pixels."""
import numpy as np
import pytest

from drake_vs.core.camera import CameraIntrinsics
from drake_vs.systems.feature_faults import FeatureFaults

CAM = CameraIntrinsics(640, 480, 800.0, 600.0, 319.5, 239.5)


def _out(system, s, t):
    ctx = system.CreateDefaultContext()
    ctx.SetTime(t)
    system.get_input_port().FixValue(ctx, s)
    return system.get_output_port().Eval(ctx).copy()


def test_outlier_and_noise_in_pixels_seeded_by_time():
    s = np.linspace(-0.1, 0.1, 8)
    out = _out(FeatureFaults(CAM, 4, outlier_point=1, outlier_px=(20.0, -6.0)), s, 0.3)
    np.testing.assert_allclose(out - s, [0, 0, 20 / 800, -6 / 600, 0, 0, 0, 0], atol=1e-15)
    noisy = FeatureFaults(CAM, 4, noise_px=1.0, seed=2)
    np.testing.assert_array_equal(_out(noisy, s, 0.3), _out(noisy, s, 0.3))
    d = np.array([_out(noisy, s, 0.04 * k) - s for k in range(500)])
    assert d[:, 0::2].std() * 800 == pytest.approx(1.0, rel=0.1)
    assert d[:, 1::2].std() * 600 == pytest.approx(1.0, rel=0.1)
    with pytest.raises(ValueError, match="outlier_point"):
        FeatureFaults(CAM, 4, outlier_point=4)
