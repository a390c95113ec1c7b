"""The free-flying-camera IBVS diagram: camera -> projector -> servo law -> camera.

    X_WC ──> PointFeatureProjector ──features/depths/visible──> ServoController
     ^                                                               │ twist
     └──────────────────── FreeFlyingCamera <────────────────────────┘

All three run at the servo period T; the command computed at t_k from the view
at t_k is applied over [t_k, t_k+1) (no delay), or, with ``servo.delay_steps`` = d,
over [t_k+d, t_k+d+1) through a Drake ``ZeroOrderHold`` (d = 1) or
``DiscreteTimeDelay`` (d - 1 steps: sampled at the camera's instants it adds one).  A ``ServoLogger`` records one
row per servo step.  Build with :func:`MakeFreeFlyingDiagram` from a
:class:`FreeFlyingSetup` and a :class:`drake_vs.diagrams.servo.ServoConfig`, simulate with
:func:`drake_vs.diagrams.simulation.simulate`.

The fused path.  When the configuration is one :func:`fusable` accepts (one stateless task of
the points and their depths -- point IBVS with any inverse, gain, interaction matrix,
continuity or saturation -- measured or constant depths, any ``delay_steps``, a moving or still
target; no faults, no law camera model, no outlier rejection, no feature filter, no predictor,
no feed-forward, no ``controller=``), the diagram is the one system
:class:`~drake_vs.systems.free_flying_loop.FreeFlyingServoLoop`, which runs the same math in
one Python call per event (about three times fewer calls per step); its log is the composed
diagram's, row for row.  ``MakeFreeFlyingDiagram(..., fused=False)`` builds the composed
diagram anyway (the systems above stay public for a user to compose).

Measured features.  A feature task measured on images (``!Features {measure: image}``)
gets the printed plate rendered at the camera's pose and a FeatureDetector between it and
the law (:mod:`drake_vs.diagrams.plate_view`); the projector still gives the logged points.
"""
from __future__ import annotations

import dataclasses
import typing

import numpy as np
from pydrake.math import RigidTransform
from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.systems.primitives import DiscreteTimeDelay, ZeroOrderHold

from drake_vs.core.camera import CameraIntrinsics
from drake_vs.diagrams.plate_view import AddPlateFeatureDetector, AddPlateView, MeasureGoalView
from drake_vs.diagrams.servo import (AddFeatureFilter, AddFeedforward, AddOutlierRejection, AddServo,
                                     ConstantDepth, EstimatedFeedforward, KalmanFeedforward, MeasuredDepth,
                                     ServoConfig)
from drake_vs.systems import FreeFlyingCamera, PointFeatureProjector, ServoLogger
from drake_vs.systems.compensation import SmithPredictor, TargetMotionEstimator
from drake_vs.systems.feature_adapter import ModelFeatures
from drake_vs.systems.feature_faults import FeatureFaults
from drake_vs.diagrams.station import PlateConfig
from drake_vs.systems.free_flying_loop import FreeFlyingServoLoop
from drake_vs.systems.pose_estimator import TruePose
from drake_vs.systems.servo_controller import ServoController


@dataclasses.dataclass
class FreeFlyingSetup:
    """The free-flying camera's world: intrinsics, initial pose X_WC0, the target's points
    in its frame O (n, 3, m), its pose X_WO and its motion (or None), the servo period T (s);
    ``faults``: keyword arguments of a :class:`~drake_vs.systems.feature_faults.FeatureFaults`
    the measured features go through (noise_px, outlier_point, outlier_px, seed), or None
    (the log keeps the true features).  ``law_camera``: the law's camera model when it is
    not the true ``camera`` (the measured features are the true pixels read through it), or
    None; ``goal_uv``: the target's points in the true image at the goal (n, 2) px, or None
    (the law's goal through the true camera).  ``plate``: target.plate, rendered and measured
    for a measured feature task (:mod:`drake_vs.diagrams.plate_view`), or None."""
    camera: CameraIntrinsics
    X_WC0: RigidTransform
    object_points: np.ndarray
    X_WO: RigidTransform
    period: float
    motion: object = None
    faults: dict | None = None
    law_camera: CameraIntrinsics | None = None
    goal_uv: np.ndarray | None = None
    #: the printed plate (a :class:`~drake_vs.diagrams.station.PlateConfig` in O) a measured
    #: feature task's regions are rendered and measured on, or None
    plate: PlateConfig | None = None

    @property
    def points_W(self) -> np.ndarray:
        R, p = self.X_WO.rotation().matrix(), self.X_WO.translation()
        return np.asarray(self.object_points, dtype=float) @ R.T + p


@dataclasses.dataclass
class FreeFlyingDiagram:
    """The built diagram and its parts.  On the fused path (``fused`` set) ``camera``,
    ``projector``, ``controller``, ``logger`` (and ``command_delay``, with a delay) are all
    the one :class:`~drake_vs.systems.free_flying_loop.FreeFlyingServoLoop`, which answers
    what callers ask of each."""
    diagram: Diagram
    camera: FreeFlyingCamera | FreeFlyingServoLoop
    projector: PointFeatureProjector | FreeFlyingServoLoop
    controller: ServoController | FreeFlyingServoLoop
    logger: ServoLogger | FreeFlyingServoLoop
    intrinsics: CameraIntrinsics
    desired_xy: np.ndarray
    period: float
    servo_offset: float = 0.0
    law_camera: CameraIntrinsics | None = None    # the law's model, when not the true camera
    goal_uv: np.ndarray | None = None             # true goal pixels (n, 2), when given
    #: the system ``command_delay`` that holds the commands between the law and the camera
    #: (ZeroOrderHold or DiscreteTimeDelay), or None without a delay
    command_delay: object = None
    #: the fused loop, when the diagram is that one system (else None)
    fused: FreeFlyingServoLoop | None = None
    #: on the fused path, builds the composed diagram of the same configuration (for its picture)
    composed: typing.Callable[[], "FreeFlyingDiagram"] | None = None
    #: the FeatureDetector of a measured feature task (on the rendered plate), or None
    feature_detector: object = None

    def picture_diagram(self) -> Diagram:
        """The diagram to draw for a reader: the composed one, also on the fused path (the
        same configuration, built for its picture; the run simulates the one system)."""
        return self.diagram if self.composed is None else self.composed().diagram

    @property
    def feature_camera(self) -> CameraIntrinsics:
        """The camera of the logged ``features`` (the projector's true view): the true one."""
        return self.intrinsics

    def delay_state(self, context) -> np.ndarray:
        """The commands the delay holds in the diagram's ``context``: 6 per delayed command
        (empty without a delay)."""
        if self.fused is not None:
            return self.fused.delay_state(self.fused.GetMyContextFromRoot(context))
        if self.command_delay is None:
            return np.zeros(0)
        return self.command_delay.GetMyContextFromRoot(context).get_discrete_state_vector().CopyToVector()

    def set_delay_state(self, context, held) -> None:
        """Set the commands the delay holds in the diagram's ``context`` (:meth:`delay_state`)."""
        if self.fused is not None:
            self.fused.set_delay_state(self.fused.GetMyMutableContextFromRoot(context), held)
            return
        if self.command_delay is None:
            if np.size(held):
                raise ValueError("the diagram has no command delay")
            return
        self.command_delay.GetMyMutableContextFromRoot(context).get_mutable_discrete_state_vector() \
            .SetFromVector(np.asarray(held, dtype=float))


def fusable(world: FreeFlyingSetup, servo: ServoConfig, controller=None) -> bool:
    """Whether :class:`~drake_vs.systems.free_flying_loop.FreeFlyingServoLoop` reproduces the
    composed diagram of this configuration: the scenario's own law (no ``controller``) with one
    stateless task that reads only the points and their depths (no switching, no pose), the
    depths measured or constant, and nothing between the projector and the law (no faults,
    no law camera model, no outlier rejection, no feature filter, no predictor, no
    feed-forward).  ``delay_steps`` and a target motion are covered."""
    if controller is not None or len(servo.tasks) != 1 or servo.switching is not None:
        return False
    task = servo.tasks[0]
    if (task.initial_state is not None or set(task.inputs) - {"xy", "Z"} or task.optional_inputs
            or servo.needs_pose):
        return False
    if world.faults or world.law_camera is not None:
        return False
    if (servo.outlier_threshold is not None or servo.feature_filter is not None or servo.predictor
            or servo.feedforward is not None):
        return False
    return type(servo.depth) in (MeasuredDepth, ConstantDepth) and servo.delay_steps >= 0


def _fused_diagram(world: FreeFlyingSetup, servo: ServoConfig) -> FreeFlyingDiagram:
    loop = FreeFlyingServoLoop(servo.tasks[0], world.camera, world.points_W, world.X_WC0, world.period,
                               desired_xy=servo.desired_xy, error_size=servo.error_size,
                               depth_values=None if servo.depth.measured else servo.depth_values,
                               delay_steps=servo.delay_steps, motion=world.motion)
    builder = DiagramBuilder()
    builder.AddNamedSystem("servo_loop", loop)
    diagram = builder.Build()
    diagram.set_name("free_flying_ibvs")
    return FreeFlyingDiagram(diagram, loop, loop, loop, loop, world.camera, servo.desired_xy, world.period,
                             law_camera=None, goal_uv=world.goal_uv,
                             command_delay=loop if servo.delay_steps > 0 else None, fused=loop,
                             composed=lambda: MakeFreeFlyingDiagram(world, servo, fused=False))


def MakeFreeFlyingDiagram(world: FreeFlyingSetup, servo: ServoConfig, *,
                          controller: ServoController | None = None, fused: bool | None = None) -> FreeFlyingDiagram:
    """Build the free-flying diagram; pass ``controller`` (a system with
    :class:`ServoController`'s ports and ``diagnostic_names()``) to swap the servo law.
    ``fused``: None builds the one-system loop when :func:`fusable` accepts the
    configuration, else the composed diagram; False always the composed one; True the
    loop (ValueError when it does not reproduce this configuration)."""
    if fused is None:
        fused = fusable(world, servo, controller)
    elif fused and not fusable(world, servo, controller):
        raise ValueError("the fused free-flying loop does not cover this configuration (see fusable)")
    if fused:
        return _fused_diagram(world, servo)
    T = world.period
    n = servo.num_points
    builder = DiagramBuilder()
    camera = builder.AddNamedSystem("camera", FreeFlyingCamera(T, world.X_WC0))
    projector = builder.AddNamedSystem(
        "projector", PointFeatureProjector(world.camera, world.points_W, world.motion))
    builder.Connect(camera.GetOutputPort("X_WC"), projector.GetInputPort("X_WC"))
    features = projector.GetOutputPort("features")
    if world.faults:
        faults = builder.AddNamedSystem("feature_faults", FeatureFaults(world.camera, n, **world.faults))
        builder.Connect(features, faults.get_input_port())
        features = faults.get_output_port()
    law_camera = world.law_camera or world.camera
    if world.law_camera is not None:
        model = builder.AddNamedSystem("model_features", ModelFeatures(world.camera, world.law_camera, n))
        builder.Connect(features, model.get_input_port())
        features = model.get_output_port()
    rejection = AddOutlierRejection(builder, servo, world.object_points, features)
    if rejection is not None:
        features = rejection.GetOutputPort("features")
    measured = features
    filt = AddFeatureFilter(builder, servo, offset=0.0, features=features,
                            visible=projector.GetOutputPort("visible"),
                            depths=projector.GetOutputPort("depths"))
    if filt is not None:
        features = filt.GetOutputPort("features")
    predictor = None
    if servo.predictor:
        predictor = builder.AddNamedSystem("predictor", SmithPredictor(n, T, max(1, servo.delay_steps)))
        builder.Connect(features, predictor.GetInputPort("features"))
        builder.Connect(projector.GetOutputPort("depths"), predictor.GetInputPort("depths"))
        features = predictor.GetOutputPort("features")
    parts = AddServo(builder, servo, period=T, offset=0.0, camera=law_camera,
                     object_points=world.object_points, features=features,
                     depths=projector.GetOutputPort("depths"), visible=projector.GetOutputPort("visible"),
                     X_WC=camera.GetOutputPort("X_WC"), X_WO=world.X_WO,
                     target_rate=projector.GetOutputPort("target_rate"), controller=controller)
    controller = parts.controller
    detector = _AddMeasuredFeatures(builder, world, servo, parts, camera, projector)
    twist = controller.GetOutputPort("twist")
    if predictor is not None:
        builder.Connect(twist, predictor.GetInputPort("twist"))
    d = servo.delay_steps
    applied = twist
    delay = None
    if d > 0:
        # The camera updates at the same instants as the delay's own state, and reads
        # its output before that update: a ZeroOrderHold delays by one sample, and
        # DiscreteTimeDelay(T, m) by m + 1 (measured: tests/app/test_latency.py).
        delay = builder.AddNamedSystem("command_delay", ZeroOrderHold(T, 6) if d == 1
                                       else DiscreteTimeDelay(T, d - 1, 6))
        builder.Connect(twist, delay.get_input_port())
        applied = delay.get_output_port()
    builder.Connect(applied, camera.GetInputPort("twist"))
    if filt is not None:
        builder.Connect(applied, filt.GetInputPort("twist"))     # the twist that moves the camera
    if isinstance(servo.feedforward, KalmanFeedforward):
        AddFeedforward(builder, servo, filt.GetOutputPort("target_rate"), controller)
    if isinstance(servo.feedforward, EstimatedFeedforward):
        estimator = builder.AddNamedSystem("target_motion_estimator", TargetMotionEstimator(
            n, T, servo.feedforward.filter))
        builder.Connect(measured, estimator.GetInputPort("features"))
        builder.Connect(projector.GetOutputPort("depths"), estimator.GetInputPort("depths"))
        builder.Connect(applied, estimator.GetInputPort("applied_twist"))
        AddFeedforward(builder, servo, estimator.get_output_port(), controller)
    logger = builder.AddNamedSystem("logger", ServoLogger(T, {
        "pose": 7, "twist": 6, "features": 2 * n, "depths": n, "visible": n,
        "diagnostics": controller.GetOutputPort("diagnostics").size()}))
    for name in ("features", "depths", "visible"):
        builder.Connect(projector.GetOutputPort(name), logger.GetInputPort(name))
    builder.Connect(twist, logger.GetInputPort("twist"))
    builder.Connect(controller.GetOutputPort("diagnostics"), logger.GetInputPort("diagnostics"))
    builder.Connect(camera.GetOutputPort("pose"), logger.GetInputPort("pose"))
    diagram = builder.Build()
    diagram.set_name("free_flying_ibvs")
    return FreeFlyingDiagram(diagram, camera, projector, controller, logger, world.camera,
                             servo.desired_xy, T, law_camera=world.law_camera, goal_uv=world.goal_uv,
                             command_delay=delay, feature_detector=detector)


def measured_task(servo: ServoConfig):
    """The servo's task that reads measured features (its ``inputs`` hold "s"), or None."""
    tasks = [t for t in servo.tasks if "s" in getattr(t, "inputs", ())]
    if tasks and len(servo.tasks) != 1:
        raise ValueError("a measured feature task runs alone (not within switching)")
    return tasks[0] if tasks else None


def _AddMeasuredFeatures(builder, world: FreeFlyingSetup, servo: ServoConfig, parts, camera, projector):
    """For a measured feature task: the plate rendered at the camera's pose and the features
    measured on it feeding the law (:mod:`drake_vs.diagrams.plate_view`); else None."""
    task = measured_task(servo)
    if task is None:
        return None
    if world.plate is None:
        raise ValueError("a measured feature task on the free-flying camera needs the printed plate (target.plate)")
    if world.motion is not None:
        raise ValueError("the printed plate is still: a measured feature task needs a still target")
    view = AddPlateView(builder, world.camera, world.plate, world.X_WO, camera.GetOutputPort("X_WC"))
    pose = parts.pose_estimator
    if pose is None:                    # the law needs no pose: the prediction from the true one
        pose = builder.AddNamedSystem("true_pose", TruePose(world.X_WO))
        builder.Connect(camera.GetOutputPort("X_WC"), pose.GetInputPort("X_WC"))
    detector = AddPlateFeatureDetector(builder, task, world.camera, world.object_points, view,
                                       X_CO=pose.GetOutputPort("X_CO"), pose_valid=pose.GetOutputPort("valid"),
                                       points=projector.GetOutputPort("features"), pixel=servo.pixel)
    controller = parts.controller
    builder.Connect(detector.GetOutputPort("features"), controller.GetInputPort("task_features"))
    if controller.HasInputPort("measurements"):
        builder.Connect(detector.GetOutputPort("measurements"), controller.GetInputPort("measurements"))
    return detector


def MeasureDesiredFeatures(world: FreeFlyingSetup, servo: ServoConfig, X_WC_goal: RigidTransform):
    """Teach by showing on the free-flying camera: (s*, measurements) of the measured task on
    the plate rendered at ``X_WC_goal`` (:func:`~drake_vs.diagrams.plate_view.MeasureGoalView`)."""
    task = measured_task(servo)
    if task is None or world.plate is None:
        raise ValueError("the goal view is measured for a measured feature task with target.plate")
    return MeasureGoalView(task, world.camera, world.plate, world.X_WO, X_WC_goal, world.object_points,
                           pixel=servo.pixel)


__all__ = ["FreeFlyingSetup", "FreeFlyingDiagram", "MakeFreeFlyingDiagram", "fusable", "measured_task",
           "MeasureDesiredFeatures"]
