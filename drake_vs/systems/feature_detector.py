"""The measured features of a mixed-feature task, from camera images (ViSP's split: the
measurement -> feature step is its own system; the task stacks, the law is ServoLaw)."""
from __future__ import annotations

import dataclasses
import math

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform
from pydrake.systems.framework import BasicVector, LeafSystem, ValueProducer
from pydrake.systems.sensors import ImageRgba8U

from drake_vs.core.camera import CameraIntrinsics
from drake_vs.core.features.ellipse import ImageEllipse, ellipse_features_from_moments
from drake_vs.core.features.image_moments import MomentFeatures
from drake_vs.core.features.line import ImageLine
from drake_vs.core.features.three_d import ImagePoints
from drake_vs.perception.detection import to_gray
from drake_vs.perception.line_detection import detect_lines, match_lines
from drake_vs.perception.region_features import dark_regions, measure_region


@dataclasses.dataclass(frozen=True)
class _Frame:
    image: np.ndarray | None
    regions: object          # perception.region_features.DarkRegions, or None
    lines: list | None       # perception.line_detection.DetectedLine, or None


class FeatureDetector(LeafSystem):
    """Measures the features of a :class:`~drake_vs.core.feature_task.FeatureTask` on the
    camera's colour image, stacked in the task's order, normalised coordinates.

    .. code-block:: yaml

        name: feature_detector
        input_ports:
        - color_image   # abstract ImageRgba8U, width x height
        - image_time    # 1, capture time (s); NaN before the first frame (optional)
        - X_CO          # abstract RigidTransform: the pose estimate (PnP of the tag), the
                        #   prediction each measurement is matched to
        - pose_valid    # 1, 1.0 when X_CO is usable
        - points        # 2n, the tag corners' normalised image points (NaN when unseen)
        output_ports:
        - features      # m = the task's size, the measured stacked features (NaN: not measured)
        - valid         # 1, 1.0 when every feature was measured

    Per feature (in the task's order):

    * :class:`ImagePoints` of some of the tag corners (``object_points``, the points the
      ``points`` input holds): those entries of ``points``;
    * :class:`ImageLine`: :func:`~drake_vs.perception.line_detection.detect_lines` on the
      image, matched to the line the pose predicts
      (:func:`~drake_vs.perception.line_detection.match_lines`, gates ``line_gates``);
    * :class:`ImageEllipse` (a dark disc) and :class:`MomentFeatures` (a dark polygon): the
      dark region nearest the predicted centroid with about the predicted area
      (:func:`~drake_vs.perception.region_features.measure_region`), its grey-level moments
      -> the features;
    * any other (3D features: theta u, a translation, a 3D point): evaluated at the pose
      estimate (they are pose measurements).

    Without a valid pose (or a frame) every entry is NaN.  The image's segmentation and
    line detection run once per new image (a cache entry on ``color_image`` and
    ``image_time`` that keeps a copy of its image, as :class:`TagDetector` does); matching
    runs when the pose or points change.
    """

    def __init__(self, features, camera: CameraIntrinsics, object_points, *, region_gate: float = 0.05,
                 line_gates: dict | None = None):
        super().__init__()
        self._features = list(features)
        self._camera = camera
        self._object_points = np.asarray(object_points, dtype=float).reshape(-1, 3)
        n = self._object_points.shape[0]
        self._sizes = [int(f.size) for f in self._features]
        self._m = int(sum(self._sizes))
        self._region_gate = float(region_gate)
        self._line_gates = dict(line_gates or {})
        self._point_index = {}
        for k, f in enumerate(self._features):
            if isinstance(f, ImagePoints):
                idx = []
                for p in f.points_O:
                    d = np.linalg.norm(self._object_points - p, axis=1)
                    if not d.min() < 1e-9:
                        raise ValueError(f"feature {k}: an image point that is not one of the object points")
                    idx.append(int(d.argmin()))
                self._point_index[k] = np.array(idx)
        self._needs_lines = any(isinstance(f, ImageLine) for f in self._features)
        self._needs_regions = any(isinstance(f, (ImageEllipse, MomentFeatures)) for f in self._features)
        W, H = camera.width, camera.height
        self._color = self.DeclareAbstractInputPort("color_image", AbstractValue.Make(ImageRgba8U(W, H)))
        self._time = self.DeclareVectorInputPort("image_time", 1)
        self._X_CO = self.DeclareAbstractInputPort("X_CO", AbstractValue.Make(RigidTransform()))
        self._pose_valid = self.DeclareVectorInputPort("pose_valid", 1)
        self._points = self.DeclareVectorInputPort("points", 2 * n)

        def ticket(port):
            return self.input_port_ticket(port.get_index())

        new_object = AbstractValue.Make(object()).Clone
        self._frame = self.DeclareCacheEntry(
            "frame", ValueProducer(allocate=new_object, calc=self._CalcFrame),
            {ticket(self._color), ticket(self._time)})
        self._measured = self.DeclareCacheEntry(
            "measured", ValueProducer(allocate=new_object, calc=self._CalcMeasured),
            {self._frame.ticket(), ticket(self._X_CO), ticket(self._pose_valid), ticket(self._points)})
        self.DeclareVectorOutputPort("features", self._m, self._CalcFeatures, {self._measured.ticket()})
        self.DeclareVectorOutputPort("valid", 1, self._CalcValid, {self._measured.ticket()})
        #: How many images were segmented, over all contexts (diagnostics, tests).
        self.num_frames_run = 0

    @property
    def size(self) -> int:
        return self._m

    def _CalcFrame(self, context, value):
        if self._time.HasValue(context) and math.isnan(self._time.Eval(context)[0]):
            value.set_value(_Frame(None, None, None))
            return
        image = self._color.Eval(context)
        if image.width() == 0 or image.height() == 0:
            value.set_value(_Frame(None, None, None))
            return
        data = image.data
        prev = value.get_value()
        if isinstance(prev, _Frame) and prev.image is not None and np.array_equal(prev.image, data):
            return
        self.num_frames_run += 1
        gray = to_gray(data)
        regions = dark_regions(gray) if self._needs_regions else None
        lines = detect_lines(gray, self._camera) if self._needs_lines else None
        value.set_value(_Frame(data.copy(), regions, lines))

    def measure(self, frame: _Frame, X_CO: RigidTransform | None, points: np.ndarray) -> np.ndarray:
        """The stacked measured features (NaN where not measured)."""
        out = np.full(self._m, np.nan)
        if frame.image is None or X_CO is None:
            return out
        start = 0
        for k, f in enumerate(self._features):
            size = self._sizes[k]
            try:
                s = self._measure_one(k, f, frame, X_CO, points)
            except ValueError:
                s = None
            if s is not None:
                out[start:start + size] = s
            start += size
        return out

    def _measure_one(self, k, f, frame, X_CO, points):
        cam = self._camera
        if isinstance(f, ImagePoints):
            return points.reshape(-1, 2)[self._point_index[k]].reshape(-1)
        if isinstance(f, ImageLine):
            s, index = match_lines(frame.lines, [f.measure(X_CO)], **self._line_gates)
            return None if index[0] < 0 else s[0]
        if isinstance(f, ImageEllipse):
            p = f.measure(X_CO)
            area = 4.0 * math.pi * math.sqrt(max(p[2] * p[4] - p[3] ** 2, 0.0))
            M = measure_region(None, cam, p[:2], area, regions=frame.regions, max_distance=self._region_gate)
            return None if M is None else ellipse_features_from_moments(M)
        if isinstance(f, MomentFeatures):
            P = f.region_moments(X_CO, order=3)
            M = measure_region(None, cam, (P.xg, P.yg), P.a, regions=frame.regions,
                               max_distance=self._region_gate)
            return None if M is None else f.value_from_moments(M)
        return f.measure(X_CO)

    def _CalcMeasured(self, context, value):
        frame = self._frame.Eval(context)
        pose_ok = self._pose_valid.HasValue(context) and self._pose_valid.Eval(context)[0] > 0.5
        X_CO = self._X_CO.Eval(context) if pose_ok else None
        points = (self._points.Eval(context) if self._points.HasValue(context)
                  else np.full(self._points.size(), np.nan))
        value.set_value(self.measure(frame, X_CO, np.asarray(points, dtype=float)))

    def _CalcFeatures(self, context, output: BasicVector):
        output.SetFromVector(self._measured.Eval(context))

    def _CalcValid(self, context, output: BasicVector):
        output.SetFromVector([1.0 if np.isfinite(self._measured.Eval(context)).all() else 0.0])


__all__ = ["FeatureDetector"]
