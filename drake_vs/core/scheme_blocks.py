"""The scenario's ``servo.scheme`` blocks of the point-target schemes: each builds the task
the one law runs (:meth:`SchemeConfig.make_task`), registered in
:data:`drake_vs.core.registry.SCHEMES` (the class name is the tag, :attr:`SchemeConfig.name`
the name ``drake-vs compare --schemes`` takes).

A scheme from a plugin is a dataclass derived from :class:`SchemeConfig` whose ``make_task``
returns a :class:`~drake_vs.core.task.Task` (its ``terms`` from the image points, their
depths and, when ``"X_CO"`` is among its ``inputs``, the pose estimate its block's ``pose``
field names: ``pnp`` or ``truth``).  The schemes that servo on a textured panel
(photometric, learned pose) and the uncalibrated Broyden law are built by the app.
"""
from __future__ import annotations

import dataclasses
import typing

import numpy as np
from pydrake.math import RigidTransform

from drake_vs.core import schemes
from drake_vs.core.feature_task import FeatureTask
from drake_vs.core.features.config import FEATURES, FeatureContext
from drake_vs.core.features.three_d import Points
from drake_vs.core.registry import SCHEMES, ConfigError
from drake_vs.core.task import ServoLaw, Task


@dataclasses.dataclass(frozen=True)
class SchemeContext:
    """What a scheme's builder may use, from the scenario: the ``law`` (gain, inverse,
    saturation), the goal pose ``desired_pose`` (cdMo; None for a goal in pixels), the target's
    ``object_points`` (n, 3) m in O, the desired points ``desired_xy`` (n, 2) normalised and
    depths ``desired_depth`` (n,) m (or None), and ``point_task`` (the scenario's point IBVS
    task: depth policy, units and robust weights applied)."""
    law: ServoLaw
    desired_pose: RigidTransform | None
    object_points: np.ndarray
    desired_xy: np.ndarray
    desired_depth: np.ndarray | None
    point_task: Task


@dataclasses.dataclass
class SchemeConfig:
    """The base of a point-target scheme's block."""
    #: the scheme's name in ``drake-vs compare --schemes`` and the summary
    name: typing.ClassVar[str] = ""
    #: servos on target.texture's image (the panel, the desired image, the region)
    textured: typing.ClassVar[bool] = False

    def make_task(self, ctx: SchemeContext) -> Task:
        raise NotImplementedError(f"{type(self).__name__}.make_task")

    def variants(self) -> list:
        """The blocks whose tasks the law runs (one; two for a switching scheme)."""
        return [self]


@SCHEMES.register
@dataclasses.dataclass
class Ibvs(SchemeConfig):
    """IBVS on the target's points (n >= 3)."""
    name = "ibvs"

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
    zstar: typing.Optional[float] = None
    zstar_factor: float = 1.0
    reference: typing.Optional[int] = None

    def make_task(self, ctx):
        args = dict(law=ctx.law, depth_ratio_source=self.source, desired_pose=ctx.desired_pose,
                    object_points=ctx.object_points,
                    reference="centroid" if self.reference is None else self.reference)
        Zstar = self.zstar
        if Zstar is None:      # the true Z* of the reference point, times the factor
            Zstar = schemes.Hybrid25D(**args).Zstar_used * self.zstar_factor
        return schemes.Hybrid25D(Zstar_estimate=Zstar, **args)


@SCHEMES.register
@dataclasses.dataclass
class Partitioned(SchemeConfig):
    """Partitioned IBVS (Corke & Hutchinson 2001): vz from sqrt(area) at ``gain_z``, wz from
    a segment angle at ``gain_wz`` (null: the servo gain), the segment two point indices
    (null: the longest of the desired view).  The L_xy inverted is servo.interaction's:
    with current (the paper's) a 150-180 deg rotation about the optical axis is an
    unstable path; desired keeps it pure."""
    name = "partitioned"
    gain_z: typing.Optional[float] = None
    gain_wz: typing.Optional[float] = None
    segment: typing.Optional[list[int]] = None

    def make_task(self, ctx):
        return schemes.PartitionedIbvs(desired_xy=ctx.desired_xy, law=ctx.law, gain_z=self.gain_z,
                                       gain_wz=self.gain_wz,
                                       segment=None if self.segment is None else tuple(self.segment),
                                       desired_depth=ctx.desired_depth)


@SCHEMES.register
@dataclasses.dataclass
class Switching(SchemeConfig):
    """``far`` (PBVS or 2.5D) until the IBVS error ||xy - xy*|| (normalised) falls below
    ``switch_below``, then ``near`` (IBVS); back to far above ``switch_above``."""
    name = "switching"
    far: typing.Union[Pbvs, Hybrid25d] = dataclasses.field(default_factory=Pbvs)
    near: Ibvs = dataclasses.field(default_factory=Ibvs)
    switch_below: float = 0.05
    switch_above: float = 0.1

    def variants(self):
        return [self.far, self.near]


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
    measurements are matched to).  ``desired``: s* ``pose`` (evaluated at the goal pose) or
    ``image`` (robot, with ``measure: image`` and a !Joints goal: measured on the view rendered
    at goal.q before the run -- teach by showing, which cancels the measurement's bias common
    to both views)."""
    name = "features"
    features: list[FEATURES.union()] = dataclasses.field(default_factory=lambda: [Points()])
    pose: str = "truth"
    measure: str = "pose"
    desired: str = "pose"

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


__all__ = ["SchemeContext", "SchemeConfig", "Ibvs", "Pbvs", "Hybrid25d", "Partitioned", "Switching", "Features"]
