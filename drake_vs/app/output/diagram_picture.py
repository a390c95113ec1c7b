"""``diagram.dot`` / ``diagram.svg`` of a run: the top-level diagram, made readable.

Drake's ``GetGraphvizString(max_depth=1)`` draws every port of every block (the
MultibodyPlant alone has 34, most of them per-model-instance ports nobody connects)
under the full Python type name of the block (``drake_vs.systems.servo_controller.
ServoController``).  It has no option to hide unconnected ports (its ``options`` only
split a block into an input and an output node), so :func:`readable_dot` post-processes
its text: each block keeps only its connected ports, and its title becomes the name the
builder gave it (``AddNamedSystem``) in bold over the short class name.  The edges and
the diagram's own exported ports are left as Drake wrote them.

The SVG needs Graphviz's ``dot``; when it is missing the run writes ``diagram.dot`` only
and says so once per process (on stderr), with how to get the picture.
"""
from __future__ import annotations

import html
import os
import re
import shutil
import subprocess
import sys

#: what to run by hand when Graphviz was missing
RENDER_HINT = "dot -Tsvg diagram.dot -o diagram.svg"
MISSING_MESSAGE = ("drake-vs: Graphviz's `dot` is not installed: the run writes diagram.dot but no "
                   "diagram.svg; to get the picture: apt-get install graphviz, then " + RENDER_HINT)
#: seconds ``dot`` may take
DOT_TIMEOUT = 60

_missing_reported = False

# a subsystem block as Drake writes it (the diagram's exported-port nodes `sNin`/`sNout`
# have another form and are left alone)
_BLOCK = re.compile(r'^(?P<id>s\d+) \[shape=none, border=0, label=<\n'
                    r'<TABLE BORDER="0" CELLSPACING="0">\n(?P<body>.*?)</TABLE>\n>\];\n',
                    re.S | re.M)
_HEADER = re.compile(r'<TR><TD BORDER="1" COLSPAN="2">\n(?P<header>.*?)</TD></TR>', re.S)
_PORT = re.compile(r'<TD PORT="(?P<kind>[uy])(?P<index>\d+)"[^>]*>(?P<text>.*?)</TD>', re.S)
_DIAGRAM_LABEL = re.compile(r'^<B>Diagram</B><BR/>\nname=(?P<name>.*)\n', re.M)
_EDGE = re.compile(r'^(?P<src>s\w+):(?P<sport>\w+):e -> (?P<dst>s\w+):(?P<dport>\w+):w', re.M)


def short_class_name(name: str) -> str:
    """``drake_vs.systems.servo_controller.ServoController`` -> ``ServoController``;
    ``drake::systems::Saturation<double>`` -> ``Saturation``; ``Gain_[float]`` -> ``Gain``."""
    name = html.unescape(name).strip()
    name = re.sub(r"<.*>$", "", name)              # C++ template arguments
    name = re.sub(r"_?\[.*\]$", "", name)          # pydrake template instantiations
    return re.split(r"::|\.", name)[-1] or name


def short_system_name(name: str, limit: int = 32) -> str:
    """A block's name as the builder gave it; a long generated one (Drake's default
    ``drake/systems/Gain@0000...``) is cut to its last path part, without the address."""
    name = html.unescape(name).strip()
    if len(name) <= limit:
        return name
    name = re.sub(r"@[0-9a-fA-F]+$", "", name)
    name = re.split(r"[/.]|::", name)[-1]
    return name if len(name) <= limit else name[: limit - 1] + "…"


def connected_ports(dot: str) -> set[tuple[str, str]]:
    """``(node id, port id)`` of every edge end in ``dot`` (``("s4", "y0")``, ``("s2", "u0")``)."""
    ends = set()
    for m in _EDGE.finditer(dot):
        ends.add((m["src"], m["sport"]))
        ends.add((m["dst"], m["dport"]))
    return ends


def readable_dot(dot: str) -> str:
    """``dot`` (Drake's ``GetGraphvizString``) with unconnected ports hidden and short
    block titles; text it does not recognise is kept as it is."""
    connected = connected_ports(dot)

    def block(m: re.Match) -> str:
        node = m["id"]
        header = _HEADER.search(m["body"])
        if header is None:
            return m[0]
        ports = {"u": [], "y": []}
        for p in _PORT.finditer(m["body"][header.end():]):
            if (node, p["kind"] + p["index"]) in connected:
                ports[p["kind"]].append((p["kind"] + p["index"], p["text"].strip()))
        return _block_text(node, _title(header["header"]), ports["u"], ports["y"])

    dot = _DIAGRAM_LABEL.sub(lambda m: f"<B>{html.escape(short_system_name(m['name']))}</B>\n", dot)
    return _BLOCK.sub(block, dot)


def _title(header: str) -> str:
    """The block's title cell: its name in bold over its short class name."""
    cls = re.search(r"<B>(.*?)</B>", header, re.S)
    name = re.search(r"^name=(.*?)(?:<BR/>)?$", header, re.M)
    cls = short_class_name(cls[1]) if cls else ""
    name = short_system_name(name[1]) if name else ""
    if not name or name == cls:
        return f"<B>{html.escape(cls or name)}</B>"
    return f'<B>{html.escape(name)}</B><BR/><FONT POINT-SIZE="11" COLOR="#555555">{html.escape(cls)}</FONT>'


def _block_text(node: str, title: str, inputs: list, outputs: list) -> str:
    rows = max(len(inputs), len(outputs))
    cols = (1 if inputs else 0) + (1 if outputs else 0)
    lines = [f"{node} [shape=none, border=0, label=<",
             '<TABLE BORDER="0" CELLSPACING="0">',
             f'<TR><TD BORDER="1"{f" COLSPAN={chr(34)}{cols}{chr(34)}" if cols > 1 else ""}>{title}</TD></TR>']
    for r in range(rows):
        cells = []
        for side, align in ((inputs, "LEFT"), (outputs, "RIGHT")):
            if not side:
                continue
            if r < len(side):
                port, text = side[r]
                span = f' ROWSPAN="{rows - r}"' if r == len(side) - 1 and rows > len(side) else ""
                cells.append(f'<TD PORT="{port}" BORDER="1" ALIGN="{align}"{span}>{text}</TD>')
        lines.append("<TR>" + "".join(cells) + "</TR>")
    lines += ["</TABLE>", ">];", ""]
    return "\n".join(lines)


def _find_dot() -> str | None:
    return shutil.which("dot")


def _report_missing() -> None:
    global _missing_reported
    if not _missing_reported:
        _missing_reported = True
        print(MISSING_MESSAGE, file=sys.stderr)


def write_diagram_picture(diagram, out_dir: str) -> list[str]:
    """Write ``diagram.dot`` (readable, see :func:`readable_dot`) into ``out_dir``, and
    ``diagram.svg`` when Graphviz's ``dot`` is installed; the paths written."""
    dot_path = os.path.join(out_dir, "diagram.dot")
    with open(dot_path, "w", encoding="utf-8") as f:
        f.write(readable_dot(diagram.GetGraphvizString(max_depth=1)))
    out = [dot_path]
    dot = _find_dot()
    if dot is None:
        _report_missing()
        return out
    svg = os.path.join(out_dir, "diagram.svg")
    try:
        done = subprocess.run([dot, "-Tsvg", dot_path, "-o", svg], capture_output=True, text=True,
                              timeout=DOT_TIMEOUT, check=False)
    except (OSError, subprocess.TimeoutExpired) as ex:
        print(f"drake-vs: Graphviz's dot failed ({ex}); no diagram.svg", file=sys.stderr)
        return out
    if done.returncode == 0 and os.path.exists(svg):
        out.append(svg)
    else:
        print(f"drake-vs: Graphviz's dot failed on diagram.dot ({done.stderr.strip()[:200]}); "
              "no diagram.svg", file=sys.stderr)
        if os.path.exists(svg):
            os.remove(svg)
    return out
