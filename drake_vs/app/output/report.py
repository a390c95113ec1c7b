"""``report.html``: one self-contained page per results folder.

It shows the run's summary as a table (the numbers of ``summary.json``, the robot's joint
limits when present), links to every file of the folder (``log.csv``, ``summary.json``
first), every PNG plot (and GIF) of it, the Meshcat recording (``meshcat.html`` in an
``<iframe>``) when there is one, and the diagram (``diagram.svg``, or a link to
``diagram.dot`` and how to render it).  Everything it refers to is a relative path in the
folder: no external resource (it opens offline, and the folder can be moved or archived
whole).

A tiny inline script writes, on the window's ``load`` event, how many of the page's images
loaded into attributes of ``<body>`` (``data-images-ok``, ``data-images-total``,
``data-images-broken``, ``data-report-loaded``); the browser test in
``tests/app/output/test_report.py`` reads them from Chromium's ``--dump-dom``.
"""
from __future__ import annotations

import html
import numbers
import os
import urllib.parse

from drake_vs.app.output import diagram_picture, formatting

REPORT_NAME = "report.html"

#: summary keys shown first, in this order: (key, label, unit, scale)
_KNOWN = [
    ("status", "status", "", 1.0),
    ("message", "why", "", 1.0),
    ("scenario", "scenario", "", 1.0),
    ("steps", "servo steps", "", 1.0),
    ("period", "servo period", "s", 1.0),
    ("simulated_time", "simulated time", "s", 1.0),
    ("steps_to_threshold", "steps to threshold", "", 1.0),
    ("time_to_threshold", "time to threshold", "s", 1.0),
    ("initial_error_norm", "initial error ‖s − s*‖", "task units", 1.0),
    ("final_error_norm", "final error ‖s − s*‖", "task units", 1.0),
    ("final_pixel_error_norm", "final pixel error (norm)", "px", 1.0),
    ("final_pixel_error_rms", "final pixel error (rms per point)", "px", 1.0),
    ("initial_image_error_rms", "initial image error (RMS over the region)", "grey levels", 1.0),
    ("final_image_error_rms", "final image error (RMS over the region)", "grey levels", 1.0),
    ("final_true_pixel_error_norm", "final true pixel error (norm)", "px", 1.0),
    ("final_true_pixel_error_rms", "final true pixel error (rms per point)", "px", 1.0),
    ("final_position_error", "final camera position error", "mm", 1000.0),
    ("final_rotation_error_deg", "final camera rotation error", "deg", 1.0),
    ("max_condition_number", "max condition number of L̂", "", 1.0),
    ("min_depth", "min point depth", "m", 1.0),
    ("max_depth", "max point depth", "m", 1.0),
    ("camera_path_length", "camera path length", "m", 1.0),
    ("detection_error_mean_px", "tag detection error (mean)", "px", 1.0),
    ("detection_error_max_px", "tag detection error (max)", "px", 1.0),
    ("detected_steps", "steps with the tag detected", "", 1.0),
    ("limits_exceeded", "joint limits exceeded", "", 1.0),
]
#: keys not shown in the main table (said by another row, or a table of their own)
_SKIP = {"converged", "limits"}

_SCRIPT = """
window.addEventListener("load", function () {
  var images = document.images, ok = 0, broken = [];
  for (var i = 0; i < images.length; i++) {
    if (images[i].complete && images[i].naturalWidth > 0) ok++;
    else broken.push(images[i].getAttribute("src"));
  }
  var body = document.body;
  body.setAttribute("data-images-ok", String(ok));
  body.setAttribute("data-images-total", String(images.length));
  body.setAttribute("data-images-broken", broken.join(" "));
  body.setAttribute("data-report-loaded", "1");
});
"""

_STYLE = """
body { font-family: sans-serif; margin: 1.5em auto; max-width: 1200px; padding: 0 1em; color: #222; }
h1 { font-size: 1.5em; } h2 { font-size: 1.2em; margin-top: 1.6em; border-bottom: 1px solid #ccc; }
table { border-collapse: collapse; margin: 0.5em 0; }
th, td { border: 1px solid #ccc; padding: 0.25em 0.6em; text-align: left; vertical-align: top; }
td.num { text-align: right; font-variant-numeric: tabular-nums; }
th { background: #f3f3f3; font-weight: normal; }
.status-converged { color: #176117; font-weight: bold; }
.status-other { color: #a11; font-weight: bold; }
.over { color: #a11; font-weight: bold; }
figure { display: inline-block; margin: 0.5em 1em 0.5em 0; vertical-align: top; max-width: calc(50% - 1.5em); }
figure img { max-width: 100%; border: 1px solid #ddd; }
figcaption { font-size: 0.9em; color: #555; }
iframe { width: 100%; height: 600px; border: 1px solid #ccc; }
.diagram img { max-width: 100%; }
code { background: #f3f3f3; padding: 0 0.2em; }
table.inner { margin: 0; font-size: 0.92em; } table.inner th, table.inner td { padding: 0.1em 0.4em; }
"""


def format_value(value, scale: float = 1.0) -> str:
    """A summary value as text: numbers as :func:`drake_vs.app.output.formatting.measured`
    writes them (the console's and the plots' rule), ``None`` and non-finite numbers as "—"
    (never "nan"), booleans as yes/no, lists comma-separated."""
    if value is None or isinstance(value, bool):
        return formatting.measured(value, missing="—")
    if isinstance(value, numbers.Real):
        scaled = value if isinstance(value, numbers.Integral) and scale == 1.0 else float(value) * scale
        return formatting.measured(scaled, missing="—")
    if isinstance(value, (list, tuple)):
        return ", ".join(format_value(v, scale) for v in value) if value else "none"
    if isinstance(value, dict):
        return "; ".join(f"{k}: {format_value(v, scale)}" for k, v in value.items())
    return str(value)


def _esc(text) -> str:
    return html.escape(str(text), quote=True)


def _href(name: str) -> str:
    """A relative URL for the file ``name`` of the folder, escaped for an attribute."""
    return _esc(urllib.parse.quote(name))


def _is_number(value) -> bool:
    return isinstance(value, numbers.Real) and not isinstance(value, bool)


def _summary_rows(summary: dict) -> list[str]:
    rows = []
    seen = set()
    for key, label, unit, scale in _KNOWN:
        if key not in summary:
            continue
        seen.add(key)
        value = summary[key]
        text = format_value(value, scale)
        if unit and text != "—":
            text = f"{text} {unit}"
        cls = ' class="num"' if _is_number(value) else ""
        if key == "status":
            cls = f' class="status-{"converged" if value == "converged" else "other"}"'
        elif key == "limits_exceeded" and value:
            cls = ' class="over"'
        rows.append(f'<tr><th title="{_esc(key)}">{_esc(label)}</th><td{cls}>{_esc(text)}</td></tr>')
    for key, value in summary.items():
        if key in seen or key in _SKIP:
            continue
        rows.append(f"<tr><th>{_esc(key)}</th>{_cell(key, value)}</tr>")
    return rows


def _cell(key: str, value) -> str:
    """A ``<td>`` for any summary value: a nested table for a dict (``tracking``,
    ``provenance``), a command line as one line, numbers right-aligned."""
    if isinstance(value, dict):
        inner = "".join(f"<tr><th>{_esc(k)}</th>{_cell(k, v)}</tr>" for k, v in value.items())
        return f'<td><table class="inner">{inner}</table></td>' if value else "<td>—</td>"
    if key == "command" and isinstance(value, (list, tuple)) and all(isinstance(v, str) for v in value):
        return f"<td><code>{_esc(' '.join(value))}</code></td>"
    cls = ' class="num"' if _is_number(value) else ""
    return f"<td{cls}>{_esc(format_value(value))}</td>"


def _limits_section(limits: dict) -> list[str]:
    """The joint-limit monitor's peaks (ratios: 1 is the limit) and its per-joint table."""
    out = ["<h2>Joint limits</h2>",
           "<p>Peak ratios to the limits (1 = at the limit) and the smallest distance to a "
           "position limit.</p>", "<table>"]
    for key, value in limits.items():
        if isinstance(value, dict):
            continue
        over = (key.endswith("_ratio") and _is_number(value) and value > 1.0) or \
               (key.endswith("_margin_rad") and _is_number(value) and value < 0.0)
        cls = ' class="num over"' if over else ' class="num"'
        out.append(f"<tr><th>{_esc(key)}</th><td{cls}>{_esc(format_value(value))}</td></tr>")
    out.append("</table>")
    per_joint = limits.get("per_joint")
    if isinstance(per_joint, dict) and per_joint:
        n = max((len(v) for v in per_joint.values() if isinstance(v, (list, tuple))), default=0)
        out += ["<table>", "<tr><th>per joint</th>" + "".join(f"<th>{j}</th>" for j in range(n)) + "</tr>"]
        for key, values in per_joint.items():
            if not isinstance(values, (list, tuple)):
                continue
            cells = []
            for v in values:
                over = (key.endswith("_ratio") and _is_number(v) and v > 1.0) or \
                       (key.endswith("_margin_rad") and _is_number(v) and v < 0.0)
                cells.append(f'<td class="num{" over" if over else ""}">{_esc(format_value(v))}</td>')
            out.append(f"<tr><th>{_esc(key)}</th>{''.join(cells)}</tr>")
        out.append("</table>")
    return out


def _folder_files(out_dir: str, files: list[str]) -> list[str]:
    """Names (relative to ``out_dir``) of ``files`` that are in the folder, then of the
    folder's other files, in order, without repeats."""
    names: list[str] = []
    top = os.path.abspath(out_dir)
    for path in files:
        full = os.path.abspath(path if os.path.isabs(path) else os.path.join(out_dir, path))
        if os.path.dirname(full) == top and os.path.isfile(full):
            names.append(os.path.basename(full))
    if os.path.isdir(out_dir):
        names += sorted(n for n in os.listdir(out_dir) if os.path.isfile(os.path.join(out_dir, n)))
    return list(dict.fromkeys(n for n in names if not n.startswith(".")))


def render_report(summary: dict, names: list[str]) -> str:
    """The page for a folder holding the files ``names`` (relative), as text."""
    present = set(names)
    status = summary.get("status", "")
    scenario = summary.get("scenario", "")
    title = f"drake-vs run: {scenario}" if scenario else "drake-vs run"
    out = [f"<h1>{_esc(title)}</h1>"]
    if status:
        cls = "converged" if status == "converged" else "other"
        out.append(f'<p>Status: <span class="status-{cls}">{_esc(status)}</span>'
                   + (f" — {_esc(summary['message'])}" if summary.get("message") else "") + "</p>")
    first = [n for n in ("log.csv", "summary.json", "diagram.dot", "meshcat.html") if n in present]
    links = first + [n for n in names if n not in first]       # every file of the folder
    if links:
        out.append(file_links(links))
    out += ["<h2>Summary</h2>", "<table>", *_summary_rows(summary), "</table>"]
    if isinstance(summary.get("limits"), dict):
        out += _limits_section(summary["limits"])
    plots = [n for n in names if n.lower().endswith((".png", ".gif"))]
    if plots:
        out.append("<h2>Plots</h2>")
        out += [figure(n) for n in plots]
    if "meshcat.html" in present:
        out += ["<h2>Meshcat recording</h2>",
                '<p>Play it with the animation controls (top right); '
                '<a href="meshcat.html">open it on its own page</a>.</p>',
                '<iframe src="meshcat.html" title="Meshcat recording"></iframe>']
    if "diagram.svg" in present or "diagram.dot" in present:
        out.append("<h2>Diagram</h2>")
        if "diagram.svg" in present:
            out.append('<div class="diagram"><a href="diagram.svg">'
                       '<img src="diagram.svg" alt="the diagram (diagram.svg)"></a></div>')
        else:
            out.append('<p>The diagram is in <a href="diagram.dot">diagram.dot</a>; Graphviz was not '
                       "installed when the run was written. To render it: <code>apt-get install graphviz</code>, "
                       f"then <code>{_esc(diagram_picture.RENDER_HINT)}</code> in this folder.</p>")
    return page(title, out)


def file_links(names: list[str], lead: str = "Files") -> str:
    """A paragraph of links to the files ``names`` (relative paths)."""
    return f"<p>{_esc(lead)}: " + " · ".join(f'<a href="{_href(n)}">{_esc(n)}</a>' for n in names) + "</p>"


def figure(name: str, caption: str | None = None) -> str:
    """The image ``name`` (a relative path) with its caption (default: its name)."""
    return (f'<figure><img src="{_href(name)}" alt="{_esc(name)}">'
            f"<figcaption>{_esc(name if caption is None else caption)}</figcaption></figure>")


def page(title: str, body: list[str]) -> str:
    """A whole page, as text: ``title``, this module's style and image-counting script, the
    HTML lines ``body`` (the single-run report's, and the compare and campaign pages' of
    :mod:`drake_vs.app.output.multi_report`)."""
    return "\n".join(["<!DOCTYPE html>", '<html lang="en">', "<head>", '<meta charset="utf-8">',
                      f"<title>{_esc(title)}</title>", f"<style>{_STYLE}</style>",
                      f"<script>{_SCRIPT}</script>", "</head>", "<body>", *body, "</body>", "</html>", ""])


def write_report(out_dir: str, summary: dict, files: list[str]) -> str:
    """Write ``report.html`` into ``out_dir`` for the run ``summary`` whose files are
    ``files`` (paths in ``out_dir``; the folder's other files are shown too); its path."""
    names = [n for n in _folder_files(out_dir, files) if n != REPORT_NAME]
    path = os.path.join(out_dir, REPORT_NAME)
    with open(path, "w", encoding="utf-8") as f:
        f.write(render_report(summary, names))
    return path
