"""The scenario reference, generated from the schema: every key a scenario file can hold,
with its type, default, range and documentation, as Markdown (the docs site's
``reference/scenario.md`` is this text, written at build time, so it cannot drift from the
code).

The keys are found by walking the schema from :class:`~drake_vs.app.scenario.schema.Scenario`
(dataclass fields, ``typing.Union`` variants selected by YAML tags, lists, optionals); the
ranges are those the loader checks (:mod:`drake_vs.app.scenario.ranges`: a field's declared
range, else the rule of its key path); a field's own text is its attribute docstring or its
comment in the class's source (a docstring or a comment line after several fields documents
all of them).
"""
from __future__ import annotations

import ast
import dataclasses
import inspect
import io
import re
import textwrap
import tokenize
import typing

from drake_vs.app.scenario import ranges, schema
from drake_vs.core.registry import field_range
from drake_vs.core.se3 import Pose


@dataclasses.dataclass
class Block:
    """One config class as the reference shows it: the key paths where it appears and
    whether a YAML tag selects it there."""
    cls: type
    paths: list[str] = dataclasses.field(default_factory=list)
    tagged: bool = False


def blocks(root: type = schema.Scenario) -> list[Block]:
    """Every config class reachable from ``root``, in the order a reader meets them (depth
    first, fields in declaration order), with the key paths where each appears."""
    schema.refresh_extensions()
    found: dict[type, Block] = {}

    def visit(cls: type, path: str, tagged: bool) -> None:
        block = found.get(cls)
        first = block is None
        if first:
            block = found[cls] = Block(cls)
        if path not in block.paths:
            block.paths.append(path)
        block.tagged |= tagged
        if not first:
            for f in _fields(cls):
                for sub, sub_tagged in _classes(_hints(cls)[f.name]):
                    if sub in found:
                        visit(sub, _join(path, f.name), sub_tagged)
            return
        for f in _fields(cls):
            for sub, sub_tagged in _classes(_hints(cls)[f.name]):
                visit(sub, _join(path, f.name), sub_tagged)

    visit(root, "", False)
    return list(found.values())


def keys(root: type = schema.Scenario) -> list[str]:
    """Every key path of the schema (list indices dropped), e.g. ``servo.gain.value``."""
    out = []
    for block in blocks(root):
        for path in block.paths:
            out += [_join(path, f.name) for f in _fields(block.cls)]
    return list(dict.fromkeys(out))


def markdown(root: type = schema.Scenario) -> str:
    """The reference page: one section per config class, its documentation, where it
    appears, and a table of its keys."""
    all_blocks = blocks(root)
    lines = ["# Scenario reference", "",
             "Generated from the schema (`drake_vs/app/scenario/schema.py` and the config classes it",
             "names) when the documentation is built: every key a scenario file can hold, its type,",
             "its default, the range the loader checks, and its documentation. Units: m, rad (angles",
             "in files in degrees where the key says `_deg`), s, px. A key left out keeps its",
             "default; a block written as `!Tag {...}` selects that variant, an untagged mapping",
             "the first variant listed. `null` is YAML's None.",
             "", "The blocks, in the order a scenario file meets them:", ""]
    lines += [f"- [{_title(b)}](#{_anchor(b.cls)})" for b in all_blocks]
    for b in all_blocks:
        lines += ["", f"({_anchor(b.cls)})=", f"## {_title(b)}", ""]
        doc = inspect.getdoc(b.cls)
        if doc and not _inherited_doc(b.cls):
            lines += [_md_text(doc), ""]
        where = ", ".join(f"`{p}`" if p else "the top level of the file" for p in b.paths)
        lines += [f"Appears at: {where}." + (f" Selected by the tag `!{b.cls.__name__}`." if b.tagged else ""), ""]
        fields = _fields(b.cls)
        if not fields:
            lines += ["No keys: `{}`.", ""]
            continue
        docs = field_docs(b.cls)
        lines += ["| key | type | default | range | documentation |", "|---|---|---|---|---|"]
        for f in fields:
            hint = _hints(b.cls)[f.name]
            lines.append("| " + " | ".join((
                f"`{f.name}`", _type_text(hint), _default_text(f, hint), _range_text(b, f),
                _cell(docs.get(f.name, "")))) + " |")
        lines.append("")
    return "\n".join(lines).rstrip() + "\n"


def field_docs(cls: type) -> dict[str, str]:
    """A dataclass's field documentation from its source: the string literal or the comment
    line after a run of fields documents every field of the run; a comment at the end of a
    field's line documents that field."""
    out: dict[str, str] = {}
    for klass in reversed(cls.__mro__):
        if not dataclasses.is_dataclass(klass) or klass is object:
            continue
        try:
            source = textwrap.dedent(inspect.getsource(klass))
        except (OSError, TypeError):
            continue
        out.update(_source_docs(source))
    return out


def _source_docs(source: str) -> dict[str, str]:
    tree = ast.parse(source)
    cls = next(n for n in tree.body if isinstance(n, ast.ClassDef))
    lines = source.splitlines()
    comments: dict[int, str] = {}            # line number (1-based) -> comment text
    code_lines: set[int] = set()
    for tok in tokenize.generate_tokens(io.StringIO(source).readline):
        if tok.type == tokenize.COMMENT:
            comments[tok.start[0]] = tok.string.lstrip("#").strip()
        elif tok.type not in (tokenize.NL, tokenize.NEWLINE, tokenize.INDENT, tokenize.DEDENT,
                              tokenize.ENDMARKER):
            code_lines.update(range(tok.start[0], tok.end[0] + 1))
    out: dict[str, str] = {}
    run: list[str] = []                      # fields since the last group documentation
    for i, node in enumerate(cls.body):
        if isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name):
            name = node.target.id
            run.append(name)
            trailing = comments.get(node.end_lineno)
            if trailing and not _noise(trailing):
                out[name] = trailing
                run = []
            # comment lines after the field, before the next statement: the run's
            nxt = cls.body[i + 1].lineno if i + 1 < len(cls.body) else len(lines) + 1
            after = [comments[n] for n in range(node.end_lineno + 1, nxt)
                     if n in comments and n not in code_lines]
            if after and run and not all(_noise(c) for c in after):
                text = " ".join(c for c in after if not _noise(c))
                for field in run:
                    out.setdefault(field, text)
                run = []
        elif (isinstance(node, ast.Expr) and isinstance(node.value, ast.Constant)
              and isinstance(node.value.value, str) and i > 0):
            for field in run:
                out[field] = " ".join(node.value.value.split())
            run = []
        elif not isinstance(node, ast.AnnAssign):
            run = []
    return out


def _noise(comment: str) -> bool:
    """A comment for the code's reader, not the user (a linter's, or an implementation note)."""
    return comment.startswith(("noqa", "type:", "pragma")) or "learned_threads." in comment


def _fields(cls: type) -> list[dataclasses.Field]:
    return [f for f in dataclasses.fields(cls) if f.init] if dataclasses.is_dataclass(cls) else []


def _hints(cls: type) -> dict:
    return typing.get_type_hints(cls)


def _join(path: str, name: str) -> str:
    return f"{path}.{name}" if path else name


def _classes(hint) -> list[tuple[type, bool]]:
    """The config classes a field's type holds, and whether a tag selects each (a union of
    several classes)."""
    origin = typing.get_origin(hint)
    if origin is typing.Union:
        args = [a for a in typing.get_args(hint) if a is not type(None)]
        many = sum(dataclasses.is_dataclass(a) for a in args) > 1
        out = []
        for a in args:
            out += [(c, tagged or many) for c, tagged in _classes(a)]
        return out
    if origin in (list, tuple):
        out = []
        for a in typing.get_args(hint):
            if a is not Ellipsis:
                out += _classes(a)
        return out
    if dataclasses.is_dataclass(hint):
        return [(hint, False)]
    return []


def _type_text(hint) -> str:
    origin = typing.get_origin(hint)
    if origin is typing.Union:
        args = typing.get_args(hint)
        optional = type(None) in args
        rest = [a for a in args if a is not type(None)]
        classes = [a for a in rest if dataclasses.is_dataclass(a)]
        if len(classes) > 1:
            text = "one of " + ", ".join(_class_link(a, tag=True) for a in rest)
        else:
            text = " or ".join(_type_text(a) for a in rest)
        return text + (" or `null`" if optional else "")
    if origin in (list, tuple):
        args = [a for a in typing.get_args(hint) if a is not Ellipsis]
        if not args:
            return "list"
        if origin is tuple and len(set(args)) > 1:
            return "list [" + ", ".join(_type_text(a) for a in args) + "]"
        return "list of " + _type_text(args[0])
    if dataclasses.is_dataclass(hint):
        return _class_link(hint, tag=False)
    return {int: "int", float: "number", str: "string", bool: "true / false"}.get(hint, getattr(hint, "__name__", str(hint)))


def _class_link(cls: type, tag: bool) -> str:
    return f"[{'!' if tag else ''}{cls.__name__}](#{_anchor(cls)})"


def _anchor(cls: type) -> str:
    return "key-" + cls.__name__.lower()


def _title(b: Block) -> str:
    return f"`!{b.cls.__name__}`" if b.tagged else b.cls.__name__


def _inherited_doc(cls: type) -> bool:
    return cls.__doc__ is None or (cls.__doc__.startswith(cls.__name__ + "(") and cls is not Pose)


def _default_text(f: dataclasses.Field, hint) -> str:
    if f.default is not dataclasses.MISSING:
        value = f.default
    elif f.default_factory is not dataclasses.MISSING:
        value = f.default_factory()
    else:
        return "required"
    return _value_text(value, tag=any(tagged for _, tagged in _classes(hint)))


def _value_text(value, tag: bool = True) -> str:
    """A default as a scenario file writes it: a block by its tag (where a tag selects it)
    and the keys that differ from the block's own defaults (``{}``: all the block's)."""
    if dataclasses.is_dataclass(value):
        changed = {f.name: getattr(value, f.name) for f in _fields(type(value))
                   if _differs(getattr(value, f.name), f)}
        inner = "{" + ", ".join(f"{k}: {_plain(v)}" for k, v in changed.items()) + "}"
        return f"`!{type(value).__name__} {inner}`" if tag else f"`{inner}`"
    return f"`{_plain(value)}`"


def _differs(value, f: dataclasses.Field) -> bool:
    if f.default is not dataclasses.MISSING:
        return value != f.default
    if f.default_factory is not dataclasses.MISSING:
        return value != f.default_factory()
    return True


def _plain(value) -> str:
    if value is None:
        return "null"
    if isinstance(value, bool):
        return str(value).lower()
    if isinstance(value, float):
        return f"{value:g}"
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_plain(v) for v in value) + "]"
    if isinstance(value, str):
        return f'"{value}"'
    if dataclasses.is_dataclass(value):
        return _value_text(value).strip("`")
    return str(value)


def _range_text(b: Block, f: dataclasses.Field) -> str:
    declared = field_range(f)
    if declared is not None:
        return f"`{declared.text()}`"
    hint = _hints(b.cls)[f.name]
    if not _numeric(hint):
        return ""
    texts = {}
    for path in b.paths:
        r = ranges.rule(_join(path, f.name))
        texts.setdefault(r.text() if r else "finite", []).append(_join(path, f.name))
    if len(texts) == 1:
        return f"`{next(iter(texts))}`"
    return "; ".join(f"`{k}` at " + ", ".join(f"`{p}`" for p in v) for k, v in texts.items())


def _numeric(hint) -> bool:
    if hint in (int, float):
        return True
    origin = typing.get_origin(hint)
    if origin in (list, tuple, typing.Union):
        return any(_numeric(a) for a in typing.get_args(hint) if a not in (type(None), Ellipsis))
    return False


def _cell(text: str) -> str:
    return " ".join(text.split()).replace("|", "\\|")


def _md_text(doc: str) -> str:
    """A docstring as Markdown: reST's double back-quotes become code, roles their target."""
    text = doc.replace("``", "`")
    text = re.sub(r":(?:class|mod|func|meth|attr|data):`~?([^`]+)`", r"`\1`", text)
    return text
