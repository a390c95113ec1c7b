"""The replay diagram: recorded frames through the scenario's perception and servo law, open loop::

    ImageSource ─color_image, image_time─> TagDetector ─corners─> PixelsToFeatures ─features─> servo law
      (the recording's frames,                                      │ visible         (AddServo: the scenario's
       periodic at their times)                                     v                  ServoConfig, sampled
                                                  PnpPoseEstimator ─X_CO─> PoseDepths   delay after each frame)
                                                  (measured depth: no depth image was recorded)
    ServoLogger (each servo sample): features, depths, visible, the law's twist and diagnostics, capture time

The camera does not move with the command (the images are what they were); the law runs on
the recording's camera (its calibration) at the recording's frame period.
"""
from __future__ import annotations

import dataclasses

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder, LeafSystem

from drake_vs.app import builders
from drake_vs.app.replay.sources import Recording
from drake_vs.app.scenario import ScenarioError
from drake_vs.diagrams.servo import AddOutlierRejection, AddServo, ConstantDepth, MeasuredDepth
from drake_vs.perception.tag import tag_corners_O
from drake_vs.systems import ServoLogger
from drake_vs.systems.feature_adapter import PixelsToFeatures
from drake_vs.systems.image_source import ImageSource
from drake_vs.systems.pose_estimator import PnpPoseEstimator
from drake_vs.systems.tag_detector import TagDetector


class PoseDepths(LeafSystem):
    """Depth Z (m, camera frame) of each object point at the estimated pose: input ``X_CO``
    (abstract RigidTransform) and ``valid`` (1); output ``depths`` (n; NaN when not valid)."""

    def __init__(self, object_points):
        super().__init__()
        self._P = np.asarray(object_points, dtype=float).reshape(-1, 3)
        self._X = self.DeclareAbstractInputPort("X_CO", AbstractValue.Make(RigidTransform()))
        self._valid = self.DeclareVectorInputPort("valid", 1)
        self.DeclareVectorOutputPort("depths", len(self._P), self._Calc, {self.all_input_ports_ticket()})

    def _Calc(self, context, output):
        if self._valid.Eval(context)[0] < 0.5:
            output.SetFromVector(np.full(len(self._P), np.nan))
            return
        X = self._X.Eval(context)
        output.SetFromVector((self._P @ X.rotation().matrix().T + X.translation())[:, 2])


@dataclasses.dataclass
class ReplayDiagram:
    diagram: object
    source: ImageSource
    detector: TagDetector
    controller: object
    logger: ServoLogger
    camera: object
    spec: object
    period: float
    offset: float                 # the first servo sample, s
    depth_source: str             # "pnp" (measured depth: from the tag's PnP pose) or "constant"
    delay: float                  # s from a frame's capture to the law's sample


def check_scenario(sc) -> None:
    """ScenarioError naming the key when the scenario's perception or law cannot run on recorded images."""
    if sc.target.tag is None:
        raise ScenarioError("target.tag: replay detects an AprilTag in the recorded images; the scenario has none")
    if sc.servo.scheme.textured:
        raise ScenarioError("servo.scheme: replay runs point laws on the tag's corners, not photometric VS")
    if builders.is_eye_to_hand(sc):
        raise ScenarioError("platform.eye_to_hand: replay is for a camera that carries the law (eye-in-hand)")
    s = sc.servo
    if s.feature_filter is not None:
        raise ScenarioError("servo.feature_filter: the filter predicts with the camera's motion, which a "
                            "replay does not have (open loop); replay without it")
    if not isinstance(s.depth, (MeasuredDepth, ConstantDepth)):
        raise ScenarioError(f"servo.depth: !{type(s.depth).__name__} estimates depth from the camera's motion, "
                            "which a replay does not have; use !MeasuredDepth (from PnP) or !ConstantDepth")
    if s.feedforward is not None:
        raise ScenarioError("servo.feedforward: replay has no target motion to feed forward; replay without it")
    if getattr(s, "camera_model", None) is not None:
        raise ScenarioError("servo.camera_model: replay's camera is the recording's calibration (the law reads "
                            "the pixels through it); remove servo.camera_model, or edit the calibration")


def build(sc, recording: Recording, delay: float) -> ReplayDiagram:
    """The replay diagram of scenario ``sc`` (checked by :func:`check_scenario`) on ``recording``;
    the law samples ``delay`` s after each frame's capture."""
    sc = builders.taught_goal(sc)
    spec = builders.make_servo_config(sc)
    for task in spec.tasks:
        extra = {"s", "joint_state", "position", "image", "depth_image"} & set(getattr(task, "inputs", ()))
        if extra:
            raise ScenarioError(f"servo.scheme: the law reads {', '.join(sorted(extra))}, which a replay of "
                                "images does not have")
    camera = recording.camera
    times = recording.times
    period = float(np.median(np.diff(times))) if len(times) > 1 else sc.servo_period
    grid = frame_grid(times, period)
    offset = grid + delay
    n = spec.num_points
    P_O = tag_corners_O(sc.target.tag.size)
    builder = DiagramBuilder()
    source = builder.AddNamedSystem("image_source", ImageSource(recording.frames, period, offset=grid))
    detector = builder.AddNamedSystem("tag_detector", TagDetector(sc.target.tag.id, camera.width, camera.height))
    for name in ("color_image", "image_time"):
        builder.Connect(source.GetOutputPort(name), detector.GetInputPort(name))
    adapter = builder.AddNamedSystem("pixels_to_features", PixelsToFeatures(camera, n))
    for name in ("corners", "corner_valid", "corner_depths"):
        builder.Connect(detector.GetOutputPort(name), adapter.GetInputPort(name))
    features, visible = adapter.GetOutputPort("features"), adapter.GetOutputPort("visible")
    rejection = AddOutlierRejection(builder, spec, P_O, features)
    if rejection is not None:
        features = rejection.GetOutputPort("features")
    depths = adapter.GetOutputPort("depths")
    if spec.depth.measured:        # no depth image: the corners' depths at the tag's PnP pose
        pnp = builder.AddNamedSystem("depth_pose", PnpPoseEstimator(camera, P_O))
        builder.Connect(features, pnp.GetInputPort("features"))
        builder.Connect(visible, pnp.GetInputPort("visible"))
        from_pose = builder.AddNamedSystem("pose_depths", PoseDepths(P_O))
        builder.Connect(pnp.GetOutputPort("X_CO"), from_pose.GetInputPort("X_CO"))
        builder.Connect(pnp.GetOutputPort("valid"), from_pose.GetInputPort("valid"))
        depths = from_pose.GetOutputPort("depths")
    parts = AddServo(builder, spec, period=period, offset=offset, camera=camera, object_points=P_O,
                     features=features, depths=depths, visible=visible)
    servo = parts.controller
    k = servo.GetOutputPort("diagnostics").size()
    logger = builder.AddNamedSystem("logger", ServoLogger(period, {
        "features": 2 * n, "depths": n, "visible": n, "twist": 6, "diagnostics": k, "capture_time": 1,
        "detected": 1}, offset=offset))
    for name, port in (("features", adapter.GetOutputPort("features")), ("depths", depths), ("visible", visible),
                       ("twist", servo.GetOutputPort("twist")), ("diagnostics", servo.GetOutputPort("diagnostics")),
                       ("capture_time", detector.GetOutputPort("capture_time")),
                       ("detected", detector.GetOutputPort("detected"))):
        builder.Connect(port, logger.GetInputPort(name))
    diagram = builder.Build()
    diagram.set_name("replay")
    return ReplayDiagram(diagram, source, detector, servo, logger, camera, spec, period, offset,
                         "pnp" if spec.depth.measured else "constant", delay)


def frame_grid(times: np.ndarray, period: float) -> float:
    """The first tick (s) of the frame grid (times[0] + k period, shifted by the frames' median
    phase): a first frame stamped off the grid (a recorder's first frame at its output time)
    leaves the grid on the others."""
    phase = np.mod(times - times[0] + 0.5 * period, period) - 0.5 * period
    return float(times[0] + np.median(phase))


def simulate(system: ReplayDiagram) -> dict[str, np.ndarray]:
    """Run the diagram to the last frame's servo sample; the logger's records."""
    simulator = Simulator(system.diagram)
    simulator.Initialize()
    times = system.source.times
    steps = int(round((times[-1] - frame_grid(times, system.period)) / system.period))
    simulator.AdvanceTo(system.offset + steps * system.period + 1e-9)
    context = system.logger.GetMyContextFromRoot(simulator.get_context())
    return system.logger.records(context)


__all__ = ["PoseDepths", "ReplayDiagram", "build", "check_scenario", "simulate"]
