"""A feature's scenario block: the config class every feature of a ``!Features`` task derives from.

A feature is added to drake-vs (inside the package or from a plugin) by one dataclass
derived from :class:`FeatureConfig` and registered in :data:`drake_vs.core.registry.FEATURES`;
its name is the scenario's tag (``!Ellipse {...}``), its fields the block's keys (ranges
declared with :func:`~drake_vs.core.registry.bounded`), and its methods

* :meth:`FeatureConfig.build` -- the :class:`~drake_vs.core.features.base.Feature` objects
  of the block (one or more: ``!Lines`` gives one line per polygon edge);
* :meth:`FeatureConfig.check` -- load-time checks beyond the ranges, raising ValueError
  with a message that names the key;
* :meth:`FeatureConfig.printed_shape` -- for a feature measured on the robot's images as a
  dark region printed on ``target.plate`` (``measure: image``): the shape to print;
* :meth:`FeatureConfig.row_names` -- the names of the block's rows (by default those of the
  features it builds: :attr:`~drake_vs.core.features.base.Feature.row_names`); a block whose
  features need the goal pose to be built names them here, so ``select`` is checked at load.

Every block inherits ``weight`` and ``select`` (a list of row names: the task stacks only
those rows of the block's features, :mod:`drake_vs.core.features.selection`).  ``select`` is
applied to what ``build`` returns and checked after ``check`` (unknown or repeated names
refused with the valid ones, under the key ``<block>.select``) for every block, a plugin's
too: a subclass's ``build`` and ``check`` are wrapped when the class is made.

The built-in features are the modules of :mod:`drake_vs.core.features` (imported by
:func:`load_builtin_features`); a new module there that registers a config class is picked
up with no edit elsewhere.
"""
from __future__ import annotations

import dataclasses
import functools
import importlib
import pkgutil
import threading
import typing

import numpy as np
from pydrake.math import RigidTransform

import drake_vs.core.features as package
from drake_vs.core.features.selection import block_row_names, select_rows
from drake_vs.core.registry import FEATURES, bounded

_RAW = threading.local()      # depth of build() calls that must not select (nested, row_names)


@dataclasses.dataclass(frozen=True)
class FeatureContext:
    """What a feature's builder and checks may use: the target's points ``points_O``
    (n, 3) m in the object frame O, the goal pose ``X_CdO`` (cdMo; None for a goal in
    pixels) and ``measure`` (``pose`` or ``image``: how the task's features are measured)."""
    points_O: np.ndarray
    X_CdO: RigidTransform | None = None
    measure: str = "pose"

    @property
    def num_points(self) -> int:
        return int(np.asarray(self.points_O).reshape(-1, 3).shape[0])


@dataclasses.dataclass(frozen=True)
class PrintedShape:
    """A dark shape on target.plate: a ``polygon`` (k, 2) m printed in O's z = 0 plane, a
    printed disc (``center`` (2,), ``radius``), or, with ``height`` (m, |height| >= radius), a
    black ball of that ``radius`` standing over the plate, its centre at (center, height) in O."""
    polygon: np.ndarray | None = None
    center: tuple[float, float] | None = None
    radius: float | None = None
    height: float | None = None

    def corners(self) -> list[list[float]]:
        """Points whose inclusion in the plate means the shape is on it (the polygon's
        vertices, the disc's or the ball's bounding box)."""
        if self.polygon is not None:
            return [list(p) for p in np.asarray(self.polygon)[:, :2]]
        (cx, cy), r = self.center, self.radius
        return [[cx - r, cy - r], [cx + r, cy + r]]


@FEATURES.set_base
@dataclasses.dataclass
class FeatureConfig:
    """The base of a feature's block; ``weight`` scales its rows in the stacked task
    (weighted least squares); ``select``: the names of the rows to keep (null: all; e.g.
    ``[Z]`` of a !Point3d, ``[theta_u_z]`` of a !ThetaU), in the features' own order."""
    weight: float = bounded(1.0, 1e-6, 1e6)
    select: typing.Optional[list[str]] = None
    #: measured on the images as a dark region on target.plate (printed, or a ball over it)
    printed: typing.ClassVar[bool] = False
    #: its features are evaluated at the pose estimate whatever ``measure`` says (3D
    #: features): their rows can be selected with ``measure: image`` too
    pose_feature: typing.ClassVar[bool] = False
    #: with measure: image, measured on the free-flying camera's renders of target.plate
    #: (regions, a ball) or from its projected points; False: nothing of it is rendered
    free_flying_image: typing.ClassVar[bool] = True

    def __init_subclass__(cls, **kwargs):
        super().__init_subclass__(**kwargs)
        if "build" in cls.__dict__:
            cls.build = _selecting(cls.__dict__["build"])
        if "check" in cls.__dict__:
            cls.check = _checking_select(cls.__dict__["check"])

    def build(self, ctx: FeatureContext) -> list:
        """The block's features (a list of :class:`~drake_vs.core.features.base.Feature`)."""
        raise NotImplementedError(f"{type(self).__name__}.build")

    def check(self, key: str, ctx: FeatureContext) -> None:
        """Refuse what the ranges cannot (shapes of vectors, indices): ValueError naming ``key``.
        (Here: ``select``, also checked after a subclass's own check.)"""
        self._check_select(key, ctx)

    def row_names(self, ctx: FeatureContext) -> tuple[str, ...]:
        """The names of the block's rows, before ``select`` (module docstring of
        :mod:`~drake_vs.core.features.selection`): by default built at ``ctx``; a block whose
        build needs ``ctx.X_CdO`` overrides this (without it, ``select`` is checked when the
        task is built, still at load time)."""
        _RAW.depth = getattr(_RAW, "depth", 0) + 1
        try:
            return block_row_names(self.build(ctx))
        finally:
            _RAW.depth -= 1

    def _check_select(self, key: str, ctx: FeatureContext) -> None:
        if self.select is None:
            return
        k, sel = f"{key}.select", self.select
        if not (isinstance(sel, list) and sel and all(isinstance(r, str) for r in sel)):
            raise ValueError(f"{k}: a list of row names (at least one), got {sel!r}")
        if len(set(sel)) != len(sel):
            raise ValueError(f"{k}: a row is named twice in {sel}")
        if ctx.measure == "image" and not self.pose_feature:
            raise ValueError(f"{k}: not with measure: image (selected rows of !{type(self).__name__} "
                             "would be evaluated at the pose estimate, not measured); use measure: pose")
        try:
            names = self.row_names(ctx)
        except (AttributeError, TypeError, ValueError):
            if ctx.X_CdO is not None:
                raise
            return                  # built only with the goal pose: checked when the task is built
        for r in sel:
            if r not in names:
                raise ValueError(f"{k}: {r!r} is not a row of !{type(self).__name__} "
                                 f"(its rows: {', '.join(names)})")

    def printed_shape(self, key: str) -> PrintedShape | None:
        """The shape printed on target.plate to measure this feature on the image, or None
        when the feature is measured otherwise (points: the tag's corners; 3D features:
        the pose).  Raises ValueError (naming ``key``) when the block cannot be printed."""
        return None


def _selecting(build):
    """``build`` followed by the block's ``select`` (once, at the outermost call)."""
    @functools.wraps(build)
    def selecting_build(self, ctx):
        if getattr(_RAW, "depth", 0) or self.select is None:
            return build(self, ctx)
        _RAW.depth = getattr(_RAW, "depth", 0) + 1
        try:
            made = build(self, ctx)
        finally:
            _RAW.depth -= 1
        return select_rows(made, self.select, f"!{type(self).__name__}")
    return selecting_build


def _checking_select(check):
    """``check`` followed by the check of ``select``."""
    @functools.wraps(check)
    def checking(self, key, ctx):
        check(self, key, ctx)
        FeatureConfig._check_select(self, key, ctx)
    return checking


def load_builtin_features() -> None:
    """Import every module of :mod:`drake_vs.core.features` (each registers its config
    classes in :data:`~drake_vs.core.registry.FEATURES`; ``!Points`` is the default kind)."""
    for info in sorted(pkgutil.iter_modules(package.__path__), key=lambda m: m.name):
        importlib.import_module(f"{package.__name__}.{info.name}")


def vector3(value, key: str) -> None:
    """Refuse anything but a 3-vector (ValueError naming ``key``)."""
    if len(value) != 3:
        raise ValueError(f"{key}: a 3-vector (m, in O)")


__all__ = ["FeatureContext", "PrintedShape", "FeatureConfig", "load_builtin_features", "vector3", "FEATURES"]
