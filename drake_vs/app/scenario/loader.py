"""Scenario files: loading, ``--set`` layering and checks whose messages name the key.

The schema is :mod:`drake_vs.app.scenario.schema` (re-exported here).  Loading:

1. the YAML text is read into a tree that keeps its tags (``!AdaptiveGain {...}``);
2. each ``--set KEY=VALUE`` is layered onto that tree: VALUE is YAML (it may carry a tag);
   a mapping merges into the mapping at KEY (keeping its variant), anything else
   replaces it; so ``--set servo.gain.value=2`` edits the gain and
   ``--set 'servo.gain=!AdaptiveGain {gain_at_zero: 4}'`` switches its kind;
3. our type pass walks the tree against the schema and names the full path of an unknown
   key, a wrong type or an unknown tag (Drake's own messages do not); numbers that
   YAML 1.1 reads as strings (``4e-2``) are taken as numbers;
4. :func:`construct` builds the dataclasses (defaults from the schema; a mapping merges into
   the field's default as Drake's ``yaml_load_typed`` merges it), checking the ranges
   the config classes declare as it goes;
5. :func:`validate` checks ranges, what the scheme can honour, and the geometry.

Paths (:data:`PATH_FIELDS`: ``target.texture.image``, ``platform.model``, a learned model
folder, ``controller``'s ``FILE.py``): a relative path in the file is looked up in the file's
folder, then in the working folder (a file written for 0.1 and run from the repository
root still works; the file's folder wins when both have it); one a ``--set`` gives, in the
working folder.  Found, it is made absolute (the run folder's scenario.yaml names the same
file from anywhere); not found, it stays as written: a shipped name (``panda_class.urdf``,
a texture in drake_vs/models/textures) or an error naming the key.  ``skimage:NAME`` and
``package://`` names are left as they are (:func:`resolve_path`).
"""
import copy
import dataclasses
import importlib.metadata
import math
import os
import re
import reprlib
import types
import typing

import yaml

from drake_vs.app.errors import ScenarioError
from drake_vs.app.scenario.ranges import check_declared, check_ranges
from drake_vs.core.registry import POINTS, PluginError, field_range, loaded_plugins
from drake_vs.app.scenario.schema import *  # noqa: F401,F403  (re-exported)
from drake_vs.app.scenario.schema import (DiffIk, EstimatedFeedforward, InverseDynamicsGains, Joints,
                                          Kalman, KalmanFeedforward, LookAt, ObjectInCamera,
                                          Pixels, Pose, Scenario, refresh_extensions, scheme_kinds,
                                          scheme_name)
from drake_vs.core.camera import CameraIntrinsics
from drake_vs.core.scheme_blocks import SchemeCheck
from drake_vs.perception.lens import check_invertible
from drake_vs.perception.tag import plate_side


# --- a YAML tree that keeps its tags ---------------------------------------------------------

@dataclasses.dataclass
class Tagged:
    tag: str                 # without the "!"
    value: object


class _Loader(yaml.SafeLoader):
    pass


def _construct_tagged(loader, suffix, node):
    if isinstance(node, yaml.MappingNode):
        value = loader.construct_mapping(node, deep=True)
    elif isinstance(node, yaml.SequenceNode):
        value = loader.construct_sequence(node, deep=True)
    else:
        value = loader.construct_scalar(node)
    return Tagged(suffix, value)


def _no_duplicates(loader, node, deep=False):
    keys = [loader.construct_object(k, deep=deep) for k, _ in node.value]
    dup = sorted({k for k in keys if keys.count(k) > 1}, key=str)
    if dup:
        raise yaml.constructor.ConstructorError(None, None, f"duplicated key {dup[0]!r}", node.start_mark)
    return yaml.SafeLoader.construct_mapping(loader, node, deep=deep)


_Loader.add_multi_constructor("!", _construct_tagged)
_Loader.construct_mapping = _no_duplicates
# YAML 1.2's floats: 1.1's pattern needs a dot, so PyYAML reads 4e-2 and 1e5 as strings; with
# this they are numbers, and a string (a quoted '800') is never taken for one
_Loader.add_implicit_resolver("tag:yaml.org,2002:float", re.compile(
    r"^[-+]?(?:[0-9][0-9_]*)(?:\.[0-9_]*)?[eE][-+]?[0-9]+$"), list("-+0123456789"))


class _Dumper(yaml.SafeDumper):
    pass


_Dumper.add_representer(Tagged, lambda d, t: (
    d.represent_mapping("!" + t.tag, t.value) if isinstance(t.value, dict)
    else d.represent_sequence("!" + t.tag, t.value) if isinstance(t.value, list)
    else d.represent_scalar("!" + t.tag, str(t.value))))


class _AsRunDumper(_Dumper):
    """Block mappings; lists of numbers on one line ([0.0, 0.0, 0.75])."""

    def represent_sequence(self, tag, sequence, flow_style=None):
        flat = all(not isinstance(v, (list, dict, Tagged)) for v in sequence)
        return super().represent_sequence(tag, sequence, flow_style=flat or flow_style)


def read_tree(text: str, where: str):
    """The YAML ``text`` as a tree of dicts, lists, scalars and :class:`Tagged` nodes."""
    try:
        return yaml.load(text, Loader=_Loader)
    except yaml.YAMLError as ex:
        raise ScenarioError(f"{where}: not valid YAML: {ex}") from None


# --- relative paths ---------------------------------------------------------------------------

#: the keys that name a file or folder, by (the tag of their mapping, or the key that holds it; ""
#: at the top level, key): platform.model, servo.scheme.model (!LearnedPose), a !Learned
#: subspace's model (also a !CoarseToFine's fine stage's), target.texture.image, controller
PATH_FIELDS = frozenset({("Robot", "model"), ("LearnedPose", "model"), ("Learned", "model"),
                         ("texture", "image"), ("Texture", "image"), ("", "controller")})


def resolve_path(text: str, base_dir: str | None) -> str:
    """The file or folder a scenario names, read from a file in ``base_dir``: a relative path
    is looked up in ``base_dir`` (the scenario file's folder), then in the working folder
    (scenario files written for 0.1, run from the repository root; ``--set`` values typed at
    a shell); the first place it exists wins, made absolute (a run folder's scenario.yaml
    then names the same file from anywhere).  Unchanged: an absolute path, a name
    (``skimage:NAME``, ``package://...``, a shipped model or texture found in drake_vs/models)
    and a path found in neither place (the check that reads it reports it)."""
    if not isinstance(text, str) or not text or os.path.isabs(text) or text.startswith("skimage:") \
            or "://" in text:
        return text
    for folder in (base_dir, os.getcwd()):
        if folder is not None and os.path.exists(os.path.join(folder, text)):
            return os.path.abspath(os.path.join(folder, text))
    return text


def _resolve_field(key: str, text, base_dir: str | None):
    if key == "controller" and isinstance(text, str) and ":" in text:     # FILE.py:FUNCTION
        module, function = text.rsplit(":", 1)
        return f"{resolve_path(module, base_dir)}:{function}" if module.endswith(".py") else text
    return resolve_path(text, base_dir)


def resolve_tree_paths(tree, base_dir: str | None):
    """``tree`` (a scenario's, as :func:`read_tree` gives it) with the paths of
    :data:`PATH_FIELDS` resolved by :func:`resolve_path` from ``base_dir`` (in place)."""
    def walk(node, owner: str) -> None:
        if isinstance(node, Tagged):
            walk(node.value, node.tag)
        elif isinstance(node, dict):
            for key, value in node.items():
                if (owner, key) in PATH_FIELDS and isinstance(value, str):
                    node[key] = _resolve_field(key, value, base_dir)
                else:
                    walk(value, key)
        elif isinstance(node, list):
            for value in node:
                walk(value, None)
    walk(tree, "")
    return tree


def _node_at(tree, key: str):
    node = tree
    for part in key.split("."):
        node = node.value if isinstance(node, Tagged) else node
        element = re.fullmatch(_ELEMENT, part)
        node = node[element.group(1)][int(element.group(2))] if element else node[part]
    return node


def resolve_override(item: str, tree, base_dir: str | None) -> str:
    """The ``--set`` item ``item`` with the relative paths it gives resolved from ``base_dir``
    (:func:`resolve_path`; which keys are paths is judged on the scenario ``tree`` it layers
    onto, not changed); ``item`` itself when it gives none."""
    key = item.split("=", 1)[0].strip()
    before = _node_at(apply_override(copy.deepcopy(tree), item), key)
    after = _node_at(resolve_tree_paths(apply_override(copy.deepcopy(tree), item), base_dir), key)
    if after == before:
        return item
    text = yaml.dump(after, Dumper=_Dumper, default_flow_style=True, width=1 << 30)
    return f"{key}={text.strip().removesuffix('...').strip()}"


def source_folder(source: str) -> str | None:
    """The folder of the scenario file ``source`` (None: not a file, e.g. ``<string>``)."""
    return os.path.dirname(os.path.abspath(source)) if os.path.isfile(source) else None


# --- loading ----------------------------------------------------------------------------------

def load_scenario(path: str, overrides: list[str] | None = None) -> Scenario:
    """Load and validate a scenario file; raises :class:`ScenarioError`.

    ``overrides``: "dotted.key=YAML value" strings layered on the file, e.g.
    ``initial.theta_u_deg=[0, 0, 170]`` or ``'servo.scheme=!Pbvs {form: cto}'``.
    """
    try:
        with open(path, encoding="utf-8") as f:
            text = f.read()
    except OSError as ex:
        raise ScenarioError(f"cannot read scenario '{path}': {ex.strerror}") from None
    except UnicodeDecodeError as ex:
        raise ScenarioError(f"{path}: not UTF-8 text ({ex.reason} at byte {ex.start})") from None
    return parse_scenario(text, source=path, overrides=overrides)


def parse_scenario(text: str, source: str = "<string>", overrides: list[str] | None = None,
                   check_start: bool = True, base_dir: str | None = None) -> Scenario:
    """Parse, layer ``overrides`` onto, check and validate scenario YAML ``text``
    (``check_start``: also refuse a start where the target is not in view).  Relative paths
    in ``text`` resolve from ``base_dir`` (default: the folder of the file ``source``), those
    ``overrides`` give from the working folder (:func:`resolve_path`)."""
    try:
        refresh_extensions()            # the plugins' tags (once per process)
    except PluginError as ex:
        raise ScenarioError(f"{source}: {ex}") from None
    tree = read_tree(text, source)
    if tree is None:
        tree = {}
    if not isinstance(tree, dict):
        raise ScenarioError(f"{source}: a scenario is a mapping of keys, got {_describe(tree)}")
    resolve_tree_paths(tree, source_folder(source) if base_dir is None else base_dir)
    for item in overrides or ():
        tree = apply_override(tree, item)
    resolve_tree_paths(tree, None)               # what the overrides named: from the working folder
    try:
        _check_plugins_installed(tree.get("plugins"))    # before the tags they give are read
        tree = _check(tree, Scenario, "")
    except ScenarioError as ex:
        raise ScenarioError(f"{source}: {ex}") from None
    try:
        scenario = construct(tree, Scenario)
    except ScenarioError as ex:
        raise ScenarioError(f"{source}: {ex}") from None
    try:
        validate(scenario, check_start=check_start)
    except (ScenarioError, ValueError) as ex:
        raise ScenarioError(f"{source}: {ex}") from None
    return scenario


_ELEMENT = r"([A-Za-z_][A-Za-z0-9_]*)\[(\d+)\]"       # name[k]: one element of a list


def _element(node: dict, match, key: str, parents: list[str]) -> tuple[list, int]:
    """(the list, k) that ``name[k]`` of a --set key names in ``node``; ScenarioError when
    there is no such element."""
    name, k = match.group(1), int(match.group(2))
    seq = node.get(name)
    seq = seq.value if isinstance(seq, Tagged) else seq
    if not isinstance(seq, list) or k >= len(seq):
        raise ScenarioError(f"--set {key}: '{'.'.join(parents + [name])}' is "
                            + (f"a list of {len(seq)}" if isinstance(seq, list) else "not a list in the file")
                            + f"; element {k} cannot be set")
    return seq, k


def apply_override(tree: dict, item: str) -> dict:
    """``tree`` with one "dotted.key=YAML value" layered on (see the module doc)."""
    if "=" not in item:
        raise ScenarioError(f"--set {item}: expected KEY=VALUE")
    key, text = item.split("=", 1)
    key = key.strip()
    parts = key.split(".")
    if not all(parts):
        raise ScenarioError(f"--set {key}: not a dotted key")
    value = read_tree(text, f"--set {key}")
    node = tree
    for i, part in enumerate(parts[:-1]):
        item = re.fullmatch(_ELEMENT, part)
        if item:                            # into one element of a list: servo.scheme.features[0].weight=2
            seq, k = _element(node, item, key, parts[:i])
            child = seq[k]
        else:
            child = node.get(part)
            if child is None:
                child = node[part] = {}
        if isinstance(child, Tagged) and isinstance(child.value, dict):
            child = child.value
        if not isinstance(child, dict):
            raise ScenarioError(f"--set {key}: '{'.'.join(parts[:i + 1])}' is not a mapping")
        node = child
    last = parts[-1]
    index = re.fullmatch(_ELEMENT, last)
    if index:                               # one element of a list: initial.theta_u_deg[2]=170
        seq, k = _element(node, index, key, parts[:-1])
        seq[k] = value
        return tree
    old = node.get(last)
    old_map = old.value if isinstance(old, Tagged) else old
    if isinstance(value, dict) and isinstance(old_map, dict):
        old_map.update(value)               # layer into the same kind
    else:
        node[last] = value
    return tree


# --- the typed scenario from the checked tree ------------------------------------------------

def construct(tree, schema, current=None, path: str = ""):
    """The typed value of a tree that :func:`_check` fitted to ``schema``, merged into
    ``current`` (the field's default) the way Drake's ``yaml_load_typed`` merges a mapping:
    keys not given keep ``current``'s values (or the class defaults); a variant of another
    kind than ``current`` starts from its class defaults.  Config classes may be frozen
    (the core's gains, inverses and saturation are used as they are): each is made once,
    by its constructor, after the numbers of its fields were checked against the ranges
    they declare; a constructor's ValueError is reported naming the block."""
    if typing.get_origin(schema) is typing.Union:
        if tree is None:
            return None
        kinds = _variants(schema)
        if isinstance(tree, Tagged):
            kind = next(k for k in kinds if dataclasses.is_dataclass(k) and k.__name__ == tree.tag)
            tree = tree.value
        else:
            kind = next((k for k in kinds if dataclasses.is_dataclass(k)), kinds[0]) \
                if isinstance(tree, dict) else kinds[0]
        same = dataclasses.is_dataclass(kind) and isinstance(current, kind)
        return construct(tree, kind, current if same else None, path)
    if dataclasses.is_dataclass(schema):
        given = tree or {}
        hints = typing.get_type_hints(schema)
        kwargs = {}
        for f in dataclasses.fields(schema):
            if not f.init:
                continue
            key = f"{path}.{f.name}" if path else f.name
            default = getattr(current, f.name) if current is not None else _field_default(f)
            if f.name in given:
                check_declared(key, given[f.name], field_range(f))
                kwargs[f.name] = construct(given[f.name], hints[f.name], copy.deepcopy(default), key)
            elif current is not None:
                kwargs[f.name] = copy.deepcopy(default)
        try:
            return schema(**kwargs)
        except ValueError as ex:       # "field: ..." names the field's key, else the block's
            field = str(ex).partition(":")[0]
            where = f"{path}.{ex}" if field in kwargs else f"{path or 'scenario'}: {ex}"
            raise ScenarioError(where) from None
    if typing.get_origin(schema) is list:
        (item_type,) = typing.get_args(schema)
        return [construct(item, item_type, None, f"{path}[{i}]") for i, item in enumerate(tree)]
    if typing.get_origin(schema) is tuple:
        return tuple(construct(item, t, None, f"{path}[{i}]")
                     for i, (item, t) in enumerate(zip(tree, _tuple_items(schema, len(tree)))))
    return tree


def _tuple_items(schema, n: int) -> list:
    """The item types of a tuple type for ``n`` entries (``tuple[X, ...]``: X each)."""
    args = typing.get_args(schema)
    return [args[0]] * n if len(args) == 2 and args[1] is Ellipsis else list(args)


def _field_default(f: dataclasses.Field):
    if f.default is not dataclasses.MISSING:
        return f.default
    if f.default_factory is not dataclasses.MISSING:
        return f.default_factory()
    return None


# --- the type pass --------------------------------------------------------------------------

def dump_scenario(sc: Scenario, header: str = "") -> str:
    """``sc`` as scenario YAML that :func:`parse_scenario` reads back equal: every key
    written (defaults filled in, ``null`` kept), every variant with its tag (``!Ibvs {}``,
    also the default kind).  ``header``: comment lines put on top."""
    body = yaml.dump(_tree(sc, Scenario), Dumper=_AsRunDumper, sort_keys=False,
                     default_flow_style=False, width=100)
    comments = "".join(f"# {line}".rstrip() + "\n" for line in header.splitlines())
    return comments + body


def _tree(value, schema):
    """The YAML tree of ``value`` (a scenario dataclass or a field value) under ``schema``."""
    if typing.get_origin(schema) is typing.Union:
        if value is None:
            return None
        kinds = [a for a in _variants(schema) if dataclasses.is_dataclass(a)]
        if len(kinds) > 1:
            return Tagged(type(value).__name__, _tree(value, type(value)))
        return _tree(value, _variants(schema)[0])
    if dataclasses.is_dataclass(schema):
        hints = typing.get_type_hints(type(value))
        return {f.name: _tree(getattr(value, f.name), hints[f.name]) for f in dataclasses.fields(value)}
    if typing.get_origin(schema) is list:
        (item_type,) = typing.get_args(schema)
        return [_tree(item, item_type) for item in value]
    if typing.get_origin(schema) is tuple:
        return [_tree(item, t) for item, t in zip(value, _tuple_items(schema, len(value)))]
    if isinstance(value, float):
        return float(value)
    return value


def _plugin_hint() -> str:
    """What an unknown tag's message adds: the plugins loaded (a tag may be a plugin's)."""
    loaded = sorted({p["distribution"] for p in loaded_plugins()})
    return (" (plugins installed: " + ", ".join(loaded) + ")" if loaded else
            " (no drake-vs plugin is installed; a plugin's tag needs its distribution: docs/extending.md)")


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def _short(value, limit: int = 40) -> str:
    """``value`` as written, cut to ``limit`` characters (a 401-digit number is not echoed whole)."""
    text = str(value)
    return text if len(text) <= limit else f"{text[:limit]}... ({len(text)} characters)"


def _describe(value) -> str:
    """``value`` for a message, bounded (nested YAML anchors can make a short file's value
    enormous when written out whole)."""
    if isinstance(value, Tagged):
        return f"!{value.tag} {_bounded_repr(value.value)}"
    return f"{_bounded_repr(value)} ({type(value).__name__})"


def _bounded_repr(value, limit: int = 200) -> str:
    """repr of ``value`` that looks at most 4 levels and 10 items deep and is cut to ``limit``
    characters."""
    r = reprlib.Repr()
    r.maxlevel, r.maxlist, r.maxdict, r.maxtuple, r.maxset = 4, 10, 10, 10, 10
    r.maxstring = r.maxother = limit
    text = r.repr(value)
    return text if len(text) <= limit else text[:limit] + f"... (cut at {limit} characters)"


def _variants(schema) -> list:
    return [a for a in typing.get_args(schema) if a is not type(None)]


def _check(value, schema, path: str):
    """``value`` fitted to ``schema`` (numbers from numeric strings); raises ScenarioError
    naming ``path`` when it does not fit."""
    where = path or "scenario"
    if typing.get_origin(schema) is typing.Union:
        options = _variants(schema)
        if value is None:
            if type(None) in typing.get_args(schema):
                return None
            raise ScenarioError(f"{where}: required")
        kinds = [a for a in options if dataclasses.is_dataclass(a)]
        if len(kinds) > 1 or isinstance(value, Tagged):
            names = [k.__name__ for k in kinds]
            if isinstance(value, Tagged):
                match = [k for k in kinds if k.__name__ == value.tag]
                if not match:
                    raise ScenarioError(f"{where}: unknown kind !{value.tag}; one of "
                                        + ", ".join("!" + n for n in names) + _plugin_hint())
                checked = _check(value.value if value.value != "" else {}, match[0], path)
                # one kind (an optional block): its tag is allowed and says nothing more
                return checked if len(kinds) == 1 else Tagged(value.tag, checked)
            return _check(value, kinds[0], path)      # untagged: the first kind
        return _check(value, options[0], path)
    if isinstance(value, Tagged):
        raise ScenarioError(f"{where}: a tag (!{value.tag}) is not allowed here")
    if dataclasses.is_dataclass(schema):
        if value == "" or value is None:
            value = {}
        if not isinstance(value, dict):
            raise ScenarioError(f"{where}: expected a mapping, got {_describe(value)}")
        fields = {f.name: f for f in dataclasses.fields(schema)}
        hints = typing.get_type_hints(schema)
        out = {}
        for key, item in value.items():
            if key not in fields:
                accepts = ", ".join(fields) if fields else "no keys"
                raise ScenarioError(f"{path + '.' if path else ''}{key}: unknown key; "
                                    f"{where} ({schema.__name__}) accepts {accepts}")
            out[key] = _check(item, hints[key], f"{path + '.' if path else ''}{key}")
        return out
    if typing.get_origin(schema) is list:
        (item_type,) = typing.get_args(schema)
        if not isinstance(value, list):
            raise ScenarioError(f"{where}: expected a list, got {_describe(value)}")
        return [_check(item, item_type, f"{where}[{i}]") for i, item in enumerate(value)]
    if typing.get_origin(schema) is tuple:      # tuple[X, ...] or tuple[X, Y]: a list in YAML
        if not isinstance(value, list):
            raise ScenarioError(f"{where}: expected a list, got {_describe(value)}")
        args = typing.get_args(schema)
        if not (len(args) == 2 and args[1] is Ellipsis) and len(value) != len(args):
            raise ScenarioError(f"{where}: expected {len(args)} entries, got {len(value)}")
        return [_check(item, t, f"{where}[{i}]") for i, (item, t) in enumerate(zip(value, _tuple_items(schema, len(value))))]
    if schema is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            hint = " (quoted: write it without quotes)" if isinstance(value, str) and _is_number(value) else ""
            raise ScenarioError(f"{where}: expected a number, got {_describe(value)}{hint}")
        try:
            return float(value)
        except OverflowError:
            raise ScenarioError(f"{where}: {_short(value)} is beyond a float's range") from None
    if schema is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ScenarioError(f"{where}: expected a whole number, got {_describe(value)}")
        if abs(value) >= 2 ** 63:
            raise ScenarioError(f"{where}: {_short(value)} is beyond a 64-bit integer's range")
        return value
    if schema is bool:
        if not isinstance(value, bool):
            raise ScenarioError(f"{where}: expected true or false, got {_describe(value)}")
        return value
    if schema is str:
        if not isinstance(value, str):
            raise ScenarioError(f"{where}: expected a string, got {_describe(value)}")
        return value
    return value


# --- semantic checks ---------------------------------------------------------------------------

def _require(ok: bool, message: str) -> None:
    if not ok:
        raise ScenarioError(message)


def _choice(value: str, key: str, choices) -> None:
    _require(value in choices, f"{key}: '{value}' is not one of {', '.join(choices)}")


def _validate_camera_model(sc) -> None:
    """``servo.camera_model``: a choice for ``desired``, 5 distortion coefficients, and a
    model that the builders can make (its distortion invertible over the image)."""
    m = sc.servo.camera_model
    if m is None:
        return
    _choice(m.desired, "servo.camera_model.desired", ("taught", "computed"))
    if m.distortion is not None:
        c = sc.camera
        pick = lambda v, true: true if v is None else v  # noqa: E731 - null: the true camera's value
        _check_camera_distortion(types.SimpleNamespace(
            width=c.width, height=c.height, fx=pick(m.fx, c.fx), fy=pick(m.fy, c.fy),
            cx=pick(m.cx, c.cx), cy=pick(m.cy, c.cy), distortion=m.distortion),
            "servo.camera_model.distortion")
    _require(not sc.servo.scheme.textured,
             "servo.camera_model: not for photometric or learned VS yet (its luminance interaction matrix "
             "uses the true camera); remove the key")
    from drake_vs.app import builders
    try:
        builders.make_law_camera(sc)
    except ValueError as ex:
        raise ScenarioError(f"servo.camera_model: {ex}") from None


def _check_camera_distortion(c, key: str = "camera.distortion") -> None:
    """The true lens: 5 coefficients [k1, k2, p1, p2, k3], |p| <= 0.1 (|k| <= 2: ranges.py),
    one-to-one over the image (drake_vs.perception.lens.check_invertible)."""
    d = list(c.distortion)
    _require(len(d) == 5, f"{key}: expected 5 numbers [k1, k2, p1, p2, k3], got {len(d)}")
    _require(all(math.isfinite(v) for v in d), f"{key}: values must be finite, got {d}")
    for name, v in (("p1", d[2]), ("p2", d[3])):
        _require(abs(v) <= 0.1, f"{key}: |{name}| must be at most 0.1, got {v:g}")
    if any(d):
        try:
            check_invertible(CameraIntrinsics(c.width, c.height, c.fx, c.fy, c.cx, c.cy, tuple(d)))
        except ValueError as ex:
            raise ScenarioError(f"{key}: {ex}") from None


def _check_pose(pose: Pose, key: str) -> None:
    _require(len(pose.translation) == 3, f"{key}.translation: expected 3 numbers, got {len(pose.translation)}")
    _require(len(pose.theta_u_deg) == 3, f"{key}.theta_u_deg: expected 3 numbers, got {len(pose.theta_u_deg)}")
    _require(all(math.isfinite(v) for v in pose.translation + pose.theta_u_deg), f"{key}: values must be finite")


#: initial: !LookAt: the shortest line of sight (m) and the smallest sine of its angle to O's y axis
LOOK_AT_MIN_DISTANCE, LOOK_AT_MIN_SINE = 1e-6, 1e-3


def _check_look_at(sc: Scenario) -> None:
    """initial: !LookAt: a free-flying start whose line of sight defines the camera's axes
    (:func:`drake_vs.app.builders.look_at_X_OC`: defined), the textured face in front of the eye."""
    v = sc.initial
    _require(not sc.is_robot, "initial: !LookAt is a free-flying camera's start; a robot starts from its "
             "joints: give !Joints {q: [...]} (joint positions, rad)")
    for key in ("eye", "at"):
        p = getattr(v, key)
        _require(isinstance(p, list) and len(p) == 3, f"initial.{key}: expected 3 numbers [x, y, z] (m, in the "
                 f"target frame O), got {p!r}")
        _require(all(math.isfinite(c) for c in p), f"initial.{key}: values must be finite")
    sight = [a - e for a, e in zip(v.at, v.eye)]
    distance = math.hypot(*sight)
    _require(distance > LOOK_AT_MIN_DISTANCE, f"initial.at: {v.at} and initial.eye {v.eye} coincide (within "
             f"{LOOK_AT_MIN_DISTANCE:g} m): no line of sight")
    _require(math.hypot(sight[0], sight[2]) > LOOK_AT_MIN_SINE * distance,
             f"initial.at: the line of sight from initial.eye {v.eye} to {v.at} is along the target's y axis "
             f"(within {math.degrees(LOOK_AT_MIN_SINE):.2g} deg): the camera's x axis, perpendicular to both, "
             "is undefined")
    _require(sc.target.texture is None or v.eye[2] < 0,
             f"initial.eye: the textured face is seen from the z < 0 side of the target frame O, got "
             f"z = {v.eye[2]:g} m (the camera would be behind or in the panel)")


def _positive(value, key: str, allow_none: bool = False) -> None:
    if value is None and allow_none:
        return
    _require(value is not None and math.isfinite(value) and value > 0,
             f"{key}: must be a positive finite number, got {value}")


def validate(sc: Scenario, check_start: bool = True) -> None:
    """Semantic checks: ranges, exclusive choices, what the scheme honours, the geometry
    (``check_start``: the target in view at the start too)."""
    _require(sc.initial is not None, "initial: required: " + (
        "!Joints {q: [...]}" if sc.is_robot
        else "!ObjectInCamera {...} (cMo), !CameraInWorld {...} or !LookAt {eye, at, roll_deg}"))
    _require(sc.goal is not None, "goal: required: !ObjectInCamera {...} (cdMo), !Pixels {...}"
             + (" or !Joints {q: [...]}" if sc.is_robot else ""))
    check_ranges(sc)
    if isinstance(sc.initial, LookAt):
        _check_look_at(sc)
    _validate_plugins(sc)
    _choice(sc.servo.interaction, "servo.interaction", ("current", "desired", "mean"))
    _choice(sc.servo.units, "servo.units", ("normalized", "pixels"))
    _validate_camera_model(sc)
    if sc.is_robot:
        _validate_robot(sc)
    else:
        p = sc.platform
        _positive(p.period, "platform.period")
        _require(p.delay_steps >= 0, f"platform.delay_steps: must be >= 0, got {p.delay_steps}")
        _require(len(p.outlier_px) == 2, "platform.outlier_px: (du, dv) in pixels")
    st = sc.stop
    _require(st.max_steps >= 1, f"stop.max_steps: must be at least 1, got {st.max_steps}")
    _require(st.divergence_factor > 1, f"stop.divergence_factor: must exceed 1, got {st.divergence_factor}")
    _require(st.depth_limit_factor is None or st.depth_limit_factor > 1,
             f"stop.depth_limit_factor: must exceed 1, got {st.depth_limit_factor}")
    for key in ("error_threshold", "pixel_error_threshold", "image_error_threshold"):
        _positive(getattr(st, key), f"stop.{key}", allow_none=True)
    photometric = sc.servo.scheme.textured
    _require(photometric or st.image_error_threshold is None,
             "stop.image_error_threshold: for photometric VS (servo.scheme: !Photometric or !LearnedPose)")
    _require(photometric or sc.is_robot or sc.platform.image_noise == 0,
             f"platform.image_noise: {getattr(sc.platform, 'image_noise', 0):g} grey levels, but this scenario's "
             "servo reads no grey image (noise on measured points: platform.feature_noise_px)")
    _require(photometric or sc.target.texture is None,
             "target.texture: a textured panel is for photometric VS (servo.scheme: !Photometric or "
             "!LearnedPose)")
    _require(photometric or not sc.servo.inverse.damps_normal_equations,
             f"servo.inverse: !{type(sc.servo.inverse).__name__} damps the normal equations of a tall "
             "interaction matrix: it is for photometric VS; use !PseudoInverse or "
             "!DampedLeastSquares")
    if not photometric:
        _require(st.error_threshold is not None or st.pixel_error_threshold is not None,
                 "stop: give error_threshold or pixel_error_threshold (what 'converged' means)")
    c = sc.camera
    _require(c.width > 0 and c.height > 0, f"camera: width and height must be positive, got {c.width}x{c.height}")
    _require(c.fx > 0 and c.fy > 0, f"camera: fx and fy must be positive, got {c.fx}, {c.fy}")
    for key, v, size in (("cx", c.cx, c.width), ("cy", c.cy, c.height)):
        _require(-0.5 <= v <= size - 0.5,
                 f"camera.{key}: the principal point must lie in the image, [-0.5, {size - 0.5:g}] px, got {v:g}")
    _check_camera_distortion(c)
    if photometric:                     # its own checks: a panel, not points
        from drake_vs.app import photometric_setup
        if not isinstance(sc.initial, (Joints, LookAt)):
            _check_pose(sc.initial, "initial")
        if isinstance(sc.goal, ObjectInCamera):
            _check_pose(sc.goal, "goal")
        _check_pose(sc.target.X_WO, "target.X_WO")
        _require(not isinstance(sc.initial, Joints) or sc.is_robot,
                 "initial: joint positions (!Joints) need a robot platform")
        from drake_vs.app import builders
        try:
            camera = builders.make_camera(sc)
        except ValueError as ex:
            raise ScenarioError(f"camera: {ex}") from None
        photometric_setup.check(sc, camera, None if sc.is_robot else builders.initial_X_WC(sc),
                                builders.desired_X_WC(sc))
        return
    n_points = _validate_target(sc)
    if not sc.is_robot:
        op = sc.platform.outlier_point
        _require(op is None or 0 <= op < n_points,
                 f"platform.outlier_point: a point index in [0, {n_points}), or null")
    _validate_start_and_goal(sc, n_points)
    from drake_vs.app import builders
    _validate_servo(sc, n_points, builders.target_points_O(sc))
    # geometry: the target must be seen at the start (and at the goal, for a pose goal);
    # with a robot the start is checked by running (an unseen tag is a run outcome)
    builders.check_geometry(sc, check_start=check_start)


def _check_plugins_installed(plugins) -> None:
    """The ``plugins`` key of a scenario tree: each named distribution installed, at the
    pinned version if one is given (anything not a list of strings is left to the type pass)."""
    if not isinstance(plugins, list):
        return
    for k, text in enumerate(plugins):
        if not isinstance(text, str):
            return
        name, _, pinned = text.partition("==")
        name, pinned = name.strip(), pinned.strip()
        _require(bool(re.fullmatch(r"[A-Za-z0-9][A-Za-z0-9._-]*", name)),
                 f"plugins[{k}]: expected a distribution name or name==version, got {text!r}")
        try:
            installed = importlib.metadata.version(name)
        except importlib.metadata.PackageNotFoundError:
            raise ScenarioError(f"plugins[{k}]: {name} is not installed; this scenario uses its methods "
                                f"(install it: pip install {text})") from None
        _require(not pinned or installed == pinned,
                 f"plugins[{k}]: this scenario was run with {name} {pinned}, {installed} is installed; "
                 f"install {name}=={pinned} to repeat the run, or write plugins: [{name}] to accept any version")


def _validate_plugins(sc: Scenario) -> None:
    """``plugins``: each named distribution installed, at the pinned version if one is given;
    ``controller``: a factory's form (it is imported when the run starts)."""
    if sc.controller is not None:
        factory_spec(sc.controller, "controller")
    _check_plugins_installed(sc.plugins)


def factory_spec(text: str, key: str) -> tuple[str, str]:
    """(module or file, function) of a factory ``MODULE:FUNCTION`` / ``FILE.py:FUNCTION``
    (``controller:``, ``--controller``); ScenarioError naming ``key`` when it is not one."""
    module, sep, function = text.rpartition(":")
    _require(bool(sep and module and function.isidentifier()),
             f"{key}: expected MODULE:FUNCTION or FILE.py:FUNCTION, got {text!r}")
    return module, function


def plugins_used(sc: Scenario) -> list[str]:
    """``name==version`` of each plugin distribution whose config classes ``sc`` holds (with
    the ones its ``plugins`` key already names), sorted: what a run records to be repeated."""
    found = {text.partition("==")[0].strip(): text for text in sc.plugins}

    def walk(value):
        if isinstance(value, list):
            for item in value:
                walk(item)
        elif dataclasses.is_dataclass(value) and not isinstance(value, type):
            tag = type(value).__name__
            for point in POINTS:
                if point.kinds().get(tag) is type(value) and point.origin(tag) != "drake_vs":
                    name = point.origin(tag)
                    found[name] = f"{name}=={importlib.metadata.version(name)}"
            for f in dataclasses.fields(value):
                walk(getattr(value, f.name))

    walk(sc)
    return [found[name] for name in sorted(found)]


def _validate_target(sc: Scenario) -> int:
    t = sc.target
    if t.tag is not None:
        _require(not t.points, "target: give points or tag, not both")
        _positive(t.tag.size, "target.tag.size")
        _require(t.tag.id >= 0, f"target.tag.id: must be >= 0, got {t.tag.id}")
        n = 4
    else:
        _require(len(t.points) >= 3, f"target.points: IBVS on points needs at least 3 points, got {len(t.points)}")
        for i, p in enumerate(t.points):
            _require(len(p) == 3, f"target.points[{i}]: expected (x, y, z) in m, got {p}")
        n = len(t.points)
    _check_pose(t.X_WO, "target.X_WO")
    _validate_plate(sc)
    if t.motion is not None:
        m = t.motion
        _require(len(m.velocity) == 3 and len(m.amplitude) == 3, "target.motion: velocity and amplitude are 3-vectors")
        _require(m.frequency_hz >= 0, "target.motion.frequency_hz: must be >= 0")
    return n


def _validate_printed_shapes(sc: Scenario, scheme) -> None:
    """target.plate: the shapes the scheme measures on it (its
    :meth:`~drake_vs.core.scheme_blocks.SchemeConfig.printed_shapes`) are printed within it."""
    for key, shape in scheme.printed_shapes():
        _require(sc.target.plate is not None,
                 f"{key}: measured on the image, it is printed on target.plate; give target.plate")
        _require(not sc.is_robot or sc.platform.sensor.roi_margin is None,
                 "platform.sensor.roi_margin: the plate's regions are measured on the whole frame "
                 "(the window around the tag would leave them out): set it to null")
        pl = sc.target.plate
        inside = all(abs(p[0] - pl.center[0]) < pl.size[0] / 2 and abs(p[1] - pl.center[1]) < pl.size[1] / 2
                     for p in shape.corners())
        _require(inside, f"{key}: the shape is not within target.plate")
    _require(sc.is_robot or not any(v.measures_on_image() for v in scheme.variants()) or scheme.printed_shapes(),
             "servo.scheme.measure: 'image' on the free-flying camera measures region features (!Moments, "
             "!Ellipse, !Sphere) on its renders of target.plate; this task has none (its points would be "
             "their projections): use measure: pose")
    _require(sc.is_robot or sc.target.plate is None or scheme.printed_shapes(),
             "target.plate: the free-flying camera renders the plate only to measure a feature task's "
             "regions on it (servo.scheme: !Features {measure: image} with !Moments / !Ellipse); "
             "without one leave it out")


def _validate_plate(sc: Scenario) -> None:
    plate = sc.target.plate
    if plate is not None:
        _require(len(plate.size) == 2 and len(plate.center) == 2,
                 "target.plate: size [w, h] and center [x, y] (m, in O)")
        _positive(min(plate.size), "target.plate.size")
        _require(sc.target.motion is None, "target.plate: the printed plate is still: no target.motion")
        _require(sc.target.tag is not None or not sc.is_robot,
                 "target.plate: printed beside the robot's tag: needs target.tag")
        if sc.target.tag is None:           # free-flying: beside the target's points, in O
            return
        h = plate_side(sc.target.tag.size) / 2
        apart = (abs(plate.center[0]) - plate.size[0] / 2 >= h or abs(plate.center[1]) - plate.size[1] / 2 >= h)
        _require(apart, "target.plate: it overlaps the tag's plate (the tag and its quiet zone, "
                 f"{2 * h:.4g} m across, centred at O)")


def _validate_measurement_options(sc: Scenario, scheme, name: str) -> None:
    """Nothing accepted and ignored: measurement faults, filters and outlier rejection act on
    the image points, so a scheme that reads only the true pose refuses them; and the task-unit
    threshold is the law's own (measured, filtered, weighted) error, so with any of them the
    verdict must come from the pixel threshold (judged on the true image)."""
    sv = sc.servo
    faults = []
    if not sc.is_robot:
        p = sc.platform
        faults += [k for k, on in (("platform.feature_noise_px", p.feature_noise_px > 0),
                                   ("platform.outlier_point", p.outlier_point is not None)) if on]
    else:
        s = sc.platform.sensor
        faults += [k for k, on in (("platform.sensor.corner_noise", s.corner_noise > 0),
                                   ("platform.sensor.outlier_corner", s.outlier_corner is not None),
                                   ("platform.sensor.image_noise", s.image_noise > 0)) if on]
    options = faults + [k for k, on in (("servo.feature_filter", sv.feature_filter is not None),
                                        ("servo.outlier_rejection", sv.outlier_rejection is not None),
                                        ("servo.robust", sv.robust is not None)) if on]
    if not options:
        return
    if not scheme.reads_image() and not sc.is_robot:
        _require(False, f"{options[0]}: {name} with pose: truth reads no image measurement "
                 "(the true pose only), so this would be ignored; use pose: pnp or remove it")
    _require(sc.stop.error_threshold is None,
             f"stop.error_threshold: with {options[0]} the task error is the law's own (measured, "
             "filtered or weighted), not the true one; judge convergence by stop.pixel_error_threshold "
             "(on the true image) and set stop.error_threshold: null")


def _validate_start_and_goal(sc: Scenario, n_points: int) -> None:
    i, g = sc.initial, sc.goal          # both given: validate() checks that first
    robot = sc.is_robot
    if robot:
        _require(isinstance(i, Joints), "initial: with a robot give !Joints {q: [...]} (joint positions, rad)")
    else:
        _require(not isinstance(i, Joints), "initial: joint positions (!Joints) need a robot platform")
        if not isinstance(i, LookAt):           # checked first, in validate
            _check_pose(i, "initial")
    _require(not isinstance(g, Joints) or robot, "goal: joint positions (!Joints) need a robot platform")
    if isinstance(g, ObjectInCamera):
        _check_pose(g, "goal")
    elif isinstance(g, Pixels):
        _require(len(g.pixels) == n_points, f"goal.pixels: {len(g.pixels)} pixels for {n_points} target points")
        for k, uv in enumerate(g.pixels):
            _require(len(uv) == 2, f"goal.pixels[{k}]: expected (u, v), got {uv}")
        _positive(g.depth, "goal.depth", allow_none=True)


def _servo_options(sc: Scenario) -> frozenset:
    """The keys of :class:`~drake_vs.core.scheme_blocks.SchemeCheck` ``options`` the scenario sets."""
    sv = sc.servo
    free = not sc.is_robot
    on = {"servo.depth": not sv.depth.measured, "servo.units": sv.units != "normalized",
          "servo.feedforward": sv.feedforward is not None, "servo.robust": sv.robust is not None,
          "servo.continuity_mu": sv.continuity_mu is not None, "servo.saturation": sv.saturation is not None,
          "servo.outlier_rejection": sv.outlier_rejection is not None,
          "servo.feature_filter": sv.feature_filter is not None,
          "platform.delay_steps": free and sc.platform.delay_steps != 0,
          "platform.predictor": free and bool(sc.platform.predictor)}
    return frozenset(k for k, v in on.items() if v)


def _validate_servo(sc: Scenario, n_points: int, points_O) -> None:
    sv = sc.servo
    scheme = sv.scheme
    # servo.gain, servo.inverse, servo.saturation, servo.depth and servo.feedforward are the
    # core's and the diagrams' own config objects: the ranges their fields declare were
    # checked when they were made; the other numbers' ranges are ranges.RULES
    ctx = SchemeCheck(n_points=n_points, points_O=points_O, robot=sc.is_robot,
                      goal_pixels=isinstance(sc.goal, Pixels), goal_joints=isinstance(sc.goal, Joints),
                      options=_servo_options(sc), eye_to_hand=sc.is_robot and sc.platform.eye_to_hand is not None,
                      image_size=(sc.camera.width, sc.camera.height))
    try:            # what the scheme's block can do here (drake_vs.core.scheme_blocks)
        scheme.check("servo.scheme", ctx)
    except ValueError as ex:
        raise ScenarioError(str(ex)) from None
    _validate_printed_shapes(sc, scheme)
    if sv.robust is not None:
        _choice(sv.robust.kind, "servo.robust.kind", ("huber", "tukey", "cauchy"))
        _choice(sv.robust.per, "servo.robust.per", ("row", "point"))
        # one MAD scale over rows of one kind: a features task mixes units (and pairs rows
        # across features), so its rows cannot share one (the scheme's check refuses it)
        _require(sv.feedforward is None, "servo.robust: not with servo.feedforward (the "
                 "feed-forward error rate would need the same weights)")
    if sv.outlier_rejection is not None:
        _require(n_points >= 5, f"servo.outlier_rejection: RANSAC needs at least 5 points to out-vote "
                 f"one (a tag's 4 corners cannot), got {n_points}")
    _validate_measurement_options(sc, scheme, scheme_name(scheme))
    ff = sv.feedforward
    if isinstance(ff, KalmanFeedforward):
        _require(isinstance(sv.feature_filter, Kalman),
                 "servo.feedforward: !KalmanFeedforward needs servo.feature_filter: !Kalman {...}")
    if isinstance(ff, EstimatedFeedforward):
        _require(not sc.is_robot,
                 "servo.feedforward: !EstimatedFeedforward is for the free-flying camera; a robot can use "
                 "!GivenFeedforward")
    _require(ff is None or sv.units == "normalized" or not sc.is_robot,
             "servo.feedforward: with a robot, use normalized feature units")


def _validate_robot(sc: Scenario) -> None:
    r = sc.platform
    _positive(r.plant_period, "platform.plant_period")
    ctrl = r.controller
    for key in ("kp", "kd") + (("ki",) if isinstance(ctrl, InverseDynamicsGains) else ()):
        v = getattr(ctrl, key)
        _require(v is None or (math.isfinite(v) and v >= 0),
                 f"platform.controller.{key}: must be >= 0 and finite, got {v}")
    res = r.resolution
    if isinstance(res, DiffIk):
        _positive(res.acceleration_limit, "platform.resolution.acceleration_limit", allow_none=True)
    else:
        _require(math.isfinite(res.damping) and res.damping >= 0,
                 f"platform.resolution.damping: must be >= 0 and finite, got {res.damping}")
        _require(math.isfinite(res.centering_gain) and res.centering_gain >= 0,
                 f"platform.resolution.centering_gain: must be >= 0, got {res.centering_gain}")
    _choice(r.resolution_rate, "platform.resolution_rate", ("servo", "joint_loop"))
    _positive(r.command_timeout, "platform.command_timeout")
    _positive(r.lost_timeout, "platform.lost_timeout")
    _check_pose(r.hand_eye_error, "platform.hand_eye_error")
    if r.hand_eye_estimate is not None:
        _check_pose(r.hand_eye_estimate, "platform.hand_eye_estimate")
        _require(r.hand_eye_error == type(r.hand_eye_error)(),
                 "platform.hand_eye_estimate: give the law's X_FC or an error of the true mount "
                 "(platform.hand_eye_error), not both")
    _check_pose(r.base_pose, "platform.base_pose")
    if r.eye_to_hand is not None:
        _validate_eye_to_hand(sc)
    if r.camera_mount is not None:
        _check_pose(r.camera_mount, "platform.camera_mount")
    s = r.sensor
    _positive(s.fps, "platform.sensor.fps")
    _require(0 <= s.capture_offset < 1.0 / s.fps,
             f"platform.sensor.capture_offset: must be in [0, 1/fps) = [0, {1.0 / s.fps:.4g}) s, "
             f"got {s.capture_offset}")
    _require(s.output_delay >= 0, f"platform.sensor.output_delay: must be >= 0, got {s.output_delay}")
    _require(s.processing_delay >= r.plant_period,
             f"platform.sensor.processing_delay: must be at least one plant period ({r.plant_period} s), "
             f"got {s.processing_delay}")
    _require(s.image_noise >= 0 and s.depth_noise >= 0, "platform.sensor: noise levels must be >= 0")
    _require(len(s.outlier_px) == 2, "platform.sensor.outlier_px: (du, dv) in pixels")
    for k, o in enumerate(sc.platform.occluders):
        _require(len(o.size) == 3 and all(v > 0 for v in o.size),
                 f"platform.occluders[{k}].size: three positive lengths (m)")
        _require(len(o.color) == 4 and all(0 <= v <= 1 for v in o.color),
                 f"platform.occluders[{k}].color: RGBA in [0, 1]")
        _check_pose(o.pose, f"platform.occluders[{k}].pose")
    _require(s.outlier_corner is None or 0 <= s.outlier_corner <= 3,
             "platform.sensor.outlier_corner: a tag corner index 0-3, or null")
    _require(s.roi_margin is None or s.roi_margin >= 0,
             f"platform.sensor.roi_margin: must be >= 0, got {s.roi_margin}")
    for k, w in enumerate(s.dropouts):
        _require(len(w) == 2 and w[1] > w[0] >= 0,
                 f"platform.sensor.dropouts[{k}]: expected [start, end] with 0 <= start < end, got {w}")
    _require(r.plant_period <= 0.5 / s.fps,
             f"platform.plant_period: must be at most half the camera period ({0.5 / s.fps:.4g} s), "
             f"got {r.plant_period}")
    _require(r.command_timeout > 1.5 / s.fps,
             f"platform.command_timeout: must exceed 1.5 frame periods ({1.5 / s.fps:.3g} s)")
    _require(sc.target.tag is not None or sc.servo.scheme.textured,
             "target.tag: the robot diagram detects an AprilTag; give target.tag")
    from drake_vs.app import builders
    try:
        lower, upper = builders.robot_joint_limits(sc)     # loads the model once
    except (ValueError, RuntimeError) as ex:
        raise ScenarioError(f"platform.model: {ex}") from None
    nq = len(lower)
    for key, block in (("initial", sc.initial), ("goal", sc.goal)):
        if not isinstance(block, Joints):
            continue
        _require(len(block.q) == nq, f"{key}.q: expected {nq} joint positions for {r.model}, "
                 f"got {len(block.q)}")
        out = [i for i, (q, lo, hi) in enumerate(zip(block.q, lower, upper)) if not lo <= q <= hi]
        _require(not out, f"{key}.q: joints {out} are outside their limits "
                 + ", ".join(f"q{i} = {block.q[i]:.4g} not in [{lower[i]:.4g}, {upper[i]:.4g}]" for i in out))
    if not isinstance(res, DiffIk):
        _require(res.nominal_q is None or len(res.nominal_q) == nq,
                 f"platform.resolution.nominal_q: expected {nq} joint positions, got {len(res.nominal_q or [])}")


def _validate_eye_to_hand(sc: Scenario) -> None:
    """platform.eye_to_hand: the camera in the world, the tag on the flange; the keys
    of the flange camera and of a target in the world do not apply."""
    r, e = sc.platform, sc.platform.eye_to_hand
    for key in ("camera_pose", "camera_pose_error", "tag_mount"):
        _check_pose(getattr(e, key), f"platform.eye_to_hand.{key}")
    if e.camera_pose_estimate is not None:
        _check_pose(e.camera_pose_estimate, "platform.eye_to_hand.camera_pose_estimate")
        _require(e.camera_pose_error == Pose(),
                 "platform.eye_to_hand.camera_pose_estimate: give the law's X_WC or an error of the "
                 "true camera pose (camera_pose_error), not both")
    _require(sc.target.X_WO == Pose(),
             "target.X_WO: with platform.eye_to_hand the tag is on the flange "
             "(platform.eye_to_hand.tag_mount); leave target.X_WO out")
    _require(r.camera_mount is None, "platform.camera_mount: the flange camera's mount; with "
             "platform.eye_to_hand the camera is fixed at platform.eye_to_hand.camera_pose")
    _require(r.hand_eye_error == Pose() and getattr(r, "hand_eye_estimate", None) is None,
             "platform.hand_eye_error / hand_eye_estimate: the flange camera's; with "
             "platform.eye_to_hand use platform.eye_to_hand.camera_pose_error (or camera_pose_estimate)")
    _require(sc.target.tag is not None, "target.tag: eye-to-hand servos on the tag on the flange; give target.tag")
    for key, value in (("target.motion", sc.target.motion), ("target.plate", sc.target.plate),
                       ("target.texture", sc.target.texture),
                       ("servo.camera_model", getattr(sc.servo, "camera_model", None)),
                       ("servo.feedforward", sc.servo.feedforward)):
        _require(value is None, f"{key}: not supported with platform.eye_to_hand (yet); leave it out")
    _require(not any(getattr(sc.camera, "distortion", None) or []),
             "camera.distortion: not supported with platform.eye_to_hand (yet); leave it zero")
    _require(not sc.servo.scheme.textured,
             "servo.scheme: photometric and learned VS are not built for platform.eye_to_hand; use the tag's points")
    _require(not any(v.measures_on_image() for v in sc.servo.scheme.variants()),
             "servo.scheme: features measured on the image (measure: image) are not built for "
             "platform.eye_to_hand; use measure: pose")


__all__ = ["ScenarioError", "load_scenario", "parse_scenario", "apply_override", "validate", "read_tree",
           "dump_scenario", "plugins_used", "scheme_name", "factory_spec",
           "Tagged", "scheme_kinds"] + [n for n in dir() if n[:1].isupper() and n not in ("Tagged",)]
