"""AprilTag corner detector as a Drake system (camera images in, corner pixels and depths out)."""
from __future__ import annotations

import dataclasses
import math

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import BasicVector, LeafSystem, ValueProducer
from pydrake.systems.sensors import ImageDepth32F, ImageRgba8U

from drake_vs.core.noise import instant_rng
from drake_vs.perception.detection import Detection, detect_tag_corners, sample_depth


@dataclasses.dataclass(frozen=True)
class _Frame:
    """A cached detection and (a copy of) the colour image it was computed from."""

    image: np.ndarray | None
    detection: Detection                 # with this frame's injected faults
    raw: Detection | None = None         # as detected (the faults are drawn per capture time)
    time: float = math.nan               # the capture time the faults were drawn for


class TagDetector(LeafSystem):
    """Detects one tag36h11 marker in a camera image and reports its four corners.

    Inputs:

    * ``color_image`` (abstract ``ImageRgba8U``, ``width`` x ``height``): e.g. an
      RgbdSensor / RgbdSensorAsync ``color_image`` port.
    * ``depth_image`` (abstract ``ImageDepth32F``, metres, Z along the optical axis):
      optional -- unconnected means ``corner_depths`` is NaN.
    * ``image_time`` (vector, 1): capture time (s) of the images, e.g.
      RgbdSensorAsync's ``image_time``; NaN before the first frame, which the
      detector then treats as "no image".  Optional: unconnected (a synchronous
      RgbdSensor renders at the context time) means the capture time is the
      context time.
    * ``window`` (vector, 4): optional -- the part of the image the camera rendered (x0, y0,
      w, h px: a region of interest, e.g. FrameCapture's ``window``), searched alone (the
      rest is blank); unconnected: the whole image.

    Outputs (pixel coordinates in OpenCV's convention, the centre of the top-left
    pixel at (0, 0), as :class:`drake_vs.core.camera.CameraIntrinsics`; corner order
    that of ``cv2.aruco`` and :func:`drake_vs.perception.tag.tag_corners_O`: top-left,
    top-right, bottom-right, bottom-left of the upright marker, whose frame O has
    x right, y up, z out of the face):

    * ``corners`` (8): (u0, v0, ..., u3, v3) px; all NaN when not detected.
    * ``corner_valid`` (4): 1.0 for a detected corner at least 2 px inside the
      image, else 0.0.
    * ``corner_depths`` (4): depth Z (m) of each corner in the camera frame, from
      :func:`drake_vs.perception.detection.sample_depth`; NaN when not detected, no depth
      image, or no depth return near the corner.
    * ``capture_time`` (1): capture time (s) of the image these outputs describe;
      NaN only before the first image.  It stays the image's time when the tag is
      not found, so a consumer can tell "looked, not seen" from "no image yet".
    * ``detected`` (1): 1.0 when tag ``tag_id`` was decoded in this image, else 0.0.

    There is no memory: a frame without the tag gives ``detected = 0`` and NaN
    corners, never the previous frame's corners.  Detection runs once per new
    image: it is a cache entry depending only on ``color_image`` and
    ``image_time`` (depths additionally on ``depth_image``), so evaluating the
    outputs repeatedly, or at times between frames, does not re-detect.  Drake
    also invalidates that entry when RgbdSensorAsync's state changes at a capture
    time although its output image is unchanged; the entry therefore keeps a copy
    of the image it was computed from and, when the image is identical, keeps its
    result (a 640x480 comparison costs ~0.1 ms; detection ~3 ms).
    Corner refinement: :func:`drake_vs.perception.detection.detect_tag_corners` (``refine``).

    Fault injection (for testing robust laws and filters), each drawn from a generator
    seeded by ``seed`` and the capture time (in microseconds), so one frame always gets
    the same faults, whichever context or evaluation order asks for it:

    * ``corner_noise`` (px): standard deviation of Gaussian noise added to each detected
      corner coordinate (a detector's localisation error, independent of image noise);
    * ``dropout_rate``: the probability that a frame's detection is lost (as if the tag
      were not found), independently per frame;
    * ``outlier_corner`` / ``outlier_px``: that corner (0-3) is reported displaced by
      ``outlier_px`` (du, dv) pixels in every frame (a gross outlier).
    """

    def __init__(self, tag_id: int, width: int, height: int, refine: bool = True,
                 corner_noise: float = 0.0, seed: int = 0, dropout_rate: float = 0.0,
                 outlier_corner: int | None = None, outlier_px=(0.0, 0.0)):
        super().__init__()
        if int(width) != width or int(height) != height or width <= 0 or height <= 0:
            raise ValueError(f"image size must be positive whole pixels, got {width}x{height}")
        if not (math.isfinite(corner_noise) and corner_noise >= 0):
            raise ValueError(f"corner_noise must be a finite std >= 0 px, got {corner_noise}")
        if not (math.isfinite(dropout_rate) and 0 <= dropout_rate < 1):
            raise ValueError(f"dropout_rate must be in [0, 1), got {dropout_rate}")
        if outlier_corner is not None and outlier_corner not in range(4):
            raise ValueError(f"outlier_corner must be a corner index 0-3, got {outlier_corner}")
        self._corner_noise, self._seed = float(corner_noise), int(seed)
        self._dropout_rate = float(dropout_rate)
        self._outlier = (None if outlier_corner is None
                         else (int(outlier_corner), np.asarray(outlier_px, dtype=float).reshape(2)))
        self._has_faults = self._corner_noise > 0 or self._dropout_rate > 0 or self._outlier is not None
        self._tag_id = int(tag_id)
        self._width, self._height = int(width), int(height)
        self._refine = refine
        self._color = self.DeclareAbstractInputPort(
            "color_image", AbstractValue.Make(ImageRgba8U(self._width, self._height)))
        self._depth = self.DeclareAbstractInputPort(
            "depth_image", AbstractValue.Make(ImageDepth32F(self._width, self._height)))
        self._time = self.DeclareVectorInputPort("image_time", 1)
        # optional: the part of the image the camera rendered (x0, y0, w, h px), searched alone
        self._window = self.DeclareVectorInputPort("window", 4)

        def ticket(port):
            return self.input_port_ticket(port.get_index())

        new_object = AbstractValue.Make(object()).Clone
        self._detection = self.DeclareCacheEntry(
            "detection", ValueProducer(allocate=new_object, calc=self._CalcDetection),
            {ticket(self._color), ticket(self._time), ticket(self._window)})
        self._depths = self.DeclareCacheEntry(
            "corner_depths", ValueProducer(allocate=new_object, calc=self._CalcDepthsCache),
            {self._detection.ticket(), ticket(self._depth)})
        det = {self._detection.ticket()}
        self.DeclareVectorOutputPort("corners", 8, self._CalcCorners, det)
        self.DeclareVectorOutputPort("corner_valid", 4, self._CalcValid, det)
        self.DeclareVectorOutputPort("corner_depths", 4, self._CalcDepths, {self._depths.ticket()})
        self.DeclareVectorOutputPort("capture_time", 1, self._CalcCaptureTime,
                                     {ticket(self._time), self.time_ticket()})
        self.DeclareVectorOutputPort("detected", 1, self._CalcDetected, det)
        #: How many times detection actually ran, over all contexts (diagnostics, tests).
        self.num_detections_run = 0

    # --- accessors ----------------------------------------------------------
    @property
    def tag_id(self) -> int:
        return self._tag_id

    def get_color_image_input_port(self):
        return self._color

    def get_depth_image_input_port(self):
        return self._depth

    def get_image_time_input_port(self):
        return self._time

    def detection(self, context) -> Detection:
        """The (cached) :class:`drake_vs.perception.detection.Detection` for this context's image."""
        return self._detection.Eval(context).detection

    # --- calculations -------------------------------------------------------
    def _image_time(self, context) -> float:
        if not self._time.HasValue(context):
            return float(context.get_time())
        return float(self._time.Eval(context)[0])

    def _CalcDetection(self, context, value):
        none = Detection.not_found(self._tag_id)
        if self._time.HasValue(context) and math.isnan(self._time.Eval(context)[0]):
            value.set_value(_Frame(None, none))     # no frame captured yet
            return
        image = self._color.Eval(context)
        if image.width() == 0 or image.height() == 0:
            value.set_value(_Frame(None, none))
            return
        if (image.width(), image.height()) != (self._width, self._height):
            raise ValueError(f"TagDetector expects {self._width}x{self._height} images, got "
                             f"{image.width()}x{image.height()}")
        data = image.data
        prev = value.get_value()
        t = self._image_time(context)
        if isinstance(prev, _Frame) and prev.image is not None and np.array_equal(prev.image, data):
            if prev.time == t or not self._has_faults:
                return                              # same frame: keep the stored detection
            # the same image at a new capture time: the detection again, this frame's faults
            value.set_value(_Frame(prev.image, self._faulty(prev.raw, context), prev.raw, t))
            return
        self.num_detections_run += 1
        window = self._window.Eval(context) if self._window.HasValue(context) else None
        raw = detect_tag_corners(data, self._tag_id, refine=self._refine, window=window)
        value.set_value(_Frame(data.copy(), self._faulty(raw, context), raw, t))

    def _faulty(self, detection: Detection, context) -> Detection:
        """``detection`` with this frame's injected faults (see the class docstring)."""
        if not detection.found or not self._has_faults:
            return detection
        rng = instant_rng(self._seed, self._image_time(context))
        noise = rng.normal(0.0, 1.0, (4, 2))        # drawn first: the noise is the same with or
        drop = rng.uniform()                         # without the other faults
        if drop < self._dropout_rate:
            return Detection.not_found(self._tag_id, detection.num_other_markers)
        corners = detection.corners + self._corner_noise * noise
        if self._outlier is not None:
            corners = corners.copy()
            corners[self._outlier[0]] += self._outlier[1]
        return dataclasses.replace(detection, corners=corners)

    def _CalcDepthsCache(self, context, value):
        det = self.detection(context)
        depths = np.full(4, np.nan)
        if det.found and self._depth.HasValue(context):
            image = self._depth.Eval(context)
            if image.width() > 0 and image.height() > 0:
                depths = sample_depth(image.data, det.corners)
        value.set_value(depths)

    def _CalcCorners(self, context, output: BasicVector):
        output.SetFromVector(self.detection(context).corners.reshape(-1))

    def _CalcValid(self, context, output: BasicVector):
        output.SetFromVector(self.detection(context).valid.astype(float))

    def _CalcDepths(self, context, output: BasicVector):
        output.SetFromVector(self._depths.Eval(context))

    def _CalcCaptureTime(self, context, output: BasicVector):
        output.SetFromVector([self._image_time(context)])

    def _CalcDetected(self, context, output: BasicVector):
        output.SetFromVector([1.0 if self.detection(context).found else 0.0])


__all__ = ["TagDetector"]
