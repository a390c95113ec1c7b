"""ImagePoseTask: PBVS on the pose an estimator reads from the image."""
import numpy as np
import pytest
from pydrake.math import RigidTransform, RollPitchYaw

from drake_vs.core.camera import CameraIntrinsics
from drake_vs.core.features.luminance import Luminance
from drake_vs.core.gain import ConstantGain
from drake_vs.core.image_pose_task import ImagePoseTask
from drake_vs.core.photometric import InvalidMeasurement
from drake_vs.core.se3 import theta_u
from drake_vs.core.task import ServoLaw


class _Fixed:
    """An estimator that reads nothing: it returns the pose it was given."""

    def __init__(self, X):
        self.X, self.regions = X, []

    def estimate(self, region):
        self.regions.append(region)
        return self.X, 0.004


def _task(X_C_Cd, form="cdtc", lam=0.7):
    cam = CameraIntrinsics(64, 48, 80.0, 80.0, 32.0, 24.0)
    desired = np.random.default_rng(0).uniform(0, 255, (48, 64))
    est = _Fixed(X_C_Cd)
    law = ServoLaw(interaction="current", gain=ConstantGain(lam))
    return ImagePoseTask(Luminance(cam, 5), desired, est, law, form=form), desired, est


def test_twist_is_pbvs_closed_form_on_the_estimated_pose():
    X_C_Cd = RigidTransform(RollPitchYaw(0.1, -0.05, 0.2), [0.03, -0.02, 0.05])
    task, desired, est = _task(X_C_Cd)
    image = desired + 3.0
    out = task.compute(image=image)
    X_Cd_C = X_C_Cd.inverse()
    R, t = X_Cd_C.rotation().matrix(), X_Cd_C.translation()
    # Chaumette & Hutchinson 2006, PBVS with s = (cd t c, theta u): v = -lambda R^T t, w = -lambda theta u
    np.testing.assert_allclose(out.twist[:3], -0.7 * R.T @ t, atol=1e-12)
    np.testing.assert_allclose(out.twist[3:], -0.7 * theta_u(X_Cd_C.rotation()), atol=1e-12)
    assert out.details["inference_ms"] == pytest.approx(4.0)
    assert out.details["image_error_rms"] == pytest.approx(3.0)
    assert est.regions[0].shape == (38, 54)


def test_zero_estimate_gives_zero_twist_and_flat_image_is_invalid():
    task, desired, _ = _task(RigidTransform())
    np.testing.assert_allclose(task.compute(image=desired).twist, 0.0, atol=1e-15)
    with pytest.raises(InvalidMeasurement, match="flat"):
        task.compute(image=np.full_like(desired, 100.0))
