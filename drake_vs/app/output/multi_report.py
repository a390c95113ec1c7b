"""``report.html`` of a results folder of many runs: ``drake-vs compare``'s (the schemes side
by side) and ``drake-vs campaign``'s (:mod:`drake_vs.app.campaign.report` builds its body).

The pages are made as the single-run report is (:func:`drake_vs.app.output.report.page`:
its style, and its script counting the images that loaded, read by the browser tests), with
only relative links into the folder: each run's own ``report.html`` in its sub-folder, the
folder's plots and tables.  A table here is built from the summaries' numbers with the
single-run report's formatting (:func:`drake_vs.app.output.report.format_value`).
"""
from __future__ import annotations

import os
import typing

from drake_vs.app.output import report
from drake_vs.app.output.report import REPORT_NAME, file_links, format_value
from drake_vs.app.output.report import _esc as esc, _href as href


class Cell(typing.NamedTuple):
    """One table cell: its HTML (already escaped) and its CSS class ("" for none)."""
    html: str
    cls: str = ""


def text_cell(text) -> Cell:
    return Cell(esc(text))


def value_cell(value, scale: float = 1.0) -> Cell:
    """A summary value formatted as the run report does; numbers right-aligned."""
    number = isinstance(value, (int, float)) and not isinstance(value, bool)
    return Cell(esc(format_value(value, scale)), "num" if number else "")


def status_cell(status) -> Cell:
    return Cell(esc(status if status else "—"), "status-converged" if status == "converged" else "status-other")


def link_cell(path: str | None, text) -> Cell:
    """A link to the relative ``path`` (plain text when None: nothing to link to)."""
    if path is None:
        return text_cell(text)
    return Cell(f'<a href="{href(path)}">{esc(text)}</a>')


def table(head: list[str], rows: list[list[Cell]]) -> list[str]:
    """A ``<table>`` (HTML lines) of the header texts ``head`` and the rows of cells."""
    out = ["<table>", "<tr>" + "".join(f"<th>{esc(h)}</th>" for h in head) + "</tr>"]
    for row in rows:
        out.append("<tr>" + "".join(f'<td class="{c.cls}">{c.html}</td>' if c.cls else f"<td>{c.html}</td>"
                                    for c in row) + "</tr>")
    out.append("</table>")
    return out


def header(label: str, unit: str = "") -> str:
    return f"{label}, {unit}" if unit else label


def figures(out_dir: str, named: list[tuple[str, str]]) -> list[str]:
    """A figure per (file, caption) of ``named`` whose file is in ``out_dir`` (a plot not
    drawn is left out, not shown broken)."""
    return [report.figure(name, caption) for name, caption in named
            if os.path.isfile(os.path.join(out_dir, name))]


def existing(out_dir: str, names) -> list[str]:
    """The names of ``names`` that are files in ``out_dir``, in order."""
    return [n for n in names if os.path.isfile(os.path.join(out_dir, n))]


def render_page(title: str, body: list[str]) -> str:
    """The page ``title`` (also its heading) of the HTML lines ``body``, as text."""
    return report.page(title, [f"<h1>{esc(title)}</h1>", *body])


def write_page(out_dir: str, title: str, body: list[str]) -> str:
    """Write ``report.html`` (:func:`render_page`) into ``out_dir``; its path."""
    path = os.path.join(out_dir, REPORT_NAME)
    with open(path, "w", encoding="utf-8") as f:
        f.write(render_page(title, body))
    return path


# ---------------------------------------------------------------- compare

#: the verdict table's columns from each scheme's summary.json: (key, label, unit, scale),
#: as the run report labels them (the task error is left out: its units differ per scheme)
COMPARE_SUMMARY = [k for k in report._KNOWN if k[0] in (
    "steps", "steps_to_threshold", "time_to_threshold", "final_pixel_error_norm", "final_true_pixel_error_norm",
    "final_position_error", "final_rotation_error_deg", "camera_path_length")]
#: columns shown even when no scheme has a value ("—": e.g. no scheme reached the threshold)
COMPARE_ALWAYS = ("steps", "steps_to_threshold", "time_to_threshold", "final_pixel_error_norm",
                  "final_position_error", "final_rotation_error_deg")
#: and from compare's own row (comparison.json)
COMPARE_ROW = [("max_retreat", "max retreat from the target", "m", 1.0),
               ("min_border_distance_px", "min distance to the image border", "px", 1.0),
               ("left_image", "a point left the image", "", 1.0),
               ("min_joint_margin_rad", "min joint position margin", "rad", 1.0),
               ("solve_ms_median", "median QP solve time", "ms", 1.0),
               ("wall_ms_per_step", "wall time per step", "ms", 1.0)]
#: the compare plots shown, with their captions
COMPARE_PLOTS = [("compare_error.png", "error curves: the pixel error norm of every scheme, with the threshold"),
                 ("compare_camera.png", "camera paths (world frame; 3D, top and side views, one scale)"),
                 ("compare_image.png", "image paths of every scheme")]


def compare_verdict(rows: list[dict], summaries: dict) -> tuple[list[str], list[list[Cell]]]:
    """(header, rows) of the verdict table: one row per scheme (``rows``: compare's rows, in
    order; ``summaries``: scheme -> its run's summary, or None when it has no folder); a
    column where no scheme has a value is left out."""
    columns = [(k, label, unit, scale, "summary") for k, label, unit, scale in COMPARE_SUMMARY]
    columns += [(k, label, unit, scale, "row") for k, label, unit, scale in COMPARE_ROW]

    def value(row, where, key):
        source = row if where == "row" else summaries.get(row["scheme"]) or {}
        return source.get(key)
    columns = [c for c in columns if c[0] in COMPARE_ALWAYS or any(value(r, c[4], c[0]) is not None for r in rows)]
    head = ["scheme", "status"] + [header(label, unit) for _, label, unit, _, _ in columns]
    body = []
    for r in rows:
        name = r["scheme"]
        own = f"{name}/{REPORT_NAME}" if summaries.get(name) is not None else None
        body.append([link_cell(own, name), status_cell(r["status"])]
                    + [value_cell(value(r, where, k), scale) for k, _, _, scale, where in columns])
    return head, body


def render_compare(out_dir: str, criterion: str, rows: list[dict], summaries: dict) -> list[str]:
    """The body of compare's page: the criterion, the verdict table (each scheme linking to
    its own run's report), the error curves, camera paths and image paths."""
    head, body = compare_verdict(rows, summaries)
    out = [f"<p>{esc(criterion)}</p>"]
    files = existing(out_dir, ("comparison.md", "comparison.csv", "comparison.json"))
    if files:
        out.append(file_links(files))
    converged = sum(r["status"] == "converged" for r in rows)
    out += ["<h2>Verdict</h2>",
            f"<p>{converged} of {len(rows)} schemes converged. Each scheme's name links to its own run's "
            "report (its folder holds its log, summary and plots).</p>", *table(head, body)]
    plots = figures(out_dir, COMPARE_PLOTS)
    if plots:
        out += ["<h2>Plots</h2>", *plots]
    return out


def write_compare_report(out_dir: str, scenario: str, criterion: str, rows: list[dict],
                         summaries: dict) -> str:
    """Write compare's ``report.html`` into ``out_dir`` (see :func:`render_compare`); its path."""
    title = f"drake-vs compare: {scenario}" if scenario else "drake-vs compare"
    return write_page(out_dir, title, render_compare(out_dir, criterion, rows, summaries))


__all__ = ["Cell", "esc", "table", "text_cell", "value_cell", "status_cell", "link_cell", "figures", "existing",
           "file_links", "render_page", "write_page", "compare_verdict", "render_compare", "write_compare_report"]
