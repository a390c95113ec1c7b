"""Discrete moments of image points (Tahri & Chaumette 2005, point-based case) as a Feature:
exact sums, a repeated point counting twice, finite differences of L row by row (and the
region rows, which they catch), the plane's closed-form rows, a fronto-parallel square,
alpha over a full turn, the block's refusals, the shipped scenario."""
import math

import numpy as np
import pytest

from drake_vs.app import builders, runner
from drake_vs.app.scenario import ScenarioError, load_scenario
from drake_vs.core import se3
from drake_vs.core.feature_task import FeatureTask
from drake_vs.core.features.base import finite_difference_interaction_matrix, wrap_angle
from drake_vs.core.features.image_moments import (centred_moment_interaction_row, centroid_interaction_rows,
                                                  plane_coefficients, raw_moment_interaction_row)
from drake_vs.core.features.point_moments import (
    PointMomentFeatures, discrete_moments, discrete_raw_moment_interaction_row, moment_gradient,
    point_moment_features, point_moment_interaction_matrix, point_moment_rows)
from drake_vs.core.gain import ConstantGain
from drake_vs.core.task import ServoLaw
from support import scenario_path, servo_to_rest

#: a non-symmetric planar pentagon's vertices (m), z = 0 in O
PENTAGON = np.array([[-0.08, -0.06, 0.0], [0.1, -0.07, 0.0], [0.06, 0.05, 0.0], [-0.02, 0.09, 0.0],
                     [-0.09, 0.02, 0.0]])
#: six points not on one plane
CLOUD = np.array([[-0.08, -0.06, 0.02], [0.1, -0.07, -0.03], [0.06, 0.05, 0.05], [-0.02, 0.09, -0.04],
                  [-0.09, 0.02, 0.0], [0.03, -0.01, 0.07]])
SQUARE = np.array([[-0.1, -0.1, 0.0], [0.1, -0.1, 0.0], [0.1, 0.1, 0.0], [-0.1, 0.1, 0.0]])
GOAL = se3.pose([0.0, 0.0, 0.75])
SEEDS = range(8)
ROWS = PointMomentFeatures.row_names


def _random_pose(rng):
    return se3.pose(rng.uniform([-0.1, -0.1, 0.5], [0.1, 0.1, 1.2]), np.radians(rng.uniform(-30, 30, 3)))


def _image(P, X):
    p = X.multiply(np.asarray(P).T).T
    return p[:, :2] / p[:, 2:3], p[:, 2]


def _region_rows(f, X):
    """The wrong variant: Chaumette's *region* rows (image_moments) applied to the point sums
    (mu00 = N, n_ij = mu_ij / N) on the plane of the points -- what a port of the dense
    moments would do."""
    xy, _ = _image(f.points_O, X)
    M = discrete_moments(xy, 3)
    A, B, C = plane_coefficients(X.rotation().multiply([0.0, 0.0, 1.0]), X.multiply(f.points_O[0]))
    mu, xg, yg, N = M.mu.copy(), M.xg, M.yg, M.m[0, 0]
    L20, L11, L02 = (centred_moment_interaction_row(i, j, mu, xg, yg, A, B, C) for i, j in ((2, 0), (1, 1), (0, 2)))
    Lg = centroid_interaction_rows(xg, yg, mu[2, 0] / N, mu[1, 1] / N, mu[0, 2] / N, A, B, C)
    a = M.area
    an = f.Z_star * math.sqrt(f.a_star / a)
    L_an = -an * (L20 + L02) / (2 * a)
    d = mu[2, 0] - mu[0, 2]
    L_alpha = (d * L11 - mu[1, 1] * (L20 - L02)) / (d * d + 4 * mu[1, 1] ** 2)
    return np.vstack([an * Lg[0] + xg * L_an, an * Lg[1] + yg * L_an, L_an, L_alpha])


def _fd_row_errors(P, seed, wrong=False):
    """Per row: (max |L - L_fd|, max |L_fd|) at a random pose (``wrong``: the region rows)."""
    f = PointMomentFeatures(P, GOAL)
    X = _random_pose(np.random.default_rng(seed))
    L = _region_rows(f, X) if wrong else f.interaction_matrix(f.measure(X), X)
    L_fd = finite_difference_interaction_matrix(f, X)
    assert L.shape == L_fd.shape == (4, 6)
    return np.abs(L - L_fd).max(axis=1), np.abs(L_fd).max(axis=1)


# --- the moments -------------------------------------------------------------------------
def test_discrete_moments_are_the_sums():
    xy = np.array([[0.1, -0.2], [0.3, 0.05], [-0.15, 0.2]])
    M = discrete_moments(xy, 4)
    x, y = xy.T
    for i in range(5):
        for j in range(5 - i):
            assert M.m[i, j] == pytest.approx(np.sum(x ** i * y ** j), rel=1e-14, abs=1e-16)
            assert M.mu[i, j] == pytest.approx(np.sum((x - x.mean()) ** i * (y - y.mean()) ** j), abs=1e-15)
    assert M.count == 3 and M.mu[0, 0] == 3 and M.mu[1, 0] == 0 and M.mu[0, 1] == 0
    assert (M.xg, M.yg) == pytest.approx((x.mean(), y.mean()))
    assert M.area == pytest.approx(np.sum((x - x.mean()) ** 2 + (y - y.mean()) ** 2))


def test_a_repeated_point_counts_twice():
    xy = np.array([[0.1, -0.2], [0.3, 0.05], [-0.15, 0.2]])
    twice = discrete_moments(xy[[0, 1, 2, 2]], 3)
    w = np.array([1.0, 1.0, 2.0])                     # the weighted sums, point 2 weighing 2
    x, y = xy.T
    xg, yg = (w @ x) / 4, (w @ y) / 4
    for i in range(4):
        for j in range(4 - i):
            assert twice.m[i, j] == pytest.approx(w @ (x ** i * y ** j), abs=1e-15)
            assert twice.mu[i, j] == pytest.approx(w @ ((x - xg) ** i * (y - yg) ** j), abs=1e-15)
    once = discrete_moments(xy, 3)
    assert twice.count == 4 and abs(twice.xg - once.xg) > 1e-2 and abs(twice.area - once.area) > 1e-3
    # as a feature: the block's repeated index is the same as listing the point twice ...
    sc = load_scenario(scenario_path("ibvs_point_moments.yaml"),
                       overrides=["servo.scheme=!Features {features: [!PointMoments {indices: [0, 1, 2, 0]}]}"])
    (f,) = builders.make_scheme(sc).features
    np.testing.assert_array_equal(f.points_O, SQUARE[[0, 1, 2, 0]])
    X = se3.pose([0.02, 0.01, 0.8], np.radians([5.0, -4.0, 20.0]))
    g = PointMomentFeatures(SQUARE[[0, 1, 2, 0]], GOAL)
    np.testing.assert_allclose(f.measure(X), g.measure(X), rtol=1e-14)
    # ... and not the same as listing it once
    once_f = PointMomentFeatures(SQUARE[:3], GOAL, full_turn=False)      # (symmetric: modulo pi)
    assert np.abs(f.measure(X)[:3] - once_f.measure(X)[:3]).max() > 1e-2
    # the square's four corners are isotropic (alpha undefined); a doubled corner is not
    with pytest.raises(ValueError, match="isotropic"):
        PointMomentFeatures(SQUARE, GOAL)
    PointMomentFeatures(SQUARE[[0, 1, 2, 3, 0]], GOAL)


def test_moment_gradients_match_finite_differences():
    rng = np.random.default_rng(3)
    xy = rng.uniform(-0.3, 0.3, (6, 2))
    h = 1e-7
    for centred in (False, True):
        M = (lambda p: discrete_moments(p, 4).mu) if centred else (lambda p: discrete_moments(p, 4).m)
        for (i, j) in [(1, 0), (0, 1), (2, 0), (1, 1), (0, 2), (3, 0), (2, 1), (1, 2), (0, 3), (2, 2)]:
            g = moment_gradient(xy, i, j, centred)
            for k in range(6):
                for c in range(2):
                    dp, dm = xy.copy(), xy.copy()
                    dp[k, c] += h
                    dm[k, c] -= h
                    assert g[k, c] == pytest.approx((M(dp)[i, j] - M(dm)[i, j]) / (2 * h), abs=1e-7)


# --- finite differences of L --------------------------------------------------------------
@pytest.mark.parametrize("points", ["pentagon", "cloud"])
@pytest.mark.parametrize("seed", SEEDS)
def test_interaction_matrix_matches_finite_differences_row_by_row(points, seed):
    P = PENTAGON if points == "pentagon" else CLOUD
    err, scale = _fd_row_errors(P, seed)
    assert np.all(err < 1e-8 * max(1.0, scale.max())), dict(zip(ROWS, err))


@pytest.mark.parametrize("seed", SEEDS)
def test_the_region_rows_are_caught_in_every_row(seed):
    """The test can fail: the dense-region rows on the point sums are off in each row."""
    err, scale = _fd_row_errors(PENTAGON, seed)
    wrong, _ = _fd_row_errors(PENTAGON, seed, wrong=True)
    assert np.all(wrong > 1e-3 * scale) and np.all(wrong > 1e4 * err), (dict(zip(ROWS, wrong)), err)


def test_largest_finite_difference_error(capsys):
    """Prints the largest |L - L_fd| of each row over the random poses (the resolve note's figures):
    pytest -q -p no:cacheprovider -s tests/core/features/test_point_moments.py -k largest"""
    runs = [(_fd_row_errors(P, seed), _fd_row_errors(P, seed, wrong=True)[0])
            for P in (PENTAGON, CLOUD) for seed in SEEDS]
    worst = np.max([r[0][0] for r in runs], axis=0)
    scale = np.max([r[0][1] for r in runs], axis=0)
    wrong = np.min([r[1] for r in runs[:len(SEEDS)]], axis=0)
    with capsys.disabled():
        print(f"\npoint moments L vs finite differences, {len(runs)} poses (pentagon and 6-point cloud):")
        for k, row in enumerate(ROWS):
            print(f"  {row:5s}: max abs error {worst[k]:.2e} (entries up to {scale[k]:.2f}); "
                  f"region rows instead: min error {wrong[k]:.2e}")
    assert np.all(worst < 1e-8)


def test_plane_rows_in_moments_equal_the_chain_rule_and_the_region_rows_do_not():
    X = se3.pose([0.05, -0.03, 0.9], np.radians([20.0, -15.0, 30.0]))
    xy, Z = _image(PENTAGON, X)
    A, B, C = plane_coefficients(X.rotation().multiply([0.0, 0.0, 1.0]), X.multiply(PENTAGON[0]))
    np.testing.assert_allclose(1.0 / Z, A * xy[:, 0] + B * xy[:, 1] + C, rtol=1e-12)
    m = discrete_moments(xy, 5).m
    for (i, j) in [(0, 0), (1, 0), (0, 1), (2, 0), (1, 1), (0, 2), (3, 0), (2, 1), (1, 2), (0, 3), (2, 2)]:
        chain = point_moment_rows(xy, Z, i, j, centred=False)
        np.testing.assert_allclose(discrete_raw_moment_interaction_row(i, j, m, A, B, C), chain,
                                   atol=1e-13 * max(1.0, np.abs(chain).max()))
        assert np.abs(raw_moment_interaction_row(i, j, m, A, B, C) - chain).max() > 1e-3 * np.abs(m[i, j])
    np.testing.assert_allclose(discrete_raw_moment_interaction_row(0, 0, m, A, B, C), 0.0)   # N is constant


# --- closed forms ---------------------------------------------------------------------------
@pytest.mark.parametrize("Z, l, Zg", [(0.8, 0.2, 0.5), (1.5, 0.1, 0.75)])
def test_fronto_parallel_square_centred_on_the_axis(Z, l, Zg):
    """Corners (+-l/2Z, +-l/2Z): xg = yg = 0, mu20 = mu02 = l^2/Z^2, mu11 = 0, a = 2 l^2/Z^2,
    an = Z, xn = yn = 0; alpha undefined; L_xn = [-1, 0, 0, 0, -(Z + l^2/4Z), 0],
    L_yn = [0, -1, 0, Z + l^2/4Z, 0, 0], L_an = [0, 0, -1, 0, 0, 0]."""
    P = SQUARE * (l / 0.2)
    xy, depths = _image(P, se3.pose([0.0, 0.0, Z]))
    M = discrete_moments(xy)
    assert (M.xg, M.yg, M.mu[1, 1]) == pytest.approx((0.0, 0.0, 0.0), abs=1e-15)
    assert M.mu[2, 0] == pytest.approx(l * l / Z ** 2, rel=1e-13) and M.mu[0, 2] == pytest.approx(M.mu[2, 0])
    assert M.area == pytest.approx(2 * l * l / Z ** 2, rel=1e-13)
    a_star = discrete_moments(_image(P, se3.pose([0.0, 0.0, Zg]))[0]).area
    assert a_star == pytest.approx(2 * l * l / Zg ** 2, rel=1e-13)
    s = point_moment_features(M, a_star, Zg, full_turn=False)
    np.testing.assert_allclose(s[:3], [0.0, 0.0, Z], atol=1e-14)
    k = Z + l * l / (4 * Z)
    np.testing.assert_allclose(point_moment_interaction_matrix(xy, depths, a_star, Zg, with_alpha=False),
                               [[-1, 0, 0, 0, -k, 0], [0, -1, 0, k, 0, 0], [0, 0, -1, 0, 0, 0]], atol=1e-13)
    with pytest.raises(ValueError, match="isotropic"):
        point_moment_interaction_matrix(xy, depths, a_star, Zg)


@pytest.mark.parametrize("turn_deg", [0.0, 35.0, -70.0, 120.0, 179.0, -150.0])
def test_alpha_follows_a_turn_about_the_optical_axis_over_a_full_turn(turn_deg):
    """A rectangle-like set along x (alpha = 0) seen by a camera turned by phi about its axis:
    the image turns by -phi, alpha = wrap(-phi) over (-pi, pi] (full turn) and modulo pi
    without; an unchanged, (xn, yn) turned with the image."""
    P = np.array([[-0.12, -0.04, 0.0], [0.12, -0.04, 0.0], [0.12, 0.04, 0.0], [-0.12, 0.04, 0.0],
                  [-0.12, 0.0, 0.0]])             # a fifth point: the skewness along +x is positive
    f = PointMomentFeatures(P, GOAL)
    g = PointMomentFeatures(P, GOAL, full_turn=False)
    phi = math.radians(turn_deg)
    X = se3.pose([0.0, 0.0, 0.0], [0.0, 0.0, -phi]) @ GOAL       # the camera turned by +phi
    assert f.measure(GOAL)[3] == pytest.approx(0.0, abs=1e-14)
    s = f.measure(X)
    assert s[3] == pytest.approx(float(wrap_angle(-phi)), abs=1e-12)
    assert g.measure(X)[3] == pytest.approx(0.5 * float(wrap_angle(-2 * phi)), abs=1e-12)
    s0 = f.measure(GOAL)                               # (xn, yn) turn with the image, an stays
    c, sn = math.cos(-phi), math.sin(-phi)
    np.testing.assert_allclose(s[:3], [c * s0[0] - sn * s0[1], sn * s0[0] + c * s0[1], s0[2]], atol=1e-12)
    assert f.error(s, f.measure(GOAL))[3] == pytest.approx(float(wrap_angle(-phi)), abs=1e-12)


@pytest.mark.parametrize("seed", SEEDS[:4])
def test_decoupling_at_a_parallel_pose_and_alpha_wz(seed):
    rng = np.random.default_rng(seed)
    f = PointMomentFeatures(PENTAGON, GOAL)
    X = se3.pose(rng.uniform([-0.1, -0.1, 0.5], [0.1, 0.1, 1.2]), [0.0, 0.0, rng.uniform(-3, 3)])
    L = f.interaction_matrix(f.measure(X), X)
    np.testing.assert_allclose(L[:3, :3], -np.eye(3), atol=1e-12)
    np.testing.assert_allclose(L[3, :3], 0.0, atol=1e-12)
    Xt = _random_pose(rng)                              # tilted: alpha's wz entry is still -1
    assert f.interaction_matrix(f.measure(Xt), Xt)[3, 5] == pytest.approx(-1.0, abs=1e-12)
    # Z* is the plane's depth on the mean point's ray at the goal (harmonic mean of the depths)
    Xg = se3.pose([0.03, -0.02, 0.8], np.radians([15.0, -10.0, 0.0]))
    h = PointMomentFeatures(PENTAGON, Xg)
    xy, Z = _image(PENTAGON, Xg)
    A, B, C = plane_coefficients(Xg.rotation().multiply([0.0, 0.0, 1.0]), Xg.multiply(PENTAGON[0]))
    assert h.Z_star == pytest.approx(1.0 / (A * xy[:, 0].mean() + B * xy[:, 1].mean() + C), rel=1e-12)


def test_the_feature_refuses_what_it_cannot_define():
    rect = SQUARE * [1.5, 1.0, 1.0]
    with pytest.raises(ValueError, match="full_turn: false"):
        PointMomentFeatures(rect, GOAL)                 # symmetric: alpha only modulo pi
    PointMomentFeatures(rect, GOAL, full_turn=False)
    with pytest.raises(ValueError, match="coincide"):
        PointMomentFeatures(SQUARE[[0, 0]], GOAL)
    with pytest.raises(ValueError, match="N >= 2"):
        PointMomentFeatures(SQUARE[:1], GOAL)
    with pytest.raises(ValueError, match="behind"):
        PointMomentFeatures(PENTAGON, GOAL).measure(se3.pose([0.0, 0.0, -0.5]))


# --- the block and the shipped scenario ----------------------------------------------------------
def _load(features, measure=""):
    m = f"measure: {measure}, " if measure else ""
    return load_scenario(scenario_path("ibvs_point_moments.yaml"),
                         overrides=[f"servo.scheme=!Features {{{m}features: [{features}]}}"])


def test_the_block_refuses_bad_keys_naming_them():
    key = r"servo.scheme.features\[0\]"
    for block, match in [("!PointMoments {indices: [0, 9]}", key + r".indices"),
                         ("!PointMoments {indices: [0]}", key + r".indices"),
                         ("!PointMoments {indices: [0, -1]}", key + r".indices"),
                         ("!PointMoments {points: [[0, 0, 0], [1, 0]]}", key + r".points"),
                         ("!PointMoments {points: [[0, 0, 0], [1000, 0, 0]]}", key + r".points"),
                         ("!PointMoments {indices: [0, 1], points: [[0, 0, 0], [1, 0, 0]]}", key + ": give"),
                         ("!PointMoments {weight: 0}", key + r".weight"),
                         ("!PointMoments {}", key + ": the points' second-order moments are isotropic")]:
        with pytest.raises(ScenarioError, match=match):
            builders.make_scheme(_load(block))
    # free-flying, measured on the image, the points would be their projections: refused
    with pytest.raises(ScenarioError, match="this task has none"):
        _load("!PointMoments {indices: [0, 1, 2, 3, 0]}", measure="image")
    f = _load("!PointMoments {indices: [0, 1, 2, 3, 0]}").servo.scheme.features[0]
    assert f.printed_shape("k") is None and not f.printed


def _servo(task, X, steps=2000, T=0.04, tol=1e-7):
    return servo_to_rest(task, X, steps, T, tol)


def test_the_four_rows_alone_have_rank_four_and_reach_their_zero():
    X0 = se3.pose([0.05, -0.04, 0.9], np.radians([8.0, -6.0, 150.0]))
    f = PointMomentFeatures(SQUARE[[0, 1, 2, 3, 0]], GOAL)
    task = FeatureTask([f], X_CdO=GOAL, law=ServoLaw(gain=ConstantGain(0.5)))
    X, steps, out = _servo(task, X0)
    assert out.details["rank"] == 4 and np.linalg.norm(out.error) < 1e-7 and steps < 2000


def test_the_shipped_scenario_converges_in_the_free_flying_diagram():
    sc = load_scenario(scenario_path("ibvs_point_moments.yaml"))
    task = builders.make_scheme(sc)
    assert [f.name for f in task.features] == ["point_moments", "theta_u"] and task.size == 7
    r = runner.run(scenario=sc)
    assert r.summary["converged"] and r.summary["final_position_error"] < 1e-3, r.summary["message"]
    assert r.summary["task_rank_min"] == 6


def test_measured_on_the_robot_from_the_detected_corners():
    # the tag's detected corners (0, 0, 1, 2: a repeated corner counts twice, so the set is
    # not the square's isotropic one) at the goal view against the pose's values
    from drake_vs.app.scenario import load_scenario
    from drake_vs.diagrams.eye_in_hand import MeasureDesiredFeatures
    from drake_vs.perception.feature_measurement import PointMomentsMeasurement, measurement_for
    sc = load_scenario(scenario_path("eye_in_hand_mixed.yaml"), overrides=[
        "servo.scheme.features=[!PointMoments {indices: [0, 0, 1, 2]}, !ThetaU {}]", "target.plate=null"])
    sc.platform.meshcat = False
    setup, spec = builders.make_eye_in_hand_setup(sc), builders.make_servo_config(sc)
    f = spec.tasks[0].features[0]
    assert isinstance(measurement_for(f), PointMomentsMeasurement)
    s = MeasureDesiredFeatures(setup, spec, sc.goal.q)
    X_CO = builders.camera_pose_at(sc, sc.goal.q).inverse() @ builders.make_pose(sc.target.X_WO)
    F = sc.camera.fx
    err = np.abs(s[:4] - f.measure(X_CO))
    assert np.all(err[:3] * F / f.Z_star < 0.05) and err[3] < math.radians(0.05), err
