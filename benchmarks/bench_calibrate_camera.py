"""Camera calibration from rendered ChArUco (issue 13): the recovered intrinsics and lens
against the truth, over seeds, and the wall time of one ``drake-vs calibrate camera`` run.

Cases (the true camera: diagrams/ibvs_four_points.yaml's, 640 x 480, f 800, c (319.5, 239.5)):

* ``pinhole``: no distortion, no noise, 25 and 50 (the default) views;
* ``lens``: k1 = -0.2, k2 = 0.05 applied to the renders; 50 views with k3 estimated, and
  100 views with ``--fix-k3``;
* ``noise``: 0.5 px Gaussian noise on every corner, 25 views: each error in units of the
  std dev OpenCV reports (z), over the seeds;
* Monte Carlo: 25 views rendered once (seed 2), ``--draws`` draws of 0.5 px noise: the
  spread of the estimates against the std devs OpenCV reports.

    .venv/bin/python benchmarks/bench_calibrate_camera.py [--seeds 5] [--write]

``--write`` replaces the "Camera calibration (issue 13)" section of benchmarks/RESULTS.md.
About 6-8 s per 25-view run and 20-25 s per 100-view run on this 2-core machine.
"""
from __future__ import annotations

import argparse
import os
import shutil
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "benchmarks"))
from _report import OtherLoad, cpu_model, sh, versions, write_section  # noqa: E402

SCENARIO = ROOT / "diagrams" / "ibvs_four_points.yaml"
LENS = (-0.2, 0.05, 0.0, 0.0, 0.0)
NAMES = ("fx", "fy", "cx", "cy", "k1", "k2")
BEGIN, END = "<!-- bench_calibrate_camera:begin -->", "<!-- bench_calibrate_camera:end -->"

#: (label, distortion, views, corner noise px, fix_k3)
CASES = [
    ("pinhole, no noise, 25 views", (0.0,) * 5, 25, 0.0, False),
    ("pinhole, no noise, 50 views (default)", (0.0,) * 5, 50, 0.0, False),
    ("lens k1 -0.2 k2 0.05, 50 views, k3 free", LENS, 50, 0.0, False),
    ("lens k1 -0.2 k2 0.05, 100 views, --fix-k3", LENS, 100, 0.0, True),
    ("pinhole, 0.5 px corner noise, 25 views", (0.0,) * 5, 25, 0.5, False),
]


def one(case, seed, tmp):
    from drake_vs.app import calibrate_camera as cc
    from drake_vs.core.camera import CameraIntrinsics
    label, dist, views, noise, fix_k3 = case
    cam = CameraIntrinsics(640, 480, 800.0, 800.0, 319.5, 239.5, dist)
    out = os.path.join(tmp, "out")
    shutil.rmtree(out, ignore_errors=True)
    t = time.perf_counter()
    r = cc.run(cam, out, n_views=views, seed=seed, corner_noise=noise, fix_k3=fix_k3)
    return r, time.perf_counter() - t


def monte_carlo(draws: int) -> list[str]:
    """Markdown lines: 25 views (seed 2) rendered and detected once, ``draws`` draws of 0.5 px
    corner noise, each calibrated; empirical std vs the mean std OpenCV reports."""
    import dataclasses
    from drake_vs.app import calibrate_camera as cc
    from drake_vs.core.calibration_views import make_views
    from drake_vs.core.camera import CameraIntrinsics
    from drake_vs.perception.charuco import DEFAULT_BOARD, corners_O, detect_board
    cam = CameraIntrinsics(640, 480, 800.0, 800.0, 319.5, 239.5)
    scene = cc.BoardScene(cam, DEFAULT_BOARD, 2)
    dets = [detect_board(scene.render(v), DEFAULT_BOARD)
            for v in make_views(cam, corners_O(DEFAULT_BOARD), DEFAULT_BOARD.board_size[0], 25, seed=2)]
    rng = np.random.default_rng(123)
    truth = np.array([800.0, 800.0, 319.5, 239.5, 0.0, 0.0])
    est, std = [], []
    t = time.perf_counter()
    for _ in range(draws):
        noisy = [dataclasses.replace(d, image_points=d.image_points + rng.normal(0.0, 0.5, d.image_points.shape))
                 for d in dets]
        c = cc.calibrate(noisy, 640, 480)
        est.append([c.camera.fx, c.camera.fy, c.camera.cx, c.camera.cy, *c.camera.distortion[:2]])
        std.append([c.std[n] for n in NAMES])
    per = (time.perf_counter() - t) / draws
    est, std = np.array(est), np.array(std)
    z = (est - truth) / std
    out = [f"Monte Carlo, 25 views (seed 2), {draws} draws of 0.5 px corner noise "
           f"(cv2.calibrateCameraExtended {1e3 * per:.0f} ms per calibration):", "",
           "| | " + " | ".join(NAMES) + " |", "|---" * (len(NAMES) + 1) + "|",
           "| std of the estimates | " + " | ".join(f"{v:.4g}" for v in est.std(axis=0, ddof=1)) + " |",
           "| mean std OpenCV reports | " + " | ".join(f"{v:.4g}" for v in std.mean(axis=0)) + " |",
           "| mean error | " + " | ".join(f"{v:+.3g}" for v in est.mean(axis=0) - truth) + " |",
           "| draws with abs(z) > 3 | " + " | ".join(str(int(v)) for v in (np.abs(z) > 3).sum(axis=0)) + " |"]
    for line in out:
        print(line, flush=True)
    return out


def fmt_err(name, e):
    if name in ("fx", "fy"):
        return f"{100 * e['relative_error']:+.3f} %"
    if name in ("cx", "cy"):
        return f"{e['error']:+.3f} px"
    if e["relative_error"] is None:
        return f"{e['error']:+.2g}"
    return f"{100 * e['relative_error']:+.1f} %"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seeds", type=int, default=5, help="seeds 0..N-1 per case (default 5)")
    ap.add_argument("--draws", type=int, default=100, help="Monte Carlo noise draws (default 100)")
    ap.add_argument("--write", action="store_true", help="write the section of benchmarks/RESULTS.md")
    a = ap.parse_args()
    lines = ["| case | seed | fx | fy | cx | cy | k1 | k2 | z fx, fy, cx, cy, k1, k2 | RMS px | views, corners | s |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    summary = []
    with tempfile.TemporaryDirectory() as tmp, OtherLoad() as load:
        for case in CASES:
            zs, worst, walls = [], {n: 0.0 for n in NAMES}, []
            for seed in range(a.seeds):
                r, wall = one(case, seed, tmp)
                e = r["errors"]
                z = [e[n]["error_in_std"] for n in NAMES]
                zs.append(z)
                walls.append(wall)
                for n in NAMES:
                    rel = e[n]["relative_error"]
                    v = abs(100 * rel) if (n not in ("cx", "cy") and rel is not None) else abs(e[n]["error"])
                    worst[n] = max(worst[n], v)
                cells = [fmt_err(n, e[n]) for n in NAMES]
                zt = ", ".join("-" if v is None else f"{v:+.1f}" for v in z)
                row = (f"| {case[0]} | {seed} | " + " | ".join(cells) + f" | {zt} | {r['reprojection_rms_px']:.3f} | "
                       f"{r['views_used']}, {r['corners_used']} | {wall:.1f} |")
                print(row, flush=True)
                lines.append(row)
            zs = np.array([[np.nan if v is None else v for v in z] for z in zs], float)
            unit = {n: ("px" if n in ("cx", "cy") else ("%" if n in ("fx", "fy") or case[1][0] else "")) for n in NAMES}
            summary.append(f"- {case[0]}, {a.seeds} seeds: largest abs(error) "
                           + ", ".join(f"{n} {worst[n]:.3g} {unit[n]}".rstrip() for n in NAMES)
                           + "; largest abs(z) "
                           + ", ".join(f"{n} {np.nanmax(np.abs(zs[:, i])):.1f}" for i, n in enumerate(NAMES))
                           + f"; wall {min(walls):.1f}-{max(walls):.1f} s")
        mc = monte_carlo(a.draws)
    for s in summary + mc:
        print(s)
    if a.write:
        commit = sh(["git", "-C", str(ROOT), "log", "-1", "--format=%h"])
        v = versions(["numpy", "drake", "opencv-python", "opencv-contrib-python", "opencv-python-headless"])
        text = "\n".join([
            BEGIN, "## Camera calibration (issue 13)", "",
            f"- date: {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}, code {commit} + working tree; "
            f"machine: {cpu_model()}, nproc {os.cpu_count()}, other load {load.cores:.1f} cores",
            "- " + ", ".join(f"{k} {x}" for k, x in v.items()),
            f"- command: `.venv/bin/python benchmarks/bench_calibrate_camera.py --seeds {a.seeds} --write`",
            "- truth: 640 x 480, fx = fy = 800, cx 319.5, cy 239.5 (diagrams/ibvs_four_points.yaml); "
            "errors are estimate - truth (fx, fy, k1, k2 relative); z = error / OpenCV's std dev "
            "(cv2.calibrateCameraExtended); s = wall time of the whole run (render, detect, calibrate, files)",
            "", *lines, "", *summary, "", *mc, "", END])
        write_section(text + "\n", BEGIN, END, ROOT / "benchmarks" / "RESULTS.md")
    return 0


if __name__ == "__main__":
    sys.exit(main())
