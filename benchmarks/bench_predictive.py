"""Visual predictive control (drake_vs.core.predictive): wall time per compute() for the 4-point
task, local and global models, horizons 1, 5 and 10 (target: N = 10 within 15 ms a frame), and
the global model's nonlinear program (solver ipopt, and snopt where Drake has it) at N = 5, 10.

Each run servos a free-flying camera (integrated with se3_exp, T = 0.04 s) from a start where
IBVS on L* takes a point out of the image, with the 10 px visibility margin on, so the rows are
active over part of the run; every call of compute() along the run is timed (the plant step is
not), after a warm-up run.  Prints a markdown table and the machine load.

    /work/venv/bin/python benchmarks/bench_predictive.py [--steps 250]
"""
from __future__ import annotations

import argparse
import os
import platform
import time

import numpy as np

from drake_vs.core.camera import CameraIntrinsics
from drake_vs.core.gain import ConstantGain
from drake_vs.core.ibvs import PointIbvs
from drake_vs.core.predictive import NLP_SOLVED, NLP_SOLVERS, PredictiveTask
from drake_vs.core.se3 import pose, se3_exp
from drake_vs.core.task import ServoLaw

CAMERA = CameraIntrinsics(width=640, height=480, fx=800, fy=800, cx=319.5, cy=239.5)
SQUARE = np.array([[-0.1, -0.1, 0.0], [0.1, -0.1, 0.0], [0.1, 0.1, 0.0], [-0.1, 0.1, 0.0]])
GOAL = pose([0.0, 0.0, 1.0])
START = pose([0.03, -0.106, 0.765], [0.191, 0.076, 1.549])
T = 0.04


def _project(X_CO):
    P = X_CO.multiply(SQUARE.T).T
    return P[:, :2] / P[:, 2:3], P[:, 2]


def run(task, steps):
    """(compute() times (s), qp solve times (ms), worst border distance (px), final |e|, the
    fraction of steps whose command is the nonlinear program's optimum (nan: no program))."""
    X, times, qp, worst, nlp = START, [], [], np.inf, []
    for _ in range(steps):
        xy, Z = _project(X)
        worst = min(worst, float(CAMERA.border_distance(CAMERA.unnormalize(xy)).min()))
        t0 = time.perf_counter()
        out = task.compute(xy, Z)
        times.append(time.perf_counter() - t0)
        qp.append(out.details["qp_time_ms"])
        nlp.append(out.details.get("nlp_status", np.nan))
        X = se3_exp(out.twist, T).inverse() @ X
    used = np.mean(np.asarray(nlp) == NLP_SOLVED) if np.isfinite(nlp).all() else np.nan
    return np.array(times), np.array(qp), worst, float(np.linalg.norm(out.error)), used


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=250, help="timed calls per configuration (>= 200)")
    args = ap.parse_args(argv)
    xy, Z = _project(GOAL)
    inner = PointIbvs(camera=CAMERA, desired_xy=xy, desired_depth=Z,
                      law=ServoLaw(interaction="desired", gain=ConstantGain(0.5)))
    load_before = os.getloadavg()
    rows = []
    configs = [(model, "osqp", N) for model in ("local", "global") for N in (1, 5, 10)]
    configs += [("global", solver, N) for solver in sorted(NLP_SOLVERS) for N in (5, 10)]
    for model, solver, N in configs:
        task = PredictiveTask(inner, camera=CAMERA, period=T, object_points=SQUARE, horizon=N,
                              model=model, margin_px=10.0, solver=solver)
        run(task, 30)                                   # warm-up
        times, qp, worst, e, used = run(task, args.steps)
        ms = 1e3 * times
        used = "-" if np.isnan(used) else f"{100 * used:.0f} %"
        rows.append(f"| {model} | {solver} | {N} | {np.median(ms):.2f} | {np.percentile(ms, 90):.2f} | "
                    f"{np.median(qp):.2f} | {worst:.1f} | {e:.1e} | {used} |")
    load_after = os.getloadavg()
    print(f"PredictiveTask.compute(), 4-point IBVS (L*), 10 px margin, {args.steps} calls each "
          f"({platform.processor() or platform.machine()}, {os.cpu_count()} CPUs; load average "
          f"{load_before[0]:.2f} before, {load_after[0]:.2f} after)\n")
    print("| model | solver | N | median (ms) | p90 (ms) | solves, median (ms) | min border (px) | final ‖e‖ | "
          "NLP optimum used |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    print("\n".join(rows))


if __name__ == "__main__":
    main()
