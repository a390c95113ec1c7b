"""The eye-to-hand robot diagram: a camera fixed in the workcell watches an AprilTag on the
arm's flange; IBVS at the camera rate moves the arm until the tag's image is at its goal::

    FrameCapture (fixed at X_WC) ─color, depth, image_time─> TagDetector ─corners─> PixelsToFeatures
                                                                        │ features, depths, visible
                                                                        v
                                       ServoController (the same law as eye-in-hand: its twist v_c
                                       is the camera's motion relative to the tag, in C)
                                                                        │ twist, valid, capture time
    MultibodyPlant (1 ms) <─ joint controller <─ JointVelocityIntegrator <─ JointVelocityResolver
        (arm, tag on the flange,                                               ^ flange twist V_F
         table, camera stand)      CommandTimeout ─> EyeToHandTransform (V_F = -Ad(X_FC(q)) v_c,
                                                     X_FC = X_WF(q)^-1 X_WC_estimate)

Frames: W world; C the fixed camera's optical frame (X right, Y down, Z forward) at X_WC
(true) -- the law uses the estimate ``X_WC_estimate``; F the flange frame, X_WF(q); T the
tag frame (OpenCV's marker frame, +z out of the printed face) at X_FT on the flange.  The
law's twist is the camera's twist relative to the tag; the tag must move, seen from C with
the camera origin as reference point, with minus that twist (:mod:`drake_vs.core.eye_to_hand`).
A wrong X_WC_estimate rotates and shifts the commanded motion, but the image error still
drives itself to zero; the tag then ends at the goal image, which is the goal pose in the
true camera (the pose offset appears when the goal is given in a frame the estimate maps,
e.g. joints taught in the world; see docs/robots.md).

Ground truth: the logger's ``pose`` is X_TC(q), the fixed camera seen from the tag (the
relative pose the image depends on, so the free-flying and eye-in-hand plots and goal
errors read the same), ``true_features`` the corners projected from it.  Build with
:func:`MakeEyeToHandDiagram`; ``drake_vs.app.runner.run`` simulates and writes the results.
"""
from __future__ import annotations

import dataclasses

import numpy as np
from pydrake.math import RigidTransform
from pydrake.systems.framework import DiagramBuilder

from drake_vs.core.camera import CameraIntrinsics
from drake_vs.diagrams.eye_in_hand import (AddArmLoop, AddRobotOutputs, ArmLoop, ConnectTagDetector, EyeInHandDiagram,
                                       servo_offset)
from drake_vs.diagrams.servo import (AddFeatureFilter, AddFeedforward, AddOutlierRejection, AddServo,
                                     KalmanFeedforward, ServoConfig)
from drake_vs.diagrams.station import (CAMERA_FRAME, TAG_FRAME, MakeStation, RobotConfig, TagConfig,
                                       tag_pose_at)
from drake_vs.perception.tag import tag_corners_O
from drake_vs.systems import PointFeatureProjector
from drake_vs.systems.eye_to_hand_transform import EyeToHandTransform
from drake_vs.systems.feature_adapter import PixelsToFeatures
from drake_vs.systems.frame_recorder import FrameRecording
from drake_vs.systems.relative_pose import RelativePose
from drake_vs.systems.tag_detector import TagDetector


@dataclasses.dataclass
class EyeToHandSetup:
    """The eye-to-hand world, built from a scenario by :mod:`drake_vs.app.builders`.

    ``robot_config``: the station's arm with its ``eye_to_hand`` set (the fixed camera's
    true X_WC, the tag's X_FT); ``X_WC_estimate``: the camera pose the law uses.
    ``sensor``, ``robot`` (:class:`~drake_vs.diagrams.eye_in_hand.ArmLoop`), ``q0``,
    ``tag_id``, ``tag_size`` (m), ``occluders``: as in
    :class:`~drake_vs.diagrams.eye_in_hand.EyeInHandSetup`."""
    camera: CameraIntrinsics
    sensor: object
    robot: ArmLoop
    robot_config: RobotConfig
    q0: np.ndarray
    tag_id: int
    tag_size: float
    X_WC_estimate: RigidTransform
    occluders: tuple = ()
    add_camera: object = None

    def __post_init__(self):
        if self.robot_config.eye_to_hand is None:
            raise ValueError("EyeToHandSetup: robot_config.eye_to_hand must be set")


@dataclasses.dataclass
class EyeToHandDiagram(EyeInHandDiagram):
    """:class:`~drake_vs.diagrams.eye_in_hand.EyeInHandDiagram`'s parts; ``camera_pose`` is
    the ground-truth X_TC (:class:`~drake_vs.systems.relative_pose.RelativePose`),
    ``X_WO`` the tag's start pose in the world, ``eye_to_hand`` the twist transform."""
    eye_to_hand: EyeToHandTransform = None


def MakeEyeToHandDiagram(world: EyeToHandSetup, servo: ServoConfig, *, meshcat=None, controller=None,
                         latency_probe: bool = False,
                         record_frames: FrameRecording | None = None) -> EyeToHandDiagram:
    """Build the eye-to-hand diagram of ``world`` with the servo ``servo`` (arguments as
    :func:`~drake_vs.diagrams.eye_in_hand.MakeEyeInHandDiagram`'s)."""
    sensor = world.sensor
    T = 1.0 / sensor.fps
    offset = servo_offset(sensor)
    camera = world.camera
    n = servo.num_points
    P_T = tag_corners_O(world.tag_size)

    builder = DiagramBuilder()
    station = MakeStation(builder, world.robot_config, world.q0, camera, sensor,
                          tag=TagConfig(world.tag_id, world.tag_size), add_camera=world.add_camera,
                          occluders=world.occluders)
    plant, control_plant, arm = station.plant, station.control_plant, station.arm
    detector = builder.AddNamedSystem("tag_detector", TagDetector(
        world.tag_id, camera.width, camera.height,
        corner_noise=sensor.corner_noise, seed=sensor.noise_seed, dropout_rate=sensor.dropout_rate,
        outlier_corner=sensor.outlier_corner, outlier_px=sensor.outlier_px))
    ConnectTagDetector(builder, station, detector)
    adapter = builder.AddNamedSystem("pixels_to_features", PixelsToFeatures(camera, n))
    for name in ("corners", "corner_valid", "corner_depths"):
        builder.Connect(detector.GetOutputPort(name), adapter.GetInputPort(name))
    # ground truth: the camera seen from the tag, X_TC(q), and the corners projected from it
    camera_in_tag = builder.AddNamedSystem("camera_in_tag", RelativePose(control_plant, TAG_FRAME, CAMERA_FRAME))
    builder.Connect(station.GetOutputPort("arm_state"), camera_in_tag.GetInputPort("state"))
    truth = builder.AddNamedSystem("true_features", PointFeatureProjector(camera, P_T))
    builder.Connect(camera_in_tag.GetOutputPort("X_AB"), truth.GetInputPort("X_WC"))
    features = adapter.GetOutputPort("features")
    rejection = AddOutlierRejection(builder, servo, P_T, features)
    if rejection is not None:
        features = rejection.GetOutputPort("features")
    filt = AddFeatureFilter(builder, servo, offset=offset, features=features,
                            visible=adapter.GetOutputPort("visible"), depths=adapter.GetOutputPort("depths"))
    if filt is not None:
        features = filt.GetOutputPort("features")
    parts = AddServo(builder, servo, period=T, offset=offset, camera=camera, object_points=P_T,
                     features=features, depths=adapter.GetOutputPort("depths"),
                     visible=adapter.GetOutputPort("visible"), controller=controller)
    servo_sys = parts.controller
    if isinstance(servo.feedforward, KalmanFeedforward):
        AddFeedforward(builder, servo, filt.GetOutputPort("target_rate"), servo_sys)

    transform = EyeToHandTransform(control_plant, station.flange_frame, world.X_WC_estimate)
    safety, integrator, monitor = AddArmLoop(builder, world, station, servo_sys.GetOutputPort("twist"),
                                             servo_sys.GetOutputPort("valid"),
                                             detector.GetOutputPort("capture_time"), T, offset,
                                             twist_transform=transform)
    if filt is not None:
        builder.Connect(safety.GetOutputPort("twist"), filt.GetInputPort("twist"))

    out = AddRobotOutputs(builder, station=station, period=T, offset=offset, n=n, adapter=adapter,
                          truth=truth, detector=detector, servo_sys=servo_sys, safety=safety,
                          integrator=integrator, pose=camera_in_tag.GetOutputPort("pose"),
                          plant_period=world.robot_config.plant_period, camera=camera,
                          latency_probe=latency_probe, record_frames=record_frames, meshcat=meshcat,
                          extra_channels={"tag_pose": 7})
    logger, probe, recorder, visualizer = out.logger, out.probe, out.recorder, out.visualizer
    builder.Connect(safety.GetOutputPort("twist"), logger.GetInputPort("command"))
    builder.Connect(servo_sys.GetOutputPort("twist"), logger.GetInputPort("twist"))
    builder.Connect(station.GetOutputPort("tag_pose"), logger.GetInputPort("tag_pose"))

    diagram = builder.Build()
    diagram.set_name("eye_to_hand_ibvs")
    return EyeToHandDiagram(diagram=diagram, plant=plant, control_plant=control_plant, arm=arm,
                            sensor=station.capture, detector=detector, controller=servo_sys, safety=safety,
                            integrator=integrator, camera_pose=camera_in_tag, logger=logger,
                            intrinsics=camera, desired_xy=servo.desired_xy, period=T, servo_offset=offset,
                            q0=station.q0, X_WO=tag_pose_at(world.robot_config, station.q0),
                            station=station, limit_monitor=monitor, meshcat=meshcat,
                            visualizer=visualizer, probe=probe, frame_recorder=recorder,
                            eye_to_hand=transform)


def camera_in_tag(robot: RobotConfig, X_WC: RigidTransform, q) -> RigidTransform:
    """X_TC = X_WT(q)^-1 X_WC: a camera fixed at ``X_WC`` (the true one, or a law's
    estimate) seen from the tag on ``robot``'s flange at joint positions ``q`` -- the
    relative pose the image depends on."""
    return tag_pose_at(robot, q).inverse() @ X_WC


def tag_in_camera(robot: RobotConfig, X_WC: RigidTransform, q) -> RigidTransform:
    """X_CT = X_WC^-1 X_WT(q): the tag on the flange at ``q`` seen from the camera at ``X_WC``."""
    return X_WC.inverse() @ tag_pose_at(robot, q)


__all__ = ["EyeToHandSetup", "EyeToHandDiagram", "MakeEyeToHandDiagram", "camera_in_tag", "tag_in_camera"]
