"""One rule writes every figure a reader sees (drake_vs.app.output.formatting): the console,
report.html, the plots' labels and the video's captions show the same text for the same
quantity; points are numbered from 1 everywhere."""
import html
import json
import re

import cv2
import numpy as np

from drake_vs.app import cli
from drake_vs.app.output import formatting, photometric_plots, plots, video
from support import scenario_path


def test_the_rule():
    m = formatting.measured
    assert [m(4.1000000000000005), m(0.3791152306889665), m(127.70041663567731), m(3.1715833458499736e-05)] \
        == ["4.1", "0.379", "128", "3.17e-05"]
    assert (m(300), m(True), m(None), m(float("nan")), m(0.0)) == ("300", "yes", "n/a", "n/a", "0")
    assert formatting.setting(0.5) == "0.5" and formatting.clock(4.1) == "4.10"
    assert [formatting.point_label(i) for i in range(4)] == ["1", "2", "3", "4"]


def _report_cells(page: str) -> dict:
    return {html.unescape(k): html.unescape(v)
            for k, v in re.findall(r"<tr><th[^>]*>([^<]+)</th><td[^>]*>([^<]*)</td></tr>", page)}


def test_console_summary_report_and_plot_labels_agree(tmp_path, capsys, monkeypatch):
    texts, numbers = [], []             # every text and line label of every figure the run saves

    def keep(fig, path):
        for t in fig.findobj(lambda a: hasattr(a, "get_text")):
            texts.append(t.get_text())
            if (t.get_gid() or "").startswith("number"):
                numbers.append(t.get_text())
        for ax in fig.axes:
            texts.extend(line.get_label() for line in ax.get_lines())
        save(fig, path)
    save = plots._save
    monkeypatch.setattr(plots, "_save", keep)
    out = tmp_path / "r"
    assert cli.main(["run", scenario_path("ibvs_four_points.yaml"), "--out", str(out), "--quiet"]) == 0
    console = capsys.readouterr().out
    s = json.loads((out / "summary.json").read_text())
    cells = _report_cells((out / "report.html").read_text(encoding="utf-8"))
    m = formatting.measured
    time, path, px = m(s["time_to_threshold"]), m(s["camera_path_length"]), m(s["final_pixel_error_norm"])
    # the console
    assert f"to threshold   {s['steps_to_threshold']} steps, {time} s" in console, console
    assert f"camera path    {path} m" in console and f", {px} px" in console, console
    assert f"max cond(L)    {m(s['max_condition_number'])}" in console, console
    assert f"pose error     {m(1e3 * s['final_position_error'])} mm" in console, console
    # the report: the same text
    assert cells["time to threshold"] == f"{time} s" and cells["camera path length"] == f"{path} m"
    assert cells["final pixel error (norm)"] == f"{px} px"
    assert cells["max condition number of L̂"] == m(s["max_condition_number"])
    assert cells["final camera position error"] == f"{m(1e3 * s['final_position_error'])} mm"
    # the plots: the time to threshold as the summary's, the points numbered 1..4
    assert f"threshold reached after {time} s" in texts and f"after {time} s" in texts
    assert numbers and set(numbers) == {"1", "2", "3", "4"}


def test_video_numbers_the_points_as_the_plots_do(monkeypatch):
    drawn = []
    real = cv2.putText
    monkeypatch.setattr(video.cv2, "putText", lambda img, text, *a, **k: (drawn.append(text), real(img, text, *a, **k)))
    uv = np.array([[100.0, 100], [200, 100], [200, 200], [100, 200]])
    caption = video.caption(4.1, 0.8880556)
    video.draw_features(np.zeros((480, 640, 3), np.uint8), uv, uv + 5, text=caption)
    assert drawn[:4] == ["1", "2", "3", "4"] and drawn[4] == caption == "t = 4.10 s  |e| = 0.888 px"
    fig = plots.plt.figure()
    log = {"t": np.zeros(2), **{f"{c}{i}": np.full(2, uv[i][j]) for i in range(4) for j, c in enumerate("uv")}}
    plots._draw_image_paths(fig.gca(), log, uv)
    assert sorted(t.get_text() for t in fig.gca().texts) == drawn[:4]
    plots.plt.close(fig)


def test_photometric_images_name_both_rms_figures():
    rng = np.random.default_rng(0)
    desired = rng.uniform(0, 255, (60, 80))
    start, end = desired + 10.0, desired + 0.5
    fig = photometric_plots.figure_images(start, desired, end, region_rms=(11.234, 0.8321))
    titles = [ax.get_title() for ax in fig.axes if ax.get_title()]
    assert "I(0) - I* (grey levels)\nRMS 11.2 in the servo region\nRMS 10 over the whole image" in titles, titles
    assert "I(N) - I* (grey levels)\nRMS 0.832 in the servo region\nRMS 0.5 over the whole image" in titles, titles
    plots.plt.close(fig)


def test_the_comparison_table_writes_figures_by_the_rule():
    from drake_vs.app import compare
    row = {m: None for m in compare.METRICS} | {"scheme": "ibvs", "status": "converged", "steps_to_threshold": 335,
                                                "final_pixel_error_norm": 0.49071, "left_image": False,
                                                "camera_path_length": 0.63423}
    cells = compare.format_table([row]).splitlines()[2].strip("| ").split(" | ")
    assert dict(zip(compare.METRICS, cells)) == {m: formatting.measured(v, missing="—") if m not in ("scheme", "status")
                                                 else v for m, v in row.items()}
    assert cells[3:5] == ["0.491", "0.634"]
