"""The scenario reference is generated from the schema: it names every key, and the range it
prints for a key is the range the loader enforces."""
import dataclasses
import math
import os

import pytest

from drake_vs.app.scenario import ScenarioError, load_scenario, ranges, reference, schema
from drake_vs.core.registry import field_range

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__)))))
BASES = ["diagrams/ibvs_four_points.yaml", "diagrams/eye_in_hand_ibvs.yaml", "diagrams/photometric_plane.yaml"]


def test_every_range_rule_names_a_key_of_the_schema():
    keys = set(reference.keys())
    assert not [k for k in ranges.RULES if k not in keys]
    # and a pose block is where the schema has a Pose
    for block in ranges.POSE_BLOCKS:
        assert block + ".translation" in keys, block


def test_every_block_and_key_is_on_the_page():
    text = reference.markdown()
    for b in reference.blocks():
        section = text.split(f"({reference._anchor(b.cls)})=", 1)[1].split("\n(key-", 1)[0]
        for f in reference._fields(b.cls):
            assert f"| `{f.name}` |" in section, (b.cls.__name__, f.name)


def test_field_documentation_is_read_from_the_source():
    docs = reference.field_docs(schema.Camera)
    assert docs["fx"] == docs["fy"] == "focal lengths, px"          # a docstring after two fields
    assert reference.field_docs(schema.CameraModel)["cx"].startswith("principal point")   # a comment line
    assert reference.field_docs(schema.Servo)["interaction"] == "current | desired | mean"  # trailing


def _paths_in(sc, block):
    """The key paths where the loaded scenario ``sc`` holds an instance of the block's class."""
    for path in block.paths:
        value = sc
        for part in path.split(".") if path else []:
            value = getattr(value, part, None)
        if isinstance(value, block.cls):
            yield path


def _outside(r: ranges.Range):
    if math.isfinite(r.high) and not r.allow_inf:
        return r.high + max(1.0, abs(r.high))
    return r.low - max(1.0, abs(r.low))


@pytest.mark.parametrize("base", BASES)
def test_the_printed_range_is_the_one_the_loader_enforces(base):
    path = os.path.join(REPO, base)
    sc = load_scenario(path)
    checked = 0
    for block in reference.blocks():
        for where in _paths_in(sc, block):
            for f in reference._fields(block.cls):
                key = f"{where}.{f.name}" if where else f.name
                r = field_range(f) or ranges.rule(key)
                hint = reference._hints(block.cls)[f.name]
                if r is None or hint not in (int, float, "float", "int") and not reference._numeric(hint):
                    continue
                if not isinstance(getattr(getattr_path(sc, where), f.name), (int, float)) \
                        or isinstance(getattr(getattr_path(sc, where), f.name), bool):
                    continue
                text = reference._range_text(block, f)
                assert r.text() in text, (key, text)
                value = _outside(r)
                with pytest.raises(ScenarioError) as err:
                    load_scenario(path, [f"{key}={value!r}"])
                assert key in str(err.value), (key, str(err.value))
                checked += 1
    assert checked >= 10


def getattr_path(value, path):
    for part in path.split(".") if path else []:
        value = getattr(value, part)
    return value
