"""The eye-in-hand robot diagram: a 1 kHz arm, a 30 Hz RGB-D camera on its flange,
AprilTag detection, IBVS at the camera rate, and the 1 kHz joint loop.

    FrameCapture (renders through SceneGraph) ─color, depth, image_time─> TagDetector ─corners─> PixelsToFeatures
        (30 Hz: capture at offset + k/fps,                                 │ features, depths, visible
         output output_delay later)                                        v
                                                          IbvsController (sampled at the camera
                                                          rate, processing_delay after each frame)
                                                                           │ twist, valid, capture time
    MultibodyPlant (1 ms) <─ joint controller <─ JointVelocityIntegrator <─ JointVelocityResolver
        (arm, camera mount,     (inverse dynamics   (q_d within limits)      (Jacobian DLS or DiffIK)
         table, tag)             or PD + gravity)                                  ^ flange twist
                   CommandTimeout (samples the servo, holds, times out) ─> HandEyeTransform (estimated X_EC)

Build with :func:`MakeEyeInHandDiagram`; ``drake_vs.app.runner.run`` simulates and writes
the results.  Every piece is a named subsystem: swap one by passing it in.
"""
from __future__ import annotations

import dataclasses

import numpy as np
from pydrake.geometry import MakeRenderEngineVtk, RenderEngineVtkParams
from pydrake.math import RigidTransform
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph, MultibodyPlant
from pydrake.systems.controllers import InverseDynamicsController
from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.systems.primitives import Demultiplexer

from drake_vs.diagrams import robot_model
from drake_vs.app import builders as setup
from drake_vs.core.camera import CameraIntrinsics
from drake_vs.core.ibvs import PointIbvs
from drake_vs.app.scenario import Scenario, Sensor
from drake_vs.systems import IbvsController, PointFeatureProjector, ServoLogger
from drake_vs.systems.feature_adapter import PixelsToFeatures
from drake_vs.systems.frame_capture import FrameCapture, RoiRenderer
from drake_vs.systems.latency_probe import LatencyProbe
from drake_vs.systems.target_motion import add_moving_tag
from drake_vs.systems.pose_estimator import PnpPoseEstimator
from drake_vs.systems.robot_loop import (CommandTimeout, HandEyeTransform, JointVelocityIntegrator,
                                         JointVelocityResolver)
from drake_vs.systems.robot_state import FramePose, GravityCompensation
from drake_vs.systems.tag_detector import TagDetector
from drake_vs.perception.tag import add_tag, tag_corners_O

RENDERER = "vtk"


@dataclasses.dataclass
class EyeInHandDiagram:
    diagram: Diagram
    plant: MultibodyPlant
    control_plant: MultibodyPlant     # the arm alone: Jacobians, kinematics, gravity
    arm: object                       # ModelInstanceIndex
    sensor: FrameCapture
    detector: TagDetector
    controller: IbvsController        # or a SchemeController
    safety: CommandTimeout
    integrator: JointVelocityIntegrator
    camera_pose: FramePose            # ground truth X_WC from the arm state
    logger: ServoLogger
    task: PointIbvs
    camera: CameraIntrinsics
    period: float                     # servo (camera) period, s
    servo_offset: float               # first servo sample time, s
    q0: np.ndarray
    X_WO: RigidTransform
    meshcat: object = None
    visualizer: object = None
    probe: object = None              # LatencyProbe: measured capture -> arm latency


def servo_offset(sensor: Sensor) -> float:
    """Time of the first servo sample: capture offset + output delay + processing delay."""
    return sensor.capture_offset + sensor.output_delay + sensor.processing_delay


def MakeControlPlant() -> MultibodyPlant:
    """The arm alone (continuous), for Jacobians, kinematics and inverse dynamics."""
    plant = MultibodyPlant(time_step=0.0)
    robot_model.add_arm(plant)
    plant.Finalize()
    return plant


def _add_camera(builder, scene_graph, plant, arm, camera: CameraIntrinsics, sensor: Sensor):
    """FrameCapture rendering through SceneGraph at 30 Hz (with its region of interest)."""
    scene_graph.AddRenderer(RENDERER, MakeRenderEngineVtk(RenderEngineVtkParams()))
    frame = plant.GetFrameByName(robot_model.CAMERA_FRAME, arm)
    renderer = RoiRenderer(camera, plant.GetBodyFrameIdOrThrow(frame.body().index()),
                           frame.GetFixedPoseInBodyFrame(), RENDERER, sensor.roi_margin)
    capture = builder.AddNamedSystem("frame_capture", FrameCapture(
        renderer=renderer, fps=sensor.fps,
        capture_offset=sensor.capture_offset, output_delay=sensor.output_delay,
        image_noise=sensor.image_noise, depth_noise=sensor.depth_noise, seed=sensor.noise_seed,
        dropouts=sensor.dropouts))
    builder.Connect(scene_graph.get_query_output_port(), capture.GetInputPort("query"))
    return capture


def _add_joint_controller(builder, sc: Scenario, plant, control_plant, arm):
    r = sc.robot
    n = control_plant.num_positions()
    state = plant.get_state_output_port(arm)
    if r.controller == "inverse_dynamics":
        kp = 1e5 if r.kp is None else r.kp
        kd = 632.0 if r.kd is None else r.kd
        ctrl = builder.AddNamedSystem("joint_controller", InverseDynamicsController(
            control_plant, np.full(n, kp), np.full(n, r.ki), np.full(n, kd), False))
        builder.Connect(state, ctrl.get_input_port_estimated_state())
        builder.Connect(ctrl.get_output_port_control(), plant.get_actuation_input_port(arm))
        return ctrl.get_input_port_desired_state()
    gravity = builder.AddNamedSystem("gravity_compensation", GravityCompensation(control_plant))
    builder.Connect(state, gravity.get_input_port())
    builder.Connect(gravity.get_output_port(), plant.get_actuation_input_port(arm))
    return plant.get_desired_state_input_port(arm)


def MakeEyeInHandDiagram(sc: Scenario, *, meshcat=None, controller: IbvsController | None = None,
                         latency_probe: bool = False) -> EyeInHandDiagram:
    """Build the eye-in-hand diagram of scenario ``sc`` (``sc.robot`` set).

    ``meshcat``: a ``pydrake.geometry.Meshcat`` to visualise in (and record), or None.
    ``controller``: a replacement servo law with :class:`IbvsController`'s ports.
    ``latency_probe``: add a :class:`LatencyProbe` (1 kHz) measuring capture-to-arm latency.
    """
    r = sc.robot
    sensor = sc.sensor or Sensor()
    T = 1.0 / sensor.fps
    offset = servo_offset(sensor)
    camera = setup.make_camera(sc)
    task = setup.make_task(sc)
    n = task.num_points
    X_WO = setup.make_pose(sc.target.X_WO)

    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, time_step=r.plant_period)
    arm = robot_model.add_arm(plant)
    robot_model.add_floor_table(plant)
    if sc.target.motion is None:
        add_tag(plant, None, X_WO, sc.target.tag.size, sc.target.tag.id, name="tag")
    else:                                   # the tag moves on its own SceneGraph frame
        add_moving_tag(builder, scene_graph, X_WO, sc.target.tag.size, sc.target.tag.id,
                       sc.target.motion)
    plant.Finalize()
    if r.controller == "pd":
        _set_pd_gains(plant, arm, r.kp, r.kd)     # None: the URDF's per-joint gains
    control_plant = MakeControlPlant()
    q0 = np.asarray(sc.initial.q, dtype=float)
    plant.SetDefaultPositions(arm, q0)

    rgbd = _add_camera(builder, scene_graph, plant, arm, camera, sensor)
    detector = builder.AddNamedSystem("tag_detector", TagDetector(sc.target.tag.id, camera.width, camera.height))
    for name in ("color_image", "depth_image", "image_time"):
        builder.Connect(rgbd.GetOutputPort(name), detector.GetInputPort(name))
    if rgbd.HasInputPort("roi_hint"):      # (a replacement camera may have no window)
        builder.Connect(detector.GetOutputPort("corners"), rgbd.GetInputPort("roi_hint"))
    adapter = builder.AddNamedSystem("pixels_to_features", PixelsToFeatures(camera, n))
    for name in ("corners", "corner_valid", "corner_depths"):
        builder.Connect(detector.GetOutputPort(name), adapter.GetInputPort(name))
    servo = builder.AddNamedSystem("servo", controller or setup.make_controller(sc, T, offset))
    for name in ("features", "depths", "visible"):
        builder.Connect(adapter.GetOutputPort(name), servo.GetInputPort(name))
    if getattr(servo, "needs_pose", lambda: False)():
        pose = builder.AddNamedSystem("pose_estimator", PnpPoseEstimator(camera, setup.target_points_O(sc)))
        builder.Connect(adapter.GetOutputPort("features"), pose.GetInputPort("features"))
        builder.Connect(adapter.GetOutputPort("visible"), pose.GetInputPort("visible"))
        builder.Connect(pose.GetOutputPort("X_CO"), servo.GetInputPort("X_CO"))
        builder.Connect(pose.GetOutputPort("valid"), servo.GetInputPort("pose_valid"))

    # the command is sampled at the servo times (processing_delay after each frame)
    # by the safety layer, which holds it and lets it decay without fresh detections
    k = servo.GetOutputPort("diagnostics").size()
    valid_index = servo.diagnostic_names().index("valid")
    demux = builder.AddNamedSystem("diagnostics_demux", Demultiplexer([valid_index, 1, k - valid_index - 1]))
    builder.Connect(servo.GetOutputPort("diagnostics"), demux.get_input_port())
    safety = builder.AddNamedSystem("command_timeout", CommandTimeout(
        timeout=r.command_timeout, hold=1.5 * T, period=T, offset=offset))
    builder.Connect(servo.GetOutputPort("twist"), safety.GetInputPort("twist"))
    builder.Connect(demux.get_output_port(1), safety.GetInputPort("valid"))
    builder.Connect(detector.GetOutputPort("capture_time"), safety.GetInputPort("capture_time"))
    X_EC_est = robot_model.X_FLANGE_CAMERA @ setup.make_pose(r.hand_eye_error)
    hand_eye = builder.AddNamedSystem("hand_eye", HandEyeTransform(X_EC_est))
    builder.Connect(safety.GetOutputPort("twist"), hand_eye.get_input_port())
    resolver = builder.AddNamedSystem("joint_velocity_resolver", JointVelocityResolver(
        control_plant, robot_model.FLANGE_FRAME, method=r.resolution, damping=r.damping,
        time_step=r.plant_period, acceleration_limit=r.acceleration_limit))
    builder.Connect(hand_eye.get_output_port(), resolver.GetInputPort("flange_twist"))
    builder.Connect(plant.get_state_output_port(arm), resolver.GetInputPort("state"))
    integrator = builder.AddNamedSystem("joint_velocity_integrator", JointVelocityIntegrator(
        q0, control_plant.GetPositionLowerLimits(), control_plant.GetPositionUpperLimits(),
        control_plant.GetVelocityUpperLimits(), period=r.plant_period))
    builder.Connect(resolver.get_output_port(), integrator.get_input_port())
    desired_state = _add_joint_controller(builder, sc, plant, control_plant, arm)
    builder.Connect(integrator.GetOutputPort("desired_state"), desired_state)

    # ground truth and logging, once per servo step
    camera_pose = builder.AddNamedSystem("camera_pose", FramePose(control_plant, robot_model.CAMERA_FRAME))
    builder.Connect(plant.get_state_output_port(arm), camera_pose.get_input_port())
    p_WP = tag_corners_O(sc.target.tag.size) @ X_WO.rotation().matrix().T + X_WO.translation()
    truth = builder.AddNamedSystem("true_features", PointFeatureProjector(camera, p_WP, sc.target.motion))
    builder.Connect(camera_pose.GetOutputPort("X_WF"), truth.GetInputPort("X_WC"))
    if sc.servo.feedforward == "true":      # the target's own image motion, given (ground truth)
        builder.Connect(truth.GetOutputPort("target_rate"), servo.GetInputPort("error_rate"))
    nq = control_plant.num_positions()
    logger = builder.AddNamedSystem("logger", ServoLogger(T, {
        "pose": 7, "twist": 6, "features": 2 * n, "depths": n, "visible": n, "diagnostics": k,
        "true_features": 2 * n, "true_depths": n, "q": 2 * nq, "capture_time": 1, "command": 6},
        offset=offset))
    builder.Connect(safety.GetOutputPort("twist"), logger.GetInputPort("command"))
    builder.Connect(camera_pose.GetOutputPort("pose"), logger.GetInputPort("pose"))
    builder.Connect(servo.GetOutputPort("twist"), logger.GetInputPort("twist"))
    builder.Connect(servo.GetOutputPort("diagnostics"), logger.GetInputPort("diagnostics"))
    for name in ("features", "depths", "visible"):
        builder.Connect(adapter.GetOutputPort(name), logger.GetInputPort(name))
    builder.Connect(truth.GetOutputPort("features"), logger.GetInputPort("true_features"))
    builder.Connect(truth.GetOutputPort("depths"), logger.GetInputPort("true_depths"))
    builder.Connect(plant.get_state_output_port(arm), logger.GetInputPort("q"))
    builder.Connect(detector.GetOutputPort("capture_time"), logger.GetInputPort("capture_time"))

    probe = None
    if latency_probe:
        probe = builder.AddNamedSystem("latency_probe", LatencyProbe(nq, r.plant_period))
        builder.Connect(safety.GetOutputPort("command_capture_time"), probe.GetInputPort("capture_time"))
        builder.Connect(integrator.GetOutputPort("desired_state"), probe.GetInputPort("desired_state"))

    visualizer = None
    if meshcat is not None:
        from pydrake.geometry import MeshcatVisualizer, MeshcatVisualizerParams
        params = MeshcatVisualizerParams()
        params.publish_period = T
        visualizer = MeshcatVisualizer.AddToBuilder(builder, scene_graph, meshcat, params)

    diagram = builder.Build()
    diagram.set_name("eye_in_hand_ibvs")
    return EyeInHandDiagram(diagram=diagram, plant=plant, control_plant=control_plant, arm=arm,
                            sensor=rgbd, detector=detector, controller=servo, safety=safety,
                            integrator=integrator, camera_pose=camera_pose, logger=logger, task=task,
                            camera=camera, period=T, servo_offset=offset, q0=q0, X_WO=X_WO,
                            meshcat=meshcat, visualizer=visualizer, probe=probe)


def _set_pd_gains(plant, arm, kp: float | None, kd: float | None) -> None:
    from pydrake.multibody.tree import PdControllerGains
    for i, index in enumerate(plant.GetJointActuatorIndices(arm)):
        p = robot_model.ARM_PD_KP[i] if kp is None else kp
        d = robot_model.ARM_PD_KD[i] if kd is None else kd
        plant.get_joint_actuator(index).set_controller_gains(PdControllerGains(p=p, d=d))
