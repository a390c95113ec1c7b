"""Measuring a task's features on a camera image: one measurement per kind of feature,
registered by the feature's class (the detector extension point).

A frame is analysed once by the image analyses the task's measurements need
(:data:`ANALYSES`: ``regions``, the dark regions of
:func:`~drake_vs.perception.region_features.dark_regions`; ``lines``, the segments of
:func:`~drake_vs.perception.line_detection.detect_lines`); each feature is then measured from
that analysis and the prediction of the pose estimate X_CO (cMo), in normalised coordinates.
A feature whose class has no registered measurement is evaluated at the pose estimate (the
3D features are pose measurements).  The built-in measurements:

* :class:`~drake_vs.core.features.three_d.ImagePoints`: its entries of the tag corners'
  detected points (the ``points`` the detector is given);
* :class:`~drake_vs.core.features.point_moments.PointMomentFeatures`: the discrete moments
  of its entries of those points;
* :class:`~drake_vs.core.features.line.ImageLine`: the detected line that matches the
  predicted one (:func:`~drake_vs.perception.line_detection.match_lines`);
* :class:`~drake_vs.core.features.ellipse.ImageEllipse` (a dark disc),
  :class:`~drake_vs.core.features.sphere.ImageSphere` (a black ball) and
  :class:`~drake_vs.core.features.image_moments.MomentFeatures` (a dark polygon): the dark
  region nearest the predicted centroid with about the predicted area
  (:func:`~drake_vs.perception.region_features.measure_region`), its grey-level moments
  (``gates.pixel``: how a pixel counts in them, ``square`` or ``point``,
  :data:`~drake_vs.core.features.image_moments.PIXEL_MODELS`).  A polygon's measurement
  also hands on the region's moments (:class:`Measured`): order 4 when the feature takes
  its interaction matrix from the measured moments (``interaction_moments: measured``),
  and for a goal area taken from the desired image.

A plugin measures its own feature by :func:`register_measurement` (and, if it needs another
analysis of the frame, :func:`register_analysis`).
"""
from __future__ import annotations

import dataclasses
import math
import typing

import numpy as np
from pydrake.math import RigidTransform

from drake_vs.core.camera import CameraIntrinsics
from drake_vs.core.features.base import Feature
from drake_vs.core.features.ellipse import ImageEllipse, ellipse_features_from_moments
from drake_vs.core.features.image_moments import MomentFeatures
from drake_vs.core.features.line import ImageLine
from drake_vs.core.features.point_moments import PointMomentFeatures
from drake_vs.core.features.sphere import ImageSphere
from drake_vs.core.features.three_d import ImagePoints
from drake_vs.perception.line_detection import detect_lines, match_lines
from drake_vs.perception.region_features import dark_regions, measure_region


@dataclasses.dataclass(frozen=True)
class Gates:
    """How far a measurement may be from its prediction: ``region`` (normalised distance of
    a region's centroid), ``lines`` (keyword arguments of
    :func:`~drake_vs.perception.line_detection.match_lines`)."""
    region: float = 0.05
    lines: dict = dataclasses.field(default_factory=dict)
    #: how a pixel counts in a region's moments (``square`` | ``point``)
    pixel: str = "square"


@dataclasses.dataclass(frozen=True)
class Measured:
    """A measurement's value with what else it measured for the feature (``data``, e.g. a
    region's :class:`~drake_vs.core.features.image_moments.RegionMoments`), which the task
    may use for the feature's interaction matrix and the detector reports per feature."""
    value: np.ndarray
    data: object = None


@dataclasses.dataclass(frozen=True)
class Frame:
    """One camera frame as the measurements see it: ``analyses`` name -> the analysis's
    result (only the analyses the task needs)."""
    analyses: dict


class Measurement(typing.Protocol):
    """How one kind of feature is measured on a frame."""
    #: the names of the :data:`ANALYSES` it reads
    analyses: tuple[str, ...]

    def prepare(self, feature: Feature, object_points: np.ndarray):
        """Per-feature state made once (e.g. which object points it holds); raise
        ValueError when the feature cannot be measured with these object points."""

    def measure(self, feature: Feature, state, frame: Frame, X_CO: RigidTransform, points: np.ndarray,
                camera: CameraIntrinsics, gates: Gates) -> np.ndarray | Measured | None:
        """The feature's value (``feature.size``,) (or a :class:`Measured` holding it), or
        None when it is not found."""


#: the analyses of a frame (grey image, camera) -> result, by name
ANALYSES: dict[str, typing.Callable] = {
    "regions": lambda gray, camera: dark_regions(gray),
    "lines": lambda gray, camera: detect_lines(gray, camera),
}
_MEASUREMENTS: dict[type, Measurement] = {}


def register_analysis(name: str, analyse: typing.Callable) -> None:
    """Add an analysis ``analyse(gray, camera) -> result`` that measurements may read as
    ``frame.analyses[name]``; a name is taken once."""
    if name in ANALYSES and ANALYSES[name] is not analyse:
        raise ValueError(f"the image analysis {name!r} is taken")
    ANALYSES[name] = analyse


def register_measurement(feature_class: type, measurement: Measurement) -> None:
    """Measure the features of ``feature_class`` (and its subclasses) with ``measurement``."""
    unknown = [a for a in measurement.analyses if a not in ANALYSES]
    if unknown:
        raise ValueError(f"{feature_class.__name__}: unknown image analyses {unknown} (known: {sorted(ANALYSES)})")
    old = _MEASUREMENTS.get(feature_class)
    if old is not None and old is not measurement:
        raise ValueError(f"{feature_class.__name__} already has a measurement ({type(old).__name__})")
    _MEASUREMENTS[feature_class] = measurement


def measurement_for(feature: Feature) -> Measurement | None:
    """The measurement registered for the feature's class (or the nearest base class), or
    None: the feature is evaluated at the pose estimate."""
    for cls in type(feature).__mro__:
        if cls in _MEASUREMENTS:
            return _MEASUREMENTS[cls]
    return None


def analyse(gray: np.ndarray, camera: CameraIntrinsics, names) -> Frame:
    """The frame with the named analyses of the grey image ``gray``."""
    return Frame({name: ANALYSES[name](gray, camera) for name in sorted(set(names))})


# --- the built-in measurements ------------------------------------------------------------------

class PointsMeasurement:
    """:class:`ImagePoints`: its entries of the tag corners' detected points."""
    analyses = ()

    def prepare(self, feature, object_points):
        idx = []
        for p in feature.points_O:
            d = np.linalg.norm(object_points - p, axis=1)
            if not d.min() < 1e-9:
                raise ValueError("an image point that is not one of the object points")
            idx.append(int(d.argmin()))
        return np.array(idx)

    def measure(self, feature, state, frame, X_CO, points, camera, gates):
        return points.reshape(-1, 2)[state].reshape(-1)


class PointMomentsMeasurement(PointsMeasurement):
    """:class:`PointMomentFeatures`: the discrete moments of its points' entries of the
    detected points (which must be object points, as for :class:`PointsMeasurement`)."""

    def measure(self, feature, state, frame, X_CO, points, camera, gates):
        xy = points.reshape(-1, 2)[state]
        return None if not np.all(np.isfinite(xy)) else feature.value_from_points(xy)


class LineMeasurement:
    """:class:`ImageLine`: the detected line matched to the predicted one."""
    analyses = ("lines",)

    def prepare(self, feature, object_points):
        return None

    def measure(self, feature, state, frame, X_CO, points, camera, gates):
        s, index = match_lines(frame.analyses["lines"], [feature.measure(X_CO)], **gates.lines)
        return None if index[0] < 0 else s[0]


class EllipseMeasurement:
    """:class:`ImageEllipse` (a dark disc) and :class:`ImageSphere` (a black ball): the dark
    region's moments -> (xg, yg, n20, n11, n02)."""
    analyses = ("regions",)

    def prepare(self, feature, object_points):
        return None

    def measure(self, feature, state, frame, X_CO, points, camera, gates):
        p = feature.measure(X_CO)
        area = 4.0 * math.pi * math.sqrt(max(p[2] * p[4] - p[3] ** 2, 0.0))
        M = measure_region(None, camera, p[:2], area, regions=frame.analyses["regions"], max_distance=gates.region,
                           pixel=gates.pixel)
        return None if M is None else ellipse_features_from_moments(M)


class MomentsMeasurement:
    """:class:`MomentFeatures`: the dark polygon's region moments -> its features."""
    analyses = ("regions",)

    def prepare(self, feature, object_points):
        return None

    def measure(self, feature, state, frame, X_CO, points, camera, gates):
        P = feature.region_moments(X_CO, order=3)
        order = 4 if feature.interaction_moments == "measured" else 3
        M = measure_region(None, camera, (P.xg, P.yg), P.a, regions=frame.analyses["regions"],
                           max_distance=gates.region, pixel=gates.pixel, order=order)
        return None if M is None else Measured(feature.value_from_moments(M), M)


register_measurement(ImagePoints, PointsMeasurement())
register_measurement(ImageLine, LineMeasurement())
register_measurement(PointMomentFeatures, PointMomentsMeasurement())
register_measurement(ImageEllipse, EllipseMeasurement())
register_measurement(ImageSphere, EllipseMeasurement())     # the ball's image: the same region features
register_measurement(MomentFeatures, MomentsMeasurement())

__all__ = ["Gates", "Measured", "Frame", "Measurement", "ANALYSES", "register_analysis", "register_measurement",
           "measurement_for", "analyse", "PointsMeasurement", "PointMomentsMeasurement", "LineMeasurement", "EllipseMeasurement",
           "MomentsMeasurement"]
