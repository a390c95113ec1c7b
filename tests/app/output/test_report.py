"""report.html (drake_vs/app/output/report.py): its content, and the page in a real headless browser.

The browser tests run Debian's Chromium (``chromium --headless=new --dump-dom``) on the
report of a real run folder: the page carries an inline script that, on the window's load
event, writes into ``<body>`` how many images loaded (complete, naturalWidth > 0), which
the dumped DOM shows; Chromium's ``--enable-logging=stderr`` prints every console message
of the page (and of the Meshcat iframe) as a ``CONSOLE`` line, and there must be none.
Without Chromium the browser tests skip (``apt-get install chromium``; ``.ci/run``
installs it when run as root and sets DRAKE_VS_REQUIRE_TOOLS=1, under which they fail
instead of skipping).
"""
import json
import math
import os
import re
import shutil
import subprocess

import pytest

from drake_vs.app import runner
from drake_vs.app.output import report

from support import scenario_path

REQUIRE_TOOLS = os.environ.get("DRAKE_VS_REQUIRE_TOOLS") == "1"
BROWSER_TIMEOUT = 120        # s, wall clock of one Chromium run
VIRTUAL_TIME_MS = 10_000     # the page's (virtual) time before the DOM is dumped


# ---------------------------------------------------------------- the page's content

def _summary(**extra):
    s = {"status": "converged", "converged": True, "message": "ran all 300 steps",
         "steps": 300, "period": 0.04, "final_error_norm": 0.0011100695578122452,
         "final_pixel_error_norm": 0.8880556462498146, "steps_to_threshold": 270,
         "max_condition_number": 127.70041663567714, "final_position_error": 0.001247649356999283,
         "final_rotation_error_deg": 0.08714762536733882, "scenario": "ibvs_four_points"}
    s.update(extra)
    return s


def _write(tmp_path, names=("log.csv", "summary.json", "error.png"), summary=None):
    for n in names:
        (tmp_path / n).write_bytes(b"x")
    path = report.write_report(str(tmp_path), summary or _summary(), [str(tmp_path / n) for n in names])
    assert path == str(tmp_path / "report.html")
    return (tmp_path / "report.html").read_text(encoding="utf-8")


def test_summary_numbers_are_formatted(tmp_path):
    page = _write(tmp_path)
    assert ">0.00111 task units<" in page and ">0.888 px<" in page   # 3 significant digits (formatting)
    assert ">1.25 mm<" in page                      # the position error in mm
    assert ">300<" in page and ">270<" in page
    assert "0.0011100695578122452" not in page


def test_no_nan_and_missing_values_are_a_dash(tmp_path):
    page = _write(tmp_path, summary=_summary(final_error_norm=math.nan, max_depth=math.inf,
                                             steps_to_threshold=None, extra_list=[1.0, math.nan]))
    assert not re.search(r"\bnan\b|\binf\b", page, re.I)
    assert ">—<" in page and "1, —" in page


def test_text_is_escaped(tmp_path):
    page = _write(tmp_path, summary=_summary(message='<script>alert("x")</script> & more',
                                             scenario="a<b>"))
    assert "<script>alert" not in page
    assert "&lt;script&gt;alert(&quot;x&quot;)&lt;/script&gt; &amp; more" in page
    assert "drake-vs run: a&lt;b&gt;" in page


def test_plots_links_and_no_external_resources(tmp_path):
    page = _write(tmp_path, names=("log.csv", "summary.json", "error.png", "twist.png", "odd name.png"))
    assert '<img src="error.png"' in page and '<img src="twist.png"' in page
    assert '<img src="odd%20name.png"' in page
    assert '<a href="log.csv">' in page and '<a href="summary.json">' in page
    assert not re.search(r"https?:|//", " ".join(re.findall(r'(?:src|href)="([^"]*)"', page)))
    assert "http://" not in page and "https://" not in page


def test_meshcat_and_the_diagram(tmp_path):
    page = _write(tmp_path, names=("log.csv", "diagram.dot"))
    assert "<iframe" not in page
    assert '<a href="diagram.dot">' in page
    assert "apt-get install graphviz" in page and "dot -Tsvg diagram.dot -o diagram.svg" in page
    page = _write(tmp_path, names=("log.csv", "diagram.dot", "diagram.svg", "meshcat.html"))
    assert '<iframe src="meshcat.html"' in page
    assert '<img src="diagram.svg"' in page and "apt-get install graphviz" not in page


def test_limits_table(tmp_path):
    limits = {"peak_velocity_ratio": 1.2, "peak_torque_ratio": 0.5, "min_position_margin_rad": 0.3,
              "per_joint": {"velocity_ratio": [0.1, 1.2], "position_margin_rad": [0.3, 1.0]}}
    page = _write(tmp_path, summary=_summary(limits=limits, limits_exceeded=["velocity"]))
    assert "<h2>Joint limits</h2>" in page
    assert '<td class="num over">1.2</td>' in page and '<td class="num">0.1</td>' in page
    assert ">velocity<" in page


def test_nested_values_are_tables(tmp_path):
    page = _write(tmp_path, summary=_summary(tracking={"lag": 0.9931, "samples": 51},
                                             provenance={"command": ["drake-vs", "run", "x.yaml"],
                                                         "versions": {"drake": "1.51.1"}}))
    assert '<table class="inner"><tr><th>lag</th><td class="num">0.993</td>' in page
    assert "<code>drake-vs run x.yaml</code>" in page and "<th>drake</th><td>1.51.1</td>" in page


# ---------------------------------------------------------------- a real run folder

@pytest.fixture(scope="module")
def four_points_run(tmp_path_factory):
    folder = tmp_path_factory.mktemp("report") / "four_points"
    result = runner.run(scenario=scenario_path("ibvs_four_points.yaml"), out_dir=str(folder))
    return folder, result


def test_a_run_writes_its_report(four_points_run):
    folder, result = four_points_run
    assert os.path.basename(result.files[-1]) == "report.html" and os.path.isfile(result.files[-1])
    page = (folder / "report.html").read_text(encoding="utf-8")
    summary = json.loads((folder / "summary.json").read_text(encoding="utf-8"))
    assert summary["status"] in page
    for png in sorted(p.name for p in folder.glob("*.png")):
        assert f'<img src="{png}"' in page
    assert '<a href="diagram.dot">' in page


# ---------------------------------------------------------------- in a real browser

#: console lines that are the browser's own notes, not the page's: SwiftShader's software
#: WebGL reports its ReadPixels stalls (Meshcat's renderer) as console messages
_BENIGN_CONSOLE = re.compile(r"GL Driver Message \(OpenGL, Performance")


def _chromium() -> str:
    for name in ("chromium", "chromium-browser", "google-chrome"):
        path = shutil.which(name)
        if path:
            return path
    if REQUIRE_TOOLS:
        pytest.fail("DRAKE_VS_REQUIRE_TOOLS=1 but Chromium is not installed")
    pytest.skip("Chromium is not installed: apt-get install chromium (.ci/run installs it when run as root)")


def load_in_browser(page: str, profile: str) -> tuple[str, list[str]]:
    """(the DOM after the page loaded, its console lines) from headless Chromium."""
    cmd = [_chromium(), "--headless=new", "--no-sandbox", "--disable-gpu", "--enable-unsafe-swiftshader",
           "--no-first-run", "--no-default-browser-check", f"--user-data-dir={profile}",
           "--enable-logging=stderr", "--v=0", f"--virtual-time-budget={VIRTUAL_TIME_MS}",
           "--dump-dom", "file://" + os.path.abspath(page)]
    try:
        done = subprocess.run(cmd, capture_output=True, text=True, timeout=BROWSER_TIMEOUT)
    except subprocess.TimeoutExpired:
        pytest.fail(f"Chromium did not finish within {BROWSER_TIMEOUT} s on {page}")
    assert done.returncode == 0, done.stderr[-2000:]
    console = [line for line in done.stderr.splitlines() if re.search(r":CONSOLE[:(\]]", line)]
    return done.stdout, console


def check_report_in_browser(folder, profile) -> dict:
    """Assert that ``folder``/report.html loads, every image resolved and the console is
    silent; the counts."""
    dom, console = load_in_browser(os.path.join(folder, "report.html"), profile)
    body = re.search(r"<body([^>]*)>", dom)
    assert body, f"no <body> in the dumped DOM: {dom[:500]!r}"
    attrs = dict(re.findall(r'([\w-]+)="([^"]*)"', body[1]))
    assert attrs.get("data-report-loaded") == "1", f"the page's load event did not run: {attrs}"
    ok, total = int(attrs["data-images-ok"]), int(attrs["data-images-total"])
    assert ok == total, f"{total - ok} of {total} images did not load: {attrs['data-images-broken']}"
    errors = [line for line in console if not _BENIGN_CONSOLE.search(line)]
    assert not errors, "console messages:\n" + "\n".join(errors)
    return {"images": total, "dom": dom}


def test_the_report_in_a_browser(four_points_run, tmp_path):
    folder, _ = four_points_run
    seen = check_report_in_browser(folder, str(tmp_path / "profile"))
    pngs = len(list(folder.glob("*.png")))
    assert pngs >= 4
    assert seen["images"] == pngs + (1 if (folder / "diagram.svg").exists() else 0)
    assert "Summary" in seen["dom"]


def test_the_browser_check_catches_a_broken_report(four_points_run, tmp_path):
    """The check can fail: a missing plot, and a script error, each make it fail."""
    folder, _ = four_points_run
    broken = tmp_path / "broken"
    shutil.copytree(folder, broken)
    os.remove(broken / "error.png")                       # the page still shows it
    with pytest.raises(AssertionError, match=r"1 of \d+ images did not load: error.png"):
        check_report_in_browser(broken, str(tmp_path / "p1"))
    shutil.copy(folder / "error.png", broken / "error.png")
    page = (broken / "report.html").read_text(encoding="utf-8")
    (broken / "report.html").write_text(
        page.replace("</body>", "<script>no_such_function();</script>\n</body>"), encoding="utf-8")
    with pytest.raises(AssertionError, match="Uncaught ReferenceError: no_such_function is not defined"):
        check_report_in_browser(broken, str(tmp_path / "p2"))


@pytest.mark.slow
def test_a_robot_report_with_its_meshcat_recording_in_a_browser(tmp_path):
    _chromium()
    folder = tmp_path / "robot"
    result = runner.run(scenario=scenario_path("eye_in_hand_ibvs.yaml"), out_dir=str(folder),
                        record_meshcat=True)
    names = {os.path.basename(f) for f in result.files}
    assert {"meshcat.html", "joints.png", "diagram.dot", "report.html"} <= names
    seen = check_report_in_browser(folder, str(tmp_path / "profile"))
    assert '<iframe src="meshcat.html"' in seen["dom"]
    assert seen["images"] >= 5
