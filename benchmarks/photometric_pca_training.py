"""How PCA subspace photometric VS depends on its training set, from the reference start.

Runs ``diagrams/subspace_plane.yaml`` (PCA, k = 32, the reference example's start) with the
training sampling varied -- the displacement box (position noise, roll), the number of views
and the seed -- and prints one line per training set: converged or not, the final pose
error, and the iterations to an image error below 1 % of its start.  docs/direct_vs.md
quotes this table.

    python benchmarks/photometric_pca_training.py [--out /tmp/pca_training] [--jobs 2]

Each run trains its basis once (cached in ``OUT/.drake-vs-cache``); about 1 min per run on
this 2-core machine.
"""
from __future__ import annotations

import argparse
import concurrent.futures
import os
import sys

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SCENARIO = os.path.join(ROOT, "diagrams", "subspace_plane.yaml")

#: (position_noise m, roll_deg, views, seed, k)
TRAINING_SETS = [
    (0.05, 10.0, 120, 0, 32), (0.10, 20.0, 200, 0, 32),
    (0.01, 2.0, 120, 0, 32), (0.01, 2.0, 120, 1, 32), (0.01, 2.0, 150, 0, 32),
    (0.01, 2.0, 200, 0, 32), (0.01, 2.0, 200, 1, 32), (0.01, 2.0, 200, 2, 32),
    (0.01, 2.0, 200, 1, 64), (0.01, 2.0, 200, 2, 64),
]


def one(args):
    (noise, roll, views, seed, k), out = args
    from drake_vs.app import runner
    from drake_vs.app.scenario import load_scenario
    pca = f"!Pca {{k: {k}, views: {views}, position_noise: {noise}, roll_deg: {roll}, seed: {seed}}}"
    sc = load_scenario(SCENARIO, [f"servo.scheme.subspace={pca}"])
    name = f"n{noise}_r{roll}_v{views}_s{seed}_k{k}"
    r = runner.run(scenario=sc, out_dir=os.path.join(out, name), make_plots=False)
    e = r.log["image_error_rms"]
    below = np.flatnonzero(e < 0.01 * e[0])
    ok = r.summary["final_position_error"] < 1e-3 and r.summary["final_rotation_error_deg"] < 0.1
    return (noise, roll, views, seed, k, ok, 1000 * r.summary["final_position_error"],
            r.summary["final_rotation_error_deg"], int(below[0]) if below.size else None)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", default="/tmp/pca_training", help="folder of the runs' outputs")
    p.add_argument("--jobs", type=int, default=2)
    a = p.parse_args(argv)
    print("| position noise (m) | roll (deg) | views | seed | k | converged | final pose error | iterations to 1 % |")
    print("|---|---|---|---|---|---|---|---|")
    with concurrent.futures.ProcessPoolExecutor(a.jobs) as pool:
        for row in pool.map(one, [(t, a.out) for t in TRAINING_SETS]):
            noise, roll, views, seed, k, ok, dp, dr, it = row
            print(f"| {noise:g} | {roll:g} | {views} | {seed} | {k} | {'yes' if ok else 'no'} | "
                  f"{dp:.3g} mm, {dr:.3g} deg | {it if it is not None else '-'} |")
            sys.stdout.flush()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
