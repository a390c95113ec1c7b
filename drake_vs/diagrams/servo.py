"""The servo part every diagram shares: depth source, pose estimator, the servo law and the
given feed-forward, wired around a feature source (a projector or a detector)."""
from __future__ import annotations

import dataclasses
import enum
import typing

import numpy as np
from pydrake.math import RigidTransform
from pydrake.systems.framework import DiagramBuilder, OutputPort
from pydrake.systems.primitives import ConstantVectorSource, Gain

from drake_vs.core.camera import CameraIntrinsics
from drake_vs.core.depth import DepthPolicy
from drake_vs.core.depth_observer import DepthObserver
from drake_vs.core.registry import DEPTHS, bounded
from drake_vs.core.task import Task
from drake_vs.systems.depth_estimator import DepthEstimator
from drake_vs.systems.depth_observer import DepthObserverSystem
from drake_vs.systems.outlier_rejection import OutlierRejection
from drake_vs.systems.pose_estimator import PnpPoseEstimator, TruePose
from drake_vs.systems.servo_controller import ServoController

# --- the scenario's servo.depth and servo.feedforward blocks, applied by AddServo ------------
# (the scenario schema uses these classes as they are; ``servo.depth``'s null values mean the
# desired depth Z* of each point, resolved into ServoConfig.depth_values by the app)


@DEPTHS.set_base
@dataclasses.dataclass(frozen=True)
class DepthConfig:
    """The base of a ``servo.depth`` block (registered in
    :data:`drake_vs.core.registry.DEPTHS`): the point task's
    :class:`~drake_vs.core.depth.DepthPolicy` (:meth:`policy`), the depths it starts from
    (:meth:`start_values`; None: it needs none) and the systems that feed the servo's
    ``depths`` port (:meth:`add`)."""
    #: the point rows use the measured depths (the default source; other sources need depth_values)
    measured: typing.ClassVar[bool] = False

    def policy(self) -> DepthPolicy:
        raise NotImplementedError(f"{type(self).__name__}.policy")

    def start_values(self, point_task) -> np.ndarray | None:
        """The (n,) m depths the source starts from, given the scenario's point IBVS task
        (its desired depths), or None when it reads the measured depths."""
        return point_task.initial_depth_estimate()

    def add(self, builder: DiagramBuilder, spec: "ServoConfig", servo, *, period: float, offset: float,
            depths: OutputPort):
        """Feed ``servo``'s ``depths`` input; returns the depth estimator added (a system with
        ``features``, ``visible`` and ``twist`` inputs and a ``depths`` output, which
        :func:`AddServo` connects), or None."""
        raise NotImplementedError(f"{type(self).__name__}.add")


@DEPTHS.register
@dataclasses.dataclass(frozen=True)
class MeasuredDepth(DepthConfig):
    """The measured depth of each point (the depth image, or the simulator's truth)."""
    measured = True

    def policy(self):
        return DepthPolicy(mode="true")

    def start_values(self, point_task):
        return None

    def add(self, builder, spec, servo, *, period, offset, depths):
        builder.Connect(depths, servo.GetInputPort("depths"))
        return None


@DEPTHS.register
@dataclasses.dataclass(frozen=True)
class ConstantDepth(DepthConfig):
    """One depth (m) for every point; null: the desired depth Z* of each point."""
    value: typing.Optional[float] = bounded(None, 0.0, 1e3, low_open=True)

    def policy(self):
        return DepthPolicy(mode="constant", value=self.value)

    def start_values(self, point_task):
        return point_task.select_depth(np.full(point_task.num_points, np.nan))

    def add(self, builder, spec, servo, *, period, offset, depths):
        source = builder.AddNamedSystem("constant_depths", ConstantVectorSource(spec.depth_values))
        builder.Connect(source.get_output_port(), servo.GetInputPort("depths"))
        return None


@DEPTHS.register
@dataclasses.dataclass(frozen=True)
class EstimatedDepth(DepthConfig):
    """Online least squares from the feature motion over ``window`` samples, starting from
    ``initial`` (m; null: Z*)."""
    window: int = bounded(3, 1, 1000)
    initial: typing.Optional[float] = bounded(None, 0.0, 1e3, low_open=True)

    def policy(self):
        return DepthPolicy(mode="estimated", window=self.window, initial=self.initial)

    def add(self, builder, spec, servo, *, period, offset, depths):
        return builder.AddNamedSystem("depth_estimator", DepthEstimator(
            spec.depth_values, self.window, period, offset, spec.depth_min_excitation))


@DEPTHS.register
@dataclasses.dataclass(frozen=True)
class ObservedDepth(DepthConfig):
    """The nonlinear inverse-depth observer (De Luca, Oriolo & Robuffo Giordano 2008,
    :mod:`drake_vs.core.depth_observer`) instead of the window least squares, starting from
    ``initial`` (m; null: Z*): ``gain`` alpha (1/s) on the image error, ``gamma`` the depth
    correction's gain (the depth error decays at about gamma |a|^2 / alpha 1/s, |a| the
    camera's translation across the point's ray); it converges only while the camera
    translates, and not along the ray -- the run reports the motion's excitation and
    claims a point's depth observed after ``min_time_constants`` error time constants."""
    gain: float = bounded(20.0, 0.0, 1e4, low_open=True)
    gamma: float = bounded(1e5, 0.0, 1e9, low_open=True)
    initial: typing.Optional[float] = bounded(None, 0.0, 1e3, low_open=True)
    min_time_constants: float = bounded(5.0, 0.0, 1e3, low_open=True)

    def observer(self) -> DepthObserver:
        return DepthObserver(gain=self.gain, gamma=self.gamma, min_time_constants=self.min_time_constants)

    def policy(self):
        return DepthPolicy(mode="estimated", initial=self.initial)   # its own system estimates

    def add(self, builder, spec, servo, *, period, offset, depths):
        return builder.AddNamedSystem("depth_observer", DepthObserverSystem(
            spec.depth_values, period, offset, self.observer()))


#: a servo.depth block (any registered :class:`DepthConfig`)
DepthSource = DepthConfig


@dataclasses.dataclass(frozen=True)
class GivenFeedforward:
    """The target's true image motion (from its known motion)."""


@dataclasses.dataclass(frozen=True)
class EstimatedFeedforward:
    """Free-flying camera: estimated from the image (measured ds/dt minus the camera's own
    L v), low-pass filtered with ``filter`` the weight of the newest sample, (0, 1]."""
    filter: float = bounded(0.3, 0.0, 1.0, low_open=True)


@dataclasses.dataclass(frozen=True)
class KalmanFeedforward:
    """The target's image motion as the servo.feature_filter Kalman filter estimates it (its
    rate state; free-flying or robot).  Needs servo.feature_filter: !Kalman."""


Feedforward = typing.Union[GivenFeedforward, EstimatedFeedforward, KalmanFeedforward]


class PoseSource(enum.Enum):
    """Where a task that needs the target's pose gets it: ``PNP`` (cv2.solvePnP on the image
    points and the target model) or ``TRUTH`` (the free-flying camera's true pose)."""
    PNP = "pnp"
    TRUTH = "truth"


@dataclasses.dataclass
class ServoConfig:
    """What the servo part of a diagram needs (made from a scenario by
    :mod:`drake_vs.app.builders`; :func:`AddServo` applies it).

    ``tasks``: one task, or (far, near) with ``switching`` = (below, above).  ``depth``:
    where the point rows' depths come from (a :data:`DepthSource` block), with
    ``depth_values`` (n,) m the constant depths or the estimate's start;
    ``depth_min_excitation`` the window estimate's excitation floor.  ``pose``: the
    :class:`PoseSource` of tasks that need one (None: none does).  ``feedforward``: a
    :data:`Feedforward` block or None; ``feature_scale`` (2n,) turns a normalised image rate
    into the task's units.  ``predictor`` and ``delay_steps``: the free-flying camera's Smith
    predictor and command delay (samples).  ``feature_filter``: a
    :mod:`drake_vs.core.feature_filter` filter the point features go through before the law
    (:func:`AddFeatureFilter`), or None.  ``outlier_threshold``: RANSAC outlier rejection of
    the points before that (:func:`AddOutlierRejection`, normalised), or None.  ``pixel``:
    how a measured task's :class:`~drake_vs.systems.feature_detector.FeatureDetector` counts a
    pixel in a region's moments (``square`` | ``point``).
    """
    tasks: list[Task]
    desired_xy: np.ndarray                      # (n, 2) normalised
    error_size: int
    switching: tuple[float, float] | None = None
    depth: DepthSource = MeasuredDepth()
    depth_values: np.ndarray | None = None      # (n,) m
    depth_min_excitation: float = 1e-10
    pose: PoseSource | None = None
    feedforward: Feedforward | None = None
    feature_scale: np.ndarray | None = None     # (2n,) normalised -> task units
    predictor: bool = False
    delay_steps: int = 0
    feature_filter: object | None = None        # core.feature_filter filter, or None
    outlier_threshold: float | None = None      # RANSAC inlier threshold (normalised), or None
    pixel: str = "square"                       # how the feature detector counts a pixel in region moments

    def __post_init__(self):
        self.desired_xy = np.asarray(self.desired_xy, dtype=float).reshape(-1, 2)
        n = self.num_points
        if not self.depth.measured:
            if self.depth_values is None:
                raise ValueError(f"the {type(self.depth).__name__} depth source needs depth_values")
            self.depth_values = np.broadcast_to(np.asarray(self.depth_values, dtype=float), (n,)).copy()
        if isinstance(self.feedforward, KalmanFeedforward) and not hasattr(self.feature_filter, "q"):
            raise ValueError("the Kalman feed-forward needs a Kalman feature filter")

    @property
    def num_points(self) -> int:
        return self.desired_xy.shape[0]

    @property
    def needs_pose(self) -> bool:
        return any("X_CO" in t.inputs for t in self.tasks)


@dataclasses.dataclass
class ServoParts:
    controller: ServoController
    depth_estimator: DepthEstimator | None
    pose_estimator: object | None


def AddServo(builder: DiagramBuilder, spec: ServoConfig, *, period: float, offset: float,
             camera: CameraIntrinsics, object_points: np.ndarray, features: OutputPort,
             depths: OutputPort, visible: OutputPort, X_WC: OutputPort | None = None,
             X_WO: RigidTransform | None = None, target_rate: OutputPort | None = None,
             controller: ServoController | None = None) -> ServoParts:
    """Add the servo law (or ``controller``, a replacement with the same ports) fed by
    ``features`` / ``depths`` / ``visible``, with its depth source, pose estimator and
    given feed-forward (``target_rate``, normalised units per second).  The estimated
    feed-forward and the predictor are the free-flying builder's (they need the
    applied command)."""
    servo = builder.AddNamedSystem("servo", controller or ServoController(
        spec.tasks, period, desired_xy=spec.desired_xy, error_size=spec.error_size,
        switch_below=spec.switching[0] if spec.switching else None,
        switch_above=spec.switching[1] if spec.switching else None, offset=offset))
    builder.Connect(features, servo.GetInputPort("features"))
    builder.Connect(visible, servo.GetInputPort("visible"))
    estimator = spec.depth.add(builder, spec, servo, period=period, offset=offset, depths=depths)
    if estimator is not None:
        builder.Connect(features, estimator.GetInputPort("features"))
        builder.Connect(visible, estimator.GetInputPort("visible"))
        builder.Connect(servo.GetOutputPort("twist"), estimator.GetInputPort("twist"))
        builder.Connect(estimator.GetOutputPort("depths"), servo.GetInputPort("depths"))
    pose = None
    if spec.needs_pose:
        if spec.pose is PoseSource.TRUTH:
            if X_WC is None or X_WO is None:
                raise ValueError("the true pose needs the camera pose X_WC and the target pose X_WO")
            pose = builder.AddNamedSystem("true_pose", TruePose(X_WO))
            builder.Connect(X_WC, pose.GetInputPort("X_WC"))
        else:
            pose = builder.AddNamedSystem("pose_estimator", PnpPoseEstimator(camera, object_points))
            builder.Connect(features, pose.GetInputPort("features"))
            builder.Connect(visible, pose.GetInputPort("visible"))
        builder.Connect(pose.GetOutputPort("X_CO"), servo.GetInputPort("X_CO"))
        builder.Connect(pose.GetOutputPort("valid"), servo.GetInputPort("pose_valid"))
    if isinstance(spec.feedforward, GivenFeedforward):
        if target_rate is None:
            raise ValueError("the given feed-forward needs the target's image motion (target_rate)")
        AddFeedforward(builder, spec, target_rate, servo)
    return ServoParts(servo, estimator, pose)


def AddFeedforward(builder: DiagramBuilder, spec: ServoConfig, rate: OutputPort, servo) -> None:
    """Feed ``rate`` (normalised units per second) into the servo's ``error_rate`` in the
    task's units."""
    n = spec.num_points
    scale = spec.feature_scale if spec.feature_scale is not None else np.ones(2 * n)
    gain = builder.AddNamedSystem("feedforward_units", Gain(np.asarray(scale, dtype=float)))
    builder.Connect(rate, gain.get_input_port())
    builder.Connect(gain.get_output_port(), servo.GetInputPort("error_rate"))


def AddFeatureFilter(builder: DiagramBuilder, spec: ServoConfig, *, offset: float, features: OutputPort,
                     visible: OutputPort, depths: OutputPort):
    """The :class:`~drake_vs.systems.feature_filter.FeatureFilter` of ``spec`` fed by the
    measured features (None when the spec has no filter); connect its ``twist`` input to the
    twist that moves the camera, and use its ``features`` output for the law."""
    if spec.feature_filter is None:
        return None
    from drake_vs.systems.feature_filter import FeatureFilter
    filt = builder.AddNamedSystem("feature_filter", FeatureFilter(spec.feature_filter, spec.num_points,
                                                                  offset=offset))
    builder.Connect(features, filt.GetInputPort("features"))
    builder.Connect(visible, filt.GetInputPort("visible"))
    builder.Connect(depths, filt.GetInputPort("depths"))
    return filt


def AddOutlierRejection(builder: DiagramBuilder, spec: ServoConfig, object_points, features: OutputPort):
    """The :class:`~drake_vs.systems.outlier_rejection.OutlierRejection` of ``spec`` on
    ``features`` (its output replaces them for the law), or None when the spec has none."""
    if spec.outlier_threshold is None:
        return None
    rejection = builder.AddNamedSystem("outlier_rejection", OutlierRejection(object_points,
                                                                            spec.outlier_threshold))
    builder.Connect(features, rejection.GetInputPort("features"))
    return rejection
