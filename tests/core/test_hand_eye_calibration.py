"""Hand-eye calibration against synthetic ground truth: poses built from a known mount
(X_FC or X_BC) and a known target pose, so every estimate has an exact answer."""
import math

import numpy as np
import pytest
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix

from drake_vs.core import hand_eye_calibration as H
from drake_vs.core.se3 import rotation_from_theta_u

X_FC_TRUE = RigidTransform(RollPitchYaw(0.1, -0.05, 1.57), [0.03, -0.08, 0.05])
X_BT_TRUE = RigidTransform(RollPitchYaw(0.0, 0.0, -1.57), [0.55, 0.0, 0.2])
X_BC_TRUE = RigidTransform(RollPitchYaw(-2.3, 0.1, 1.2), [1.1, 0.3, 0.9])     # fixed camera
X_FT_TRUE = RigidTransform(RollPitchYaw(0.05, 3.0, 0.2), [0.0, 0.02, 0.06])   # tag on the flange
STRICT = ("tsai", "park", "horaud", "daniilidis")


def views(rng, n, *, vary_distance=True, tilt_deg=35.0, roll_deg=45.0):
    """n poses X_TC of a camera looking at the target from above its face: tilted up to
    tilt_deg in any direction, rolled up to roll_deg, 0.3-0.55 m away (or 0.4 m, looking at
    the centre, when not vary_distance)."""
    out = []
    for _ in range(n):
        az = rng.uniform(0, 2 * math.pi)
        el = math.radians(tilt_deg) * rng.uniform(0.3, 1.0)
        roll = math.radians(roll_deg) * rng.uniform(-1.0, 1.0)
        R = (RotationMatrix.MakeZRotation(az) @ RotationMatrix.MakeYRotation(el)
             @ RotationMatrix.MakeZRotation(-az) @ RotationMatrix.MakeXRotation(math.pi)
             @ RotationMatrix.MakeZRotation(roll))
        d, look = ((rng.uniform(0.3, 0.55), np.r_[rng.uniform(-0.05, 0.05, 2), 0.0]) if vary_distance
                   else (0.4, np.zeros(3)))
        out.append(RigidTransform(R, look - d * R.matrix()[:, 2]))
    return out


def eye_in_hand_data(rng, n, **kw):
    """(X_BF, X_CT): camera on the flange at X_FC_TRUE, target fixed at X_BT_TRUE."""
    X_BC = [X_BT_TRUE @ X_TC for X_TC in views(rng, n, **kw)]
    return [X @ X_FC_TRUE.inverse() for X in X_BC], [X.inverse() @ X_BT_TRUE for X in X_BC]


def eye_to_hand_data(rng, n, **kw):
    """(X_BF, X_CT): camera fixed at X_BC_TRUE, target on the flange at X_FT_TRUE."""
    X_CT = [X_TC.inverse() for X_TC in views(rng, n, **kw)]
    return [X_BC_TRUE @ X @ X_FT_TRUE.inverse() for X in X_CT], X_CT


def perturb(rng, X, deg=0.1, m=0.001):
    """X times a rotation of exactly ``deg`` about a random axis and a translation of exactly
    ``m`` in a random direction."""
    u, v = rng.normal(size=3), rng.normal(size=3)
    return X @ RigidTransform(rotation_from_theta_u(math.radians(deg) * u / np.linalg.norm(u)),
                              m * v / np.linalg.norm(v))


def test_the_data_satisfy_the_frame_equations():
    rng = np.random.default_rng(0)
    X_BF, X_CT = eye_in_hand_data(rng, 3)
    for a, c in zip(X_BF, X_CT):
        assert (a @ X_FC_TRUE @ c).IsNearlyEqualTo(X_BT_TRUE, 1e-12)
    X_BF, X_CT = eye_to_hand_data(rng, 3)
    for a, c in zip(X_BF, X_CT):
        assert (a.inverse() @ X_BC_TRUE @ c).IsNearlyEqualTo(X_FT_TRUE, 1e-12)


@pytest.mark.parametrize("setup", H.SETUPS)
@pytest.mark.parametrize("method", H.METHODS)
def test_noise_free_ten_poses_every_method_exact(setup, method):
    rng = np.random.default_rng(1)
    make = eye_in_hand_data if setup == "eye_in_hand" else eye_to_hand_data
    X_BF, X_CT = make(rng, 10)
    s = H.solve(X_BF, X_CT, method, setup)
    X_true, X_target_true = ((X_FC_TRUE, X_BT_TRUE) if setup == "eye_in_hand" else (X_BC_TRUE, X_FT_TRUE))
    rot_deg, tr = H.pose_error(s.X, X_true)
    assert math.radians(rot_deg) < 1e-6 and tr < 1e-6
    rot_deg, tr = H.pose_error(s.X_target, X_target_true)
    assert math.radians(rot_deg) < 1e-6 and tr < 1e-6
    assert s.scatter_translation_m < 1e-6 and s.scatter_rotation_deg < 1e-4


@pytest.mark.parametrize("setup", H.SETUPS)
def test_noisy_twenty_poses_within_tolerance(setup):
    """0.1 deg / 1 mm on every robot pose and every target pose, 20 poses, 20 seeds: Tsai,
    Park, Horaud and Daniilidis within 0.2 deg / 2 mm in at least 18 of the 20 trials (the
    bound is a per-trial figure; over 100 seeds eye-to-hand Daniilidis exceeds 2 mm in 6,
    the others in at most 1, see benchmarks/RESULTS.md), their median error within 0.6 of
    the bound; the estimate ``choose`` picks without the truth within 0.2 deg / 4 mm in every
    trial."""
    X_true = X_FC_TRUE if setup == "eye_in_hand" else X_BC_TRUE
    make = eye_in_hand_data if setup == "eye_in_hand" else eye_to_hand_data
    errors = {m: [] for m in STRICT}
    for seed in range(20):
        rng = np.random.default_rng(100 + seed)
        X_BF, X_CT = make(rng, 20)
        X_BF = [perturb(rng, X) for X in X_BF]
        X_CT = [perturb(rng, X) for X in X_CT]
        solutions = H.solve_all(X_BF, X_CT, setup)
        for method in STRICT:
            errors[method].append(H.pose_error(solutions[method].X, X_true))
        chosen = H.choose(solutions)            # uses no truth
        rot_deg, tr = H.pose_error(solutions[chosen].X, X_true)
        assert rot_deg < 0.2 and tr < 0.004, (seed, chosen, rot_deg, tr)
    for method, e in errors.items():
        rot, tr = np.array(e).T
        within = int(np.sum((rot < 0.2) & (tr < 0.002)))
        assert within >= 18, (method, within, rot.max(), tr.max())
        assert np.median(rot) < 0.12 and np.median(tr) < 0.0012, (method, np.median(rot), np.median(tr))


def test_views_at_one_distance_break_the_simultaneous_linear_methods():
    """All views looking at the target centre from 0.4 m: p_CT is constant, Andreff's and
    Li's linear systems lose their scale and the translation is wrong by decimetres even
    without noise, while Tsai is exact; target_position_spread flags the set."""
    rng = np.random.default_rng(2)
    X_BF, X_CT = eye_in_hand_data(rng, 10, vary_distance=False)
    assert H.target_position_spread(X_CT) < 1e-9
    assert H.pose_error(H.solve(X_BF, X_CT, "tsai").X, X_FC_TRUE)[1] < 1e-9
    for method in ("andreff", "li"):
        try:
            tr = H.pose_error(H.solve(X_BF, X_CT, method).X, X_FC_TRUE)[1]
        except Exception:          # noqa: BLE001 - OpenCV may also give up on it
            continue
        assert tr > 0.05, method
    X_BF, X_CT = eye_in_hand_data(rng, 10)
    assert H.target_position_spread(X_CT) > 0.03


def test_rotation_spread_closed_form():
    Rz = [RigidTransform(RotationMatrix.MakeZRotation(math.radians(a)), [0, 0, 0]) for a in (0, 10, 30)]
    s = H.rotation_spread(Rz)
    assert s["num_pairs"] == 3
    assert s["max_angle_deg"] == pytest.approx(30.0) and s["min_angle_deg"] == pytest.approx(10.0)
    assert s["median_angle_deg"] == pytest.approx(20.0)
    assert s["axis_spread_deg"] == pytest.approx(0.0, abs=1e-6)         # one axis: degenerate
    assert s["axis_eigenvalues"][1] == pytest.approx(0.0, abs=1e-12)
    Rxz = Rz + [RigidTransform(RotationMatrix.MakeXRotation(0.5), [0, 0, 0])]
    assert H.rotation_spread(Rxz)["axis_spread_deg"] > 45.0


def test_degenerate_single_axis_set_cannot_be_solved():
    """Robot motions all about one axis leave the mount's rotation about it (and its
    translation along it) free: no method finds the truth -- each raises or ends at least
    1 cm or 1 deg off, some with a consistent-looking (zero-scatter) answer, which is why
    the rotation spread is reported."""
    X_BF = [RigidTransform(RotationMatrix.MakeZRotation(math.radians(a)), [0.1 * a / 90, 0, 0.5])
            for a in (0, 20, 45, 70, 90)]
    X_CT = [X_FC_TRUE.inverse() @ X.inverse() @ X_BT_TRUE for X in X_BF]
    assert H.rotation_spread(X_BF)["axis_spread_deg"] < 1e-6
    for method, s in H.solve_all(X_BF, X_CT).items():
        if isinstance(s, str):
            continue
        rot_deg, tr = H.pose_error(s.X, X_FC_TRUE)
        assert rot_deg > 1.0 or tr > 0.01, method


def test_select_diverse_greedy_max_min():
    angles = [0, 10, 20, 30, 40, 50, 60, 70, 80, 90]
    cands = [RotationMatrix.MakeZRotation(math.radians(a)) for a in angles]
    chosen = H.select_diverse(cands, 3)
    assert chosen[:2] == [0, 9] and angles[chosen[2]] in (40, 50)
    assert len(set(H.select_diverse(cands, 10))) == 10
    with pytest.raises(ValueError):
        H.select_diverse(cands, 11)


def test_choose_prefers_the_consistent_estimate():
    rng = np.random.default_rng(3)
    X_BF, X_CT = eye_in_hand_data(rng, 8)
    good = H.solve(X_BF, X_CT, "tsai")
    wrong_X = X_FC_TRUE @ RigidTransform(RotationMatrix.MakeXRotation(0.05), [0.01, 0, 0])
    poses = H.per_pose_target(X_BF, X_CT, wrong_X)
    X_mean = H.target_pose(X_BF, X_CT, wrong_X)
    bad = H.HandEyeSolution("bad", "eye_in_hand", wrong_X, X_mean, 1.0, 0.01)
    assert len(poses) == 8
    assert H.choose({"bad": bad, "tsai": good, "failed": "cv2.error"}) == "tsai"


def test_bad_input():
    rng = np.random.default_rng(4)
    X_BF, X_CT = eye_in_hand_data(rng, 4)
    with pytest.raises(ValueError):
        H.solve(X_BF[:2], X_CT[:2])
    with pytest.raises(ValueError):
        H.solve(X_BF, X_CT[:3])
    with pytest.raises(ValueError):
        H.solve(X_BF, X_CT, "nope")
    with pytest.raises(ValueError):
        H.solve(X_BF, X_CT, "tsai", "eye_on_base")
