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
  dark region printed on ``target.plate`` (``measure: image``): the shape to print.

The built-in features are the modules of :mod:`drake_vs.core.features` (imported by
:func:`load_builtin_features`); a new module there that registers a config class is picked
up with no edit elsewhere.
"""
from __future__ import annotations

import dataclasses
import importlib
import pkgutil
import typing

import numpy as np
from pydrake.math import RigidTransform

import drake_vs.core.features as package
from drake_vs.core.registry import FEATURES, bounded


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
    """A dark shape printed on target.plate: a ``polygon`` (k, 2) m in O's z = 0 plane, or a
    disc (``center`` (2,), ``radius``)."""
    polygon: np.ndarray | None = None
    center: tuple[float, float] | None = None
    radius: float | None = None

    def corners(self) -> list[list[float]]:
        """Points whose inclusion in the plate means the shape is on it (the polygon's
        vertices, the disc's bounding box)."""
        if self.polygon is not None:
            return [list(p) for p in np.asarray(self.polygon)[:, :2]]
        (cx, cy), r = self.center, self.radius
        return [[cx - r, cy - r], [cx + r, cy + r]]


@FEATURES.set_base
@dataclasses.dataclass
class FeatureConfig:
    """The base of a feature's block; ``weight`` scales its rows in the stacked task
    (weighted least squares)."""
    weight: float = bounded(1.0, 1e-6, 1e6)
    #: measured on the robot's images as a dark region printed on target.plate
    printed: typing.ClassVar[bool] = False

    def build(self, ctx: FeatureContext) -> list:
        """The block's features (a list of :class:`~drake_vs.core.features.base.Feature`)."""
        raise NotImplementedError(f"{type(self).__name__}.build")

    def check(self, key: str, ctx: FeatureContext) -> None:
        """Refuse what the ranges cannot (shapes of vectors, indices): ValueError naming ``key``."""

    def printed_shape(self, key: str) -> PrintedShape | None:
        """The shape printed on target.plate to measure this feature on the image, or None
        when the feature is measured otherwise (points: the tag's corners; 3D features:
        the pose).  Raises ValueError (naming ``key``) when the block cannot be printed."""
        return None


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
