"""Scenario files: typed dataclasses loaded from YAML, validated with messages that name the key.

A scenario describes one free-flying-camera IBVS run; see ``diagrams/*.yaml`` and
the README for every key.  Loading is Drake's ``yaml_load_typed`` (unknown keys
rejected) after a pass of our own that names the full path of a bad key or value.
"""
# no "from __future__ import annotations": yaml_load_typed needs real field types

import dataclasses
import math
import typing

from pydrake.common.yaml import yaml_load_typed

from drake_vs.core.se3 import Pose  # noqa: F401  (the scenario's poses)
from drake_vs.diagrams.station import SensorConfig as Sensor, TagConfig as Tag


from drake_vs.app.errors import ScenarioError  # noqa: E402  (re-exported)


@dataclasses.dataclass
class Camera:
    """Intrinsics in pixels, OpenCV convention (centre of the top-left pixel at (0, 0))."""
    width: int = 640
    height: int = 480
    fx: float = 800.0
    fy: float = 800.0
    cx: float = 319.5
    cy: float = 239.5


@dataclasses.dataclass
class Motion:
    """Target motion: p_WO(t) = p_WO(0) + velocity t + amplitude sin(2 pi f t) (m, m/s, Hz).
    With a robot the tag moves on its own SceneGraph frame (it is rendered where it is)."""
    velocity: list[float] = dataclasses.field(default_factory=lambda: [0.0, 0.0, 0.0])
    amplitude: list[float] = dataclasses.field(default_factory=lambda: [0.0, 0.0, 0.0])
    frequency_hz: float = 0.0


@dataclasses.dataclass
class Target:
    """The target in its object frame O and the pose X_WO of O in the world.

    Either ``points`` (m, free-flying camera) or ``tag`` (its 4 corners are the
    points; rendered and detected in the robot diagram).
    """
    points: list[list[float]] = dataclasses.field(default_factory=list)
    tag: typing.Optional[Tag] = None
    X_WO: Pose = dataclasses.field(default_factory=Pose)
    motion: typing.Optional[Motion] = None


@dataclasses.dataclass
class Initial:
    """Initial state: exactly one of cMo (object in camera), X_WC (camera in world)
    or, with a robot, q (joint positions, rad)."""
    cMo: typing.Optional[Pose] = None
    X_WC: typing.Optional[Pose] = None
    q: typing.Optional[list[float]] = None


@dataclasses.dataclass
class Goal:
    """Goal: exactly one of cdMo (desired pose of the object in the camera), pixels,
    or (robot) q, the joint positions whose camera view of the target is the goal.

    ``pixels`` lists the desired (u, v) of each target point, in order.  With
    pixels, ``depth`` (m) gives Z* where the servo settings need it (desired or
    mean interaction matrix, constant or estimated depth defaulting to Z*).
    """
    cdMo: typing.Optional[Pose] = None
    pixels: typing.Optional[list[list[float]]] = None
    depth: typing.Optional[float] = None
    q: typing.Optional[list[float]] = None     # robot: the goal view is taught at these joints


@dataclasses.dataclass
class Gain:
    """Constant gain ``value`` (1/s), or adaptive when gain_at_zero/infinity/slope are all set."""
    value: float = 0.5
    gain_at_zero: typing.Optional[float] = None
    gain_at_infinity: typing.Optional[float] = None
    slope_at_zero: typing.Optional[float] = None


@dataclasses.dataclass
class Inverse:
    """``pinv`` (truncated SVD, singular values below rcond * sigma_max dropped) or ``dls``."""
    method: str = "pinv"
    rcond: float = 1e-6
    damping: float = 0.01


@dataclasses.dataclass
class Saturation:
    """Per-component twist limits (m/s, rad/s); the twist is scaled by one common factor."""
    max_linear: float = math.inf
    max_angular: float = math.inf


@dataclasses.dataclass
class Depth:
    """``mode``: true | constant | estimated.  See :mod:`drake_vs.core.depth`."""
    mode: str = "true"
    value: typing.Optional[float] = None
    window: int = 3
    initial: typing.Optional[float] = None


@dataclasses.dataclass
class PbvsSettings:
    """PBVS: ``form`` cdtc (s = (cd t c, theta u), straight camera path) or cto
    (s = (c t o, theta u), the target origin straight in the image); ``pose``: the
    pose estimate from ``pnp`` (cv2.solvePnP on the image points) or ``truth``
    (free-flying camera only)."""
    form: str = "cdtc"
    pose: str = "pnp"


@dataclasses.dataclass
class Hybrid25dSettings:
    """2.5D: rotation and Z/Z* from the ``homography`` between current and desired
    points, or from the estimated ``pose``; ``zstar``: the depth estimate of the
    reference point (m; null: the true Z*) or ``zstar_factor`` times the true Z*;
    ``reference``: index of the reference point (null: the point of the target
    plane seen at the centroid of the desired image points)."""
    source: str = "homography"
    zstar: typing.Optional[float] = None
    zstar_factor: float = 1.0
    reference: typing.Optional[int] = None


@dataclasses.dataclass
class PartitionedSettings:
    """Partitioned IBVS (Corke & Hutchinson 2001): gains of vz (from sqrt(area)) and
    wz (from a segment angle), null: the servo gain; ``segment``: two point indices
    (null: the longest segment of the desired view).  The L_xy inverted is
    ``servo.interaction``'s: with current (the paper's), a pure rotation of 150-180 deg
    about the optical axis is an unstable path (a tiny perturbation grows into an
    excursion of the camera: several % retreat at 170 deg); desired keeps it pure."""
    gain_z: typing.Optional[float] = None
    gain_wz: typing.Optional[float] = None
    segment: typing.Optional[list[int]] = None


@dataclasses.dataclass
class SwitchingSettings:
    """Switching: ``far`` scheme (pbvs or hybrid25d) until the IBVS error norm
    ||s - s*|| (normalised) falls below ``switch_below``, then ``near`` (ibvs); back
    to far above ``switch_above`` (hysteresis)."""
    far: str = "pbvs"
    near: str = "ibvs"
    switch_below: float = 0.05
    switch_above: float = 0.1


@dataclasses.dataclass
class Servo:
    scheme: str = "ibvs"                  # ibvs | pbvs | hybrid25d | partitioned | switching
    pbvs: PbvsSettings = dataclasses.field(default_factory=PbvsSettings)
    hybrid25d: Hybrid25dSettings = dataclasses.field(default_factory=Hybrid25dSettings)
    partitioned: PartitionedSettings = dataclasses.field(default_factory=PartitionedSettings)
    switching: SwitchingSettings = dataclasses.field(default_factory=SwitchingSettings)
    interaction: str = "current"          # current | desired | mean
    units: str = "normalized"             # normalized | pixels
    gain: Gain = dataclasses.field(default_factory=Gain)
    inverse: Inverse = dataclasses.field(default_factory=Inverse)
    depth: Depth = dataclasses.field(default_factory=Depth)
    continuity_mu: typing.Optional[float] = None     # 1/s; null: off
    saturation: typing.Optional[Saturation] = None
    delay_steps: int = 0                  # free-flying: the command acts this many periods late
    feedforward: str = "none"             # none | true (given target motion) | estimated (from the image)
    feedforward_filter: float = 0.3       # estimated: weight of the newest sample (0..1]
    predictor: bool = False               # Smith-style: predict the features at the time the command acts


@dataclasses.dataclass
class Stop:
    """Run length and stopping rule.

    The run lasts at most ``max_steps`` servo steps.  It has converged when the
    error norm is at most ``error_threshold`` (in the task's units) or, if set,
    the pixel error norm ||s - s*|| in px is at most ``pixel_error_threshold``;
    with ``stop_at_threshold`` the run ends there.  It has diverged when a
    feature leaves the image or goes behind the camera, or the error norm
    exceeds ``divergence_factor`` times its initial value, or the camera runs away:
    a point's depth exceeds ``depth_limit_factor`` times the larger of its initial
    and desired depths (null: no limit).  With a robot a lost
    tag is tolerated for ``lost_timeout`` seconds (default 1 s): never seen by
    then is ``target_not_detected``, lost for longer mid-run is ``target_lost``.
    """
    max_steps: int = 300
    error_threshold: typing.Optional[float] = None
    pixel_error_threshold: typing.Optional[float] = None
    stop_at_threshold: bool = True
    divergence_factor: float = 10.0
    lost_timeout: typing.Optional[float] = None    # robot: s without detection before the run ends (default 1)
    depth_limit_factor: typing.Optional[float] = 10.0   # diverged when the target gets this much deeper


@dataclasses.dataclass
class Robot:
    """The eye-in-hand arm (models/): joint control at 1 kHz.

    ``controller``: inverse_dynamics (Drake's InverseDynamicsController, gains
    kp, kd, ki per joint) or pd (the discrete plant's built-in PD with gravity
    feed-forward).  ``resolution``: dls (damped least squares, ``damping``) or
    diffik (Drake's differential IK with joint limits).  ``hand_eye_error``: the
    estimated X_EC used by the hand-eye transform is the true mount times this.
    ``command_timeout``: without a fresh detection the command decays to zero
    within this time (s).  Your own arm: ``model`` (URDF/SDF path, absolute or relative
    to drake_vs/models), its ``flange_frame``, the ``camera_mount`` pose X_FC (null: the
    shipped bracket's), the ``base_pose`` in the world; a redundant arm (more than 6
    joints) resolved by dls moves its extra joints toward ``nominal_q`` (null: the
    middle of the joint limits) at ``centering_gain`` in the Jacobian's null space.
    """
    model: str = "ur5e_class.urdf"                  # URDF/SDF: absolute, or in drake_vs/models
    flange_frame: str = "flange"                    # the model's frame the camera is mounted on
    camera_mount: typing.Optional[Pose] = None      # X_FC, camera optical frame in the flange; null: ours
    base_pose: Pose = dataclasses.field(default_factory=Pose)
    nominal_q: typing.Optional[list[float]] = None  # dls null-space centering target; null: mid-range
    centering_gain: float = 1.0                     # 1/s, dls with more than 6 joints; 0: off
    plant_period: float = 0.001
    controller: str = "inverse_dynamics"
    # null: inverse_dynamics 1e5 1/s^2 and 632 1/s (316 rad/s, critically damped);
    # pd: the URDF's per-joint gains (N m/rad, N m s/rad)
    kp: typing.Optional[float] = None
    kd: typing.Optional[float] = None
    ki: float = 0.0
    resolution: str = "dls"
    damping: float = 0.01
    acceleration_limit: typing.Optional[float] = None
    hand_eye_error: Pose = dataclasses.field(default_factory=Pose)
    command_timeout: float = 0.2


@dataclasses.dataclass
class Scenario:
    name: str = ""
    description: str = ""
    camera: Camera = dataclasses.field(default_factory=Camera)
    target: Target = dataclasses.field(default_factory=Target)
    initial: Initial = dataclasses.field(default_factory=Initial)
    goal: Goal = dataclasses.field(default_factory=Goal)
    servo: Servo = dataclasses.field(default_factory=Servo)
    period: typing.Optional[float] = None           # servo period (s); with a robot: 1 / sensor.fps
    stop: Stop = dataclasses.field(default_factory=Stop)
    robot: typing.Optional[Robot] = None            # set: the eye-in-hand robot diagram
    sensor: typing.Optional[Sensor] = None          # the robot's camera (default Sensor())
    meshcat: bool = True                            # robot diagram: record meshcat.html

    @property
    def is_robot(self) -> bool:
        return self.robot is not None

    @property
    def sensor_config(self) -> Sensor:
        """The robot's camera settings (the defaults when the file gives none)."""
        return self.sensor or Sensor()

    @property
    def servo_period(self) -> float:
        if self.is_robot:
            return 1.0 / (self.sensor or Sensor()).fps
        return self.period


# --- loading --------------------------------------------------------------------------------

def load_scenario(path: str, overrides: list[str] | None = None) -> Scenario:
    """Load and validate a scenario file; raises :class:`ScenarioError`.

    ``overrides``: "dotted.key=YAML value" strings applied before validation, e.g.
    ``initial.cMo.theta_u_deg=[0, 0, 170]``.
    """
    try:
        with open(path, encoding="utf-8") as f:
            text = f.read()
    except OSError as ex:
        raise ScenarioError(f"cannot read scenario '{path}': {ex.strerror}") from None
    if overrides:
        text = apply_overrides(text, overrides, source=path)
    return parse_scenario(text, source=path)


def apply_overrides(text: str, overrides: list[str], source: str = "<string>") -> str:
    """The scenario YAML ``text`` with "dotted.key=value" overrides applied."""
    import yaml
    data = yaml.safe_load(text) or {}
    for item in overrides:
        if "=" not in item:
            raise ScenarioError(f"--set {item}: expected KEY=VALUE")
        key, value = item.split("=", 1)
        parts = key.strip().split(".")
        node = data
        for part in parts[:-1]:
            if not isinstance(node.get(part, {}), dict):
                raise ScenarioError(f"--set {key}: '{part}' is not a mapping")
            node = node.setdefault(part, {})
        try:
            node[parts[-1]] = yaml.safe_load(value)
        except yaml.YAMLError as ex:
            raise ScenarioError(f"--set {key}: value is not valid YAML: {ex}") from None
    return yaml.safe_dump(data, sort_keys=False)


def parse_scenario(text: str, source: str = "<string>") -> Scenario:
    """Parse and validate scenario YAML ``text``; ``source`` names it in messages."""
    import yaml
    try:
        raw = yaml.safe_load(text)
    except yaml.YAMLError as ex:
        raise ScenarioError(f"{source}: not valid YAML: {ex}") from None
    if raw is None:
        raw = {}
    if not isinstance(raw, dict):
        raise ScenarioError(f"{source}: a scenario is a mapping of keys, got {type(raw).__name__}")
    try:
        _check_types(raw, Scenario, "")
    except ScenarioError as ex:
        raise ScenarioError(f"{source}: {ex}") from None
    try:
        scenario = yaml_load_typed(schema=Scenario, data=text)
    except Exception as ex:  # our own pass should have caught it; keep Drake's words
        raise ScenarioError(f"{source}: {ex}") from None
    try:
        validate(scenario)
    except (ScenarioError, ValueError) as ex:
        raise ScenarioError(f"{source}: {ex}") from None
    return scenario


def _describe(value) -> str:
    return f"{value!r} ({type(value).__name__})"


def _check_types(value, schema, path: str) -> None:
    """Raise ScenarioError naming ``path`` when ``value`` does not fit ``schema``."""
    where = path or "scenario"
    origin = typing.get_origin(schema)
    if origin is typing.Union:
        args = [a for a in typing.get_args(schema) if a is not type(None)]
        if value is None:
            return
        return _check_types(value, args[0], path)
    if dataclasses.is_dataclass(schema):
        if not isinstance(value, dict):
            raise ScenarioError(f"{where}: expected a mapping, got {_describe(value)}")
        fields = {f.name: f for f in dataclasses.fields(schema)}
        hints = typing.get_type_hints(schema)
        for key, item in value.items():
            if key not in fields:
                raise ScenarioError(
                    f"{path + '.' if path else ''}{key}: unknown key; "
                    f"{where} accepts {', '.join(fields)}")
            _check_types(item, hints[key], f"{path + '.' if path else ''}{key}")
        return
    if origin is list:
        (item_type,) = typing.get_args(schema)
        if not isinstance(value, list):
            raise ScenarioError(f"{where}: expected a list, got {_describe(value)}")
        for i, item in enumerate(value):
            _check_types(item, item_type, f"{where}[{i}]")
        return
    if schema is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            # YAML 1.1 reads '.inf' as float already; accept the strings inf / -inf too
            if not (isinstance(value, str) and value.strip().lower() in ("inf", "+inf", "-inf")):
                raise ScenarioError(f"{where}: expected a number, got {_describe(value)}")
        return
    if schema is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ScenarioError(f"{where}: expected a whole number, got {_describe(value)}")
        return
    if schema is bool:
        if not isinstance(value, bool):
            raise ScenarioError(f"{where}: expected true or false, got {_describe(value)}")
        return
    if schema is str:
        if not isinstance(value, str):
            raise ScenarioError(f"{where}: expected a string, got {_describe(value)}")
        return


SCHEMES = ("ibvs", "pbvs", "hybrid25d", "partitioned", "switching")

_CHOICES = {
    "servo.scheme": SCHEMES,
    "servo.pbvs.form": ("cdtc", "cto"),
    "servo.pbvs.pose": ("pnp", "truth"),
    "servo.hybrid25d.source": ("homography", "pose"),
    "servo.switching.far": ("pbvs", "hybrid25d"),
    "servo.switching.near": ("ibvs",),
    "servo.interaction": ("current", "desired", "mean"),
    "servo.feedforward": ("none", "true", "estimated"),
    "servo.units": ("normalized", "pixels"),
    "servo.inverse.method": ("pinv", "dls"),
    "servo.depth.mode": ("true", "constant", "estimated"),
}


def _require(ok: bool, message: str) -> None:
    if not ok:
        raise ScenarioError(message)


def _check_pose(pose: Pose, key: str) -> None:
    _require(len(pose.translation) == 3, f"{key}.translation: expected 3 numbers, got {len(pose.translation)}")
    _require(len(pose.theta_u_deg) == 3, f"{key}.theta_u_deg: expected 3 numbers, got {len(pose.theta_u_deg)}")
    _require(all(math.isfinite(v) for v in pose.translation + pose.theta_u_deg), f"{key}: values must be finite")


def validate(sc: Scenario) -> None:
    """Semantic checks: ranges, exclusive choices, geometry at the start and the goal."""
    for key, choices in _CHOICES.items():
        obj = sc
        for part in key.split("."):
            obj = getattr(obj, part)
        _require(obj in choices, f"{key}: '{obj}' is not one of {', '.join(choices)}")
    if sc.is_robot:
        _validate_robot(sc)
    else:
        _require(sc.period is not None, "period: the servo period (s) is required")
        _require(math.isfinite(sc.period) and sc.period > 0,
                 f"period: must be a positive number of seconds, got {sc.period}")
        _require(sc.sensor is None, "sensor: only used with a robot (give robot: {...})")
    _require(sc.stop.max_steps >= 1, f"stop.max_steps: must be at least 1, got {sc.stop.max_steps}")
    _require(sc.stop.divergence_factor > 1, f"stop.divergence_factor: must exceed 1, got {sc.stop.divergence_factor}")
    _require(sc.stop.depth_limit_factor is None or sc.stop.depth_limit_factor > 1,
             f"stop.depth_limit_factor: must exceed 1, got {sc.stop.depth_limit_factor}")
    for key in ("error_threshold", "pixel_error_threshold"):
        v = getattr(sc.stop, key)
        _require(v is None or v > 0, f"stop.{key}: must be positive, got {v}")
    _require(sc.stop.error_threshold is not None or sc.stop.pixel_error_threshold is not None,
             "stop: give error_threshold or pixel_error_threshold (what 'converged' means)")
    c = sc.camera
    _require(c.width > 0 and c.height > 0, f"camera: width and height must be positive, got {c.width}x{c.height}")
    _require(c.fx > 0 and c.fy > 0, f"camera: fx and fy must be positive, got {c.fx}, {c.fy}")
    if sc.target.tag is not None:
        _require(not sc.target.points, "target: give points or tag, not both")
        _require(sc.target.tag.size > 0, f"target.tag.size: must be positive, got {sc.target.tag.size}")
        _require(sc.target.tag.id >= 0, f"target.tag.id: must be >= 0, got {sc.target.tag.id}")
        n_points = 4
    else:
        pts = sc.target.points
        _require(len(pts) >= 3, f"target.points: IBVS on points needs at least 3 points, got {len(pts)}")
        for i, p in enumerate(pts):
            _require(len(p) == 3, f"target.points[{i}]: expected (x, y, z) in m, got {p}")
        n_points = len(pts)
    _check_pose(sc.target.X_WO, "target.X_WO")
    if not sc.is_robot:
        _require(sc.initial.q is None, "initial.q: joint positions need a robot")
        _require((sc.initial.cMo is None) != (sc.initial.X_WC is None),
                 "initial: give exactly one of cMo or X_WC")
        _check_pose(sc.initial.cMo or sc.initial.X_WC, "initial.cMo" if sc.initial.cMo else "initial.X_WC")
    g = sc.goal
    _require(g.q is None or sc.is_robot, "goal.q: joint positions need a robot")
    _require(sum(x is not None for x in (g.cdMo, g.pixels, g.q)) == 1,
             "goal: give exactly one of cdMo, pixels" + (" or q" if sc.is_robot else ""))
    if g.q is not None:
        _require(g.depth is None, "goal.depth: only used with goal.pixels")
    elif g.cdMo is not None:
        _check_pose(g.cdMo, "goal.cdMo")
        _require(g.depth is None, "goal.depth: only used with goal.pixels (cdMo gives the depths)")
    else:
        _require(len(g.pixels) == n_points,
                 f"goal.pixels: {len(g.pixels)} pixels for {n_points} target points")
        for i, uv in enumerate(g.pixels):
            _require(len(uv) == 2, f"goal.pixels[{i}]: expected (u, v), got {uv}")
        _require(g.depth is None or g.depth > 0, f"goal.depth: must be positive, got {g.depth}")
    gain = sc.servo.gain
    adaptive = [gain.gain_at_zero, gain.gain_at_infinity, gain.slope_at_zero]
    _require(all(v is None for v in adaptive) or all(v is not None for v in adaptive),
             "servo.gain: an adaptive gain needs gain_at_zero, gain_at_infinity and slope_at_zero")
    _require(gain.value > 0, f"servo.gain.value: must be positive, got {gain.value}")
    _require(sc.servo.inverse.rcond >= 0, f"servo.inverse.rcond: must be >= 0, got {sc.servo.inverse.rcond}")
    _require(sc.servo.inverse.damping >= 0, f"servo.inverse.damping: must be >= 0, got {sc.servo.inverse.damping}")
    _require(sc.servo.depth.window >= 1, f"servo.depth.window: must be at least 1, got {sc.servo.depth.window}")
    for key in ("value", "initial"):
        v = getattr(sc.servo.depth, key)
        _require(v is None or v > 0, f"servo.depth.{key}: must be positive, got {v}")
    _validate_scheme(sc, n_points)
    _require(sc.servo.delay_steps >= 0, f"servo.delay_steps: must be >= 0, got {sc.servo.delay_steps}")
    if sc.target.motion is not None:
        m = sc.target.motion
        _require(len(m.velocity) == 3 and len(m.amplitude) == 3, "target.motion: velocity and amplitude are 3-vectors")
        _require(m.frequency_hz >= 0, "target.motion.frequency_hz: must be >= 0")
    ff = sc.servo.feedforward
    _require(ff == "none" or sc.servo.scheme == "ibvs", "servo.feedforward: for the ibvs scheme")
    _require(ff != "estimated" or not sc.is_robot,
             "servo.feedforward: 'estimated' is for the free-flying camera; a robot can use 'true'")
    _require(ff == "none" or sc.servo.units == "normalized" or not sc.is_robot,
             "servo.feedforward: with a robot, use normalized feature units")
    _require(0 < sc.servo.feedforward_filter <= 1, "servo.feedforward_filter: must be in (0, 1]")
    _require(not sc.servo.predictor or (sc.servo.scheme == "ibvs" and not sc.is_robot),
             "servo.predictor: for the ibvs scheme on the free-flying camera")
    _require(sc.servo.delay_steps == 0 or not sc.is_robot,
             "servo.delay_steps: for the free-flying camera; a robot's delays are sensor.output_delay "
             "and sensor.processing_delay")
    _require(sc.servo.continuity_mu is None or sc.servo.continuity_mu > 0,
             f"servo.continuity_mu: must be positive, got {sc.servo.continuity_mu}")
    if sc.servo.saturation is not None:
        _require(sc.servo.saturation.max_linear > 0 and sc.servo.saturation.max_angular > 0,
                 "servo.saturation: limits must be positive")
    # geometry: the target must be seen at the start (and at the goal, for a pose goal);
    # with a robot the start is checked by running (an unseen tag is a run outcome)
    from drake_vs.app import builders as setup  # local import: builders depends on this module
    setup.check_geometry(sc)


def _validate_scheme(sc: Scenario, n_points: int) -> None:
    sv = sc.servo
    used = {sv.scheme} if sv.scheme != "switching" else {sv.switching.far, sv.switching.near}
    if "pbvs" in used or ("hybrid25d" in used and sv.hybrid25d.source == "pose"):
        _require(not (sv.pbvs.pose == "truth" and sc.is_robot),
                 "servo.pbvs.pose: 'truth' is for the free-flying camera; a robot estimates it by PnP")
    needs_model = "pbvs" in used or "hybrid25d" in used
    _require(not needs_model or sc.goal.pixels is None,
             f"servo.scheme: {sv.scheme} needs the desired pose (goal.cdMo or goal.q), "
             "not only desired pixels")
    if "hybrid25d" in used:
        _require(n_points >= 4, f"servo.scheme: hybrid25d needs at least 4 points, got {n_points}")
        _require(sv.hybrid25d.zstar is None or sv.hybrid25d.zstar > 0, "servo.hybrid25d.zstar: must be positive")
        _require(sv.hybrid25d.zstar_factor > 0, "servo.hybrid25d.zstar_factor: must be positive")
        _require(sv.hybrid25d.reference is None or 0 <= sv.hybrid25d.reference < n_points,
                 f"servo.hybrid25d.reference: a point index in [0, {n_points}), or null (centroid)")
    if "pbvs" in used and sv.pbvs.pose == "pnp":
        _require(n_points >= 4, f"servo.pbvs.pose: PnP needs at least 4 points, got {n_points}")
    if sv.scheme == "partitioned":
        p = sv.partitioned
        for key in ("gain_z", "gain_wz"):
            v = getattr(p, key)
            _require(v is None or v > 0, f"servo.partitioned.{key}: must be positive")
        _require(p.segment is None or (len(p.segment) == 2 and p.segment[0] != p.segment[1]
                                       and all(0 <= i < n_points for i in p.segment)),
                 f"servo.partitioned.segment: two different point indices in [0, {n_points})")
    if sv.scheme == "switching":
        w = sv.switching
        _require(0 < w.switch_below < w.switch_above,
                 "servo.switching: need 0 < switch_below < switch_above (hysteresis)")
    # what each scheme can honour (the one law takes interaction, gain, inverse, continuity
    # and saturation for all); nothing is accepted and ignored
    if sv.scheme in ("pbvs", "hybrid25d"):
        _require(sv.depth.mode == "true",
                 f"servo.depth: {sv.scheme} uses no point depths"
                 + (" (its depth is servo.hybrid25d.zstar / zstar_factor)" if sv.scheme == "hybrid25d" else "")
                 + "; remove servo.depth")
    if sv.scheme != "ibvs":
        _require(sv.units == "normalized", f"servo.units: 'pixels' is for the ibvs scheme only, not {sv.scheme}")
    if sv.scheme != "partitioned":
        p = sv.partitioned
        _require(p.gain_z is None and p.gain_wz is None and p.segment is None,
                 f"servo.partitioned: settings of the partitioned scheme, not {sv.scheme}")
    if "pbvs" not in used and not ("hybrid25d" in used and sv.hybrid25d.source == "pose"):
        _require(sv.pbvs.form == "cdtc" and sv.pbvs.pose == "pnp" or "pbvs" in used,
                 f"servo.pbvs: settings of the pbvs scheme, not {sv.scheme}")


_ROBOT_CHOICES = {"robot.controller": ("inverse_dynamics", "pd"), "robot.resolution": ("dls", "diffik")}


def _validate_robot(sc: Scenario) -> None:
    r = sc.robot
    for key, choices in _ROBOT_CHOICES.items():
        value = getattr(r, key.split(".")[1])
        _require(value in choices, f"{key}: '{value}' is not one of {', '.join(choices)}")
    _require(r.plant_period > 0, f"robot.plant_period: must be positive, got {r.plant_period}")
    for key in ("kp", "kd", "ki", "damping"):
        v = getattr(r, key)
        _require(v is None or v >= 0, f"robot.{key}: must be >= 0, got {v}")
    _require(r.command_timeout > 0, f"robot.command_timeout: must be positive, got {r.command_timeout}")
    _require(r.acceleration_limit is None or r.acceleration_limit > 0,
             f"robot.acceleration_limit: must be positive, got {r.acceleration_limit}")
    _check_pose(r.hand_eye_error, "robot.hand_eye_error")
    s = sc.sensor or Sensor()
    _require(math.isfinite(s.fps) and s.fps > 0, f"sensor.fps: must be positive, got {s.fps}")
    _require(0 <= s.capture_offset < 1.0 / s.fps,
             f"sensor.capture_offset: must be in [0, 1/fps) = [0, {1.0 / s.fps:.4g}) s, got {s.capture_offset}")
    _require(s.output_delay >= 0, f"sensor.output_delay: must be >= 0, got {s.output_delay}")
    _require(s.processing_delay >= r.plant_period,
             f"sensor.processing_delay: must be at least one plant period ({r.plant_period} s), "
             f"got {s.processing_delay}")
    _require(s.image_noise >= 0 and s.depth_noise >= 0, "sensor: noise levels must be >= 0")
    _require(s.roi_margin is None or s.roi_margin >= 0, f"sensor.roi_margin: must be >= 0, got {s.roi_margin}")
    for i, w in enumerate(s.dropouts):
        _require(len(w) == 2 and w[1] > w[0] >= 0,
                 f"sensor.dropouts[{i}]: expected [start, end] with 0 <= start < end, got {w}")
    _require(r.command_timeout > 1.5 / s.fps,
             f"robot.command_timeout: must exceed 1.5 frame periods ({1.5 / s.fps:.3g} s)")
    _require(sc.period is None or abs(sc.period - 1.0 / s.fps) < 1e-12,
             "period: with a robot the servo runs at the camera rate; omit period or set 1/fps")
    _require(sc.target.tag is not None, "target.tag: the robot diagram detects an AprilTag; give target.tag")
    _require(sc.initial.q is not None and sc.initial.cMo is None and sc.initial.X_WC is None,
             "initial: with a robot give initial.q (joint positions, rad) only")
    from drake_vs.app import builders
    try:
        nq = builders.robot_joint_count(sc)
    except (ValueError, RuntimeError) as ex:
        raise ScenarioError(f"robot.model: {ex}") from None
    _require(len(sc.initial.q) == nq, f"initial.q: expected {nq} joint positions for {r.model}, "
             f"got {len(sc.initial.q)}")
    _require(sc.goal.q is None or len(sc.goal.q) == nq,
             f"goal.q: expected {nq} joint positions for {r.model}, got {len(sc.goal.q or [])}")
    _require(r.nominal_q is None or len(r.nominal_q) == nq,
             f"robot.nominal_q: expected {nq} joint positions, got {len(r.nominal_q or [])}")
    _require(r.centering_gain >= 0, f"robot.centering_gain: must be >= 0, got {r.centering_gain}")
