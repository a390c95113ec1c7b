"""The detector extension point: a feature's class picks its measurement (nearest base class
first), a class and an analysis name are taken once, and the FeatureDetector measures a
feature through what is registered for it (else at the pose estimate)."""
import numpy as np
import pytest
from pydrake.math import RigidTransform

from drake_vs.core.camera import CameraIntrinsics
from drake_vs.core.features.base import Feature
from drake_vs.core.features.line import ImageLine
from drake_vs.core.features.three_d import ImagePoints, Point3dFeature
from drake_vs.perception import feature_measurement as fm
from drake_vs.systems.feature_detector import FeatureDetector, _Frame

SQUARE = np.array([[-0.1, -0.1, 0.0], [0.1, -0.1, 0.0], [0.1, 0.1, 0.0], [-0.1, 0.1, 0.0]])
CAMERA = CameraIntrinsics(640, 480, 800.0, 800.0, 319.5, 239.5)


class Centroid(Feature):
    name, size = "centroid", 2

    def measure(self, X_CO):
        p = X_CO.multiply(SQUARE.T).T
        return (p[:, :2] / p[:, 2:3]).mean(axis=0)


class Counting:
    """Measures a Centroid from a registered analysis that counts the frames it saw."""
    analyses = ("test_mean_grey",)

    def prepare(self, feature, object_points):
        return "state"

    def measure(self, feature, state, frame, X_CO, points, camera, gates):
        assert state == "state"
        return np.array([frame.analyses["test_mean_grey"], -1.0])


def test_builtin_measurements_and_the_pose_fallback():
    assert isinstance(fm.measurement_for(ImagePoints(SQUARE)), fm.PointsMeasurement)
    assert isinstance(fm.measurement_for(ImageLine(SQUARE[0], SQUARE[1])), fm.LineMeasurement)
    assert fm.measurement_for(Point3dFeature([0.0, 0.0, 0.0])) is None       # a pose measurement

    class MyLine(ImageLine):
        pass
    assert isinstance(fm.measurement_for(MyLine(SQUARE[0], SQUARE[1])), fm.LineMeasurement)


def test_a_registered_measurement_is_what_the_detector_uses():
    fm.register_analysis("test_mean_grey", lambda gray, camera: float(np.mean(gray)))
    fm.register_measurement(Centroid, Counting())
    with pytest.raises(ValueError, match="already has a measurement"):
        fm.register_measurement(Centroid, fm.LineMeasurement())
    with pytest.raises(ValueError, match="unknown image analyses"):
        fm.register_measurement(type("Other", (Feature,), {}), type("M", (), {"analyses": ("nope",)})())
    with pytest.raises(ValueError, match="is taken"):
        fm.register_analysis("lines", lambda gray, camera: None)
    detector = FeatureDetector([ImagePoints(SQUARE[[2, 0]]), Centroid(), Point3dFeature([0.0, 0.0, 0.0])],
                               CAMERA, SQUARE)
    image = np.full((480, 640, 4), 200, dtype=np.uint8)
    frame = _Frame(image, fm.analyse(image[..., 0], CAMERA, ["test_mean_grey"]))
    X_CO = RigidTransform([0.0, 0.0, 1.0])
    points = np.arange(8, dtype=float)
    s = detector.measure(frame, X_CO, points)
    np.testing.assert_allclose(s[:4], [4.0, 5.0, 0.0, 1.0])        # corners 2 and 0 of the detected points
    np.testing.assert_allclose(s[4:6], [200.0, -1.0])               # the registered measurement
    np.testing.assert_allclose(s[6:], [0.0, 0.0, 1.0])              # at the pose estimate
    with pytest.raises(ValueError, match="feature 0: an image point that is not one of the object points"):
        FeatureDetector([ImagePoints(SQUARE + 1.0)], CAMERA, SQUARE)
