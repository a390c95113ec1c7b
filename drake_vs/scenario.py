"""Scenario files: typed dataclasses loaded from YAML, validated with messages that name the key.

A scenario describes one free-flying-camera IBVS run; see ``diagrams/*.yaml`` and
the README for every key.  Loading is Drake's ``yaml_load_typed`` (unknown keys
rejected) after a pass of our own that names the full path of a bad key or value.
"""
# no "from __future__ import annotations": yaml_load_typed needs real field types

import dataclasses
import math
import typing

import numpy as np
from pydrake.common.yaml import yaml_load_typed


class ScenarioError(ValueError):
    """A scenario that cannot be built; the message names the offending key."""


@dataclasses.dataclass
class Pose:
    """A rigid transform: translation (m) and rotation as an angle-axis vector theta*u (deg)."""
    translation: list[float] = dataclasses.field(default_factory=lambda: [0.0, 0.0, 0.0])
    theta_u_deg: list[float] = dataclasses.field(default_factory=lambda: [0.0, 0.0, 0.0])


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
class Target:
    """Points of the target in its object frame O (m), and the pose X_WO of O in the world."""
    points: list[list[float]] = dataclasses.field(default_factory=list)
    X_WO: Pose = dataclasses.field(default_factory=Pose)


@dataclasses.dataclass
class Initial:
    """Initial camera pose: exactly one of cMo (object in camera) or X_WC (camera in world)."""
    cMo: typing.Optional[Pose] = None
    X_WC: typing.Optional[Pose] = None


@dataclasses.dataclass
class Goal:
    """Goal: exactly one of cdMo (desired pose of the object in the camera) or pixels.

    ``pixels`` lists the desired (u, v) of each target point, in order.  With
    pixels, ``depth`` (m) gives Z* where the servo settings need it (desired or
    mean interaction matrix, constant or estimated depth defaulting to Z*).
    """
    cdMo: typing.Optional[Pose] = None
    pixels: typing.Optional[list[list[float]]] = None
    depth: typing.Optional[float] = None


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
    """``mode``: true | constant | estimated.  See :mod:`drake_vs.depth`."""
    mode: str = "true"
    value: typing.Optional[float] = None
    window: int = 3
    initial: typing.Optional[float] = None


@dataclasses.dataclass
class Servo:
    interaction: str = "current"          # current | desired | mean
    units: str = "normalized"             # normalized | pixels
    gain: Gain = dataclasses.field(default_factory=Gain)
    inverse: Inverse = dataclasses.field(default_factory=Inverse)
    depth: Depth = dataclasses.field(default_factory=Depth)
    continuity_mu: typing.Optional[float] = None     # 1/s; null: off
    saturation: typing.Optional[Saturation] = None


@dataclasses.dataclass
class Stop:
    """Run length and stopping rule.

    The run lasts at most ``max_steps`` servo steps.  It has converged when the
    error norm is at most ``error_threshold`` (in the task's units) or, if set,
    the pixel error norm ||s - s*|| in px is at most ``pixel_error_threshold``;
    with ``stop_at_threshold`` the run ends there.  It has diverged when a
    feature leaves the image or goes behind the camera, or the error norm
    exceeds ``divergence_factor`` times its initial value.
    """
    max_steps: int = 300
    error_threshold: typing.Optional[float] = None
    pixel_error_threshold: typing.Optional[float] = None
    stop_at_threshold: bool = True
    divergence_factor: float = 10.0


@dataclasses.dataclass
class Scenario:
    name: str = ""
    description: str = ""
    camera: Camera = dataclasses.field(default_factory=Camera)
    target: Target = dataclasses.field(default_factory=Target)
    initial: Initial = dataclasses.field(default_factory=Initial)
    goal: Goal = dataclasses.field(default_factory=Goal)
    servo: Servo = dataclasses.field(default_factory=Servo)
    period: float = 0.04
    stop: Stop = dataclasses.field(default_factory=Stop)


# --- loading --------------------------------------------------------------------------------

def load_scenario(path: str) -> Scenario:
    """Load and validate a scenario file; raises :class:`ScenarioError`."""
    try:
        with open(path, encoding="utf-8") as f:
            text = f.read()
    except OSError as ex:
        raise ScenarioError(f"cannot read scenario '{path}': {ex.strerror}") from None
    return parse_scenario(text, source=path)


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


_CHOICES = {
    "servo.interaction": ("current", "desired", "mean"),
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
    _require(math.isfinite(sc.period) and sc.period > 0, f"period: must be a positive number of seconds, got {sc.period}")
    _require(sc.stop.max_steps >= 1, f"stop.max_steps: must be at least 1, got {sc.stop.max_steps}")
    _require(sc.stop.divergence_factor > 1, f"stop.divergence_factor: must exceed 1, got {sc.stop.divergence_factor}")
    for key in ("error_threshold", "pixel_error_threshold"):
        v = getattr(sc.stop, key)
        _require(v is None or v > 0, f"stop.{key}: must be positive, got {v}")
    _require(sc.stop.error_threshold is not None or sc.stop.pixel_error_threshold is not None,
             "stop: give error_threshold or pixel_error_threshold (what 'converged' means)")
    c = sc.camera
    _require(c.width > 0 and c.height > 0, f"camera: width and height must be positive, got {c.width}x{c.height}")
    _require(c.fx > 0 and c.fy > 0, f"camera: fx and fy must be positive, got {c.fx}, {c.fy}")
    pts = sc.target.points
    _require(len(pts) >= 3, f"target.points: IBVS on points needs at least 3 points, got {len(pts)}")
    for i, p in enumerate(pts):
        _require(len(p) == 3, f"target.points[{i}]: expected (x, y, z) in m, got {p}")
    _check_pose(sc.target.X_WO, "target.X_WO")
    _require((sc.initial.cMo is None) != (sc.initial.X_WC is None), "initial: give exactly one of cMo or X_WC")
    _check_pose(sc.initial.cMo or sc.initial.X_WC, "initial.cMo" if sc.initial.cMo else "initial.X_WC")
    g = sc.goal
    _require((g.cdMo is None) != (g.pixels is None), "goal: give exactly one of cdMo or pixels")
    if g.cdMo is not None:
        _check_pose(g.cdMo, "goal.cdMo")
        _require(g.depth is None, "goal.depth: only used with goal.pixels (cdMo gives the depths)")
    else:
        _require(len(g.pixels) == len(pts),
                 f"goal.pixels: {len(g.pixels)} pixels for {len(pts)} target points")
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
    _require(sc.servo.continuity_mu is None or sc.servo.continuity_mu > 0,
             f"servo.continuity_mu: must be positive, got {sc.servo.continuity_mu}")
    if sc.servo.saturation is not None:
        _require(sc.servo.saturation.max_linear > 0 and sc.servo.saturation.max_angular > 0,
                 "servo.saturation: limits must be positive")
    # geometry: the target must be seen at the start (and at the goal, for a pose goal)
    from drake_vs import setup  # local import: setup depends on this module
    setup.check_geometry(sc)
