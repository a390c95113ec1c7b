"""A campaign's report.html and its worst runs (drake_vs/app/campaign/report.py): which runs
are the worst, the page against the summary it is built from, a real tiny campaign whose
worst runs are re-run into worst/ (each the same run as the campaign's row) and the page in
headless Chromium; domain.png's axes span the sampled values."""
import json
import math
import os
import re
import types

import numpy as np
import pandas as pd
import pytest

from drake_vs.app.campaign import command as campaign
from drake_vs.app.campaign import plots as campaign_plots
from drake_vs.app.campaign import report
from drake_vs.app.campaign.schema import parse_campaign
from drake_vs.app.campaign.summary import summarize

from browser import assert_links_resolve, check_report_in_browser, chromium
from support import scenario_path

FOUR = scenario_path("ibvs_four_points.yaml")
#: 2 x 2 grid cells, one run each; at gain 2 IBVS reaches 1 px in 66 steps from 0 deg and in 76-77
#: from 150 deg (its retreat about the optical axis): in 70 steps the first two converge, the others not
TINY = f"""
name: tiny
scenario: {FOUR}
set: ["stop.error_threshold=null", "stop.pixel_error_threshold=1.0", "stop.max_steps=70", "servo.gain.value=2.0"]
master_seed: 3
parameters:
  initial.theta_u_deg[2]: !Grid {{values: [0.0, 150.0]}}
  initial.translation[0]: !Grid {{values: [-0.1, 0.1]}}
metrics: [status, steps_to_threshold, final_pixel_error_norm, final_position_error, final_rotation_error_deg,
          steps, wall_time_s]
"""


def _campaign(text=TINY):
    return parse_campaign(text, ".", source="tiny.yaml")


def _rows(c, status, error, **extra):
    """Rows of every run of ``c`` with the given statuses and final pixel errors."""
    rows = []
    for i in range(c.n_runs):
        cell, values, seed = c.run_parameters(i)
        rows.append({"run": i, "cell": cell, "seed": seed, "status": status[i], "final_pixel_error_norm": error[i],
                     "steps_to_threshold": 50.0 if status[i] == "converged" else math.nan, "steps": 100.0,
                     "wall_time_s": 0.1, **{k: v[i] for k, v in extra.items()},
                     **{f"param:{k}": c.column_value(k, v) for k, v in values.items()}})
    return pd.DataFrame(rows)


# ---------------------------------------------------------------- which runs are the worst

def test_the_worst_are_the_failed_first_then_the_largest_final_error():
    c = _campaign()
    df = _rows(c, ["converged", "not_converged", "diverged", "not_converged"], [9.0, 3.0, math.nan, 5.0])
    # failed runs (1, 2, 3) before the converged one whatever its error; NaN counts as the largest
    assert report.worst_runs(c, df, 4) == [2, 3, 1, 0]
    assert report.worst_runs(c, df, 2) == [2, 3]
    assert report.worst_runs(c, df, 0) == []
    # a refused draw is not a run: never among the worst
    df.loc[2, "status"] = "bad_parameters"
    assert report.worst_runs(c, df, 4) == [3, 1, 0]
    assert "final_pixel_error_norm" in report.worst_rule(c, df)


def test_with_a_success_criterion_the_worst_are_ranked_by_the_ratio_to_its_bounds():
    c = _campaign(TINY + "success: {final_position_error: 0.001, final_rotation_error_deg: 0.1}\n")
    df = _rows(c, ["converged"] * 4, [0.1, 0.1, 0.1, 0.1],
               final_position_error=[0.0005, 0.003, 0.0009, 0.002],       # ratios 0.5, 3, 0.9, 2
               final_rotation_error_deg=[0.5, 0.01, 0.05, 0.01])           # ratios 5, 0.1, 0.5, 0.1
    # runs 0 (rotation 5x), 1 (3x), 3 (2x) fail the criterion; run 2 succeeds
    assert report.worst_runs(c, df, 4) == [0, 1, 3, 2]
    assert "ratio" in report.worst_rule(c, df)


def test_a_worst_runs_folder_and_its_command():
    c = _campaign()
    assert report.folder_name(c, 2) == "150_-0.1-2"
    cmd = report.reproduce_command(c, 3)
    assert cmd[:3] == ["drake-vs", "run", FOUR]
    sets = [cmd[j + 1] for j in range(3, len(cmd), 2)]
    assert cmd[3::2] == ["--set"] * len(sets)
    assert sets == c.overrides(*c.run_parameters(3)[1:])
    assert "initial.theta_u_deg[2]=150.0" in sets and "initial.translation[0]=0.1" in sets
    labelled = _campaign(TINY.replace("values: [0.0, 150.0]}", 'values: [0.0, 150.0], labels: ["IBVS L(s)", "b/c"]}'))
    assert report.folder_name(labelled, 1) == "IBVS_L_s_0.1-1"
    assert report.folder_name(labelled, 2) == "b_c_-0.1-2"


# ---------------------------------------------------------------- the page

def _cells(page):
    return [[re.sub(r"<[^>]+>", "", c) for c in re.findall(r"<td[^>]*>(.*?)</td>", r)]
            for r in re.findall(r"<tr>(.*?)</tr>", page) if "<td" in r]


def test_the_page_is_the_summarys_success_table_plots_and_no_worst(tmp_path):
    c = _campaign()
    df = _rows(c, ["converged", "converged", "not_converged", "bad_parameters"], [0.5, 0.7, 80.0, math.nan])
    summary = summarize(c, df)
    files = campaign_plots.write_plots(c, df, str(tmp_path), period=0.04)
    (tmp_path / "summary.json").write_text(json.dumps(summary))
    page = report.render_report(c, summary, df, str(tmp_path), "the fast path")
    (tmp_path / "report.html").write_text(page, encoding="utf-8")
    o = summary["overall"]
    assert (o["succeeded"], o["ran"], o["refused"]) == (2, 3, 1)
    lo, hi = o["ci95"]
    assert (f"<b>2 of 3</b> runs that ran (66.7 %; 95 % Clopper-Pearson interval "
            f"{100 * lo:.1f}–{100 * hi:.1f} %)") in page
    # one row per grid cell, the summary's numbers: grid values, k/n, the interval
    rows = _cells(page)
    assert len(rows) == len(summary["cells"]) == 4
    for row, cell in zip(rows, summary["cells"]):
        assert row[:2] == [str(cell["initial.theta_u_deg[2]"]), str(cell["initial.translation[0]"])]
        rate = (f"{cell['succeeded']}/{cell['ran']} ({100 * cell['success_rate']:.1f} %)"
                if cell["success_rate"] is not None else "n/a")
        assert row[2] == rate
        assert row[3] == f"{100 * cell['ci95'][0]:.1f}-{100 * cell['ci95'][1]:.1f} %"
        assert row[4] == str(cell["refused"])
    assert rows[3][2] == "n/a"            # the refused draw's cell: nothing ran
    for f in files:
        assert f'<img src="{os.path.basename(f)}"' in page
    assert "--worst 0" in page and "worst/" not in page
    links = assert_links_resolve(tmp_path)
    assert "summary.json" in links and "results.parquet" not in links      # only files that exist
    assert set(report.CAPTIONS) == set(campaign_plots.PLOT_FILES)


def test_bad_worst_is_refused_naming_the_flag(tmp_path, capsys):
    path = tmp_path / "tiny.yaml"
    path.write_text(TINY)
    for k in (-1, report.WORST_MAX + 1):
        args = types.SimpleNamespace(campaign=str(path), out=str(tmp_path / "out"), workers=1, scheduler=None,
                                     resume=False, quiet=True, no_plots=False, dry_run=False, worst=k)
        assert campaign.cmd(args) == 2
        assert "--worst must be in [0, 50]" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()


# ---------------------------------------------------------------- domain.png

@pytest.mark.parametrize("xs, ys", [([0.0, 90.0], [-0.1, 0.1]),                  # the 2 x 2
                                    ([0.0, 30.0, 180.0], [-0.2, 0.0, 0.05, 0.2])])  # uneven grids
def test_the_domain_axes_span_the_sampled_values(xs, ys):
    text = TINY.replace("values: [0.0, 150.0]", f"values: {xs}").replace("values: [-0.1, 0.1]", f"values: {ys}")
    c = _campaign(text)
    n = c.n_runs
    df = _rows(c, ["converged", "not_converged"] * (n // 2) + ["converged"] * (n % 2), [1.0] * n)
    fig = campaign_plots.figure_domain(c, df)
    ax = fig.axes[0]
    for lim, v in ((ax.get_xlim(), xs), (ax.get_ylim(), ys)):
        span = max(v) - min(v)
        assert abs(lim[0] - min(v)) <= 0.02 * span and abs(lim[1] - max(v)) <= 0.02 * span, (lim, v)
    samples = next(a for a in ax.collections if a.get_gid() == "samples").get_offsets()
    assert sorted(map(tuple, np.asarray(samples))) == sorted((x, y) for x in xs for y in ys)
    np.testing.assert_allclose(ax.get_xticks(), xs)


# ---------------------------------------------------------------- a real campaign

@pytest.fixture(scope="module")
def tiny_campaign(tmp_path_factory):
    """TINY run through run_campaign on an in-process dask cluster, its 2 worst runs re-run."""
    from distributed import Client
    folder = tmp_path_factory.mktemp("campaign")
    path = folder / "tiny.yaml"
    path.write_text(TINY)
    from drake_vs.app.campaign.schema import load_campaign
    c = load_campaign(str(path))
    with Client(processes=False, n_workers=1, threads_per_worker=1, dashboard_address=None) as client:
        summary = campaign.run_campaign(c, str(folder / "out"), client=client, campaign_dir=str(folder),
                                        source=str(path), worst=2)
    return c, folder / "out", summary


@pytest.mark.slow
def test_a_campaign_page_links_its_worst_runs_each_the_same_run(tiny_campaign):
    c, out, summary = tiny_campaign
    df = pd.read_parquet(out / "results.parquet")
    assert set(df["status"]) == {"converged", "not_converged"}          # a real mix (0 vs 150 deg)
    written = json.loads((out / "summary.json").read_text())
    worst = written["worst"]
    assert [e["run"] for e in worst] == report.worst_runs(c, df, 2) == [e["run"] for e in summary["worst"]]
    page = (out / "report.html").read_text(encoding="utf-8")
    rows = df.set_index("run")
    for e in worst:
        assert e["folder"] == f"worst/{report.folder_name(c, e['run'])}"
        assert f'<a href="{e["folder"]}/report.html">' in page
        own = json.loads((out / e["folder"] / "summary.json").read_text())
        # the re-run is the campaign's run: same status, same final error (fast path vs diagram: 1e-6)
        assert own["status"] == e["rerun_status"] == e["status"] == rows.at[e["run"], "status"]
        assert own["final_pixel_error_norm"] == pytest.approx(rows.at[e["run"], "final_pixel_error_norm"], rel=1e-6)
        assert e["rerun"] == {"final_pixel_error_norm": pytest.approx(own["final_pixel_error_norm"], rel=1e-12)}
        assert own["provenance"]["command"] == report.reproduce_command(c, e["run"])
    links = assert_links_resolve(out)
    assert {"domain.png", "summary.json", *(f"{e['folder']}/report.html" for e in worst)} <= set(links)


@pytest.mark.slow
def test_the_campaign_page_and_a_worst_runs_page_in_a_browser(tiny_campaign, tmp_path):
    chromium()
    _, out, summary = tiny_campaign
    seen = check_report_in_browser(out, str(tmp_path / "profile"))
    assert seen["images"] == len(summary["plots"]) == 3
    assert "Worst runs" in seen["dom"]
    own = check_report_in_browser(out / summary["worst"][0]["folder"], str(tmp_path / "profile-worst"))
    assert own["images"] >= 4
