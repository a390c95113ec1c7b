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
from drake_vs.perception.detection import to_gray
from drake_vs.perception.feature_measurement import Frame, Gates, Measured, analyse, measurement_for


@dataclasses.dataclass(frozen=True)
class _Frame:
    image: np.ndarray | None
    frame: Frame | None      # the analyses the task's measurements read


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
        - measurements  # abstract tuple, per feature what its measurement measured beyond
                        #   the value (a region's moments), or None

    Each feature (in the task's order) is measured by the measurement registered for its
    class (:mod:`drake_vs.perception.feature_measurement`: the tag's corners for image
    points, the matched detected line, the dark region of a disc or polygon), or, without
    one, evaluated at the pose estimate (3D features: theta u, a translation, a 3D point).

    Without a valid pose (or a frame) every entry is NaN.  The image analyses the
    measurements need (segmentation, line detection) run once per new image (a cache entry on ``color_image`` and
    ``image_time`` that keeps a copy of its image, as :class:`TagDetector` does); matching
    runs when the pose or points change.
    """

    def __init__(self, features, camera: CameraIntrinsics, object_points, *, region_gate: float = 0.05,
                 line_gates: dict | None = None, pixel: str = "square"):
        super().__init__()
        self._features = list(features)
        self._camera = camera
        self._object_points = np.asarray(object_points, dtype=float).reshape(-1, 3)
        n = self._object_points.shape[0]
        self._sizes = [int(f.size) for f in self._features]
        self._m = int(sum(self._sizes))
        self._measurements = [measurement_for(f) for f in self._features]
        self._states = []
        for k, (f, m) in enumerate(zip(self._features, self._measurements)):
            try:
                self._states.append(None if m is None else m.prepare(f, self._object_points))
            except ValueError as ex:
                raise ValueError(f"feature {k}: {ex}") from None
        self._analyses = sorted({a for m in self._measurements if m is not None for a in m.analyses})
        self._gates = Gates(region=float(region_gate), lines=dict(line_gates or {}), pixel=pixel)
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
        self.DeclareAbstractOutputPort("measurements", lambda: AbstractValue.Make((None,) * len(self._features)),
                                       self._CalcMeasurements, {self._measured.ticket()})
        #: How many images were segmented, over all contexts (diagnostics, tests).
        self.num_frames_run = 0

    @property
    def size(self) -> int:
        return self._m

    def _CalcFrame(self, context, value):
        if self._time.HasValue(context) and math.isnan(self._time.Eval(context)[0]):
            value.set_value(_Frame(None, None))
            return
        image = self._color.Eval(context)
        if image.width() == 0 or image.height() == 0:
            value.set_value(_Frame(None, None))
            return
        data = image.data
        prev = value.get_value()
        if isinstance(prev, _Frame) and prev.image is not None and np.array_equal(prev.image, data):
            return
        self.num_frames_run += 1
        value.set_value(_Frame(data.copy(), analyse(to_gray(data), self._camera, self._analyses)))

    def measure(self, frame: _Frame, X_CO: RigidTransform | None, points: np.ndarray) -> np.ndarray:
        """The stacked measured features (NaN where not measured)."""
        return self.measure_with_data(frame, X_CO, points)[0]

    def measure_with_data(self, frame: _Frame, X_CO: RigidTransform | None, points: np.ndarray):
        """(the stacked measured features (NaN where not measured), per feature what its
        measurement measured beyond the value or None)."""
        out = np.full(self._m, np.nan)
        data = [None] * len(self._features)
        if frame.image is None or X_CO is None:
            return out, tuple(data)
        start = 0
        for k, f in enumerate(self._features):
            size = self._sizes[k]
            try:
                s = self._measure_one(k, f, frame, X_CO, points)
            except ValueError:
                s = None
            if isinstance(s, Measured):
                s, data[k] = s.value, s.data
            if s is not None:
                out[start:start + size] = s
            start += size
        return out, tuple(data)

    def _measure_one(self, k, f, frame, X_CO, points):
        m = self._measurements[k]
        if m is None:
            return f.measure(X_CO)
        return m.measure(f, self._states[k], frame.frame, X_CO, points, self._camera, self._gates)

    def _CalcMeasured(self, context, value):
        frame = self._frame.Eval(context)
        pose_ok = self._pose_valid.HasValue(context) and self._pose_valid.Eval(context)[0] > 0.5
        X_CO = self._X_CO.Eval(context) if pose_ok else None
        points = (self._points.Eval(context) if self._points.HasValue(context)
                  else np.full(self._points.size(), np.nan))
        value.set_value(self.measure_with_data(frame, X_CO, np.asarray(points, dtype=float)))

    def _CalcFeatures(self, context, output: BasicVector):
        output.SetFromVector(self._measured.Eval(context)[0])

    def _CalcValid(self, context, output: BasicVector):
        output.SetFromVector([1.0 if np.isfinite(self._measured.Eval(context)[0]).all() else 0.0])

    def measured_all(self, context):
        """(features, measurements) in ``context`` (e.g. of a goal view), ValueError unless
        every feature was measured."""
        s, data = self._measured.Eval(context)
        if not np.all(np.isfinite(s)):
            raise ValueError(f"the goal view does not show every feature (measured: {np.round(s, 6).tolist()})")
        return np.array(s), data

    def _CalcMeasurements(self, context, value):
        value.set_value(self._measured.Eval(context)[1])


__all__ = ["FeatureDetector"]
