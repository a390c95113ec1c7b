"""The robot station: arm, workcell, tag, joint controller and flange camera -- like
Drake's ``MakeHardwareStation``, for any arm model file::

    builder = DiagramBuilder()
    station = MakeStation(builder, RobotConfig(), q0, camera, SensorConfig(),
                          tag=TagConfig(id=0, size=0.1), X_WO=X_WO)
    builder.Connect(my_joint_command, station.GetInputPort("desired_state"))

:func:`MakeStation` adds its systems to the caller's ``builder`` (names as in the
eye-in-hand diagram: ``plant``, ``scene_graph``, ``frame_capture``,
``joint_controller`` or ``gravity_compensation``, ``camera_pose``) and returns a
:class:`Station` whose ``ports`` name the ports to use:

===================  ======  =================================================
``arm_state``        output  the arm's (q, v) (the plant's state port of the arm)
``desired_state``    input   (q_d, v_d) for the joint controller
``color_image``      output  FrameCapture's ImageRgba8U
``depth_image``      output  FrameCapture's ImageDepth32F
``image_time``       output  capture time of the frame on the image outputs (s)
``roi_hint``         input   corners (px) around which the next capture renders
``X_WC``             output  true camera pose (RigidTransform) from the arm state
``camera_pose``      output  the same as (qw, qx, qy, qz, x, y, z)
``query``            output  SceneGraph's QueryObject
===================  ======  =================================================

Without a camera (``camera=None``) the image ports and ``roi_hint`` are absent.

Config dataclasses (plain data, loadable with ``pydrake.common.yaml.yaml_load_typed``):
:class:`RobotConfig` (model file, flange frame, camera mount, base pose, controller
:class:`InverseDynamicsGains` or :class:`PdGains`, plant period, nominal q),
:class:`SensorConfig`, :class:`TagConfig`.  :func:`camera_pose_at` is the one
camera forward-kinematics function of the package.
"""
import dataclasses
from typing import Optional, Union

import numpy as np
from pydrake.geometry import Box, MakeRenderEngineVtk, RenderEngineVtkParams
from pydrake.math import RigidTransform
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph, MultibodyPlant
from pydrake.multibody.tree import FixedOffsetFrame, PdControllerGains
from pydrake.systems.analysis import SimulatorConfig
from pydrake.systems.controllers import InverseDynamics, PidController
from pydrake.systems.framework import InputPort
from pydrake.systems.primitives import Saturation

from drake_vs.core.camera import CameraIntrinsics
from drake_vs.core.se3 import Pose
from drake_vs.diagrams import robot_model
from drake_vs.diagrams.scene import add_moving_tag, add_plate, add_tag, panel_geometry, plate_balls
from drake_vs.perception.plate import write_plate_model
from drake_vs.systems.frame_capture import FrameCapture, RoiRenderer
from drake_vs.systems.robot_state import FramePose, GravityCompensation

#: Name of the render engine the station registers with its SceneGraph.
RENDERER = "vtk"
#: Name of the camera frame the station adds (a FixedOffsetFrame on the flange frame).
CAMERA_FRAME = "camera"


# --- config ------------------------------------------------------------------------------------

@dataclasses.dataclass
class InverseDynamicsGains:
    """Drake's ``InverseDynamicsController`` on the control plant: gains are
    accelerations (1/s^2, 1/s, 1/s^3), the same on every joint.  The defaults give
    wn = sqrt(kp) = 316 rad/s, zeta = 1."""
    kp: float = 1e5
    kd: float = 632.0
    ki: float = 0.0


@dataclasses.dataclass
class PdGains:
    """The discrete plant's built-in PD (N m/rad, N m s/rad) plus gravity compensation
    from the control plant.  None: the model file's per-joint ``drake:controller_gains``."""
    kp: Optional[float] = None
    kd: Optional[float] = None


def _default_camera_mount() -> Pose:
    return Pose(translation=list(robot_model.CAMERA_MOUNT_XYZ),
                theta_u_deg=[float(np.degrees(robot_model.CAMERA_MOUNT_RPY[0])), 0.0, 0.0])


# --- eye-to-hand: the camera fixed in the world, the tag on the flange --------------------------
#: Name of the tag frame an eye-to-hand station adds (a FixedOffsetFrame on the flange frame).
TAG_FRAME = "tag"


def _default_tag_mount() -> Pose:
    return Pose(translation=[0.0, 0.0, 0.06])


@dataclasses.dataclass
class EyeToHandConfig:
    """An eye-to-hand station: the camera fixed in the world at ``camera_pose`` (X_WC, its
    optical frame C: X right, Y down, Z forward) and the tag on the flange at ``tag_mount``
    (X_FT, the tag frame T in the flange frame F; default 6 cm out along the flange's z,
    printed face away from the flange, clear of the UR5e-class camera bracket).  The
    station's :data:`CAMERA_FRAME` is then a frame of the world (X_WC constant) and
    :data:`TAG_FRAME` one of the flange."""
    camera_pose: Pose = dataclasses.field(default_factory=Pose)
    tag_mount: Pose = dataclasses.field(default_factory=_default_tag_mount)
# --- end eye-to-hand ------------------------------------------------------------------------


@dataclasses.dataclass
class RobotConfig:
    """The arm of a station.

    ``model``: URDF or SDFormat file, absolute or relative to
    :func:`robot_model.models_dir`; its joints, position / velocity / effort limits
    and actuators are read from it.  ``flange_frame``: the frame the camera is
    mounted on; ``camera_mount``: X_EC, the camera optical frame C (X right, Y down,
    Z forward) in that frame (default: the UR5e-class bracket,
    :data:`robot_model.X_FLANGE_CAMERA`).  ``base_pose``: X_WB of the model's root
    body.  ``controller``: the joint controller.  ``plant_period``: the discrete
    plant's time step (s).  ``nominal_q``: the joint configuration the redundancy
    resolution centres on (None: mid-range of the joint limits).  ``contact``: load the
    collision geometry of the arm and the workcell (off: the discrete plant makes no
    contact query, and SceneGraph does not move every geometry at every plant step).
    """
    model: str = robot_model.ARM_URDF
    flange_frame: str = robot_model.FLANGE_FRAME
    camera_mount: Pose = dataclasses.field(default_factory=_default_camera_mount)
    base_pose: Pose = dataclasses.field(default_factory=Pose)
    controller: Union[InverseDynamicsGains, PdGains] = dataclasses.field(
        default_factory=InverseDynamicsGains)
    plant_period: float = 0.001
    nominal_q: Optional[list[float]] = None
    joint_acceleration_limit: float = 50.0      # rad/s^2, every joint (the models give none)
    eye_to_hand: Optional[EyeToHandConfig] = None   # the camera in the world, the tag on the flange
    contact: bool = False


@dataclasses.dataclass
class SensorConfig:
    """The flange camera (a :class:`~drake_vs.systems.frame_capture.FrameCapture`):
    capture at capture_offset + k / fps, frames appear output_delay later;
    ``processing_delay`` is not used by the station (the servo's), kept so that one
    object describes the sensor.  Noise std in grey levels / m, seeded;
    ``corner_noise``: std (px) added to each detected corner coordinate by the detector;
    ``dropout_rate``: probability that a frame's detection is lost; ``outlier_corner`` /
    ``outlier_px``: that corner reported displaced by (du, dv) px in every frame;
    ``dropouts``: capture-time windows [start, end] (s) that see nothing;
    ``roi_margin``: render only a window around where the last detection predicts the tag,
    grown by ``max(roi_margin px, roi_share x the tag's size)`` plus twice the tag's motion
    over the last frame (:class:`~drake_vs.systems.frame_capture.RoiRenderer`; the full frame
    while the tag is not detected); None: full frames."""
    fps: float = 30.0
    capture_offset: float = 0.0
    output_delay: float = 0.01
    processing_delay: float = 0.005
    dropouts: list[list[float]] = dataclasses.field(default_factory=list)
    image_noise: float = 0.0
    depth_noise: float = 0.0
    corner_noise: float = 0.0
    dropout_rate: float = 0.0
    outlier_corner: Optional[int] = None
    outlier_px: list[float] = dataclasses.field(default_factory=lambda: [0.0, 0.0])
    noise_seed: int = 0
    roi_margin: Optional[float] = 30.0
    roi_share: float = 0.15


@dataclasses.dataclass
class TagConfig:
    """A tag36h11 marker: id and side of the black square (m)."""
    id: int = 0
    size: float = 0.1


@dataclasses.dataclass
class PlateConfig:
    """A printed plate beside the tag (:mod:`drake_vs.perception.plate`, placed by
    :func:`drake_vs.diagrams.scene.add_plate`): a white rectangle
    ``size`` (w, h) m centred at ``center`` (x, y) in the tag frame O, with dark
    ``polygons`` (each a list of (x, y[, 0]) in O) and ``discs`` ((center, radius) each),
    and black balls standing over it, ``spheres`` ((center (x, y, z) in O, radius) each)."""
    size: tuple = (0.14, 0.14)
    center: tuple = (0.13, 0.0)
    polygons: tuple = ()
    discs: tuple = ()
    spheres: tuple = ()


@dataclasses.dataclass
class JointLimits:
    """The arm's joint limits as the model declares them (rad, rad/s, N m)."""
    position_lower: np.ndarray
    position_upper: np.ndarray
    velocity_lower: np.ndarray
    velocity_upper: np.ndarray
    effort_upper: np.ndarray

    def mid_range(self) -> np.ndarray:
        """(lower + upper) / 2 where both are finite, else 0."""
        lo, hi = self.position_lower, self.position_upper
        ok = np.isfinite(lo) & np.isfinite(hi)
        return np.where(ok, 0.5 * (np.where(ok, lo, 0) + np.where(ok, hi, 0)), 0.0)


@dataclasses.dataclass
class Station:
    """What :func:`MakeStation` added to the builder (see the module docstring for ``ports``)."""
    plant: MultibodyPlant
    scene_graph: object
    control_plant: MultibodyPlant     # the arm alone, continuous: Jacobians, kinematics, gravity
    arm: object                       # ModelInstanceIndex of the arm in ``plant``
    camera_frame: str                 # in ``plant`` (model instance ``arm``) and ``control_plant``
    flange_frame: str
    q0: np.ndarray
    nominal_q: np.ndarray             # RobotConfig.nominal_q or mid-range of the limits
    limits: JointLimits
    capture: object                   # FrameCapture, or None without a camera
    camera_pose: FramePose            # X_WC from the arm state
    controller: object                # the PidController of the inverse dynamics, or GravityCompensation
    robot: RobotConfig
    X_WO: RigidTransform
    tag: object = None                # scene.AddedTag, TargetMotion, or None
    ports: dict = dataclasses.field(default_factory=dict)

    @property
    def simulator_config(self) -> Optional[SimulatorConfig]:
        """How a simulator integrates the station's one continuous state, the inverse-dynamics
        controller's PID integral: with ki = 0 the integral feeds nothing back, so explicit
        Euler at the plant period (one derivative a step, no error control) gives the same
        trajectory as Drake's default (RK3, error-controlled) at a fraction of the cost;
        with ki > 0 (or the PD controller, which has no continuous state) None: the simulator's
        default."""
        c = self.robot.controller
        if isinstance(c, InverseDynamicsGains) and c.ki == 0.0:
            return SimulatorConfig(integration_scheme="explicit_euler", max_step_size=self.robot.plant_period,
                                   use_error_control=False)
        return None

    def GetInputPort(self, name: str):
        return self._port(name, input=True)

    def GetOutputPort(self, name: str):
        return self._port(name, input=False)

    def _port(self, name, input):
        port = self.ports.get(name)
        if port is None or isinstance(port, InputPort) != input:
            kind = "input" if input else "output"
            names = sorted(k for k, p in self.ports.items() if isinstance(p, InputPort) == input)
            raise ValueError(f"station has no {kind} port '{name}'; {kind} ports: {names}")
        return port


# --- the arm -----------------------------------------------------------------------------------

def _add_robot(plant: MultibodyPlant, robot: RobotConfig, *, visual: bool):
    """Load the model, weld its base, add the camera frame; returns the model instance."""
    path = robot_model.resolve_model_path(robot.model)
    arm = robot_model.add_model(plant, path, X_WB=robot.base_pose.transform(), pd_gains=False,
                                collision=robot.contact)
    if not plant.HasFrameNamed(robot.flange_frame, arm):
        frames = sorted({plant.get_frame(i).name() for i in plant.GetFrameIndices(arm)})
        raise ValueError(f"robot model {path.name}: no frame named '{robot.flange_frame}' "
                         f"(flange_frame); its frames: {frames}")
    if plant.HasFrameNamed(CAMERA_FRAME, arm):
        raise ValueError(f"robot model {path.name} already has a frame named '{CAMERA_FRAME}'")
    flange = plant.GetFrameByName(robot.flange_frame, arm)
    if robot.eye_to_hand is not None:          # the camera in the world, the tag on the flange
        return _add_eye_to_hand_frames(plant, arm, flange, robot.eye_to_hand, visual=visual)
    X_EC = robot.camera_mount.transform()
    plant.AddFrame(FixedOffsetFrame(CAMERA_FRAME, flange, X_EC))
    # a small camera body behind the optical centre, unless the model brings its own camera
    if visual and plant.geometry_source_is_registered() \
            and not plant.HasFrameNamed(robot_model.CAMERA_FRAME, arm):
        X_FG = flange.GetFixedPoseInBodyFrame() @ X_EC @ RigidTransform([0.0, 0.0, -0.02])
        plant.RegisterVisualGeometry(flange.body(), X_FG, Box(0.09, 0.025, 0.025), "camera_body",
                                     np.array([0.1, 0.1, 0.12, 1.0]))
    return arm


def make_control_plant(robot: RobotConfig) -> MultibodyPlant:
    """A finalised continuous plant holding only the arm of ``robot`` (base at
    ``base_pose``, camera frame :data:`CAMERA_FRAME` added; no PD gains, no SceneGraph)."""
    plant = MultibodyPlant(time_step=0.0)
    _add_robot(plant, robot, visual=False)
    plant.Finalize()
    return plant


_FK_CACHE: dict = {}


def _camera_fk(robot: RobotConfig) -> FramePose:
    key = repr(robot)
    fk = _FK_CACHE.get(key)
    if fk is None:
        if len(_FK_CACHE) >= 16:
            _FK_CACHE.clear()
        fk = _FK_CACHE[key] = FramePose(make_control_plant(robot), CAMERA_FRAME)
    return fk


def camera_pose_at(robot: RobotConfig, q) -> RigidTransform:
    """True X_WC of ``robot``'s camera at joint positions ``q`` (forward kinematics of
    the control plant; cached per config, so repeated calls are cheap)."""
    q = np.asarray(q, dtype=float)
    fk = _camera_fk(robot)
    n = fk.num_positions()
    if q.shape != (n,):
        raise ValueError(f"q must have {n} entries for {robot.model}, got shape {q.shape}")
    return fk.pose_at(q)


def joint_limits(plant: MultibodyPlant) -> JointLimits:
    return JointLimits(plant.GetPositionLowerLimits(), plant.GetPositionUpperLimits(),
                       plant.GetVelocityLowerLimits(), plant.GetVelocityUpperLimits(),
                       plant.GetEffortUpperLimits())


def _file_pd_gains(robot: RobotConfig) -> dict:
    """{actuator name: (p, d)} from the model file's drake:controller_gains."""
    plant = MultibodyPlant(time_step=robot.plant_period)
    arm = robot_model.add_model(plant, robot_model.resolve_model_path(robot.model), pd_gains=True)
    plant.Finalize()
    out = {}
    for index in plant.GetJointActuatorIndices(arm):
        actuator = plant.get_joint_actuator(index)
        if actuator.has_controller():
            g = actuator.get_controller_gains()
            out[actuator.name()] = (g.p, g.d)
    return out


def _set_pd_gains(plant, arm, robot: RobotConfig) -> None:
    """Built-in PD gains on every actuator of ``arm`` (after Finalize)."""
    gains = robot.controller
    from_file = _file_pd_gains(robot) if gains.kp is None or gains.kd is None else {}
    for index in plant.GetJointActuatorIndices(arm):
        actuator = plant.get_joint_actuator(index)
        if (gains.kp is None or gains.kd is None) and actuator.name() not in from_file:
            raise ValueError(f"robot model {robot.model}: actuator '{actuator.name()}' has no "
                             "drake:controller_gains; give PdGains kp and kd")
        p = gains.kp if gains.kp is not None else from_file[actuator.name()][0]
        d = gains.kd if gains.kd is not None else from_file[actuator.name()][1]
        actuator.set_controller_gains(PdControllerGains(p=p, d=d))


def _add_joint_controller(builder, robot: RobotConfig, plant, control_plant, arm):
    """The joint controller; returns (system, its desired-state input port, the torque port)."""
    c = robot.controller
    n = control_plant.num_positions()
    state = plant.get_state_output_port(arm)
    if isinstance(c, InverseDynamicsGains):
        # Drake's InverseDynamicsController, its parts laid out so that the commanded joint
        # acceleration kp (q_d - q) + kd (v_d - v) + ki int(q_d - q) is clipped to the joint
        # acceleration limit before the inverse dynamics: a tracking error (the target lost, an
        # aggressive gain) cannot drive a light wrist joint to hundreds of times its limit
        pid = builder.AddNamedSystem("joint_controller", PidController(
            np.full(n, c.kp), np.full(n, c.ki), np.full(n, c.kd)))
        builder.Connect(state, pid.get_input_port_estimated_state())
        a_max = np.full(n, float(robot.joint_acceleration_limit))
        accel = builder.AddNamedSystem("acceleration_limit", Saturation(-a_max, a_max))
        builder.Connect(pid.get_output_port_control(), accel.get_input_port())
        dynamics = builder.AddNamedSystem("inverse_dynamics", InverseDynamics(control_plant))
        builder.Connect(state, dynamics.get_input_port_estimated_state())
        builder.Connect(accel.get_output_port(), dynamics.get_input_port_desired_acceleration())
        # the motors' torque limits (the model's effort limits), as a real drive has them
        effort = control_plant.GetEffortUpperLimits()
        limit = builder.AddNamedSystem("torque_limit", Saturation(-effort, effort))
        builder.Connect(dynamics.get_output_port_generalized_force(), limit.get_input_port())
        builder.Connect(limit.get_output_port(), plant.get_actuation_input_port(arm))
        return pid, pid.get_input_port_desired_state(), limit.get_output_port()
    if isinstance(c, PdGains):
        gravity = builder.AddNamedSystem("gravity_compensation", GravityCompensation(control_plant))
        builder.Connect(state, gravity.get_input_port())
        builder.Connect(gravity.get_output_port(), plant.get_actuation_input_port(arm))
        return gravity, plant.get_desired_state_input_port(arm), plant.get_net_actuation_output_port(arm)
    raise ValueError(f"robot controller must be InverseDynamicsGains or PdGains, got {c!r}")


# --- the station -------------------------------------------------------------------------------

def MakeStation(builder, robot: RobotConfig, q0, camera: Optional[CameraIntrinsics] = None,
                sensor=None, *, tag=None, X_WO: Optional[RigidTransform] = None,
                target_motion=None, floor_table: bool = True, add_camera=None,
                occluders=(), plate: Optional[PlateConfig] = None, panel=None) -> Station:
    """Add the station to ``builder``: a discrete MultibodyPlant (``robot.plant_period``)
    and SceneGraph with the arm (default positions ``q0``), floor and table, the tag;
    the joint controller; the flange camera; the true camera pose.

    ``add_camera(builder, scene_graph, plant, arm, camera, sensor)``: replaces the camera
    (default: our FrameCapture with its region of interest); it returns a system with
    the ``color_image``, ``depth_image`` and ``image_time`` outputs, and ``roi_hint``
    input if it has one (e.g. Drake's RgbdSensorAsync, benchmarks/bench_async_sensor.py).

    ``camera``: the camera's intrinsics (None: no renderer and no camera);
    ``sensor``: a :class:`SensorConfig` or any object with its attributes (e.g. the
    scenario's Sensor; default ``SensorConfig()``).  ``tag``: a :class:`TagConfig` (or
    anything with ``id`` and ``size``), or None for no tag; at ``X_WO`` (default
    identity), anchored to the world, or moving on its own SceneGraph frame when
    ``target_motion`` (velocity, amplitude, frequency_hz) is given.  Raises
    ``ValueError`` for a bad model path, a missing flange frame, or q0 of the wrong
    size.  The UR5e-class default builds the same plant, controller and camera as
    the eye-in-hand diagram did before the station existed.  ``occluders``: boxes in the
    world, (size (3,) m, X_WB, rgba (4,)) each, seen by the camera (visual geometry, no
    collision): a fault that hides part of the tag.  ``plate``: a :class:`PlateConfig`
    printed with dark shapes, welded to the world at ``X_WO`` (the tag's frame; a fixed
    target only), or None.  ``panel``: a textured panel's
    :class:`~drake_vs.perception.texture.PanelFiles` (photometric VS), welded at ``X_WO``, or None.
    """
    sensor = sensor if sensor is not None else SensorConfig()
    X_WO = RigidTransform() if X_WO is None else RigidTransform(X_WO)
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, time_step=robot.plant_period)
    arm = _add_robot(plant, robot, visual=camera is not None)
    if floor_table:
        robot_model.add_floor_table(plant, collision=robot.contact)
    for k, (size, X_WB, rgba) in enumerate(occluders):
        plant.RegisterVisualGeometry(plant.world_body(), RigidTransform(X_WB), Box(*size),
                                     f"occluder_{k}", np.asarray(rgba, dtype=float))
    added_tag = None
    if tag is not None:
        if robot.eye_to_hand is not None:       # welded to the flange at X_FT
            added_tag = _add_flange_tag(plant, arm, robot, tag)
        elif target_motion is None:
            added_tag = add_tag(plant, None, X_WO, tag.size, tag.id, name="tag")
        else:                               # the tag moves on its own SceneGraph frame
            added_tag = add_moving_tag(builder, scene_graph, X_WO, tag.size, tag.id, target_motion)
    if plate is not None:
        if target_motion is not None:
            raise ValueError("a plate on a moving target is not supported")
        add_plate(plant, X_WO, write_plate_model(plate.size, plate.center, plate.polygons, plate.discs))
        for g in plate_balls(X_WO, plate.spheres):
            plant.RegisterVisualGeometry(plant.world_body(), g)
    if panel is not None:
        if target_motion is not None:
            raise ValueError("a textured panel on a moving target is not supported")
        plant.RegisterVisualGeometry(plant.world_body(), panel_geometry(panel, X_WO))
    plant.Finalize()
    if isinstance(robot.controller, PdGains):
        _set_pd_gains(plant, arm, robot)
    control_plant = make_control_plant(robot)
    n = control_plant.num_positions()
    q0 = np.asarray(q0, dtype=float)
    if q0.shape != (n,):
        raise ValueError(f"q0 must have {n} entries for {robot.model}, got shape {q0.shape}")
    plant.SetDefaultPositions(arm, q0)
    limits = joint_limits(control_plant)
    nominal = (limits.mid_range() if robot.nominal_q is None
               else np.asarray(robot.nominal_q, dtype=float))
    if nominal.shape != (n,):
        raise ValueError(f"nominal_q must have {n} entries, got {nominal.shape}")

    ports = {"arm_state": plant.get_state_output_port(arm),
             "query": scene_graph.get_query_output_port()}
    capture = None
    if camera is not None:
        capture = (add_camera or _add_camera)(builder, scene_graph, plant, arm, camera, sensor)
        for name in ("color_image", "depth_image", "image_time"):
            ports[name] = capture.GetOutputPort(name)
        if capture.HasInputPort("roi_hint"):
            ports["roi_hint"] = capture.GetInputPort("roi_hint")
        if capture.HasOutputPort("window"):
            ports["window"] = capture.GetOutputPort("window")
    controller, desired, torque = _add_joint_controller(builder, robot, plant, control_plant, arm)
    ports["desired_state"] = desired
    ports["torque"] = torque      # what the motors apply (N m): the limited ID torque, or the plant's PD
    camera_pose = builder.AddNamedSystem("camera_pose", FramePose(control_plant, CAMERA_FRAME))
    builder.Connect(plant.get_state_output_port(arm), camera_pose.get_input_port())
    ports["X_WC"] = camera_pose.GetOutputPort("X_WF")
    ports["camera_pose"] = camera_pose.GetOutputPort("pose")
    if robot.eye_to_hand is not None:           # the true tag pose follows the arm
        tag_pose = builder.AddNamedSystem("tag_pose", FramePose(control_plant, TAG_FRAME))
        builder.Connect(plant.get_state_output_port(arm), tag_pose.get_input_port())
        ports["X_WT"], ports["tag_pose"] = tag_pose.GetOutputPort("X_WF"), tag_pose.GetOutputPort("pose")
    return Station(plant=plant, scene_graph=scene_graph, control_plant=control_plant, arm=arm,
                   camera_frame=CAMERA_FRAME, flange_frame=robot.flange_frame, q0=q0,
                   nominal_q=nominal, limits=limits, capture=capture, camera_pose=camera_pose,
                   controller=controller, robot=robot, X_WO=X_WO, tag=added_tag, ports=ports)


def _add_camera(builder, scene_graph, plant, arm, camera: CameraIntrinsics, sensor):
    """FrameCapture rendering through SceneGraph (with its region of interest)."""
    scene_graph.AddRenderer(RENDERER, MakeRenderEngineVtk(RenderEngineVtkParams()))
    frame = plant.GetFrameByName(CAMERA_FRAME, arm)
    renderer = RoiRenderer(camera, plant.GetBodyFrameIdOrThrow(frame.body().index()),
                           frame.GetFixedPoseInBodyFrame(), RENDERER, sensor.roi_margin,
                           roi_share=sensor.roi_share)
    capture = builder.AddNamedSystem("frame_capture", FrameCapture(
        renderer=renderer, fps=sensor.fps,
        capture_offset=sensor.capture_offset, output_delay=sensor.output_delay,
        image_noise=sensor.image_noise, depth_noise=sensor.depth_noise, seed=sensor.noise_seed,
        dropouts=sensor.dropouts))
    builder.Connect(scene_graph.get_query_output_port(), capture.GetInputPort("query"))
    return capture


# --- eye-to-hand ------------------------------------------------------------------------------

def _add_eye_to_hand_frames(plant, arm, flange, config: EyeToHandConfig, *, visual: bool):
    """:data:`CAMERA_FRAME` on the world frame at X_WC and :data:`TAG_FRAME` on the flange at
    X_FT (both in the arm's model instance); with ``visual``, a small camera body behind the
    fixed camera's optical centre.  Returns ``arm``."""
    X_WC = config.camera_pose.transform()
    plant.AddFrame(FixedOffsetFrame(CAMERA_FRAME, plant.world_frame(), X_WC, arm))
    plant.AddFrame(FixedOffsetFrame(TAG_FRAME, flange, config.tag_mount.transform(), arm))
    if visual and plant.geometry_source_is_registered():
        plant.RegisterVisualGeometry(plant.world_body(), X_WC @ RigidTransform([0.0, 0.0, -0.03]),
                                     Box(0.09, 0.03, 0.05), "fixed_camera_body",
                                     np.array([0.1, 0.1, 0.12, 1.0]))
    return arm


def _add_flange_tag(plant, arm, robot: RobotConfig, tag):
    """The tag's visual welded to the flange's body at X_FT (its face along T's +z)."""
    flange = plant.GetFrameByName(robot.flange_frame, arm)
    X_BT = flange.GetFixedPoseInBodyFrame() @ robot.eye_to_hand.tag_mount.transform()
    return add_tag(plant, None, X_BT, tag.size, tag.id, name="tag", body=flange.body())


def tag_pose_at(robot: RobotConfig, q) -> RigidTransform:
    """True X_WT of an eye-to-hand ``robot``'s tag at joint positions ``q`` (forward
    kinematics of the control plant)."""
    if robot.eye_to_hand is None:
        raise ValueError("tag_pose_at: the robot has no eye_to_hand config (the tag is not on the flange)")
    key = repr(robot)
    fk = _TAG_FK_CACHE.get(key)
    if fk is None:
        if len(_TAG_FK_CACHE) >= 16:
            _TAG_FK_CACHE.clear()
        fk = _TAG_FK_CACHE[key] = FramePose(make_control_plant(robot), TAG_FRAME)
    return fk.pose_at(q)


_TAG_FK_CACHE: dict = {}
# --- end eye-to-hand ------------------------------------------------------------------------


__all__ = ["InverseDynamicsGains", "PdGains", "PlateConfig", "RobotConfig", "SensorConfig", "TagConfig",
           "JointLimits", "Station", "MakeStation", "make_control_plant", "camera_pose_at",
           "joint_limits", "CAMERA_FRAME", "RENDERER"]
