"""The eye-in-hand robot diagram: a 1 kHz arm, a 30 Hz RGB-D camera on its flange,
AprilTag detection, IBVS at the camera rate, and the 1 kHz joint loop::

    FrameCapture (renders through SceneGraph) ─color, depth, image_time─> TagDetector ─corners─> PixelsToFeatures
        (30 Hz: capture at offset + k/fps,                                 │ features, depths, visible
         output output_delay later)                                        v
                                                          ServoController (sampled at the camera
                                                          rate, processing_delay after each frame)
                                                                           │ twist, valid, capture time
    MultibodyPlant (1 ms) <─ joint controller <─ JointVelocityIntegrator <─ JointVelocityResolver
        (arm, camera mount,     (inverse dynamics   (q_d within limits,      (Jacobian DLS or DiffIK,
         table, tag)             or PD + gravity)    C++ primitives)          once per servo sample)
                   CommandTimeout (samples the servo, holds, times out) ─> HandEyeTransform ─^ flange twist

Build with :func:`MakeEyeInHandDiagram`; ``drake_vs.app.runner.run`` simulates and writes
the results.  Every piece is a named subsystem: swap one by passing it in.
"""
from __future__ import annotations

import dataclasses

import numpy as np
from pydrake.geometry import MeshcatVisualizer, MeshcatVisualizerParams
from pydrake.math import RigidTransform
from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource, Demultiplexer, ZeroOrderHold

from drake_vs.core.camera import CameraIntrinsics
from drake_vs.core.constrained import JointModel
from drake_vs.diagrams.servo import (AddFeatureFilter, AddFeedforward, AddOutlierRejection, AddServo,
                                     KalmanFeedforward, ServoConfig)
from drake_vs.diagrams.station import MakeStation, RobotConfig, Station, TagConfig
from drake_vs.systems import PointFeatureProjector, ServoLogger
from drake_vs.systems.servo_controller import ServoController
from drake_vs.systems.feature_adapter import PixelsToFeatures
from drake_vs.systems.feature_detector import FeatureDetector
from drake_vs.systems.frame_capture import FrameCapture
from drake_vs.systems.frame_recorder import FrameRecorder, FrameRecording
from drake_vs.systems.latency_probe import LatencyProbe
from drake_vs.systems.limit_monitor import JointLimitMonitor
from drake_vs.systems.pose_estimator import PnpPoseEstimator
from drake_vs.systems.robot_loop import (CommandTimeout, HandEyeTransform, JointVelocityIntegrator,
                                         JointVelocityResolver)
from drake_vs.systems.robot_state import FramePose
from drake_vs.systems.tag_detector import TagDetector
from drake_vs.perception.tag import tag_corners_O



#: the share of the joint acceleration limit the desired state may use (see the integrator)
DESIRED_ACCELERATION_SHARE = 0.75


@dataclasses.dataclass
class ArmLoop:
    """The arm's servo-side loop: camera twist -> joint velocities by ``resolution``
    (``dls``: damped least squares with ``damping`` and, with more than 6 joints,
    null-space centering at ``centering_gain`` 1/s; ``diffik``: Drake's differential IK
    with ``acceleration_limit`` rad/s^2 or None), and ``command_timeout`` (s) without a
    fresh detection before the command has decayed to zero; ``resolution_rate`` below."""
    resolution: str = "dls"
    damping: float = 0.01
    centering_gain: float = 1.0
    acceleration_limit: float | None = None
    command_timeout: float = 0.2
    #: when the resolution runs: ``servo``, once per servo command, from the arm's state
    #: sampled at the servo's instant (joint velocities held until the next command: no
    #: Python at the joint loop's rate); ``joint_loop``, at every joint-loop tick from the
    #: current state (the flange twist held instead; Python at 1 kHz)
    resolution_rate: str = "servo"


@dataclasses.dataclass
class EyeInHandSetup:
    """The eye-in-hand world, built from a scenario by :mod:`drake_vs.app.builders`.

    ``sensor``: the camera's timing and noise (fps, capture_offset, output_delay,
    processing_delay in s; image_noise in grey levels, depth_noise in m, corner_noise in
    px, noise_seed, dropouts [[start, end], ...] s, roi_margin px or None).  ``robot``: the :class:`ArmLoop`; ``robot_config``: the station's arm (model file,
    flange frame, camera mount, joint controller, plant period).  ``X_EC_estimate``: the
    hand-eye transform the law uses.  The tag (``tag_id``, ``tag_size`` m) is at X_WO,
    moving with ``motion`` (or None).
    """
    camera: CameraIntrinsics
    sensor: object
    robot: ArmLoop
    robot_config: RobotConfig
    q0: np.ndarray
    tag_id: int
    tag_size: float
    X_WO: RigidTransform
    X_EC_estimate: RigidTransform
    motion: object = None
    add_camera: object = None         # a replacement camera (see MakeStation), or None
    occluders: tuple = ()             # boxes hiding part of the scene (see MakeStation)
    plate: object = None              # a station.PlateConfig printed beside the tag, or None
    law_camera: CameraIntrinsics = None   # the law's camera model when not ``camera`` (the true one)
    goal_uv: np.ndarray = None        # the tag corners in the true image at the goal (4, 2) px, or None


@dataclasses.dataclass
class EyeInHandDiagram:
    diagram: Diagram
    plant: MultibodyPlant
    control_plant: MultibodyPlant     # the arm alone: Jacobians, kinematics, gravity
    arm: object                       # ModelInstanceIndex
    sensor: FrameCapture
    detector: TagDetector
    controller: ServoController
    safety: CommandTimeout
    integrator: JointVelocityIntegrator
    camera_pose: FramePose            # ground truth X_WC from the arm state
    logger: ServoLogger
    intrinsics: CameraIntrinsics
    desired_xy: np.ndarray
    period: float                     # servo (camera) period, s
    servo_offset: float               # first servo sample time, s
    q0: np.ndarray
    X_WO: RigidTransform
    station: Station = None
    limit_monitor: JointLimitMonitor = None
    meshcat: object = None
    visualizer: object = None
    probe: object = None              # LatencyProbe: measured capture -> arm latency
    frame_recorder: FrameRecorder = None   # the camera's frames and corners (record_frames), or None
    feature_detector: object = None   # FeatureDetector of a measured feature task, or None
    law_camera: CameraIntrinsics = None   # the law's camera model (the logged features' camera), or None
    goal_uv: np.ndarray = None        # true goal pixels (n, 2), or None

    @property
    def simulator_config(self):
        """The station's :attr:`~drake_vs.diagrams.station.Station.simulator_config` (None:
        the simulator's default integrator)."""
        return None if self.station is None else self.station.simulator_config

    @property
    def feature_camera(self) -> CameraIntrinsics:
        """The camera that turns the logged ``features`` (the detections as the law reads
        them) back into pixels: the law's model."""
        return self.law_camera or self.intrinsics


def ConnectTagDetector(builder, station: Station, detector: TagDetector) -> None:
    """The station's camera into ``detector`` (images, capture time, the rendered window),
    and the detected corners back as the camera's region-of-interest hint (a replacement
    camera may have no window)."""
    for name in ("color_image", "depth_image", "image_time"):
        builder.Connect(station.GetOutputPort(name), detector.GetInputPort(name))
    if "window" in station.ports:
        builder.Connect(station.GetOutputPort("window"), detector.GetInputPort("window"))
    if "roi_hint" in station.ports:
        builder.Connect(detector.GetOutputPort("corners"), station.GetInputPort("roi_hint"))


def servo_offset(sensor) -> float:
    """Time of the first servo sample: capture offset + output delay + processing delay."""
    return sensor.capture_offset + sensor.output_delay + sensor.processing_delay


def MakeEyeInHandDiagram(world: EyeInHandSetup, servo: ServoConfig, *, meshcat=None,
                         controller: ServoController | None = None,
                         latency_probe: bool = False,
                         record_frames: FrameRecording | None = None) -> EyeInHandDiagram:
    """Build the eye-in-hand diagram of ``world`` with the servo ``servo``.

    ``meshcat``: a ``pydrake.geometry.Meshcat`` to visualise in (and record), or None.
    ``controller``: a replacement servo law with :class:`ServoController`'s ports.
    ``latency_probe``: add a :class:`LatencyProbe` (1 kHz) measuring capture-to-arm latency.
    ``record_frames``: add a :class:`FrameRecorder` keeping the camera's frames and the detected
    corners at the servo times (off by default; it does not change the simulation).
    """
    sensor = world.sensor
    T = 1.0 / sensor.fps
    offset = servo_offset(sensor)
    camera = world.camera
    n = servo.num_points
    X_WO = world.X_WO

    builder = DiagramBuilder()
    station = MakeStation(builder, world.robot_config, world.q0, camera, sensor,
                          tag=TagConfig(world.tag_id, world.tag_size), X_WO=X_WO,
                          target_motion=world.motion, add_camera=world.add_camera,
                          occluders=world.occluders, plate=world.plate)
    plant, control_plant, arm = station.plant, station.control_plant, station.arm
    q0 = station.q0
    rgbd = station.capture
    detector = builder.AddNamedSystem("tag_detector", TagDetector(
        world.tag_id, camera.width, camera.height,
        corner_noise=sensor.corner_noise, seed=sensor.noise_seed, dropout_rate=sensor.dropout_rate,
        outlier_corner=sensor.outlier_corner, outlier_px=sensor.outlier_px))
    ConnectTagDetector(builder, station, detector)
    law_camera = world.law_camera or camera        # the law reads the pixels through its model
    adapter = builder.AddNamedSystem("pixels_to_features", PixelsToFeatures(law_camera, n))
    for name in ("corners", "corner_valid", "corner_depths"):
        builder.Connect(detector.GetOutputPort(name), adapter.GetInputPort(name))
    # ground truth: the true image of the corners from the camera pose of the arm state
    camera_pose = station.camera_pose
    p_WP = tag_corners_O(world.tag_size) @ X_WO.rotation().matrix().T + X_WO.translation()
    truth = builder.AddNamedSystem("true_features", PointFeatureProjector(camera, p_WP, world.motion))
    builder.Connect(station.GetOutputPort("X_WC"), truth.GetInputPort("X_WC"))
    features = adapter.GetOutputPort("features")
    rejection = AddOutlierRejection(builder, servo, tag_corners_O(world.tag_size), features)
    if rejection is not None:
        features = rejection.GetOutputPort("features")
    filt = AddFeatureFilter(builder, servo, offset=offset, features=features,
                            visible=adapter.GetOutputPort("visible"), depths=adapter.GetOutputPort("depths"))
    if filt is not None:
        features = filt.GetOutputPort("features")
    parts = AddServo(builder, servo, period=T, offset=offset, camera=law_camera,
                     object_points=tag_corners_O(world.tag_size), features=features,
                     depths=adapter.GetOutputPort("depths"), visible=adapter.GetOutputPort("visible"),
                     target_rate=truth.GetOutputPort("target_rate"), controller=controller)
    servo_sys = parts.controller
    feature_detector = AddFeatureDetector(builder, servo, parts, station, law_camera,
                                          tag_corners_O(world.tag_size), features,
                                          adapter.GetOutputPort("visible"))
    if isinstance(servo.feedforward, KalmanFeedforward):
        AddFeedforward(builder, servo, filt.GetOutputPort("target_rate"), servo_sys)

    # the command is sampled at the servo times (processing_delay after each frame)
    # by the safety layer, which holds it and lets it decay without fresh detections
    # a law commanding joint velocities (a joint-space task: the uncalibrated Broyden one)
    # bypasses the hand-eye transform and the resolver, and reads the joint positions at each
    # image's capture time (a replacement controller may not say: then it commands a twist)
    joint_space = bool(getattr(servo_sys, "joint_space", False))
    safety, integrator, monitor = AddArmLoop(builder, world, station, servo_sys.GetOutputPort("twist"),
                                             servo_sys.GetOutputPort("valid"),
                                             detector.GetOutputPort("capture_time"), T, offset,
                                             joint_space=joint_space)
    if joint_space and servo_sys.HasInputPort("position"):
        AddCapturedJointPositions(builder, station, servo_sys.GetInputPort("position"), T,
                                  sensor.capture_offset)
    # the command reaches the arm output_delay + processing_delay after the capture and ramps
    # in over the next period (CommandTimeout): it finds the joints about half a period later
    BindJointModel(builder, world, servo, station, servo_sys, T, sensor.capture_offset,
                   latency=sensor.output_delay + sensor.processing_delay + 0.5 * T)
    if filt is not None:      # the command the arm tracks (held, or decaying without detections)
        builder.Connect(safety.GetOutputPort("twist"), filt.GetInputPort("twist"))

    # logging, once per servo step
    out = AddRobotOutputs(builder, station=station, period=T, offset=offset, n=n, adapter=adapter,
                          truth=truth, detector=detector, servo_sys=servo_sys, safety=safety,
                          integrator=integrator, pose=camera_pose.GetOutputPort("pose"),
                          plant_period=world.robot_config.plant_period, camera=camera,
                          latency_probe=latency_probe, record_frames=record_frames, meshcat=meshcat)
    logger, probe, recorder, visualizer = out.logger, out.probe, out.recorder, out.visualizer
    if joint_space:           # no camera twist is commanded: the log's twist columns are empty
        none = builder.AddNamedSystem("no_camera_twist", ConstantVectorSource(np.full(6, np.nan)))
        builder.Connect(none.get_output_port(), logger.GetInputPort("command"))
        builder.Connect(none.get_output_port(), logger.GetInputPort("twist"))
    else:
        builder.Connect(safety.GetOutputPort("twist"), logger.GetInputPort("command"))
        builder.Connect(servo_sys.GetOutputPort("twist"), logger.GetInputPort("twist"))

    diagram = builder.Build()
    diagram.set_name("eye_in_hand_ibvs")
    return EyeInHandDiagram(diagram=diagram, plant=plant, control_plant=control_plant, arm=arm,
                            sensor=rgbd, detector=detector, controller=servo_sys, safety=safety,
                            integrator=integrator, camera_pose=camera_pose, logger=logger,
                            intrinsics=camera, desired_xy=servo.desired_xy, period=T, servo_offset=offset, q0=q0, X_WO=X_WO,
                            meshcat=meshcat, visualizer=visualizer, probe=probe, station=station,
                            limit_monitor=monitor, frame_recorder=recorder,
                            feature_detector=feature_detector, law_camera=world.law_camera,
                            goal_uv=world.goal_uv)


def AddArmLoop(builder, world: EyeInHandSetup, station: Station, twist, valid, capture_time, T: float,
               offset: float, twist_transform=None, joint_space: bool = False):
    """The arm side of every eye-in-hand diagram: the safety layer (samples the servo's
    ``twist`` / ``valid`` at the servo times, holds the command and lets it decay without
    fresh images, a step per servo period; ``capture_time`` of the image the command came
    from), the hand-eye transform (the estimated X_EC), joint velocities by the resolver
    (once per servo sample, or at every tick: ``resolution_rate``), their integration into
    the desired state within the limits, and the 1 kHz limit monitor (C++ at 1 kHz).  Returns
    (safety, integrator, monitor).  ``twist_transform``: a system replacing the hand-eye
    transform (ports ``camera_twist`` -> ``flange_twist``, and ``state``, the arm's, if it
    has one; e.g. the eye-to-hand diagram's), added as ``hand_eye``.  ``joint_space``: the
    servo's command is joint velocities (nq): no hand-eye transform and no resolver, the
    held command goes straight to the integrator."""
    r = world.robot
    plant, control_plant, arm = station.plant, station.control_plant, station.arm
    safety = builder.AddNamedSystem("command_timeout", CommandTimeout(
        timeout=r.command_timeout, hold=1.5 * T, period=T, offset=offset,
        size=control_plant.num_velocities() if joint_space else 6))
    builder.Connect(twist, safety.GetInputPort("twist"))
    builder.Connect(valid, safety.GetInputPort("valid"))
    builder.Connect(capture_time, safety.GetInputPort("capture_time"))
    command = safety.GetOutputPort("command")        # changes at the servo's samples only
    if joint_space:
        return _AddJointIntegration(builder, world, station, command, safety)
    if r.resolution_rate not in ("servo", "joint_loop"):
        raise ValueError(f"resolution_rate must be 'servo' or 'joint_loop', got '{r.resolution_rate}'")
    state = plant.get_state_output_port(arm)
    if r.resolution_rate == "servo":     # the arm's state at the servo's instants (C++)
        sampled = builder.AddNamedSystem("servo_sampled_arm_state", ZeroOrderHold(
            T, state.size(), offset))
        builder.Connect(state, sampled.get_input_port())
        state = sampled.get_output_port()
    hand_eye = builder.AddNamedSystem("hand_eye", twist_transform or HandEyeTransform(world.X_EC_estimate))
    builder.Connect(command, hand_eye.GetInputPort("camera_twist"))
    if hand_eye.HasInputPort("state"):
        builder.Connect(state, hand_eye.GetInputPort("state"))
    resolver = builder.AddNamedSystem("joint_velocity_resolver", JointVelocityResolver(
        control_plant, station.flange_frame, method=r.resolution, damping=r.damping,
        time_step=world.robot_config.plant_period, acceleration_limit=r.acceleration_limit,
        centering_gain=r.centering_gain, nominal_q=station.nominal_q))
    builder.Connect(hand_eye.GetOutputPort("flange_twist"), resolver.GetInputPort("flange_twist"))
    builder.Connect(state, resolver.GetInputPort("state"))
    return _AddJointIntegration(builder, world, station, resolver.get_output_port(), safety)


def _AddJointIntegration(builder, world: EyeInHandSetup, station: Station, qdot, safety):
    """AddArmLoop's end: the joint velocities ``qdot`` integrated into the desired state, and
    the limit monitor.  Returns (safety, integrator, monitor)."""
    control_plant = station.control_plant
    tick = world.robot_config.plant_period
    a_max = world.robot_config.joint_acceleration_limit
    # the desired state's acceleration keeps headroom under the limit: the joint loop
    # (kd s + kp) / (s^2 + kd s + kp) overshoots a step of its desired acceleration by 13.5 %,
    # a reversal (a step of twice the limit) by 27 % of the limit
    integrator = builder.AddNamedSystem("joint_velocity_integrator", JointVelocityIntegrator(
        station.q0, control_plant.GetPositionLowerLimits(), control_plant.GetPositionUpperLimits(),
        control_plant.GetVelocityUpperLimits(), period=tick,
        acceleration_limit=DESIRED_ACCELERATION_SHARE * a_max))
    builder.Connect(qdot, integrator.get_input_port())
    builder.Connect(integrator.GetOutputPort("desired_state"), station.GetInputPort("desired_state"))
    limits = station.limits
    monitor = builder.AddNamedSystem("joint_limit_monitor", JointLimitMonitor(
        limits.position_lower, limits.position_upper, limits.velocity_upper, a_max, limits.effort_upper,
        tick))
    builder.Connect(station.GetOutputPort("arm_state"), monitor.GetInputPort("state"))
    builder.Connect(station.GetOutputPort("torque"), monitor.GetInputPort("torque"))
    return safety, integrator, monitor


def BindJointModel(builder, world: EyeInHandSetup, servo: ServoConfig, station: Station, servo_sys, T: float,
                   capture_offset: float, latency: float):
    """For a law with joint rows (the QP law, ``joint_state`` in its task's inputs): its
    :class:`~drake_vs.core.constrained.JointModel` -- the chain's camera twist -> joint
    velocities (the hand-eye transform's matrix, then the resolver's DLS map and centering),
    the camera Jacobian of the joint velocities (for a joint-space law, which has no resolver
    in its chain: the same resolver's Jacobian, built outside the diagram), the arm's limits,
    the braking deceleration (the desired-acceleration limit) and ``latency`` -- and the arm
    state sampled at the capture times on ``joint_state``."""
    tasks = [t for t in servo.tasks if "joint_state" in getattr(t, "inputs", ())]
    if not tasks:
        return
    r = world.robot
    if builder.HasSubsystemNamed("joint_velocity_resolver"):    # the chain's own resolver and transform
        resolver = builder.GetSubsystemByName("joint_velocity_resolver")
        hand_eye = builder.GetSubsystemByName("hand_eye")
        if not hasattr(hand_eye, "matrix"):
            raise ValueError("the constrained law's joint rows need the eye-in-hand chain (a fixed hand-eye transform)")
        M = hand_eye.matrix
    else:               # a joint-space law: the same resolver's Jacobian, outside the diagram
        resolver = JointVelocityResolver(station.control_plant, station.flange_frame, damping=r.damping,
                                         centering_gain=r.centering_gain, nominal_q=station.nominal_q)
        M = HandEyeTransform(world.X_EC_estimate).matrix
    M_inv = np.linalg.inv(M)

    def camera_jacobian(q):
        J = resolver.flange_jacobian(q)                        # flange (w, v) in E
        return M_inv @ np.vstack([J[3:], J[:3]])

    limits = station.limits
    model = JointModel(resolution=lambda q: resolver.resolution_matrix(q) @ M, lower=limits.position_lower,
                       upper=limits.position_upper, velocity=limits.velocity_upper, drift=resolver.centering,
                       braking=DESIRED_ACCELERATION_SHARE * world.robot_config.joint_acceleration_limit,
                       latency=latency, camera_jacobian=camera_jacobian)
    for task in tasks:
        task.bind_joints(model)
    state = station.GetOutputPort("arm_state")
    hold = builder.AddNamedSystem("captured_joint_state", ZeroOrderHold(T, state.size(), capture_offset))
    builder.Connect(state, hold.get_input_port())
    builder.Connect(hold.get_output_port(), servo_sys.GetInputPort("joint_state"))


def AddCapturedJointPositions(builder, station: Station, port, T: float, capture_offset: float):
    """Feed ``port`` the arm's joint positions sampled at the camera's capture times
    (capture_offset + k T, a Drake ``ZeroOrderHold``): the input positions that go with each
    image, for a law that measures its own input motion (the Broyden law)."""
    nq = station.control_plant.num_positions()
    split = builder.AddNamedSystem("arm_state_split", Demultiplexer(
        [nq, station.control_plant.num_velocities()]))
    builder.Connect(station.GetOutputPort("arm_state"), split.get_input_port())
    hold = builder.AddNamedSystem("captured_joint_positions", ZeroOrderHold(T, nq, capture_offset))
    builder.Connect(split.get_output_port(0), hold.get_input_port())
    builder.Connect(hold.get_output_port(), port)
    return hold


def MeasureDesiredFeatures(world: EyeInHandSetup, servo: ServoConfig, q_goal, *, with_measurements: bool = False):
    """Teach by showing: the measured feature task's features as its
    :class:`~drake_vs.systems.feature_detector.FeatureDetector` measures them on the first
    frame rendered with the arm held at ``q_goal`` (the station, the tag detector and the PnP
    pose of the diagram, nothing else).  Raises ``ValueError`` when a feature is not found.
    ``with_measurements``: return (s, the detector's ``measurements``) for
    :meth:`~drake_vs.core.feature_task.FeatureTask.set_desired`."""
    sensor, camera = world.sensor, world.camera
    n = 4
    builder = DiagramBuilder()
    station = MakeStation(builder, world.robot_config, q_goal, camera, sensor,
                          tag=TagConfig(world.tag_id, world.tag_size), X_WO=world.X_WO,
                          add_camera=world.add_camera, occluders=world.occluders, plate=world.plate)
    q_goal = np.asarray(q_goal, dtype=float)
    hold = builder.AddSystem(ConstantVectorSource(np.concatenate([q_goal, np.zeros(q_goal.size)])))
    builder.Connect(hold.get_output_port(), station.GetInputPort("desired_state"))
    detector = builder.AddSystem(TagDetector(world.tag_id, camera.width, camera.height))
    ConnectTagDetector(builder, station, detector)
    adapter = builder.AddSystem(PixelsToFeatures(camera, n))
    for name in ("corners", "corner_valid", "corner_depths"):
        builder.Connect(detector.GetOutputPort(name), adapter.GetInputPort(name))

    class _Parts:
        pose_estimator = None
        controller = None
    parts = _Parts()
    fd = AddFeatureDetector(builder, servo, parts, station, camera, tag_corners_O(world.tag_size),
                            adapter.GetOutputPort("features"), adapter.GetOutputPort("visible"))
    diagram = builder.Build()
    simulator = Simulator(diagram)
    simulator.AdvanceTo(sensor.capture_offset + sensor.output_delay + 1e-3)
    s, data = fd.measured_all(fd.GetMyContextFromRoot(simulator.get_context()))
    return (s, data) if with_measurements else s


def AddFeatureDetector(builder, servo: ServoConfig, parts, station, camera, object_points, features,
                       visible):
    """For a measured feature task (its ``inputs`` hold "s"): a
    :class:`~drake_vs.systems.feature_detector.FeatureDetector` on the station's colour image,
    matched to the predictions of the PnP pose (the servo's pose estimator, or one of its own
    when the law needs no pose), feeding the controller's ``task_features``; else None."""
    tasks = [t for t in servo.tasks if "s" in getattr(t, "inputs", ())]
    if not tasks:
        return None
    if len(servo.tasks) != 1:
        raise ValueError("a measured feature task runs alone (not within switching)")
    task = tasks[0]
    detector = builder.AddNamedSystem("feature_detector", FeatureDetector(task.features, camera, object_points,
                                                                          pixel=servo.pixel))
    for name in ("color_image", "image_time"):
        builder.Connect(station.GetOutputPort(name), detector.GetInputPort(name))
    pose = parts.pose_estimator
    if pose is None:
        pose = builder.AddNamedSystem("pose_estimator", PnpPoseEstimator(camera, object_points))
        builder.Connect(features, pose.GetInputPort("features"))
        builder.Connect(visible, pose.GetInputPort("visible"))
    builder.Connect(pose.GetOutputPort("X_CO"), detector.GetInputPort("X_CO"))
    builder.Connect(pose.GetOutputPort("valid"), detector.GetInputPort("pose_valid"))
    builder.Connect(features, detector.GetInputPort("points"))
    controller = parts.controller
    if controller is None:          # (MeasureDesiredFeatures: no law)
        return detector
    port = controller.GetInputPort("task_features")
    if port.size() != detector.size:
        raise ValueError(f"the controller's task_features has {port.size()} entries, the task {detector.size}")
    builder.Connect(detector.GetOutputPort("features"), port)
    if controller.HasInputPort("measurements"):
        builder.Connect(detector.GetOutputPort("measurements"), controller.GetInputPort("measurements"))
    return detector


@dataclasses.dataclass
class RobotOutputs:
    """What :func:`AddRobotOutputs` added: the servo-rate logger and the optional latency
    probe, frame recorder and Meshcat visualizer (None when not asked for)."""
    logger: ServoLogger
    probe: LatencyProbe | None
    recorder: FrameRecorder | None
    visualizer: object | None


def AddRobotOutputs(builder: DiagramBuilder, *, station: Station, period: float, offset: float, n: int,
                    adapter, truth, detector, servo_sys, safety, integrator, pose, plant_period: float,
                    camera: CameraIntrinsics, latency_probe: bool, record_frames, meshcat,
                    extra_channels: dict | None = None) -> RobotOutputs:
    """The outputs shared by the robot diagrams (eye-in-hand and eye-to-hand): a
    :class:`ServoLogger` at the servo times (``period``, ``offset``) of ``pose`` (the
    camera's pose relative to the target, 7), the measured and true features, depths and
    visibility of ``n`` points, the servo's diagnostics, the arm's state and the frame's
    capture time -- its ``twist`` and ``command`` inputs (and any ``extra_channels``) are
    left for the caller to connect; with ``latency_probe`` a :class:`LatencyProbe` on the
    command's capture time and the integrator's desired state; with ``record_frames`` a
    :class:`FrameRecorder` of the station's colour images and the detected corners; with
    ``meshcat`` a MeshcatVisualizer publishing once per servo period."""
    nq = station.control_plant.num_positions()
    k = servo_sys.GetOutputPort("diagnostics").size()
    logger = builder.AddNamedSystem("logger", ServoLogger(period, {
        "pose": 7, "twist": 6, "features": 2 * n, "depths": n, "visible": n, "diagnostics": k,
        "true_features": 2 * n, "true_depths": n, "q": 2 * nq, "capture_time": 1, "command": 6,
        **(extra_channels or {})}, offset=offset))
    builder.Connect(pose, logger.GetInputPort("pose"))
    builder.Connect(servo_sys.GetOutputPort("diagnostics"), logger.GetInputPort("diagnostics"))
    for name in ("features", "depths", "visible"):
        builder.Connect(adapter.GetOutputPort(name), logger.GetInputPort(name))
    builder.Connect(truth.GetOutputPort("features"), logger.GetInputPort("true_features"))
    builder.Connect(truth.GetOutputPort("depths"), logger.GetInputPort("true_depths"))
    builder.Connect(station.plant.get_state_output_port(station.arm), logger.GetInputPort("q"))
    builder.Connect(detector.GetOutputPort("capture_time"), logger.GetInputPort("capture_time"))
    probe = None
    if latency_probe:
        probe = builder.AddNamedSystem("latency_probe", LatencyProbe(nq, plant_period))
        builder.Connect(safety.GetOutputPort("command_capture_time"), probe.GetInputPort("capture_time"))
        builder.Connect(integrator.GetOutputPort("desired_state"), probe.GetInputPort("desired_state"))
    recorder = None
    if record_frames is not None:
        recorder = builder.AddNamedSystem("frame_recorder", FrameRecorder(
            camera.width, camera.height, 4, period=period, offset=offset, recording=record_frames))
        for name in ("color_image", "image_time"):
            builder.Connect(station.GetOutputPort(name), recorder.GetInputPort(name))
        builder.Connect(detector.GetOutputPort("corners"), recorder.GetInputPort("corners"))
    return RobotOutputs(logger, probe, recorder, AddMeshcatVisualizer(builder, station, meshcat, period))


def AddMeshcatVisualizer(builder: DiagramBuilder, station: Station, meshcat, period: float):
    """A MeshcatVisualizer of the station's scene graph publishing every ``period`` s, or
    None without ``meshcat``."""
    if meshcat is None:
        return None
    params = MeshcatVisualizerParams()
    params.publish_period = period
    return MeshcatVisualizer.AddToBuilder(builder, station.scene_graph, meshcat, params)
