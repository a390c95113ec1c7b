"""The image of a sphere as a Feature: its limb's ellipse, finite differences of L (and a
wrong plane that they catch), the closed form on the axis, its rank, closed loops."""
import time

import numpy as np
import pytest
from pydrake.math import RigidTransform

from drake_vs.app import builders, runner
from drake_vs.app.scenario import ScenarioError, load_scenario
from drake_vs.core import se3
from drake_vs.core.feature_task import FeatureTask
from drake_vs.core.features.base import finite_difference_interaction_matrix
from drake_vs.core.features.ellipse import ImageEllipse, ellipse_from_conic
from drake_vs.core.features.image_moments import plane_coefficients, polygon_region_moments
from drake_vs.core.features.sphere import ImageSphere, sphere_limb, sphere_plane
from drake_vs.core.features.three_d import ImagePoints
from drake_vs.core.gain import ConstantGain
from drake_vs.core.task import ServoLaw
from support import scenario_path, servo_to_rest

CENTER, RADIUS = np.array([0.03, -0.02, 0.01]), 0.1
GOAL = se3.pose([0.0, 0.0, 0.75])
SEEDS = range(8)


def _random_pose(rng):
    return se3.pose(rng.uniform([-0.15, -0.15, 0.4], [0.15, 0.15, 1.2]), np.radians(rng.uniform(-30, 30, 3)))


def _fd_errors(seed):
    """(|L - L_fd|, |L_equator - L_fd|, |L_fd|) maxima at a random pose; L_equator: the rows
    of a fixed disc of radius R at the centre facing the camera (plane c / |c|^2)."""
    f = ImageSphere(CENTER, RADIUS)
    X = _random_pose(np.random.default_rng(seed))
    s = f.measure(X)
    L, L_fd = f.interaction_matrix(s, X), finite_difference_interaction_matrix(f, X)
    c = f.center_C(X)
    L_eq = ImageEllipse(c, c, RADIUS).interaction_matrix(s, RigidTransform())
    assert L.shape == L_fd.shape == (5, 6)
    return np.abs(L - L_fd).max(), np.abs(L_eq - L_fd).max(), np.abs(L_fd).max()


@pytest.mark.parametrize("seed", SEEDS)
def test_interaction_matrix_matches_finite_differences_and_a_wrong_plane_does_not(seed):
    err, err_equator, scale = _fd_errors(seed)
    assert err < 1e-8 * scale, err
    # the test can fail: the plane through the centre (not the limb's) is off by ~R^2/|c|^2
    assert err_equator > 1e-3 * scale and err_equator > 1e4 * err, (err, err_equator)


def test_largest_finite_difference_error(capsys):
    """Prints the largest |L - L_fd| over the random poses (the resolve note's figure):
    pytest -q -p no:cacheprovider -s tests/core/features/test_sphere.py -k largest"""
    rows = [_fd_errors(seed) for seed in SEEDS]
    worst = max(r[0] for r in rows)
    with capsys.disabled():
        print(f"\nsphere L vs finite differences, {len(rows)} poses: max abs error {worst:.2e} "
              f"(entries up to {max(r[2] for r in rows):.2f}); equator plane instead: "
              f"min {min(r[1] for r in rows):.2e}, max {max(r[1] for r in rows):.2e}")
    assert worst < 1e-8


@pytest.mark.parametrize("seed", SEEDS[:4])
def test_the_sliding_limb_moves_the_image_as_the_frozen_limb_does(seed):
    """To first order the limb's slide on the sphere does not move the contour: finite
    differences of the sphere equal those of its limb held fixed in O (the !Ellipse circle)."""
    f = ImageSphere(CENTER, RADIUS)
    X = _random_pose(np.random.default_rng(seed))
    centre, normal, r = sphere_limb(f.center_C(X), RADIUS)
    X_OC = X.inverse()
    frozen = ImageEllipse(X_OC.multiply(centre), X_OC.rotation().multiply(normal), r)
    np.testing.assert_allclose(frozen.measure(X), f.measure(X), rtol=1e-10, atol=1e-14)
    L_fd = finite_difference_interaction_matrix(f, X)
    assert np.abs(finite_difference_interaction_matrix(frozen, X) - L_fd).max() < 1e-7 * np.abs(L_fd).max()
    # and the plane the rows use is the limb's: c / (|c|^2 - R^2)
    np.testing.assert_allclose(plane_coefficients(normal, centre), f.plane(X), rtol=1e-12)


@pytest.mark.parametrize("seed", range(4))
def test_image_is_the_tangent_cone_and_the_limb_is_on_the_sphere(seed):
    f = ImageSphere(CENTER, RADIUS)
    X = _random_pose(np.random.default_rng(50 + seed))
    c = f.center_C(X)
    # the cone of rays touching the sphere: (q . c)^2 = (|c|^2 - R^2) |q|^2 (negative inside)
    p0, S = ellipse_from_conic((c @ c - RADIUS ** 2) * np.eye(3) - np.outer(c, c))
    p0_f, S_f = f.ellipse(X)
    np.testing.assert_allclose(p0_f, p0, rtol=1e-10, atol=1e-14)
    np.testing.assert_allclose(S_f, S, rtol=1e-10, atol=1e-14)
    # limb points: on the sphere, their rays tangent to it; their polygon has the ellipse's moments
    centre, normal, r = sphere_limb(c, RADIUS)
    u = np.cross(normal, [1.0, 0.0, 0.0])
    u /= np.linalg.norm(u)
    w = np.cross(normal, u)
    t = np.linspace(0.0, 2 * np.pi, 4000, endpoint=False)[:, None]
    P = centre + r * (np.cos(t) * u + np.sin(t) * w)
    np.testing.assert_allclose(np.linalg.norm(P - c, axis=1), RADIUS, rtol=1e-12)
    np.testing.assert_allclose(np.einsum("ni,ni->n", P - c, P), 0.0, atol=1e-12)
    M = polygon_region_moments(P[:, :2] / P[:, 2:3], 2)
    s = f.measure(X)
    np.testing.assert_allclose([M.xg, M.yg], s[:2], atol=1e-7 * np.sqrt(s[2]))
    np.testing.assert_allclose([M.n(2, 0), M.n(1, 1), M.n(0, 2)], s[2:], rtol=1e-5, atol=1e-6 * s[2])


@pytest.mark.parametrize("Z, R", [(0.75, 0.1), (0.3, 0.2), (2.0, 0.05)])
def test_sphere_on_the_optical_axis(Z, R):
    """xg = yg = n11 = 0, n20 = n02 = rho^2 / 4, rho = tan(asin(R / Z)) = R / sqrt(Z^2 - R^2)."""
    f = ImageSphere([0.0, 0.0, 0.0], R)
    rho = R / np.sqrt(Z * Z - R * R)
    assert rho == pytest.approx(np.tan(np.arcsin(R / Z)), rel=1e-14)
    for turn in ([0, 0, 0], [0, 0, 40], [25, -10, 70]):      # any turn about the centre: same image
        X = se3.pose([0.0, 0.0, Z]) @ se3.pose([0.0, 0.0, 0.0], np.radians(turn))
        np.testing.assert_allclose(f.measure(X), [0.0, 0.0, rho * rho / 4, 0.0, rho * rho / 4],
                                   rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(f.plane(se3.pose([0.0, 0.0, Z])), [0.0, 0.0, Z / (Z * Z - R * R)], rtol=1e-14)
    assert sphere_plane([0.0, 0.0, Z], R) == pytest.approx((0.0, 0.0, Z / (Z * Z - R * R)))


@pytest.mark.parametrize("seed", SEEDS)
def test_five_rows_of_rank_three_whose_kernel_is_the_turns_about_the_centre(seed):
    f = ImageSphere(CENTER, RADIUS)
    X = _random_pose(np.random.default_rng(seed))
    L = f.interaction_matrix(f.measure(X), X)
    sv = np.linalg.svd(L, compute_uv=False)
    assert sv[2] > 1e-4 * sv[0] and sv[3] < 1e-12 * sv[0], sv / sv[0]
    # the camera turning about the sphere's centre c (c fixed in C: -v - w x c = 0): twist (c x w, w)
    c = f.center_C(X)
    for w in np.eye(3):
        np.testing.assert_allclose(L @ np.concatenate([np.cross(c, w), w]), 0.0, atol=1e-12)


def test_rejects_a_sphere_not_wholly_in_front():
    f = ImageSphere([0.0, 0.0, 0.0], 0.1)
    for z in (-1.0, 0.05, 0.1):
        with pytest.raises(ValueError, match="in front"):
            f.measure(se3.pose([0.0, 0.0, z]))
    with pytest.raises(ValueError):
        ImageSphere([0.0, 0.0, 0.0], 0.0)
    with pytest.raises(ValueError):
        ImageSphere([0.0, np.nan, 0.0], 0.1)


def _servo(task, X, steps=2000, T=0.04, tol=1e-7):
    return servo_to_rest(task, X, steps, T, tol)


X0 = se3.pose([0.08, -0.04, 1.0], np.radians([10.0, -10.0, 30.0]))


def test_sphere_alone_brings_its_centre_to_the_goal_and_no_more():
    f = ImageSphere(CENTER, RADIUS)
    task = FeatureTask([f], X_CdO=GOAL, law=ServoLaw(gain=ConstantGain(0.5)))
    X, steps, out = _servo(task, X0)
    assert out.details["rank"] == 3
    assert np.linalg.norm(out.error) < 1e-7 and steps < 2000
    np.testing.assert_allclose(X.multiply(CENTER), GOAL.multiply(CENTER), atol=1e-5)
    assert se3.pose_error(X, GOAL)[1] > 0.1          # the orientation about the centre is free


MARKS = CENTER + RADIUS * np.array([[0.6, 0.0, -0.8], [0.0, 0.6, -0.8]])


@pytest.mark.parametrize("marks, rank", [(MARKS[:1], 5), (MARKS, 6)])
def test_marks_on_the_sphere_fix_the_turns(marks, rank):
    task = FeatureTask([ImageSphere(CENTER, RADIUS), ImagePoints(marks)], X_CdO=GOAL,
                       law=ServoLaw(gain=ConstantGain(0.5)))
    X, steps, out = _servo(task, X0)
    assert out.details["rank"] == rank and np.linalg.norm(out.error) < 1e-7
    dt, dr = se3.pose_error(X, GOAL)
    if rank == 6:
        assert dt < 1e-5 and dr < 1e-5
    else:                                             # the centre and the mark are where they were
        np.testing.assert_allclose(X.multiply(marks[0]), GOAL.multiply(marks[0]), atol=1e-5)


def test_the_shipped_scenario_converges_in_the_free_flying_diagram():
    sc = load_scenario(scenario_path("ibvs_sphere.yaml"))
    task = builders.make_scheme(sc)
    assert [f.name for f in task.features] == ["sphere", "points"] and task.size == 9
    t0 = time.perf_counter()
    r = runner.run(scenario=sc)
    elapsed = time.perf_counter() - t0
    assert r.summary["converged"] and r.summary["final_position_error"] < 1e-3, r.summary["message"]
    assert r.summary["task_rank_min"] == 6
    sc.servo.scheme.features = sc.servo.scheme.features[:1]
    assert builders.make_scheme(sc).terms(X_CO=builders.make_pose(sc.initial)).details["rank"] == 3
    assert elapsed < 10.0, elapsed


def test_the_block_refuses_a_ball_it_cannot_render_and_bad_vectors():
    with pytest.raises(ScenarioError, match=r"servo.scheme.features\[0\]"):
        load_scenario(scenario_path("ibvs_sphere.yaml"),
                      overrides=["servo.scheme=!Features {features: [!Sphere {center: [0, 0]}]}"])
    with pytest.raises(ScenarioError, match=r"servo.scheme.features\[0\].radius"):
        load_scenario(scenario_path("ibvs_sphere.yaml"),
                      overrides=["servo.scheme=!Features {features: [!Sphere {radius: 0}]}"])
    # measured on the image it is a ball over target.plate: one is needed, the ball wholly
    # on one side of it (the default centre at O cuts the plate)
    with pytest.raises(ScenarioError, match=r"servo.scheme.features\[0\].center: .* at least its radius"):
        load_scenario(scenario_path("ibvs_sphere.yaml"),
                      overrides=["servo.scheme=!Features {measure: image, features: [!Sphere {}]}"])
    with pytest.raises(ScenarioError, match="give target.plate"):
        load_scenario(scenario_path("ibvs_sphere.yaml"), overrides=[
            "servo.scheme=!Features {measure: image, features: [!Sphere {center: [0, 0, -0.1]}]}"])
