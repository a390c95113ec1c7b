"""The scenario's ``servo.scheme`` blocks of the point-target schemes: each builds the task
the one law runs (:meth:`SchemeConfig.make_task`), registered in
:data:`drake_vs.core.registry.SCHEMES` (the class name is the tag, :attr:`SchemeConfig.name`
the name ``drake-vs compare --schemes`` takes).

A scheme from a plugin is a dataclass derived from :class:`SchemeConfig` whose ``make_task``
returns a :class:`~drake_vs.core.task.Task` (its ``terms`` from the image points, their
depths and, when ``"X_CO"`` is among its ``inputs``, the pose estimate its block's ``pose``
field names: ``pnp`` or ``truth``).  At load time :meth:`SchemeConfig.check` refuses what
the block cannot do in the scenario (:class:`SchemeCheck`: the target's size, the platform,
the goal, the servo options set), with a message naming the key.  The schemes that servo on
a textured panel (photometric, learned pose) are built by the app.  The uncalibrated law
(:class:`Broyden`) is a stateful task of the same law, on the goal image's pixels.
"""
from __future__ import annotations

import dataclasses
import typing

import numpy as np
from pydrake.math import RigidTransform

from drake_vs.core import schemes
from drake_vs.core.broyden import BroydenConfig, BroydenTask
from drake_vs.core.camera import CameraIntrinsics
from drake_vs.core.constrained import SOLVERS, QpTask
from drake_vs.core.feature_task import FeatureTask
from drake_vs.core.features.config import FEATURES, FeatureContext
from drake_vs.core.features.image_moments import PIXEL_MODELS
from drake_vs.core.features.three_d import Points
from drake_vs.core.predictive import MODELS, NLP_SOLVERS, PredictiveTask
from drake_vs.core.registry import SCHEMES, ConfigError, bounded
from drake_vs.core.task import ServoLaw, Task


@dataclasses.dataclass(frozen=True)
class SchemeContext:
    """What a scheme's builder may use, from the scenario: the ``law`` (gain, inverse,
    saturation), the goal pose ``desired_pose`` (cdMo; None for a goal in pixels), the target's
    ``object_points`` (n, 3) m in O, the desired points ``desired_xy`` (n, 2) normalised and
    depths ``desired_depth`` (n,) m (or None), and ``point_task`` (the scenario's point IBVS
    task: depth policy, units and robust weights applied).  For a law on pixels: the goal
    image ``goal_uv`` (n, 2) px (the true camera's view at the goal), the law's camera model
    ``pixel_camera`` and the ``true_camera`` (:class:`~drake_vs.core.camera.CameraIntrinsics`),
    the servo ``period`` (s), whether the platform is a ``robot`` (its commands then joint
    velocities), ``num_inputs`` (6, or the robot's joints) and ``model_jacobian()``, the
    image Jacobian a calibrated law would believe at the start (px per input unit)."""
    law: ServoLaw
    desired_pose: RigidTransform | None
    object_points: np.ndarray
    desired_xy: np.ndarray
    desired_depth: np.ndarray | None
    point_task: Task
    goal_uv: np.ndarray | None = None
    pixel_camera: CameraIntrinsics | None = None
    true_camera: CameraIntrinsics | None = None
    period: float = 0.0
    robot: bool = False
    num_inputs: int = 6
    model_jacobian: typing.Callable[[], np.ndarray] | None = None


@dataclasses.dataclass(frozen=True)
class SchemeCheck:
    """What a scheme block's load-time check may use: the target's ``n_points``, its
    ``points_O`` (n, 3) m, whether the platform is a ``robot``, whether the goal is given
    in ``goal_pixels`` only (no desired pose) or as ``goal_joints``, and ``options``: the
    scenario keys set that a scheme may not honour (``servo.depth`` when not measured,
    ``servo.units`` when pixels, ``servo.feedforward``, ``servo.robust``,
    ``servo.continuity_mu``, ``servo.saturation``, ``servo.outlier_rejection``,
    ``servo.feature_filter``, ``platform.delay_steps``, ``platform.predictor``), and whether
    the platform is ``eye_to_hand`` (the camera fixed in the world), and the camera's
    ``image_size``."""
    n_points: int
    points_O: np.ndarray
    robot: bool
    goal_pixels: bool
    goal_joints: bool
    options: frozenset = frozenset()
    eye_to_hand: bool = False
    #: (width, height) of the camera's image, px (None: not known)
    image_size: tuple | None = None


def _require(ok: bool, message: str) -> None:
    if not ok:
        raise ConfigError(message)


def _choice(value: str, key: str, choices) -> None:
    _require(value in choices, f"{key}: '{value}' is not one of {', '.join(choices)}")


@SCHEMES.set_base
@dataclasses.dataclass
class SchemeConfig:
    """The base of a point-target scheme's block."""
    #: the scheme's name in ``drake-vs compare --schemes`` and the summary
    name: typing.ClassVar[str] = ""
    #: servos on target.texture's image (the panel, the desired image, the region)
    textured: typing.ClassVar[bool] = False
    #: its task's point rows take the depths of servo.depth (else it refuses a depth source)
    point_depths: typing.ClassVar[bool] = False
    #: the point IBVS task's own options apply: servo.units pixels, servo.feedforward,
    #: servo.robust, platform.predictor
    point_ibvs: typing.ClassVar[bool] = False
    #: its goal is the goal image (the true camera's view at the goal: teach by showing),
    #: whatever servo.camera_model.desired says
    taught_goal: typing.ClassVar[bool] = False
    #: its task is a law of its own (a stateful estimator): ``--controller`` cannot replace it
    own_law: typing.ClassVar[bool] = False

    def make_task(self, ctx: SchemeContext) -> Task:
        raise NotImplementedError(f"{type(self).__name__}.make_task")

    def variants(self) -> list:
        """The blocks whose tasks the law runs (one; two for a switching scheme)."""
        return [self]

    def reads_image(self) -> bool:
        """Whether the law reads the measured image points (else only a true pose: the
        measurement faults, filters and outlier rejection would be ignored)."""
        return True

    def check(self, key: str, ctx: SchemeCheck) -> None:
        """Refuse (:class:`~drake_vs.core.registry.ConfigError`, naming the key) what the
        block cannot do in the scenario: here the servo options only the point IBVS task
        honours, and a depth source for a task without point depths; a block adds its own."""
        if "servo.depth" in ctx.options and not self.point_depths:
            _require(False, f"servo.depth: {self.name} uses no point depths; remove servo.depth")
        if not self.point_ibvs:
            _require("servo.units" not in ctx.options,
                     f"servo.units: 'pixels' is for the ibvs scheme only, not {self.name}")
            _require("servo.feedforward" not in ctx.options, f"servo.feedforward: for the ibvs scheme, not {self.name}")
            _require("servo.robust" not in ctx.options, f"servo.robust: for the ibvs scheme, not {self.name}")
            _require("platform.predictor" not in ctx.options,
                     f"platform.predictor: for the ibvs scheme, not {self.name}")

    def measures_on_image(self) -> bool:
        """Whether its features are measured on the robot's rendered images (beyond the
        points: detected lines and regions)."""
        return False

    def printed_shapes(self) -> list:
        """(key, :class:`~drake_vs.core.features.config.PrintedShape`) of what the robot's
        images measure on target.plate ([] for none)."""
        return []


def _check_pose_source(block, key: str, ctx: SchemeCheck, pnp_points: bool = True) -> None:
    """A ``pose`` field: pnp or truth, truth only free-flying, PnP on at least 4 points."""
    _choice(block.pose, f"{key}.pose", ("pnp", "truth"))
    _require(not (block.pose == "truth" and ctx.robot),
             f"{key}.pose: 'truth' is for the free-flying camera; a robot estimates it by PnP")
    _require(not (pnp_points and block.pose == "pnp" and ctx.n_points < 4),
             f"{key}.pose: PnP needs at least 4 points, got {ctx.n_points}")
    _require(not ctx.goal_pixels,
             f"servo.scheme: {block.name} needs the desired pose (goal !ObjectInCamera or "
             "!Joints), not only desired pixels")


@SCHEMES.register
@dataclasses.dataclass
class Ibvs(SchemeConfig):
    """IBVS on the target's points (n >= 3)."""
    name = "ibvs"
    point_depths = True
    point_ibvs = True

    def make_task(self, ctx):
        return ctx.point_task


@SCHEMES.register
@dataclasses.dataclass
class Pbvs(SchemeConfig):
    """PBVS: ``form`` cdtc (s = (cd t c, theta u): the camera centre on a straight line) or
    cto (s = (c t o, theta u): the target origin straight in the image); ``pose``: the
    pose estimate from ``pnp`` (cv2.solvePnP on the image points) or ``truth``
    (free-flying camera only)."""
    name = "pbvs"
    form: str = "cdtc"
    pose: str = "pnp"

    def make_task(self, ctx):
        return schemes.Pbvs(desired_pose=ctx.desired_pose, form=self.form, law=ctx.law)

    def reads_image(self):
        return self.pose == "pnp"

    def check(self, key, ctx):
        _choice(self.form, f"{key}.form", ("cdtc", "cto"))
        _check_pose_source(self, key, ctx)
        super().check(key, ctx)


@SCHEMES.register
@dataclasses.dataclass
class Hybrid25d(SchemeConfig):
    """2.5D (Malis): rotation and Z/Z* from the ``homography`` of current and desired points,
    or from the estimated ``pose`` (then ``pose`` says which estimate, as for PBVS);
    ``zstar``: the depth estimate of the reference point (m; null: the true Z*) or
    ``zstar_factor`` times the true Z*; ``reference``: index of the reference point
    (null: the point of the target plane seen at the centroid of the desired points)."""
    name = "hybrid25d"
    source: str = "homography"
    pose: str = "pnp"
    zstar: typing.Optional[float] = bounded(None, 0.0, 1e3, low_open=True)
    zstar_factor: float = bounded(1.0, 0.0, 1e3, low_open=True)
    reference: typing.Optional[int] = bounded(None, 0, 1e6)

    def make_task(self, ctx):
        args = dict(law=ctx.law, depth_ratio_source=self.source, desired_pose=ctx.desired_pose,
                    object_points=ctx.object_points,
                    reference="centroid" if self.reference is None else self.reference)
        Zstar = self.zstar
        if Zstar is None:      # the true Z* of the reference point, times the factor
            Zstar = schemes.Hybrid25D(**args).Zstar_used * self.zstar_factor
        return schemes.Hybrid25D(Zstar_estimate=Zstar, **args)

    def reads_image(self):
        return self.source == "homography" or self.pose == "pnp"

    def check(self, key, ctx):
        _check_pose_source(self, key, ctx, pnp_points=False)
        _choice(self.source, f"{key}.source", ("homography", "pose"))
        _require(ctx.n_points >= 4, f"servo.scheme: hybrid25d needs at least 4 points, got {ctx.n_points}")
        _require(self.reference is None or 0 <= self.reference < ctx.n_points,
                 f"{key}.reference: a point index in [0, {ctx.n_points}), or null (centroid)")
        if "servo.depth" in ctx.options:
            _require(False, "servo.depth: hybrid25d uses no point depths (its depth is "
                     "servo.scheme.zstar / zstar_factor); remove servo.depth")
        super().check(key, ctx)


@SCHEMES.register
@dataclasses.dataclass
class Partitioned(SchemeConfig):
    """Partitioned IBVS (Corke & Hutchinson 2001): vz from sqrt(area) at ``gain_z``, wz from
    a segment angle at ``gain_wz`` (null: the servo gain), the segment two point indices
    (null: the longest of the desired view).  The L_xy inverted is servo.interaction's:
    with current (the paper's) a 150-180 deg rotation about the optical axis is an
    unstable path; desired keeps it pure."""
    name = "partitioned"
    point_depths = True
    gain_z: typing.Optional[float] = bounded(None, 0.0, 1e4, low_open=True)
    gain_wz: typing.Optional[float] = bounded(None, 0.0, 1e4, low_open=True)
    segment: typing.Optional[list[int]] = bounded(None, 0, 1e6)

    def make_task(self, ctx):
        return schemes.PartitionedIbvs(desired_xy=ctx.desired_xy, law=ctx.law, gain_z=self.gain_z,
                                       gain_wz=self.gain_wz,
                                       segment=None if self.segment is None else tuple(self.segment),
                                       desired_depth=ctx.desired_depth)

    def check(self, key, ctx):
        seg, n = self.segment, ctx.n_points
        _require(seg is None or (len(seg) == 2 and seg[0] != seg[1] and all(0 <= k < n for k in seg)),
                 f"{key}.segment: two different point indices in [0, {n})")
        super().check(key, ctx)


@SCHEMES.register
@dataclasses.dataclass
class Switching(SchemeConfig):
    """``far`` (PBVS or 2.5D) until the IBVS error ||xy - xy*|| (normalised) falls below
    ``switch_below``, then ``near`` (IBVS); back to far above ``switch_above``."""
    name = "switching"
    far: typing.Union[Pbvs, Hybrid25d] = dataclasses.field(default_factory=Pbvs)
    near: Ibvs = dataclasses.field(default_factory=Ibvs)
    switch_below: float = bounded(0.05, 0.0, 1e3, low_open=True)
    switch_above: float = bounded(0.1, 0.0, 1e3, low_open=True)

    def variants(self):
        return [self.far, self.near]

    def check(self, key, ctx):
        self.far.check(f"{key}.far", ctx)
        self.near.check(f"{key}.near", ctx)
        _require(0 < self.switch_below < self.switch_above,
                 f"{key}: need 0 < switch_below < switch_above (hysteresis)")


@SCHEMES.register
@dataclasses.dataclass
class Features(SchemeConfig):
    """A task of mixed features stacked into the one law, each row block scaled by its
    feature's ``weight`` (weighted least squares); the features are evaluated from the
    pose estimate ``pose`` (``truth``: the free-flying camera's true pose; ``pnp``:
    cv2.solvePnP on the image points), the goal is the scenario's goal pose.  ``measure``:
    ``pose`` (the image features evaluated at the pose estimate) or ``image`` (robot:
    measured on the rendered images -- points: the tag's detected corners, lines: detected
    edges, ellipses and moments: the dark regions of target.plate; 3D features from the
    pose; the pose estimate still gives the 3D information of L and the predictions the
    measurements are matched to) -- on the robot's rendered images, or on the free-flying
    camera's renders of target.plate (the region features' shapes printed on it).
    ``desired``: s* ``pose`` (evaluated at the goal pose) or ``image`` (with ``measure:
    image``: measured on the view rendered at the goal -- goal.q on the robot, the goal pose
    free-flying -- before the run: teach by showing, which cancels the measurement's bias
    common to both views).  ``pixel``: how a pixel counts in a measured region's moments."""
    name = "features"
    features: list[FEATURES.union()] = dataclasses.field(default_factory=lambda: [Points()])
    pose: str = "truth"
    measure: str = "pose"
    desired: str = "pose"
    #: with measure: image, how a pixel counts in the moments of a measured region (moments,
    #: ellipses): ``square`` (a unit square: mu20, mu02 gain a / (12 fx^2), a / (12 fy^2))
    #: or ``point`` (a point at its centre, cv2.moments's sums)
    pixel: str = "square"

    def make_task(self, ctx):
        """The :class:`~drake_vs.core.feature_task.FeatureTask`: each block builds its features
        (:class:`~drake_vs.core.registry.ConfigError` naming the block, ``servo.scheme.features[i]``)."""
        X_CdO = ctx.desired_pose
        if X_CdO is None:
            raise ConfigError("servo.scheme: !Features needs a goal pose (not goal pixels)")
        fctx = FeatureContext(points_O=ctx.object_points, X_CdO=X_CdO, measure=self.measure)
        features, weights = [], []
        for i, f in enumerate(self.features):
            try:
                made = f.build(fctx)
                for feature in made:
                    feature.measure(X_CdO)           # defined at the goal
            except ValueError as ex:
                raise ConfigError(f"servo.scheme.features[{i}]: {ex}") from None
            features += made
            weights += [f.weight] * len(made)
        return FeatureTask(features, X_CdO, law=ctx.law, weights=weights, measured=self.measure == "image")

    def reads_image(self):
        return self.pose == "pnp" or self.measure == "image"

    def check(self, key, ctx):
        _check_pose_source(self, key, ctx)
        _require(len(self.features) >= 1, f"{key}.features: give at least one feature")
        fctx = FeatureContext(points_O=ctx.points_O, measure=self.measure)
        for i, f in enumerate(self.features):
            f.check(f"{key}.features[{i}]", fctx)
        _choice(self.measure, f"{key}.measure", ("pose", "image"))
        image = self.measure == "image"
        _choice(self.desired, f"{key}.desired", ("pose", "image"))
        _require(self.desired == "pose" or image,
                 f"{key}.desired: 'image' measures s* on the goal view: needs measure: image")
        _require(self.desired == "pose" or not ctx.robot or ctx.goal_joints,
                 f"{key}.desired: 'image' on the robot measures s* on the view at goal.q: needs a "
                 "!Joints goal")
        _choice(self.pixel, f"{key}.pixel", PIXEL_MODELS)
        _require(self.pixel == "square" or image,
                 f"{key}.pixel: how a pixel counts in the measured regions' moments: needs measure: image")
        for i, f in enumerate(self.features):
            _require(not image or ctx.robot or f.free_flying_image,
                     f"{key}.features[{i}]: !{type(f).__name__} is not measured on the free-flying camera's "
                     "renders (nothing of it is drawn on target.plate; its edges are detected on the robot's "
                     "renders): use measure: pose, or a robot")
            _require(getattr(f, "goal_area", "pose") == "pose" or self.desired == "image",
                     f"{key}.features[{i}].goal_area: 'image' takes a* from the desired image: needs "
                     f"{key}.desired: image")
        super().check(key, ctx)

    def measures_on_image(self):
        return self.measure == "image"

    def printed_shapes(self):
        if self.measure != "image":
            return []
        keys = [f"servo.scheme.features[{i}]" for i in range(len(self.features))]
        return [(key, f.printed_shape(key)) for key, f in zip(keys, self.features) if f.printed]


# --- uncalibrated VS ------------------------------------------------------------------------

@SCHEMES.register
@dataclasses.dataclass
class Broyden(SchemeConfig):
    """Uncalibrated IBVS (:mod:`drake_vs.core.broyden`): u = -lambda J^+ (s - s*) on the pixels,
    J estimated online -- camera twist inputs for the free-flying camera, joint velocities
    for the robot (no intrinsics, hand-eye transform or depth in the law).  J is updated
    J <- J + beta (ds - J dq) dq^T / |dq|^2 (``forgetting`` rho: recursive least squares with
    forgetting instead; null: plain Broyden), skipped while |dq| <= ``min_motion`` (m / rad
    of the input); ``dynamic``: estimate the target's image drift as one more column and
    compensate it.  ``init``: ``explore`` (central differences, +/- ``explore_step`` per
    input, ``explore_settle`` still samples after each move; null: 0 free-flying, 2 robot)
    or ``model``: ``model_scale`` times the model Jacobian (free-flying: the true pixel
    interaction matrix at the start; robot: the law's model -- servo.camera_model,
    the hand-eye estimate, the start's depths and the arm's Jacobian).  Its goal is the
    goal image (the true camera's view at the goal: teach by showing), whatever
    servo.camera_model.desired says; the model serves ``init: model`` only."""
    name = "broyden"
    taught_goal = True
    own_law = True
    beta: float = bounded(1.0, 0.0, 2.0, low_open=True, high_open=True)
    min_motion: float = bounded(1e-6, 0.0, 1.0)
    init: str = "explore"
    explore_step: float = bounded(0.01, 0.0, 1.0, low_open=True)
    explore_settle: typing.Optional[int] = bounded(None, 0, 1000)
    model_scale: float = bounded(1.0, 0.0, 100.0, low_open=True)
    forgetting: typing.Optional[float] = bounded(None, 0.0, 1.0, low_open=True)
    dynamic: bool = False

    def check(self, key, ctx):
        """Its own keys, and the servo options it cannot honour (the law sees pixels and its
        own Jacobian estimate: no depth, no filtering, no delay)."""
        _require(not ctx.eye_to_hand, "servo.scheme: !Broyden runs eye-in-hand or free-flying, not eye-to-hand")
        _choice(self.init, f"{key}.init", ("explore", "model"))
        _require("servo.depth" not in ctx.options, "servo.depth: the broyden law uses no depth; remove servo.depth")
        for option in ("servo.continuity_mu", "servo.robust", "servo.outlier_rejection", "servo.feature_filter"):
            _require(option not in ctx.options, f"{option}: not with servo.scheme: !Broyden (its law takes gain, "
                     "inverse" + (" and saturation" if not ctx.robot else "") + "); remove it")
        _require(not (ctx.robot and "servo.saturation" in ctx.options),
                 "servo.saturation: limits a camera twist; the broyden robot law commands joint velocities "
                 "(the joint velocity limits apply); remove it")
        _require(not ({"platform.delay_steps", "platform.predictor"} & ctx.options),
                 "platform.delay_steps / platform.predictor: the broyden law pairs each image change with the "
                 "command of the previous period; use no delay and no predictor")
        super().check(key, ctx)

    def make_task(self, ctx):
        """The :class:`~drake_vs.core.broyden.BroydenTask`: the law's gain and inverse, the goal
        image, camera-twist inputs (free-flying) or joint velocities (robot), J from
        exploration or ``model_scale`` times ``ctx.model_jacobian()``."""
        settle = self.explore_settle if self.explore_settle is not None else (2 if ctx.robot else 0)
        J0 = self.model_scale * ctx.model_jacobian() if self.init == "model" else None
        config = BroydenConfig(beta=self.beta, min_motion=self.min_motion, forgetting=self.forgetting,
                               dynamic=self.dynamic, initial_jacobian=J0, explore_step=self.explore_step,
                               explore_settle=settle)
        return BroydenTask(ctx.law, config, period=ctx.period, desired_uv=ctx.goal_uv,
                           pixel_camera=ctx.pixel_camera, command_size=ctx.num_inputs,
                           truth_camera=None if ctx.robot else ctx.true_camera, joint_space=ctx.robot)




# --- constrained laws (drake_vs.core.constrained, drake_vs.core.predictive) ------------------

#: the schemes a constrained law wraps (tasks of (s, s*, L))
CONSTRAINABLE = (Ibvs, Pbvs, Hybrid25d, Features)


@dataclasses.dataclass
class ConstrainedLaw(SchemeConfig):
    """What the constrained laws share: the wrapped ``scheme`` (a task of (s, s*, L):
    !Ibvs, !Pbvs, !Hybrid25d, !Features), the visibility margin ``margin_px`` (every target
    point kept that many px inside the image; null: no visibility rows), ``max_depth`` (m:
    no target point farther from the camera; null: none), the camera twist
    bounds ``max_linear`` (m/s) and ``max_angular`` (rad/s) per component (null: none), the
    robot's joint rows (``joint_margin`` rad inside the position limits, the model's
    velocity limits, ``acceleration_limit`` rad/s^2 or null), ``damping`` rho on ||u||^2,
    ``solver`` and ``slack_weight`` (the softened problem when the rows are infeasible)."""
    scheme: typing.Union[Ibvs, Pbvs, Hybrid25d, Features] = dataclasses.field(default_factory=Ibvs)
    margin_px: typing.Optional[float] = bounded(10.0, 0.0, 1e4)
    max_depth: typing.Optional[float] = bounded(None, 0.0, 1e3, low_open=True)
    max_linear: typing.Optional[float] = bounded(None, 0.0, 100.0, low_open=True)
    max_angular: typing.Optional[float] = bounded(None, 0.0, 100.0, low_open=True)
    joint_margin: float = bounded(0.05, 0.0, 3.0)
    acceleration_limit: typing.Optional[float] = bounded(None, 0.0, 1e4, low_open=True)
    damping: float = bounded(0.0, 0.0, 1e6)
    solver: str = "osqp"
    slack_weight: float = bounded(1e6, 1e-6, 1e12, low_open=True)

    def __getattr__(self, name):           # the wrapped scheme's own fields (pose, measure, ...)
        if name.startswith("__") or name == "scheme":
            raise AttributeError(name)
        return getattr(self.scheme, name)

    @property
    def point_depths(self):
        return self.scheme.point_depths

    @property
    def point_ibvs(self):
        return self.scheme.point_ibvs

    def reads_image(self):
        return self.scheme.reads_image()

    def measures_on_image(self):
        return self.scheme.measures_on_image()

    def printed_shapes(self):
        return self.scheme.printed_shapes()

    def check(self, key, ctx):
        self.scheme.check(f"{key}.scheme", ctx)
        _choice(self.solver, f"{key}.solver", tuple(SOLVERS) + getattr(type(self), "nonlinear_solvers", ()))
        for option, instead in (("servo.saturation", "max_linear / max_angular"),
                                ("servo.continuity_mu", "nothing (the QP's solution is the command)"),
                                ("servo.inverse", "damping")):
            _require(option not in ctx.options,
                     f"{option}: the constrained law solves the command itself; use its {instead} instead")
        _require(not ctx.eye_to_hand, f"{key}: the constrained laws run eye-in-hand or free-flying, not eye-to-hand")
        if self.margin_px is not None and ctx.image_size is not None:
            half = 0.5 * min(ctx.image_size) - 1.0
            _require(self.margin_px < half, f"{key}.margin_px: {self.margin_px:g} px leaves no image inside it "
                     f"(the {ctx.image_size[0]} x {ctx.image_size[1]} image: below {half:g} px)")
        _require(not (isinstance(self.scheme, Features) and self.scheme.desired == "image"),
                 f"{key}.scheme.desired: 'image' (teach by showing) is not built for a constrained law; use pose")

    def _qp_options(self, ctx):
        camera = ctx.pixel_camera or ctx.true_camera
        return dict(camera=camera, period=ctx.period, object_points=ctx.object_points,
                    margin_px=self.margin_px, max_depth=self.max_depth, max_linear=self.max_linear,
                    max_angular=self.max_angular,
                    damping=self.damping, solver=self.solver, slack_weight=self.slack_weight)


@SCHEMES.register
@dataclasses.dataclass
class QpServo(ConstrainedLaw):
    """The wrapped scheme's law as a quadratic program each frame
    (:mod:`drake_vs.core.constrained`): min ||L u + lambda e||^2 + rho ||u||^2 under the
    visibility, twist and (robot) joint rows, solved by Drake's OSQP or Clarabel."""
    name = "qp"
    #: robot: the QP's variables, ``joints`` (the joint velocities; the command a joint-space
    #: one, a redundant arm's null space the QP's) or ``twist`` (the camera twist, the joints
    #: following through the resolution chain); null: joints on a robot, twist free-flying
    command: typing.Optional[str] = None

    def check(self, key, ctx):
        super().check(key, ctx)
        _require(self.command in (None, "joints", "twist"), f"{key}.command: joints or twist, got {self.command!r}")
        _require(self.command != "joints" or ctx.robot,
                 f"{key}.command: 'joints' is a robot's (the free-flying camera's command is its twist)")

    def make_task(self, ctx):
        inner = self.scheme.make_task(ctx)
        command = self.command or ("joints" if ctx.robot else "twist")
        return QpTask(inner, **self._qp_options(ctx), joint_margin=self.joint_margin,
                      acceleration_limit=self.acceleration_limit,
                      num_joints=ctx.num_inputs if ctx.robot else None, command=command)



@SCHEMES.register
@dataclasses.dataclass
class PredictiveServo(ConstrainedLaw):
    """Visual predictive control (:mod:`drake_vs.core.predictive`, Allibert, Courtial &
    Chaumette 2010) of the wrapped scheme: the error driven along (1 - lambda T)^j e over a
    ``horizon`` of N servo periods by the image-motion ``model`` (``local``: L held over the
    horizon, one QP; ``global``: the camera pose integrated and the target re-projected,
    ``sqp_iterations`` linearised QPs), the visibility and twist rows at every step of the
    horizon, ``input_weight`` rho on ||u_j||^2 and ``terminal_weight`` on the last step;
    the first command applied.  On a robot, the joint rows (``joint_margin``,
    ``acceleration_limit``, the chain's velocity limits and braking) at every step too.
    ``solver``: the QPs' (osqp, clarabel) or, with ``model: global``, ``ipopt`` / ``snopt``:
    the global model's nonlinear program after the SQP (the SQP's result when it fails)."""
    name = "predictive"
    #: the solvers ConstrainedLaw.check accepts beyond the QPs' (the global model's only)
    nonlinear_solvers: typing.ClassVar[tuple[str, ...]] = tuple(NLP_SOLVERS)
    horizon: int = bounded(10, 1, 200)
    model: str = "local"
    input_weight: float = bounded(1e-3, 0.0, 1e6)
    terminal_weight: float = bounded(1.0, 0.0, 1e6)
    sqp_iterations: int = bounded(2, 1, 50)

    def check(self, key, ctx):
        super().check(key, ctx)
        _choice(self.model, f"{key}.model", MODELS)
        _require(self.solver not in NLP_SOLVERS or self.model == "global",
                 f"{key}.solver: '{self.solver}' solves the global model's nonlinear program; "
                 f"with model: {self.model} use one of {', '.join(SOLVERS)}")
        _require(self.max_depth is None, f"{key}.max_depth: the depth rows are !QpServo's (not over a horizon)")
        _require(self.damping == 0.0, f"{key}.damping: !QpServo's; the predictive law weighs u by input_weight")
        _require(ctx.robot or (self.acceleration_limit is None and self.joint_margin == 0.05),
                 f"{key}: joint_margin / acceleration_limit are robot rows: not on the free-flying camera")

    def make_task(self, ctx):
        inner = self.scheme.make_task(ctx)
        options = self._qp_options(ctx)
        options.pop("max_depth")
        options.pop("damping")
        return PredictiveTask(inner, **options, horizon=self.horizon, model=self.model,
                              input_weight=self.input_weight, terminal_weight=self.terminal_weight,
                              sqp_iterations=self.sqp_iterations, joint_margin=self.joint_margin,
                              acceleration_limit=self.acceleration_limit,
                              num_joints=ctx.num_inputs if ctx.robot else None)


__all__ = ["SchemeContext", "SchemeCheck", "SchemeConfig", "Ibvs", "Pbvs", "Hybrid25d", "Partitioned", "Switching",
           "Features", "Broyden", "ConstrainedLaw", "CONSTRAINABLE", "QpServo", "PredictiveServo"]
