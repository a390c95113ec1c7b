"""The servo part every diagram shares: depth source, pose estimator, the servo law and the
given feed-forward, wired around a feature source (a projector or a detector)."""
from __future__ import annotations

import dataclasses

import numpy as np
from pydrake.math import RigidTransform
from pydrake.systems.framework import DiagramBuilder, OutputPort
from pydrake.systems.primitives import ConstantVectorSource, Gain

from drake_vs.core.camera import CameraIntrinsics
from drake_vs.core.task import Task
from drake_vs.systems.depth_estimator import DepthEstimator
from drake_vs.systems.pose_estimator import PnpPoseEstimator, TruePose
from drake_vs.systems.servo_controller import ServoController

DEPTH_SOURCES = ("measured", "constant", "estimated")
POSE_SOURCES = ("pnp", "truth")
FEEDFORWARDS = ("none", "given", "estimated", "kalman")


@dataclasses.dataclass
class ServoSpec:
    """What the servo needs, built from a scenario by :mod:`drake_vs.app.builders`.

    ``tasks``: one task, or (far, near) with ``switching`` = (below, above).
    ``depth``: where the depths of the point rows come from: ``measured`` (the sensor's
    or the simulator's), ``constant`` (``depth_values``, m) or ``estimated`` online from
    the feature motion (starting from ``depth_values``, over ``depth_window`` samples).
    ``pose``: the pose estimate for tasks that need one, ``pnp`` (cv2.solvePnP on the
    image points and ``object_points``) or ``truth`` (free-flying camera).
    ``feedforward``: ``given`` (the target's true image motion, scaled by
    ``feature_scale`` into the task's units), ``estimated`` (free-flying: from the image),
    ``kalman`` (the feature filter's target-rate estimate) or ``none``;
    ``feedforward_filter``: the estimate's weight of the newest sample.
    ``predictor`` and ``delay_steps``: the free-flying camera's Smith predictor and
    command delay (samples).  ``feature_filter``: a
    :mod:`drake_vs.core.feature_filter` filter the point features go through before the
    law (:func:`AddFeatureFilter`), or None.  ``outlier_threshold``: RANSAC outlier
    rejection of the points before that (:func:`AddOutlierRejection`), or None.
    """
    tasks: list[Task]
    desired_xy: np.ndarray                      # (n, 2) normalised
    error_size: int
    switching: tuple[float, float] | None = None
    depth: str = "measured"
    depth_values: np.ndarray | None = None      # (n,) m
    depth_window: int = 3
    depth_min_excitation: float = 1e-10
    pose: str | None = None
    feedforward: str = "none"
    feedforward_filter: float = 0.3
    feature_scale: np.ndarray | None = None     # (2n,) normalised -> task units
    predictor: bool = False
    delay_steps: int = 0
    feature_filter: object | None = None        # core.feature_filter filter, or None
    outlier_threshold: float | None = None      # RANSAC inlier threshold (normalised), or None
    depth_observer: object | None = None        # estimated: a core DepthObserver instead of the window LS

    def __post_init__(self):
        self.desired_xy = np.asarray(self.desired_xy, dtype=float).reshape(-1, 2)
        n = self.num_points
        if self.depth not in DEPTH_SOURCES:
            raise ValueError(f"depth source must be one of {DEPTH_SOURCES}, got {self.depth!r}")
        if self.depth != "measured":
            if self.depth_values is None:
                raise ValueError(f"the {self.depth} depth source needs depth_values")
            self.depth_values = np.broadcast_to(np.asarray(self.depth_values, dtype=float), (n,)).copy()
        if self.pose is not None and self.pose not in POSE_SOURCES:
            raise ValueError(f"pose source must be one of {POSE_SOURCES}, got {self.pose!r}")
        if self.feedforward not in FEEDFORWARDS:
            raise ValueError(f"feedforward must be one of {FEEDFORWARDS}, got {self.feedforward!r}")
        if self.feedforward == "kalman" and not hasattr(self.feature_filter, "q"):
            raise ValueError("the kalman feed-forward needs a Kalman feature filter")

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


def AddServo(builder: DiagramBuilder, spec: ServoSpec, *, period: float, offset: float,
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
    estimator = None
    if spec.depth == "measured":
        builder.Connect(depths, servo.GetInputPort("depths"))
    elif spec.depth == "constant":
        source = builder.AddNamedSystem("constant_depths", ConstantVectorSource(spec.depth_values))
        builder.Connect(source.get_output_port(), servo.GetInputPort("depths"))
    elif spec.depth_observer is not None:      # the inverse-depth observer (h4), same ports
        from drake_vs.systems.depth_observer import DepthObserverSystem
        estimator = builder.AddNamedSystem("depth_observer", DepthObserverSystem(
            spec.depth_values, period, offset, spec.depth_observer))
    else:
        estimator = builder.AddNamedSystem("depth_estimator", DepthEstimator(
            spec.depth_values, spec.depth_window, period, offset, spec.depth_min_excitation))
    if estimator is not None:
        builder.Connect(features, estimator.GetInputPort("features"))
        builder.Connect(visible, estimator.GetInputPort("visible"))
        builder.Connect(servo.GetOutputPort("twist"), estimator.GetInputPort("twist"))
        builder.Connect(estimator.GetOutputPort("depths"), servo.GetInputPort("depths"))
    pose = None
    if spec.needs_pose:
        if spec.pose == "truth":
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
    if spec.feedforward == "given":
        if target_rate is None:
            raise ValueError("the given feed-forward needs the target's image motion (target_rate)")
        AddFeedforward(builder, spec, target_rate, servo)
    return ServoParts(servo, estimator, pose)


def AddFeedforward(builder: DiagramBuilder, spec: ServoSpec, rate: OutputPort, servo) -> None:
    """Feed ``rate`` (normalised units per second) into the servo's ``error_rate`` in the
    task's units."""
    n = spec.num_points
    scale = spec.feature_scale if spec.feature_scale is not None else np.ones(2 * n)
    gain = builder.AddNamedSystem("feedforward_units", Gain(np.asarray(scale, dtype=float)))
    builder.Connect(rate, gain.get_input_port())
    builder.Connect(gain.get_output_port(), servo.GetInputPort("error_rate"))


def AddFeatureFilter(builder: DiagramBuilder, spec: ServoSpec, *, offset: float, features: OutputPort,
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


def AddOutlierRejection(builder: DiagramBuilder, spec: ServoSpec, object_points, features: OutputPort):
    """The :class:`~drake_vs.systems.outlier_rejection.OutlierRejection` of ``spec`` on
    ``features`` (its output replaces them for the law), or None when the spec has none."""
    if spec.outlier_threshold is None:
        return None
    from drake_vs.systems.outlier_rejection import OutlierRejection
    rejection = builder.AddNamedSystem("outlier_rejection", OutlierRejection(object_points,
                                                                            spec.outlier_threshold))
    builder.Connect(features, rejection.GetInputPort("features"))
    return rejection
