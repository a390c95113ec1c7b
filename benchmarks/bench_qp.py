"""Time per frame of the constrained QP law (drake_vs/core/constrained.py) against the plain
law it wraps: the 4-point IBVS task and PBVS (theta u, translation) as a feature task, with
visibility rows (20 px) and twist bounds, OSQP and Clarabel, along a closed loop of the
free-flying camera from pbvs_leaves_view's start (so rows are active on part of it).

    python benchmarks/bench_qp.py [--calls 300]

Prints a markdown table (median and p90 of compute() per frame, after a warm-up) and the
machine's load average.  The issue's target: the 4-point QP law <= 1 ms per frame.
"""
from __future__ import annotations

import argparse
import os
import time

import numpy as np

from drake_vs.core import se3
from drake_vs.core.camera import CameraIntrinsics
from drake_vs.core.constrained import QpTask
from drake_vs.core.feature_task import FeatureTask
from drake_vs.core.features.three_d import ThetaUFeature, TranslationFeature
from drake_vs.core.gain import ConstantGain
from drake_vs.core.ibvs import PointIbvs
from drake_vs.core.task import ServoLaw

CAM = CameraIntrinsics(width=640, height=480, fx=800.0, fy=800.0, cx=319.5, cy=239.5)
SQUARE = np.array([[-0.1, -0.1, 0.0], [0.1, -0.1, 0.0], [0.1, 0.1, 0.0], [-0.1, 0.1, 0.0]])
GOAL = se3.pose([0.0, 0.0, 0.75])
START = se3.pose([-0.115, -0.064, 1.059], np.radians([-0.4, 22.7, -81.6]))
T = 0.04


def _project(X):
    P = X.multiply(SQUARE.T).T
    return P[:, :2] / P[:, 2:3], P[:, 2]


def tasks():
    law = ServoLaw(gain=ConstantGain(0.5))
    xy, Z = _project(GOAL)
    ibvs = PointIbvs(CAM, xy, Z, law=law)
    pbvs = FeatureTask([TranslationFeature(GOAL), ThetaUFeature(GOAL)], GOAL, law=law)
    out = [("ibvs, plain", ibvs), ("pbvs, plain", pbvs)]
    for solver in ("osqp", "clarabel"):
        for name, inner in (("ibvs", ibvs), ("pbvs", pbvs)):
            out.append((f"{name}, QP {solver}", QpTask(inner, camera=CAM, period=T, object_points=SQUARE,
                                                       margin_px=20.0, max_linear=0.5, max_angular=1.0,
                                                       solver=solver)))
    return out


def time_task(task, calls: int, warmup: int = 30):
    X = START
    times, active = [], 0
    for k in range(warmup + calls):
        xy, Z = _project(X)
        t0 = time.perf_counter()
        out = task.compute(xy, Z, X) if "X_CO" in task.inputs else task.compute(xy, Z)
        dt = time.perf_counter() - t0
        if k >= warmup:
            times.append(dt)
            active += int((out.details or {}).get("qp_active", 0) > 0)
        X = se3.se3_exp(out.twist, T).inverse() @ X
    ms = 1e3 * np.array(times)
    return float(np.median(ms)), float(np.percentile(ms, 90)), active


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--calls", type=int, default=300)
    args = ap.parse_args(argv)
    load0 = os.getloadavg()
    print("| law | median ms/frame | p90 ms/frame | frames with an active row |")
    print("|---|---|---|---|")
    for name, task in tasks():
        med, p90, active = time_task(task, args.calls)
        print(f"| {name} | {med:.3f} | {p90:.3f} | {active} / {args.calls} |")
    print(f"\nload average before {load0[0]:.2f}, after {os.getloadavg()[0]:.2f} (1 min); {os.cpu_count()} CPUs")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
