"""Extension points: one registry per kind of method, mapping a YAML tag to its config class.

A scenario names a method by a tag (``!Ellipse {...}``, ``!Pbvs {...}``); the tag is the
config class's name (the scenario loader selects a ``typing.Union`` variant by it, as Drake's
YAML loader does).  A config class is a dataclass whose fields are the method's keys, with their
defaults and ranges (:func:`bounded`), and whose methods build the method's objects -- the
protocol of each point is stated where the point is declared (features:
:class:`drake_vs.core.features.config.FeatureConfig`).  Built-in methods register exactly
like outside ones::

    @FEATURES.register
    @dataclasses.dataclass
    class MyFeature(FeatureConfig):
        ...

Outside the package a distribution declares an entry point in the group of the point
(``drake_vs.features``, ``drake_vs.schemes``, ...) naming the module that registers its
classes (or the class itself); :func:`load_plugins` imports them, once, when a scenario is
loaded.  Loading is explicit and reported: :func:`loaded_plugins` says which distribution
gave which tag, so a run records what it needs to be repeated.
"""
from __future__ import annotations

import dataclasses
import importlib.metadata
import math
import traceback
import typing


class PluginError(Exception):
    """A plugin that cannot be loaded or registered (its entry point and the reason named)."""


class ConfigError(ValueError):
    """A config block refusing what it was given, in a message that names the scenario key."""


# --- ranges: each number's finite, meaningful range, declared with its field ----------------

@dataclasses.dataclass(frozen=True)
class Range:
    """[low, high] (or open ends); ``allow_inf``: +inf is accepted and means "no limit"."""
    low: float
    high: float
    low_open: bool = False
    high_open: bool = False
    allow_inf: bool = False

    def holds(self, v: float) -> bool:
        if self.allow_inf and v == math.inf:
            return True
        if not math.isfinite(v):
            return False
        above = v > self.low if self.low_open else v >= self.low
        below = v < self.high if self.high_open else v <= self.high
        return above and below

    def text(self) -> str:
        lo = "(" if self.low_open else "["
        hi = ")" if self.high_open else "]"
        return f"{lo}{self.low:g}, {self.high:g}{hi}" + (" or .inf (no limit)" if self.allow_inf else "")


def bounded(default, low: float, high: float, *, low_open: bool = False, high_open: bool = False,
            allow_inf: bool = False, factory=None):
    """A dataclass field with its range: every number in it (a list's entries too) is
    checked against [low, high] when a scenario is loaded.  ``factory``: a default factory
    (for list defaults) instead of ``default``."""
    meta = {"range": Range(low, high, low_open, high_open, allow_inf)}
    if factory is not None:
        return dataclasses.field(default_factory=factory, metadata=meta)
    return dataclasses.field(default=default, metadata=meta)


def field_range(f: dataclasses.Field) -> Range | None:
    """The range :func:`bounded` declared on a field, or None."""
    return f.metadata.get("range")


def numbers(value, path: str = ""):
    """(path, number) of every number in ``value``: a number, or nested lists / tuples of
    them (``path[i][j]``); booleans, strings and None are not numbers."""
    if isinstance(value, bool) or value is None or isinstance(value, str):
        return
    if isinstance(value, (int, float)):
        yield path, value
    elif isinstance(value, (list, tuple)):
        for i, item in enumerate(value):
            yield from numbers(item, f"{path}[{i}]")


def check_fields(config) -> None:
    """Raise ValueError naming the first field of the dataclass ``config`` whose number (or
    a number in its list) is outside the range the field declares: a config class's
    ``__post_init__`` calls it, so its one declaration holds wherever it is made."""
    for f in dataclasses.fields(config):
        r = field_range(f)
        if r is None:
            continue
        for _, v in numbers(getattr(config, f.name)):
            if not r.holds(float(v)):
                raise ValueError(f"{f.name}: must be in {r.text()}, got {v}")


# --- the registries ----------------------------------------------------------------------------

class ExtensionPoint:
    """The config classes of one kind of method, by tag (the class name)."""

    def __init__(self, name: str, doc: str, base: type | None = None, default: str | None = None):
        self.name = name
        self.doc = doc
        self.default = default      # the tag of the kind an untagged block is (first in the union)
        self.base = base            # the class every config of this point derives from (optional)
        self._kinds: dict[str, type] = {}
        self._origin: dict[str, str] = {}     # tag -> "drake_vs" or the plugin's distribution

    @property
    def group(self) -> str:
        """The entry-point group a distribution declares its plugins of this point in."""
        return f"drake_vs.{self.name}"

    def set_base(self, base: type) -> type:
        """Declare the class every config of this point derives from (where that class is
        defined: the registries come first); returns it."""
        self.base = base
        return base

    def register(self, cls: type | None = None, *, origin: str | None = None):
        """Register a dataclass config class under its name (decorator, or a call).
        Refuses a tag that is taken by another class."""
        def add(c: type) -> type:
            if not (isinstance(c, type) and dataclasses.is_dataclass(c)):
                raise PluginError(f"{self.name}: {c!r} is not a dataclass config class")
            if self.base is not None and not issubclass(c, self.base):
                raise PluginError(f"{self.name}: {c.__name__} must derive from {self.base.__name__}")
            tag = c.__name__
            old = self._kinds.get(tag)
            if old is not None and old is not c:
                raise PluginError(f"{self.name}: the tag !{tag} is taken by {old.__module__}.{old.__qualname__}"
                                  f" ({self._origin[tag]}); {c.__module__}.{c.__qualname__} cannot take it")
            _resolve_field_types(c)
            self._kinds[tag] = c
            self._origin.setdefault(tag, origin or _current_origin or "drake_vs")
            return c
        return add if cls is None else add(cls)

    def kinds(self) -> dict[str, type]:
        """Tag -> config class, in registration order."""
        return dict(self._kinds)

    def union(self):
        """The registered classes as a ``typing.Union`` (a field's type in the schema)."""
        kinds = tuple(sorted(self._kinds.values(), key=lambda c: c.__name__ != self.default))
        if not kinds:
            raise PluginError(f"{self.name}: nothing registered")
        return typing.Union[kinds] if len(kinds) > 1 else kinds[0]

    def tag(self, config) -> str:
        """The tag of a config object of this point."""
        tag = type(config).__name__
        if self._kinds.get(tag) is not type(config):
            raise PluginError(f"{self.name}: {type(config).__qualname__} is not registered")
        return tag

    def origin(self, tag: str) -> str:
        """"drake_vs" for a built-in, else the distribution that registered ``tag``."""
        return self._origin[tag]


def _resolve_field_types(cls: type) -> None:
    """Give each field its type object (a module with ``from __future__ import annotations``
    leaves strings there), so an annotation naming something undefined is refused when the
    class registers, not when a scenario is loaded."""
    try:
        hints = typing.get_type_hints(cls)
    except Exception as ex:  # noqa: BLE001 - an annotation naming something undefined
        raise PluginError(f"{cls.__qualname__}: its field types cannot be resolved ({ex})") from None
    for f in dataclasses.fields(cls):
        f.type = hints[f.name]


FEATURES = ExtensionPoint("features", "the features of a !Features task (servo.scheme.features)",
                          default="Points")
SCHEMES = ExtensionPoint("schemes", "servo.scheme: the task the one law runs (core.scheme_blocks)",
                         default="Ibvs")
GAINS = ExtensionPoint("gains", "servo.gain: lambda(x) of x = ||L+ e||_inf, a callable config",
                       default="ConstantGain")
INVERSES = ExtensionPoint("inverses", "servo.inverse: what inverts the interaction matrix "
                          "(core.linalg.InverseConfig)", default="PseudoInverse")
DEPTHS = ExtensionPoint("depths", "servo.depth: where the point rows' depths come from "
                        "(diagrams.servo.DepthConfig)", default="MeasuredDepth")
POINTS = (FEATURES, SCHEMES, GAINS, INVERSES, DEPTHS)


# --- plugins from other distributions ----------------------------------------------------------

_current_origin: str | None = None
_loaded: list[dict] | None = None


def _entry_points(group: str):
    return list(importlib.metadata.entry_points(group=group))


def load_plugins() -> list[dict]:
    """Import every plugin declared in the points' entry-point groups (once per process);
    returns :func:`loaded_plugins`.  An entry point may name a module (its import
    registers its classes) or a config class (registered into the point of its group).
    Raises :class:`PluginError` naming the entry point when one fails."""
    global _loaded, _current_origin
    if _loaded is not None:
        return list(_loaded)
    loaded = []
    for point in POINTS:
        for ep in _entry_points(point.group):
            dist = getattr(ep, "dist", None)
            name = dist.metadata["Name"] if dist is not None else ep.value.split(":")[0].split(".")[0]
            version = dist.version if dist is not None else None
            _current_origin = name
            try:
                obj = ep.load()
                if isinstance(obj, type):
                    point.register(obj, origin=name)
            except PluginError as ex:
                raise PluginError(f"plugin {ep.name} ({ep.value}, group {point.group}): {ex}") from None
            except Exception as ex:  # noqa: BLE001 - a plugin's own failure, reported with its name
                where = traceback.extract_tb(ex.__traceback__)[-1] if ex.__traceback__ else None
                raise PluginError(f"plugin {ep.name} ({ep.value}, group {point.group}) failed to load: "
                                  f"{type(ex).__name__}: {ex}"
                                  + (f" (raised at {where.filename}:{where.lineno})" if where else "")) from None
            finally:
                _current_origin = None
            tags = sorted(tag for p in POINTS for tag in p.kinds() if p.origin(tag) == name)
            loaded.append({"group": point.group, "entry_point": ep.name, "value": ep.value,
                           "distribution": name, "version": version, "tags": tags})
    _loaded = loaded
    return list(loaded)


def loaded_plugins() -> list[dict]:
    """The plugins :func:`load_plugins` imported: group, entry point, distribution, version
    and the tags each gave ([] before loading or without plugins)."""
    return list(_loaded or [])


__all__ = ["PluginError", "ConfigError", "SCHEMES", "Range", "bounded", "field_range", "check_fields", "ExtensionPoint", "FEATURES",
           "GAINS", "INVERSES", "DEPTHS", "POINTS", "load_plugins", "loaded_plugins", "numbers"]
