"""Uncalibrated VS (Broyden) and the depth observer (issue 13): the figures of the shipped
scenarios and their counterparts, measured in the true camera and against the true goal.

Runs:

* ``diagrams/broyden_free_flying.yaml``: J from 0.7x the true pixel interaction matrix;
* ``diagrams/broyden_robot.yaml``: the arm, the law's intrinsics 20 % (fx = fy = 720, true
  600) and the hand-eye estimate 10 deg wrong -- Broyden, then the IBVS that believes that
  model with its goal computed through it (the file's ``desired: computed``), then the same
  IBVS taught the goal image (``desired: taught``);
* ``diagrams/depth_observer.yaml``: free-flying IBVS on the observer's depths from a 2 m
  guess, against the window least squares from the same guess and the measured depth;
  the along-the-ray case (a centre point approached straight on, gamma 4e5);
* ``diagrams/eye_in_hand_ibvs.yaml`` with ``servo.depth: !ObservedDepth {initial: 1.0}``.

    .venv/bin/python benchmarks/bench_broyden.py [--write]

``--write`` replaces the "Uncalibrated VS and depth observer (issue 13)" section of
benchmarks/RESULTS.md.  About 2 min on this 2-core machine (the robot runs ~20 s each).
"""
from __future__ import annotations

import argparse
import datetime
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "benchmarks"))
from _report import OtherLoad, cpu_model, sh, versions, write_section  # noqa: E402

BEGIN, END = "<!-- bench_broyden:begin -->", "<!-- bench_broyden:end -->"
D = ROOT / "diagrams"
ALONG_RAY = ["target.points=[[-0.1, -0.1, 0.0], [0.1, -0.1, 0.0], [0.1, 0.1, 0.0], [-0.1, 0.1, 0.0], [0.0, 0.0, 0.0]]",
             "initial=!ObjectInCamera {translation: [0.0, 0.0, 1.0]}",
             "servo.depth=!ObservedDepth {gamma: 4.0e+5, initial: 2.0}"]

#: (label, scenario, overrides)
SERVO_RUNS = [
    ("free-flying Broyden, J0 = 0.7 J", "broyden_free_flying.yaml", []),
    ("robot Broyden (explore), wrong model", "broyden_robot.yaml", []),
    ("robot IBVS, same wrong model, desired: computed", "broyden_robot.yaml", ["servo.scheme=!Ibvs {}"]),
    ("robot IBVS, same wrong model, desired: taught", "broyden_robot.yaml",
     ["servo.scheme=!Ibvs {}", "servo.camera_model.desired=taught"]),
]
DEPTH_RUNS = [
    ("free-flying, observer from 2 m", "depth_observer.yaml", []),
    ("free-flying, window LS from 2 m", "depth_observer.yaml", ["servo.depth=!EstimatedDepth {initial: 2.0}"]),
    ("free-flying, measured depth", "depth_observer.yaml", ["servo.depth=!MeasuredDepth {}"]),
    ("free-flying, along the centre point's ray (5 points)", "depth_observer.yaml", ALONG_RAY),
    ("robot eye_in_hand_ibvs, observer from 1 m", "eye_in_hand_ibvs.yaml", ["servo.depth=!ObservedDepth {initial: 1.0}"]),
]


def run(name, overrides):
    from drake_vs.app import runner
    from drake_vs.app.scenario import load_scenario
    t = time.perf_counter()
    r = runner.run(scenario=load_scenario(str(D / name), overrides=overrides), make_plots=False)
    return r, time.perf_counter() - t


def _f(v, spec=".3g"):
    return "-" if v is None else format(v, spec)


def servo_row(label, r, wall):
    s = r.summary
    true_px = s.get("final_true_pixel_error_norm", s["final_pixel_error_norm"])
    return (f"| {label} | {s['status']} | {_f(s.get('steps_to_threshold'), 'd')} | {_f(true_px)} | "
            f"{_f(s.get('final_law_pixel_error_norm', s['final_pixel_error_norm']))} | "
            f"{_f(1e3 * s['final_position_error'])} mm, {_f(s['final_rotation_error_deg'])} deg | {wall:.1f} |")


def depth_row(label, r, wall):
    s, log = r.summary, r.log
    n = sum(1 for k in log if k.startswith("depth_used"))
    used = np.column_stack([log[f"depth_used{i}"] for i in range(n)])
    true = np.column_stack([log[f"depth{i}"] for i in range(n)])
    err = np.abs(used / true - 1.0).max(axis=1)
    within = np.flatnonzero(err < 0.01)
    first = "-" if not within.size else f"{within[0]} ({log['t'][within[0]]:.2f} s)"
    obs = s.get("depth_observer")
    if obs is None:
        claims = "-"
    else:
        claims = ", ".join("no" if t is None else f"{t:.2f} s" for t in obs["converged_at"])
        claims += " / " + ", ".join(f"{x:.2g}" for x in obs["excitation"])
    return (f"| {label} | {s['status']} | {_f(s.get('steps_to_threshold'), 'd')} | {first} | "
            f"{np.abs(used[-1] / true[-1] - 1.0).max():.2g} | {claims} | {_f(s['final_pixel_error_norm'])} | "
            f"{_f(1e3 * s['final_position_error'])} mm | {wall:.1f} |")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--write", action="store_true", help="replace the section in benchmarks/RESULTS.md")
    args = ap.parse_args()
    rows_s, rows_d = [], []
    with OtherLoad() as load:
        for label, name, ov in SERVO_RUNS:
            r, wall = run(name, ov)
            rows_s.append(servo_row(label, r, wall))
            print(rows_s[-1], flush=True)
        for label, name, ov in DEPTH_RUNS:
            r, wall = run(name, ov)
            rows_d.append(depth_row(label, r, wall))
            print(rows_d[-1], flush=True)
    v = versions(["numpy", "drake", "opencv-python-headless"])
    now = datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
    text = "\n".join([
        BEGIN, "## Uncalibrated VS and depth observer (issue 13)", "",
        f"- date: {now}, code {sh(['git', '-C', str(ROOT), 'rev-parse', '--short', 'HEAD'])} + working tree; "
        f"machine: {cpu_model()}, nproc {sh(['nproc'])}, other load {load.cores:.1f} cores",
        "- " + ", ".join(f"{k} {x}" for k, x in v.items()),
        "- command: `.venv/bin/python benchmarks/bench_broyden.py --write`; the same runs by hand: "
        "`drake-vs run diagrams/broyden_free_flying.yaml --out runs/ff`, "
        "`drake-vs compare diagrams/broyden_robot.yaml --schemes broyden,ibvs --failures-are-data --out runs/robot`, "
        "`drake-vs run diagrams/depth_observer.yaml --out runs/obs`",
        "- true px: the final image error in the true camera (robot: the analytic projection of the "
        "tag corners); law's view: the error in the law's own model and goal; pose: against the true "
        "goal; s: wall time of the run (simulation and files, no plots)", "",
        "| run | status | steps to threshold | true px | law's view px | pose error | s |",
        "|---|---|---|---|---|---|---|", *rows_s, "",
        "Depth: `first < 1 %`: the first step where every point's depth_used is within 1 % of the "
        "true depth; claims: the observer's claim time per point / its excitation (error time "
        "constants, claimed at 5).", "",
        "| run | status | steps to threshold | first < 1 % | final max rel. error | claims / excitation "
        "| final px | pose error | s |",
        "|---|---|---|---|---|---|---|---|---|", *rows_d, "", END])
    print(text)
    if args.write:
        write_section(text, BEGIN, END, ROOT / "benchmarks" / "RESULTS.md")
    return 0


if __name__ == "__main__":
    sys.exit(main())
