"""compare's report.html (drake_vs/app/output/multi_report.py): its verdict table against
the summaries it is built from, its links, and the page of a real compare in headless
Chromium (the run report's check, tests/browser.py); the threshold of compare_error.png
drawn in a style no scheme's curve has."""
import json
import math
import re

import matplotlib.colors as mcolors
import numpy as np
import pytest

from drake_vs.app import compare
from drake_vs.app.output import multi_report, plots
from drake_vs.app.output.report import format_value
from drake_vs.app.scenario import load_scenario
from drake_vs.app.scenario.loader import scheme_kinds
from drake_vs.core.camera import CameraIntrinsics

from browser import assert_links_resolve, check_report_in_browser, chromium
from support import scenario_path

SUMMARIES = {
    "ibvs": {"status": "converged", "steps": 120, "steps_to_threshold": 103, "time_to_threshold": 4.12,
             "final_pixel_error_norm": 0.4123456, "final_position_error": 0.0012345,
             "final_rotation_error_deg": 0.0876543, "camera_path_length": 0.3333333, "final_error_norm": 77.0},
    "partitioned": {"status": "not_converged", "steps": 400, "steps_to_threshold": None,
                    "time_to_threshold": None, "final_pixel_error_norm": 118.76543,
                    "final_position_error": 0.39154, "final_rotation_error_deg": 29.6123,
                    "camera_path_length": 0.40715, "final_error_norm": 55.0},
}
ROWS = [{"scheme": s, "status": v["status"], "steps_to_threshold": v["steps_to_threshold"],
         "final_pixel_error_norm": v["final_pixel_error_norm"], "camera_path_length": v["camera_path_length"],
         "max_retreat": 0.0113 if s == "ibvs" else 0.0, "min_border_distance_px": 44.138, "left_image": s != "ibvs",
         "min_joint_margin_rad": None, "wall_ms_per_step": 0.5, "solve_ms_median": None}
        for s, v in SUMMARIES.items()]


def _cells(page: str, scheme: str) -> list[str]:
    """The texts of the verdict table's row of ``scheme``."""
    row = next(r for r in re.findall(r"<tr>(.*?)</tr>", page) if f">{scheme}</a></td>" in r or
               f"<td>{scheme}</td>" in r)
    return [re.sub(r"<[^>]+>", "", c) for c in re.findall(r"<td[^>]*>(.*?)</td>", row)]


def _head(page: str) -> list[str]:
    return re.findall(r"<th>(.*?)</th>", re.search(r"<table>\s*<tr>(.*?)</tr>", page, re.S)[1])


def _page(tmp_path, summaries=SUMMARIES, files=("compare_error.png", "comparison.md")):
    for f in files:
        (tmp_path / f).write_bytes(b"x")
    multi_report.write_compare_report(str(tmp_path), "four<points>", "judged by <= 1.6 px", ROWS, summaries)
    return (tmp_path / "report.html").read_text(encoding="utf-8")


def test_the_verdict_rows_are_the_summaries_numbers(tmp_path):
    page = _page(tmp_path)
    head = _head(page)
    assert head[:2] == ["scheme", "status"]
    for scheme, s in SUMMARIES.items():
        cells = dict(zip(head, _cells(page, scheme)))
        assert cells["status"] == s["status"]
        assert cells["servo steps"] == str(s["steps"])
        assert cells["steps to threshold"] == format_value(s["steps_to_threshold"])
        assert cells["time to threshold, s"] == format_value(s["time_to_threshold"])
        assert cells["final pixel error (norm), px"] == format_value(s["final_pixel_error_norm"])
        assert cells["final camera position error, mm"] == format_value(1e3 * s["final_position_error"])
        assert cells["final camera rotation error, deg"] == format_value(s["final_rotation_error_deg"])
        assert cells["a point left the image"] == ("no" if scheme == "ibvs" else "yes")
    # the partitioned run did not reach the threshold: a dash, not "None"
    assert dict(zip(head, _cells(page, "partitioned")))["time to threshold, s"] == "—"
    assert "None" not in page and not re.search(r"\bnan\b", page)
    # the scheme's own task error (units differ per scheme) and columns nobody has are left out
    assert not any("task" in h or "joint" in h or "QP" in h for h in head)
    assert "1 of 2 schemes converged" in page


def test_each_scheme_links_to_its_own_report_and_only_existing_plots_are_shown(tmp_path):
    page = _page(tmp_path, summaries={"ibvs": SUMMARIES["ibvs"], "partitioned": None})
    assert '<a href="ibvs/report.html">ibvs</a>' in page
    assert "partitioned/report.html" not in page and "<td>partitioned</td>" in page
    assert '<img src="compare_error.png"' in page
    assert "compare_camera.png" not in page              # not drawn: not shown broken
    assert '<a href="comparison.md">' in page and "comparison.csv" not in page
    assert "drake-vs compare: four&lt;points&gt;" in page and "judged by &lt;= 1.6 px" in page


def _log(N, shift):
    """The columns figures_comparison draws: time, 4 points' pixels, their error, the camera."""
    t = 0.04 * np.arange(N)
    goal = np.array([[220.0, 140.0], [420.0, 140.0], [420.0, 340.0], [220.0, 340.0]])
    s = np.exp(-t)[:, None]
    log = {"t": t, "pixel_error_norm": 100.0 * s[:, 0] + shift}
    for i, (u, v) in enumerate(goal):
        log[f"u{i}"], log[f"v{i}"] = u + 30.0 * s[:, 0], v + shift + 0.0 * t
    for k, c in enumerate("xyz"):
        log[f"X_WC_{c}"] = 0.1 * k + 0.01 * shift + 0.2 * s[:, 0]
    return log


def test_the_threshold_is_drawn_unlike_every_scheme_curve():
    """compare_error.png: the threshold's colour and dashes are none of the schemes' curves',
    with every scheme compare knows (the issue: it was the fourth curve's red dotted line)."""
    import types
    camera = CameraIntrinsics(width=640, height=480, fx=800.0, fy=800.0, cx=319.5, cy=239.5)
    names = list(scheme_kinds())
    runs = [(n, types.SimpleNamespace(log=_log(20, j), summary={"status": "converged"})) for j, n in enumerate(names)]
    figs = plots.figures_comparison(runs, camera, np.zeros((4, 3)), np.zeros((4, 2)), threshold_px=1.6)
    ax = figs["compare_error.png"].axes[0]
    threshold = next(ln for ln in ax.get_lines() if ln.get_gid() == "pixel_threshold")
    curves = [ln for ln in ax.get_lines() if ln.get_label() in names]
    assert len(curves) == len(names)

    def style(ln):
        return mcolors.to_rgba(ln.get_color()), ln.get_linestyle(), tuple(ln._dash_pattern[1] or ())
    t_color, _, t_dashes = style(threshold)
    for ln in curves:
        color, _, dashes = style(ln)
        assert color != t_color, ln.get_label()
        assert dashes != t_dashes, ln.get_label()
    assert np.allclose(threshold.get_ydata(), 1.6)


# ---------------------------------------------------------------- a real compare

@pytest.fixture(scope="module")
def compare_folder(tmp_path_factory):
    folder = tmp_path_factory.mktemp("compare") / "out"
    sc = load_scenario(scenario_path("ibvs_four_points.yaml"), overrides=["stop.max_steps=40"])
    compare.compare(sc, ["ibvs", "partitioned"], str(folder))
    return folder


@pytest.mark.slow
def test_a_compare_writes_one_page_from_its_summaries(compare_folder):
    folder = compare_folder
    page = (folder / "report.html").read_text(encoding="utf-8")
    table = json.loads((folder / "comparison.json").read_text(encoding="utf-8"))
    assert multi_report.esc(table["criterion"]) in page
    head = _head(page)
    for row in table["rows"]:
        own = json.loads((folder / row["scheme"] / "summary.json").read_text(encoding="utf-8"))
        cells = dict(zip(head, _cells(page, row["scheme"])))
        assert cells["status"] == own["status"] == row["status"]
        assert cells["servo steps"] == str(own["steps"])
        assert cells["final pixel error (norm), px"] == format_value(own["final_pixel_error_norm"])
        assert cells["final camera position error, mm"] == format_value(own["final_position_error"], 1e3)
        assert cells["max retreat from the target, m"] == format_value(row["max_retreat"])
        assert math.isfinite(own["final_pixel_error_norm"])
        assert f'<a href="{row["scheme"]}/report.html">' in page
    links = assert_links_resolve(folder)
    assert {"ibvs/report.html", "partitioned/report.html", *plots.COMPARE_FILES} <= set(links)


@pytest.mark.slow
def test_the_compare_page_and_a_schemes_page_in_a_browser(compare_folder, tmp_path):
    chromium()
    seen = check_report_in_browser(compare_folder, str(tmp_path / "profile"))
    assert seen["images"] == len(plots.COMPARE_FILES)
    assert "Verdict" in seen["dom"]
    # a link leads to a working page: the first scheme's own report (the run report's test covers it)
    own = check_report_in_browser(compare_folder / "ibvs", str(tmp_path / "profile-ibvs"))
    assert own["images"] >= len(plots.PLOT_FILES)
