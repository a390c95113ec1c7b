"""Accuracy, not timing: every built-in feature's interaction matrix against central finite
differences of its value under camera twists, at random poses around a target 0.4 - 1.2 m
away; prints the table of docs/features.md (largest |L - L_fd| and the largest |L| entry).

    python benchmarks/feature_fd_check.py [--poses 8] [--seed 0]

The tests assert each feature's own bound (tests/core/features/); this script gathers them
in one place for the docs.  h = 1e-6 (central differences: error ~ h^2 |s'''| plus rounding
~ 1e-16 / h).
"""
from __future__ import annotations

import argparse

import numpy as np

from drake_vs.core import se3
from drake_vs.core.features.base import finite_difference_interaction_matrix
from drake_vs.core.features.ellipse import ImageEllipse
from drake_vs.core.features.image_moments import MomentFeatures
from drake_vs.core.features.line import ImageLine
from drake_vs.core.features.point_moments import PointMomentFeatures
from drake_vs.core.features.sphere import ImageSphere
from drake_vs.core.features.three_d import ImagePoints, Point3dFeature, ThetaUFeature, TranslationFeature

GOAL = se3.pose([0.0, 0.0, 0.75])
PENTAGON = np.array([[-0.08, -0.06, 0.0], [0.1, -0.07, 0.0], [0.06, 0.05, 0.0], [-0.02, 0.09, 0.0],
                     [-0.09, 0.02, 0.0]])
TRAPEZOID = np.array([[-0.1, -0.06, 0.0], [0.1, -0.06, 0.0], [0.04, 0.06, 0.0], [-0.04, 0.06, 0.0]])


def features():
    """(YAML block, feature) pairs, one of each kind the package builds."""
    return [
        ("!Points", ImagePoints(PENTAGON[:4])),
        ("!Line / !Lines", ImageLine(PENTAGON[0], PENTAGON[1])),
        ("!Ellipse", ImageEllipse([0.02, -0.01, 0.0], [0.0, 0.0, 1.0], 0.05)),
        ("!Sphere", ImageSphere([0.0, 0.0, -0.1], 0.1)),
        ("!Moments (p_pair)", MomentFeatures(PENTAGON, GOAL)),
        ("!Moments (s_pair, full_turn: false)", MomentFeatures(TRAPEZOID, GOAL, invariants="s_pair",
                                                               full_turn=False)),
        ("!PointMoments", PointMomentFeatures(PENTAGON, GOAL)),
        ("!Point3d", Point3dFeature([0.03, -0.02, 0.01])),
        ("!ThetaU", ThetaUFeature(GOAL)),
        ("!Translation", TranslationFeature(GOAL)),
    ]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--poses", type=int, default=8)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    rng = np.random.default_rng(args.seed)
    poses = [se3.pose(rng.uniform([-0.1, -0.1, 0.6], [0.1, 0.1, 1.2]), np.radians(rng.uniform(-20, 20, 3)))
             for _ in range(args.poses)]
    print(f"| feature | rows | largest abs(L - L_fd) | largest abs(L) |  ({args.poses} poses, seed {args.seed})")
    print("|---|---|---|---|")
    for block, f in features():
        err = big = 0.0
        for X in poses:
            L = np.asarray(f.interaction_matrix(f.measure(X), X))
            L_fd = finite_difference_interaction_matrix(f, X)
            err = max(err, float(np.abs(L - L_fd).max()))
            big = max(big, float(np.abs(L).max()))
        print(f"| `{block}` | {', '.join(f.row_names)} | {err:.2g} | {big:.3g} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
