"""The extension points: tags are class names, one class per tag, a union with the default
kind first, field types resolved for Drake's loader, ranges declared with the fields."""
from __future__ import annotations

import dataclasses
import typing

import pytest

from drake_vs.core import registry
from drake_vs.core.features.config import FEATURES, FeatureConfig, load_builtin_features
from drake_vs.core.registry import ExtensionPoint, PluginError, bounded, field_range


def test_the_builtin_features_register_themselves_with_points_the_default():
    load_builtin_features()
    kinds = FEATURES.kinds()
    assert {"Points", "Point3d", "ThetaU", "Translation", "Lines", "Line", "Ellipse", "Moments"} <= set(kinds)
    assert typing.get_args(FEATURES.union())[0] is kinds["Points"]
    assert all(FEATURES.origin(tag) == "drake_vs" for tag in kinds)


def test_a_tag_is_taken_once_and_only_dataclasses_register():
    point = ExtensionPoint("things", "test", base=FeatureConfig)

    @point.register
    @dataclasses.dataclass
    class Thing(FeatureConfig):
        size: float = 1.0

    assert point.register(Thing) is Thing                    # the same class again: a no-op
    Other = dataclasses.make_dataclass("Thing", [("x", float, 0.0)], bases=(FeatureConfig,))
    with pytest.raises(PluginError, match="the tag !Thing is taken by"):
        point.register(Other)
    with pytest.raises(PluginError, match="is not a dataclass config class"):
        ExtensionPoint("any", "test").register(type("Plain", (), {}))
    with pytest.raises(PluginError, match="must derive from FeatureConfig"):
        point.register(dataclasses.make_dataclass("Loose", [("x", float, 0.0)]))
    assert point.tag(Thing()) == "Thing"
    with pytest.raises(PluginError, match="not registered"):
        point.tag(Other())


def test_string_annotations_become_types_for_drakes_loader():
    """This module has ``from __future__ import annotations``: Field.type would be a string."""
    point = ExtensionPoint("typed", "test")

    @point.register
    @dataclasses.dataclass
    class Block:
        values: list[float] = dataclasses.field(default_factory=list)
        name: typing.Optional[str] = None

    types = {f.name: f.type for f in dataclasses.fields(Block)}
    assert types == {"values": list[float], "name": typing.Optional[str]}


def test_bounded_declares_the_range_on_the_field():
    @dataclasses.dataclass
    class Block:
        gain: float = bounded(1.0, 0.0, 10.0, low_open=True)
        limits: list[float] = bounded(None, -1.0, 1.0, factory=lambda: [0.0])
        plain: float = 2.0

    f = {x.name: x for x in dataclasses.fields(Block)}
    assert Block().limits == [0.0] and Block().gain == 1.0
    r = field_range(f["gain"])
    assert r.text() == "(0, 10]" and not r.holds(0.0) and r.holds(10.0) and not r.holds(float("nan"))
    assert field_range(f["plain"]) is None


def test_a_failing_plugin_is_named(monkeypatch):
    class EntryPoint:
        name, value, dist = "broken", "no_such_module_anywhere", None

        def load(self):
            raise ImportError("No module named 'no_such_module_anywhere'")

    monkeypatch.setattr(registry, "_loaded", None)
    monkeypatch.setattr(registry, "_entry_points", lambda group: [EntryPoint()] if group == "drake_vs.features" else [])
    with pytest.raises(PluginError, match=r"plugin broken \(no_such_module_anywhere, group drake_vs.features\) "
                                          "failed to load: ImportError"):
        registry.load_plugins()
