"""PnP: the pose of a known object from its image points (drake_vs.perception.pnp)."""
import math

import numpy as np
import pytest

from drake_vs.perception.pnp import is_tag_square, pose_from_points
from drake_vs.perception.tag import tag_corners_O

from scenes import CAM, facing_pose as _facing_pose, project as _project, rot_err as _rot_err


# =============================================================================
# pose_from_points
# =============================================================================
def _rand_points(rng, kind):
    if kind == "tag":
        return tag_corners_O(0.1)
    if kind == "coplanar":
        return np.column_stack([rng.uniform(-0.1, 0.1, (6, 2)), np.zeros(6)])
    return rng.uniform(-0.1, 0.1, (8, 3))


@pytest.mark.parametrize("kind,method", [("tag", "auto"), ("tag", "ippe_square"), ("coplanar", "ippe"),
                                         ("coplanar", "auto"), ("cloud", "auto"), ("cloud", "iterative"),
                                         ("cloud", "sqpnp")])
def test_pose_from_points_exact(kind, method):
    rng = np.random.default_rng(1)
    for _ in range(30):
        P = _rand_points(rng, kind)
        X = _facing_pose(rng, tilt_deg=40.0)
        uv = _project(X, P).uv
        Xe = pose_from_points(CAM, uv, P, method)
        assert np.linalg.norm(Xe.translation() - X.translation()) < 1e-6
        assert _rot_err(Xe.rotation(), X.rotation()) < 1e-6


@pytest.mark.parametrize("kind,t_median,t_max,r_median_deg", [("tag", 3e-3, 0.02, 2.0),
                                                              ("cloud", 2e-3, 0.01, 0.5)])
def test_pose_from_points_noise(kind, t_median, t_max, r_median_deg):
    """0.3 px Gaussian noise, 10 cm tag / 20 cm cloud at 0.3-0.8 m, 640x480 at 60 deg fov.
    (The tag's worst rotation errors, several degrees, are IPPE's planar flip ambiguity.)"""
    rng = np.random.default_rng(2)
    et, er = [], []
    for _ in range(200):
        P = _rand_points(rng, kind)
        X = _facing_pose(rng)
        uv = _project(X, P).uv + rng.normal(0.0, 0.3, (len(P), 2))
        Xe = pose_from_points(CAM, uv, P)
        et.append(np.linalg.norm(Xe.translation() - X.translation()))
        er.append(_rot_err(Xe.rotation(), X.rotation()))
    assert np.median(et) < t_median and max(et) < t_max
    assert math.degrees(np.median(er)) < r_median_deg


def test_pose_from_points_validation():
    P = tag_corners_O(0.1)
    X = _facing_pose(np.random.default_rng(0))
    uv = _project(X, P).uv
    assert is_tag_square(P) and not is_tag_square(P[[1, 0, 2, 3]])
    with pytest.raises(ValueError, match="at least 4 points"):
        pose_from_points(CAM, uv[:3], P[:3])
    with pytest.raises(ValueError, match="IPPE_SQUARE"):
        pose_from_points(CAM, uv[[1, 0, 2, 3]], P[[1, 0, 2, 3]], "ippe_square")
    with pytest.raises(ValueError, match="method"):
        pose_from_points(CAM, uv, P, "p3p")
    with pytest.raises(ValueError, match=r"\(n, 2\)"):
        pose_from_points(CAM, uv[:, :1], P)
    # a wrong corner order is not silently "auto"-solved as a square: EPnP still works
    Xe = pose_from_points(CAM, uv[[1, 0, 2, 3]], P[[1, 0, 2, 3]])
    assert np.linalg.norm(Xe.translation() - X.translation()) < 1e-6


# =============================================================================
# PBVS
# =============================================================================
