"""Image moments of polygons and binary images, Chaumette's rows and Tahri & Chaumette's
moment features: exact values, finite differences, decoupling, invariance, closed loop."""
import math
import types

import cv2
import numpy as np
import pytest

from drake_vs.core import se3
from drake_vs.core.camera import CameraIntrinsics
from drake_vs.core.feature_task import FeatureTask
from drake_vs.core.features.base import finite_difference_interaction_matrix, wrap_angle
from drake_vs.core.features.image_moments import (
    PIXEL_MODELS, MomentFeatures, Moments, binary_image_moments, weighted_image_moments, centred_moment_interaction_row, invariants_px_py,
    invariants_sx_sy, plane_coefficients, polygon_raw_moments, polygon_region_moments, principal_angle,
    raw_from_centred, raw_moment_interaction_row)
from drake_vs.core.features.moments import polygon_moments
from drake_vs.core.features.three_d import ImagePoints
from drake_vs.core.gain import ConstantGain
from drake_vs.core.task import ServoLaw

#: a non-symmetric planar pentagon (m) on the plane z = 0 of O
POLY = np.array([[-0.08, -0.06, 0.0], [0.1, -0.07, 0.0], [0.06, 0.05, 0.0], [-0.02, 0.09, 0.0],
                 [-0.09, 0.02, 0.0]])
GOAL = se3.pose([0.0, 0.0, 0.75])


def _random_pose(rng):
    return se3.pose(rng.uniform([-0.1, -0.1, 0.6], [0.1, 0.1, 1.2]), np.radians(rng.uniform(-25, 25, 3)))


def _fd(fun, X_CO, h=1e-6):
    """d fun(X_CO)/dt under each unit camera twist (central differences), (m, 6)."""
    cols = []
    for k in range(6):
        e = np.zeros(6)
        e[k] = 1.0
        cols.append((np.atleast_1d(fun(se3.se3_exp(e, h).inverse() @ X_CO))
                     - np.atleast_1d(fun(se3.se3_exp(e, -h).inverse() @ X_CO))) / (2 * h))
    return np.column_stack(cols)


def _rel_err_rows(L, L_fd):
    return np.abs(L - L_fd).max(axis=1) / np.abs(L_fd).max(axis=1)


# --- moments of polygons -----------------------------------------------------------
def test_polygon_raw_moments_exact_shapes():
    tri = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]])     # m_pq = p! q! / (p + q + 2)!
    m = polygon_raw_moments(tri, 5)
    x0, x1, y0, y1 = -0.3, 0.5, 0.2, 0.9                        # rectangle, closed form
    rect = np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]])
    mr = polygon_raw_moments(rect, 5)
    for p in range(6):
        for q in range(6 - p):
            want = math.factorial(p) * math.factorial(q) / math.factorial(p + q + 2)
            assert m[p, q] == pytest.approx(want, rel=1e-12)
            want = (x1 ** (p + 1) - x0 ** (p + 1)) * (y1 ** (q + 1) - y0 ** (q + 1)) / ((p + 1) * (q + 1))
            assert mr[p, q] == pytest.approx(want, rel=1e-12, abs=1e-15)
    # the other orientation: signed moments flip, the region's do not
    np.testing.assert_allclose(polygon_raw_moments(tri[::-1], 4), -polygon_raw_moments(tri, 4))
    np.testing.assert_allclose(polygon_region_moments(tri[::-1]).mu, polygon_region_moments(tri).mu)


def test_polygon_moments_agree_with_moments_module_and_cv2():
    xy = POLY[:, :2] * 3 + [0.05, -0.02]
    M = polygon_region_moments(xy, 4)
    old = polygon_moments(xy)
    for k in ["a", "xg", "yg"]:
        assert getattr(M, k) == pytest.approx(old[k], rel=1e-12)
    for (i, j) in [(2, 0), (1, 1), (0, 2)]:
        assert M.mu[i, j] == pytest.approx(old[f"mu{i}{j}"], rel=1e-10)
    # cv2.moments of a contour (Green's theorem too, to order 3), scaled to avoid float32 loss
    k = 1000.0
    cm = cv2.moments((xy * k).astype(np.float32).reshape(-1, 1, 2))
    for (i, j) in [(2, 0), (1, 1), (0, 2), (3, 0), (2, 1), (1, 2), (0, 3)]:
        assert M.mu[i, j] * k ** (i + j + 2) == pytest.approx(cm[f"mu{i}{j}"], rel=1e-4,
                                                              abs=1e-4 * abs(cm["mu20"]) * k)
    # raw from centred reproduces the raw moments
    np.testing.assert_allclose(raw_from_centred(M.a, M.xg, M.yg, M.mu), M.m, rtol=1e-10, atol=1e-16)


def test_binary_image_moments_match_the_polygon_within_rasterisation():
    cam = CameraIntrinsics(width=800, height=600, fx=900.0, fy=850.0, cx=403.5, cy=297.0)
    X = se3.pose([0.02, -0.01, 0.5], np.radians([12.0, -8.0, 25.0]))
    p = X.multiply(POLY.T).T
    xy = p[:, :2] / p[:, 2:3]
    uv = cam.unnormalize(xy)
    shift = 8                                                    # sub-pixel vertices
    mask = np.zeros((cam.height, cam.width), np.uint8)
    cv2.fillPoly(mask, [np.round(uv * 2 ** shift).astype(np.int32)], 1, lineType=cv2.LINE_8, shift=shift)
    B = binary_image_moments(mask, cam.fx, cam.fy, cam.cx, cam.cy)
    P = polygon_region_moments(xy, 3)
    size = math.sqrt(P.a)                                        # the region's length scale
    assert B.a == pytest.approx(P.a, rel=1e-2)
    assert abs(B.xg - P.xg) < 0.3 / cam.fx and abs(B.yg - P.yg) < 0.3 / cam.fy
    for (i, j) in [(2, 0), (1, 1), (0, 2), (3, 0), (2, 1), (1, 2), (0, 3)]:
        assert abs(B.n(i, j) - P.n(i, j)) < 1.5e-2 * size ** (i + j)
    np.testing.assert_allclose(B.m[:2, :2], P.m[:2, :2], rtol=2e-2, atol=1e-2 * P.a * size)


# --- pixel models and the moments of order 4 ----------------------------------------------
def test_one_pixel_moments_in_closed_form():
    # a unit square centred on its pixel: int t^2 = 1/12, int t^4 = 1/80, int t^2 s^2 = 1/144;
    # a point: all zero
    w = np.zeros((5, 5))
    w[2, 3] = 1.0
    sq = binary_image_moments(w, 1.0, 1.0, 0.0, 0.0, order=4)
    pt = binary_image_moments(w, 1.0, 1.0, 0.0, 0.0, order=4, pixel="point")
    assert (sq.xg, sq.yg, sq.a) == (3.0, 2.0, 1.0) and (pt.xg, pt.yg, pt.a) == (3.0, 2.0, 1.0)
    expected = {(2, 0): 1 / 12, (0, 2): 1 / 12, (1, 1): 0.0, (4, 0): 1 / 80, (0, 4): 1 / 80, (2, 2): 1 / 144,
                (3, 1): 0.0, (1, 3): 0.0, (3, 0): 0.0, (2, 1): 0.0}
    for (i, j), v in expected.items():
        assert sq.mu[i, j] == pytest.approx(v, abs=1e-15), (i, j)
        assert pt.mu[i, j] == pytest.approx(0.0, abs=1e-15), (i, j)


def test_point_model_is_cv2s_sums_and_square_adds_a_twelfth():
    rng = np.random.default_rng(3)
    w = np.zeros((40, 50))
    w[8:30, 10:41] = rng.uniform(0.2, 1.0, (22, 31))
    M = cv2.moments(w, binaryImage=False)
    fx, fy, cx, cy = 500.0, 450.0, 24.5, 19.5
    pt = weighted_image_moments(w, fx, fy, cx, cy, pixel="point")
    sq = weighted_image_moments(w, fx, fy, cx, cy)
    a = M["m00"]
    assert pt.mu[2, 0] * fx ** 3 * fy == pytest.approx(M["mu20"], rel=1e-12)
    assert pt.mu[0, 2] * fx * fy ** 3 == pytest.approx(M["mu02"], rel=1e-12)
    assert sq.mu[2, 0] * fx ** 3 * fy == pytest.approx(M["mu20"] + a / 12, rel=1e-12)
    assert sq.mu[0, 2] * fx * fy ** 3 == pytest.approx(M["mu02"] + a / 12, rel=1e-12)
    for (i, j) in [(1, 1), (3, 0), (2, 1), (1, 2), (0, 3)]:
        assert sq.mu[i, j] == pytest.approx(pt.mu[i, j], rel=1e-12, abs=1e-300)
    with pytest.raises(ValueError, match="pixel: one of square, point"):
        weighted_image_moments(w, fx, fy, cx, cy, pixel="disc")
    with pytest.raises(ValueError, match="order 3 or 4"):
        weighted_image_moments(w, fx, fy, cx, cy, order=5)
    assert PIXEL_MODELS == ("square", "point")


def test_square_pixels_are_the_exact_moments_of_the_union_of_squares():
    # a random binary region: with every pixel a unit square, its moments up to order 4 are
    # those of the union of the pixels' squares -- each square a polygon, its moments by
    # Green's theorem (polygon_raw_moments), summed
    rng = np.random.default_rng(11)
    mask = (rng.uniform(size=(9, 12)) < 0.4).astype(np.uint8)
    fx, fy, cx, cy = 7.0, 5.0, 4.2, 3.9
    W = binary_image_moments(mask, fx, fy, cx, cy, order=4)
    m = np.zeros((5, 5))
    for v, u in zip(*np.nonzero(mask)):
        sq = np.array([[u - 0.5, v - 0.5], [u + 0.5, v - 0.5], [u + 0.5, v + 0.5], [u - 0.5, v + 0.5]])
        m += polygon_region_moments((sq - [cx, cy]) / [fx, fy], 4).m
    np.testing.assert_allclose(W.m, m, rtol=1e-9, atol=1e-12 * np.abs(m).max())
    pt = binary_image_moments(mask, fx, fy, cx, cy, order=4, pixel="point")
    assert not np.allclose(pt.m, m, rtol=1e-3)                 # the point model is another one


def test_order_four_moments_of_an_area_sampled_polygon_match_the_exact_ones():
    # a region about 150 px across, each pixel's coverage by the polygon (an 8x
    # supersampled fill reduced by area): its moments of order 4 are within 0.5 % of the
    # polygon's exact ones (the fill's rasterisation; at this size the two pixel models
    # differ by about 1 / (12 sigma^2) ~ 1e-4)
    cam = CameraIntrinsics(width=400, height=300, fx=500.0, fy=500.0, cx=199.5, cy=149.5)
    X = se3.pose([0.01, -0.005, 0.5], np.radians([10.0, -6.0, 20.0]))
    p = X.multiply(POLY.T).T
    xy = p[:, :2] / p[:, 2:3]
    k = 8
    uv = cam.unnormalize(xy)
    fine = np.zeros((cam.height * k, cam.width * k), np.uint8)
    cv2.fillPoly(fine, [np.round((k * uv + (k - 1) / 2) * 256).astype(np.int32)], 255, lineType=cv2.LINE_8, shift=8)
    w = cv2.resize(fine, (cam.width, cam.height), interpolation=cv2.INTER_AREA).astype(float) / 255.0
    P = polygon_region_moments(xy, 4)
    for pixel in PIXEL_MODELS:
        W = weighted_image_moments(w, cam.fx, cam.fy, cam.cx, cam.cy, pixel=pixel, order=4)
        assert W.a == pytest.approx(P.a, rel=2e-3)
        for i in range(5):
            assert W.mu[i, 4 - i] == pytest.approx(P.mu[i, 4 - i], rel=1e-2, abs=5e-3 * P.mu[0, 4]), (pixel, i)


def test_interaction_from_moments_is_the_model_rows_at_the_model_moments():
    f = MomentFeatures(POLY, GOAL)
    rng = np.random.default_rng(7)
    for _ in range(3):
        X = _random_pose(rng)
        L = f.interaction_matrix(f.measure(X), X)
        np.testing.assert_array_equal(f.interaction_matrix_from_moments(f.region_moments(X), X), L)
        with pytest.raises(ValueError, match="order 4"):
            f.interaction_matrix_from_moments(f.region_moments(X, order=3), X)
    g = MomentFeatures(POLY, GOAL, interaction_moments="measured")
    X = _random_pose(rng)
    M = g.region_moments(X)
    np.testing.assert_array_equal(g.interaction_matrix_measured(g.measure(X), X, M), f.interaction_matrix(None, X))
    with pytest.raises(ValueError, match="measured moments"):
        g.interaction_matrix_measured(g.measure(X), X, None)
    # the model's rows whatever the data, without the option
    np.testing.assert_array_equal(f.interaction_matrix_measured(None, X, None), f.interaction_matrix(None, X))


def test_feature_task_passes_the_measurements_to_l():
    f = MomentFeatures(POLY, GOAL, interaction_moments="measured")
    task = FeatureTask([f], GOAL, law=ServoLaw(gain=ConstantGain(0.5)), measured=True)
    assert task.inputs == ("s", "X_CO", "measurements")            # L reads them: required
    X = se3.pose([0.01, 0.0, 0.8], np.radians([3.0, -2.0, 10.0]))
    s = f.measure(X)
    # the measured moments of another pose give another L: they are the ones used
    other = f.region_moments(se3.pose([0.0, 0.02, 0.7], np.radians([0.0, 8.0, 0.0])))
    L_other = task.terms(s=s, X_CO=X, measurements=[other]).L
    np.testing.assert_allclose(L_other, f.interaction_matrix_from_moments(other, X), rtol=1e-12)
    assert not np.allclose(L_other, f.interaction_matrix(s, X))
    with pytest.raises(ValueError, match="measured moments"):
        task.terms(s=s, X_CO=X, measurements=[None])
    with pytest.raises(ValueError, match="one entry per feature"):
        task.terms(s=s, X_CO=X, measurements=[other, other])
    with pytest.raises(ValueError, match="needs what the detector measured"):
        task.terms(s=s, X_CO=X)
    model = FeatureTask([MomentFeatures(POLY, GOAL)], GOAL, law=ServoLaw(gain=ConstantGain(0.5)), measured=True)
    assert model.inputs == ("s", "X_CO") and model.optional_inputs == ("measurements",)
    np.testing.assert_array_equal(model.terms(s=s, X_CO=X, measurements=[other]).L, model.terms(s=s, X_CO=X).L)


def test_goal_area_from_the_desired_image():
    f = MomentFeatures(POLY, GOAL, goal_area="image")
    a_model = f.a_star
    M = polygon_region_moments(f.image_vertices(GOAL) * 1.01, 4)      # a region 2 % larger
    s_star = f.teach(M)
    assert f.a_star == pytest.approx(a_model * 1.01 ** 2, rel=1e-12)
    assert s_star[2] == pytest.approx(f.Z_star, rel=1e-12)             # an* = Z* there
    task = FeatureTask([MomentFeatures(POLY, GOAL, goal_area="image")], GOAL, measured=True)
    task.set_desired(s_star + 1.0, [M])                                # the block comes from teach
    np.testing.assert_allclose(task.s_star, s_star, rtol=1e-12)
    g = MomentFeatures(POLY, GOAL)                                     # goal_area: pose keeps a*
    g.teach(M)
    assert g.a_star == a_model
    for bad in (0.0, -1.0, float("nan"), float("inf")):
        with pytest.raises(ValueError, match="goal area"):
            f.set_goal_area(bad)
    with pytest.raises(ValueError, match="interaction_moments"):
        MomentFeatures(POLY, GOAL, interaction_moments="image")
    with pytest.raises(ValueError, match="goal_area"):
        MomentFeatures(POLY, GOAL, goal_area="model")


# --- Chaumette's rows against finite differences --------------------------------------
@pytest.mark.parametrize("seed", range(5))
def test_moment_rows_match_finite_differences(seed):
    X = _random_pose(np.random.default_rng(seed))
    f = MomentFeatures(POLY, GOAL)
    M = f.region_moments(X)
    n_C = X.rotation().multiply(f.normal_O)
    A, B, C = plane_coefficients(n_C, X.multiply(POLY[0]))
    for order in range(0, 4):
        for i in range(order + 1):
            j = order - i
            L = raw_moment_interaction_row(i, j, M.m, A, B, C)
            L_fd = _fd(lambda Y: f.region_moments(Y).m[i, j], X)[0]
            np.testing.assert_allclose(L, L_fd, rtol=1e-5, atol=1e-6 * np.abs(L_fd).max())
            if order >= 2:
                L = centred_moment_interaction_row(i, j, M.mu, M.xg, M.yg, A, B, C)
                L_fd = _fd(lambda Y: f.region_moments(Y).mu[i, j], X)[0]
                np.testing.assert_allclose(L, L_fd, rtol=1e-5, atol=1e-6 * np.abs(L_fd).max())


@pytest.mark.parametrize("seed", range(6))
def test_moment_features_match_finite_differences(seed):
    f = MomentFeatures(POLY, GOAL)
    X = _random_pose(np.random.default_rng(10 + seed))
    L = f.interaction_matrix(f.measure(X), X)
    L_fd = finite_difference_interaction_matrix(f, X)
    assert L.shape == (6, 6)
    assert np.all(_rel_err_rows(L, L_fd) < 1e-5), _rel_err_rows(L, L_fd)


# --- the paper's properties ----------------------------------------------------------
@pytest.mark.parametrize("t, wz_deg", [([0.0, 0.0, 0.75], 0.0), ([0.04, -0.03, 0.9], 30.0),
                                       ([-0.05, 0.02, 0.6], -140.0), ([0.0, 0.05, 1.1], 95.0)])
def test_decoupled_at_parallel_poses(t, wz_deg):
    """Camera z along the plane normal: (xn, yn, an) vs (vx, vy, vz) is -I, alpha vs wz -1,
    and the invariants react to wx, wy only."""
    f = MomentFeatures(POLY, GOAL)
    X = se3.pose(t, np.radians([0.0, 0.0, wz_deg]))
    s = f.measure(X)
    L = f.interaction_matrix(s, X)
    np.testing.assert_allclose(L[:3, :3], -np.eye(3), atol=1e-12)
    assert s[2] == pytest.approx(t[2], rel=1e-12)                     # an = Z at a parallel pose
    assert L[3, 5] == pytest.approx(-1.0, abs=1e-12)
    np.testing.assert_allclose(L[3, :3], 0.0, atol=1e-12)
    np.testing.assert_allclose(L[4:, [0, 1, 2, 5]], 0.0, atol=1e-12)
    assert abs(np.linalg.det(L[4:, 3:5])) > 1e-5                       # they do carry wx, wy


def test_alpha_wz_entry_is_minus_one_anywhere():
    f = MomentFeatures(POLY, GOAL)
    rng = np.random.default_rng(3)
    for _ in range(5):
        X = _random_pose(rng)
        assert f.interaction_matrix(f.measure(X), X)[3, 5] == pytest.approx(-1.0, abs=1e-12)


@pytest.mark.parametrize("seed", range(3))
def test_invariants_unchanged_by_a_rotation_about_the_optical_axis(seed):
    f = MomentFeatures(POLY, GOAL)
    X = _random_pose(np.random.default_rng(20 + seed))
    s = f.measure(X)
    for phi in np.radians([17.0, 90.0, 170.0, -123.0]):
        R = se3.pose([0.0, 0.0, 0.0], [0.0, 0.0, phi])        # the camera turned by phi about z
        s2 = f.measure(R.inverse() @ X)
        np.testing.assert_allclose(s2[4:], s[4:], rtol=1e-10)
        # alpha (full turn) follows the image rotation, -phi, over the whole circle
        assert wrap_angle(s2[3] - s[3] + phi) == pytest.approx(0.0, abs=1e-10)
    # and the scale: fronto-parallel at two depths
    s_near, s_far = f.measure(se3.pose([0.01, 0, 0.5])), f.measure(se3.pose([0.02, 0, 1.5]))
    np.testing.assert_allclose(s_near[4:], s_far[4:], rtol=1e-10)


def test_invariants_px_py_values():
    M = polygon_region_moments(POLY[:, :2], 4)
    mu = M.mu
    I1 = (mu[2, 0] - mu[0, 2]) ** 2 + 4 * mu[1, 1] ** 2
    I2 = (mu[0, 3] - 3 * mu[2, 1]) ** 2 + (mu[3, 0] - 3 * mu[1, 2]) ** 2
    I3 = mu[2, 0] + mu[0, 2]
    assert invariants_px_py(mu) == pytest.approx((I1 / I3 ** 2, M.a * I2 / I3 ** 3))
    # alpha mod pi vs over a full turn
    a_full, a_half = principal_angle(mu, True), principal_angle(mu, False)
    assert wrap_angle(2 * (a_full - a_half)) == pytest.approx(0.0, abs=1e-12)


def test_error_wraps_alpha_and_construction_checks():
    f = MomentFeatures(POLY, GOAL)
    s, t = np.zeros(6), np.zeros(6)
    s[3], t[3] = np.radians(175.0), np.radians(-175.0)
    assert f.error(s, t)[3] == pytest.approx(np.radians(-10.0))
    h = MomentFeatures(POLY, GOAL, full_turn=False)
    s[3], t[3] = np.radians(85.0), np.radians(-85.0)
    assert h.error(s, t)[3] == pytest.approx(np.radians(-10.0))
    square = np.array([[-0.1, -0.1, 0], [0.1, -0.1, 0], [0.1, 0.1, 0], [-0.1, 0.1, 0]])
    with pytest.raises(ValueError, match="isotropic"):
        MomentFeatures(square, GOAL)
    with pytest.raises(ValueError, match="coplanar"):
        MomentFeatures(POLY + np.vstack([np.zeros((4, 3)), [[0, 0, 0.01]]]), GOAL)
    with pytest.raises(ValueError, match="behind"):
        f.measure(se3.pose([0.0, 0.0, -1.0]))


# --- closed loop: 170 deg about the optical axis ----------------------------------------
def _servo(task, X, steps, T=0.04, tol=1e-6):
    """X_CO <- exp(v T)^-1 X_CO until ||e|| < tol; returns (X, steps, max camera-plane distance)."""
    depth_max = abs(X.inverse().translation()[2])                # camera's distance to z = 0 of O
    for k in range(1, steps + 1):
        out = task.compute(X_CO=X)
        X = se3.se3_exp(out.twist, T).inverse() @ X
        depth_max = max(depth_max, abs(X.inverse().translation()[2]))
        if np.linalg.norm(out.error) < tol:
            return X, k, depth_max, out
    return X, steps, depth_max, out


@pytest.mark.parametrize("t, rot_deg", [([0.0, 0.0, 0.75], [0.0, 0.0, 170.0]),
                                        ([0.02, -0.01, 0.78], [5.0, -4.0, 170.0])],
                         ids=["pure", "offset"])
def test_170_degrees_about_the_optical_axis_converges_without_retreat(t, rot_deg):
    law = ServoLaw(gain=ConstantGain(0.5))
    X0 = se3.pose(t, np.radians(rot_deg))
    depth0 = abs(X0.inverse().translation()[2])
    task = FeatureTask([MomentFeatures(POLY, GOAL)], X_CdO=GOAL, law=law)
    X, steps, depth_max, out = _servo(task, X0, 1500)
    dt, dr = se3.pose_error(X, GOAL)
    print(f"moments 170 deg ({t}, {rot_deg}): {steps} steps, depth max {depth_max / depth0 - 1:+.2%}, "
          f"final error {dt:.1e} m {np.degrees(dr):.1e} deg")
    assert steps < 1500 and out.details["rank"] == 6
    assert dt < 1e-4 and dr < 1e-4
    assert depth_max <= 1.05 * depth0
    # the points' IBVS retreats along the optical axis from the same start
    points = FeatureTask([ImagePoints(POLY)], X_CdO=GOAL, law=law)
    _, steps_p, depth_max_p, _ = _servo(points, X0, 1500)
    print(f"points 170 deg: {steps_p} steps, depth max x{depth_max_p / depth0:.1f}")
    assert depth_max_p > 5 * depth0


def test_alpha_modulo_pi_converges_to_the_half_turn():
    """The paper's alpha (mod pi) with rotation invariants: the task has an exact zero at the
    pose turned by 180 deg, where it ends from 170 deg."""
    task = FeatureTask([MomentFeatures(POLY, GOAL, full_turn=False)], X_CdO=GOAL,
                       law=ServoLaw(gain=ConstantGain(0.5)))
    X, steps, _, out = _servo(task, se3.pose([0.0, 0.0, 0.75], np.radians([0.0, 0.0, 170.0])), 1500)
    assert np.linalg.norm(out.error) < 1e-6
    assert se3.pose_error(X, GOAL)[1] == pytest.approx(np.pi, abs=1e-4)


# --- the s-pair (sx, sy) for symmetric targets ------------------------------------------
#: an isosceles trapezoid (mirror axis y, wider than tall: its principal axis is x, across
#: which it is symmetric, so alpha is defined modulo pi only)
TRAP = np.array([[-0.1, -0.06, 0.0], [0.1, -0.06, 0.0], [0.04, 0.06, 0.0], [-0.04, 0.06, 0.0]])


def test_sx_sy_values_as_complex_moments():
    """sx, sy of ViSP's vpMomentCInvariant (c/s form) equal the complex-moment form
    sy + i (-sx) = z3 conj(z2)^2 / K, z_p = int (x + i y)^p about the centroid."""
    for P in (POLY, TRAP):
        M = polygon_region_moments(P[:, :2] * 1.7 + [0.03, -0.02], 4)
        mu = M.mu
        z2 = complex(mu[2, 0] - mu[0, 2], 2 * mu[1, 1])
        z3 = complex(mu[3, 0] - 3 * mu[1, 2], 3 * mu[2, 1] - mu[0, 3])
        K = abs(z2) ** 2 * (mu[2, 0] + mu[0, 2]) ** 1.5 / math.sqrt(M.a)
        q = z3 * z2.conjugate() ** 2 / K
        assert invariants_sx_sy(mu) == pytest.approx((-q.imag, q.real), rel=1e-12)


@pytest.mark.parametrize("shape", ["pentagon", "trapezoid"])
@pytest.mark.parametrize("seed", range(4))
def test_sx_sy_rows_match_finite_differences(shape, seed):
    P = POLY if shape == "pentagon" else TRAP
    f = MomentFeatures(P, GOAL, full_turn=False, invariants="s_pair")
    X = _random_pose(np.random.default_rng(40 + seed))
    L = f.interaction_matrix(f.measure(X), X)
    L_fd = finite_difference_interaction_matrix(f, X)
    err = np.abs(L - L_fd).max(axis=1)
    print(f"s_pair {shape} seed {seed}: max abs error sx {err[4]:.1e}, sy {err[5]:.1e} "
          f"(row scale {np.abs(L_fd[4]).max():.2f}, {np.abs(L_fd[5]).max():.2f})")
    assert np.all(_rel_err_rows(L, L_fd) < 1e-5), _rel_err_rows(L, L_fd)


def test_a_wrong_sx_sy_row_fails_the_finite_differences(monkeypatch):
    """The check has teeth: the rows of a K without its 1/sqrt(a) (La dropped from L_K,
    the values unchanged) are caught."""
    f = MomentFeatures(TRAP, GOAL, full_turn=False, invariants="s_pair")
    X = _random_pose(np.random.default_rng(41))
    L_fd = finite_difference_interaction_matrix(f, X)
    right = MomentFeatures._sx_sy_rows
    monkeypatch.setattr(MomentFeatures, "_sx_sy_rows",
                        staticmethod(lambda mu, a, La, Lmu: right(mu, a, 0.0 * La, Lmu)))
    bad = _rel_err_rows(f.interaction_matrix(f.measure(X), X), L_fd)[4:]
    print(f"K without 1/sqrt(a): relative row errors {bad}")
    assert np.all(bad > 1e-2)


@pytest.mark.parametrize("t, wz_deg", [([0.0, 0.0, 0.75], 0.0), ([0.04, -0.03, 0.9], 30.0),
                                       ([-0.05, 0.02, 0.6], -140.0)])
def test_sx_sy_at_parallel_poses(t, wz_deg):
    """At a parallel pose: (sx, sy) do not react to translations, and turn with wz
    (L_sx wz = -sy, L_sy wz = sx); they are invariant to image translation and scale and
    covariant with image rotation (they rotate like a vector: sx + i sy has the weight of
    z3 conj(z2)^2, one turn), so |(sx, sy)| is the rotation invariant."""
    for P in (POLY, TRAP):
        f = MomentFeatures(P, GOAL, full_turn=False, invariants="s_pair")
        X = se3.pose(t, np.radians([0.0, 0.0, wz_deg]))
        s = f.measure(X)
        L = f.interaction_matrix(s, X)
        np.testing.assert_allclose(L[4:, :3], 0.0, atol=1e-12)
        np.testing.assert_allclose(L[4:, 5], [-s[5], s[4]], atol=1e-12)
        s0 = f.measure(se3.pose([0.0, 0.0, 0.75]))
        phi = np.radians(wz_deg)
        z, z0 = complex(s[4], s[5]), complex(s0[4], s0[5])
        assert abs(z - z0 * np.exp(-1j * phi)) < 1e-10 * abs(z0)      # the image turned by phi


def test_sx_sy_image_rotation_translation_scale():
    M = polygon_region_moments(POLY[:, :2], 4)
    sx, sy = invariants_sx_sy(M.mu)
    for phi in np.radians([17.0, 90.0, -123.0]):
        c, s = math.cos(phi), math.sin(phi)
        xy = (POLY[:, :2] @ np.array([[c, s], [-s, c]])) * 2.3 + [0.4, -0.7]   # rotated by phi
        sx2, sy2 = invariants_sx_sy(polygon_region_moments(xy, 4).mu)
        assert math.hypot(sx2, sy2) == pytest.approx(math.hypot(sx, sy), rel=1e-10)
        assert complex(sx2, sy2) == pytest.approx(complex(sx, sy) * np.exp(-1j * phi), rel=1e-10)
    xy = POLY[:, :2] * 0.37 + [-0.2, 0.1]                                       # no rotation
    assert invariants_sx_sy(polygon_region_moments(xy, 4).mu) == pytest.approx((sx, sy), rel=1e-10)


def test_symmetric_target_needs_the_s_pair():
    """A mirror-symmetric target: alpha over a full turn refused, the P-pair's rows
    are singular at the goal (both r1 and r2 are even under the mirror), the S-pair's are
    not (sx is odd under it); a centrally symmetric one (a rectangle) is refused for the
    S-pair (its third-order moments vanish)."""
    with pytest.raises(ValueError, match="full_turn=False"):
        MomentFeatures(TRAP, GOAL, invariants="s_pair")
    p = MomentFeatures(TRAP, GOAL, full_turn=False)
    s = MomentFeatures(TRAP, GOAL, full_turn=False, invariants="s_pair")
    assert s.row_names == ("xn", "yn", "an", "alpha", "sx", "sy")
    assert p.row_names == MomentFeatures.row_names == ("xn", "yn", "an", "alpha", "r1", "r2")
    assert np.linalg.matrix_rank(p.interaction_matrix(p.measure(GOAL), GOAL), tol=1e-9) == 5
    Ls = s.interaction_matrix(s.measure(GOAL), GOAL)
    assert np.linalg.matrix_rank(Ls, tol=1e-9) == 6 and np.linalg.cond(Ls) < 100
    rect = np.array([[-0.1, -0.06, 0], [0.1, -0.06, 0], [0.1, 0.06, 0], [-0.1, 0.06, 0]])
    with pytest.raises(ValueError, match="third-order"):
        MomentFeatures(rect, GOAL, full_turn=False, invariants="s_pair")
    with pytest.raises(ValueError, match="invariants"):
        MomentFeatures(TRAP, GOAL, full_turn=False, invariants="q_pair")


def test_moments_block_invariants_option():
    ctx = types.SimpleNamespace(points_O=TRAP, X_CdO=GOAL)
    block = Moments(full_turn=False, invariants="s_pair")
    block.check("servo.scheme.features[0]", ctx)
    assert tuple(block.row_names(ctx)) == ("xn", "yn", "an", "alpha", "sx", "sy")
    (f,) = block.build(ctx)
    assert f.invariants == "s_pair" and not f.full_turn
    assert tuple(Moments().row_names(ctx))[4:] == ("r1", "r2")
    with pytest.raises(ValueError, match="p_pair, s_pair"):
        Moments(invariants="sx").check("k", ctx)


@pytest.mark.parametrize("t, rot_deg", [([0.02, -0.01, 0.8], [12.0, -10.0, 30.0]),
                                        ([0.03, 0.02, 0.9], [-20.0, 15.0, -60.0])],
                         ids=["tilt-30", "tilt-60"])
def test_symmetric_trapezoid_converges_with_the_s_pair(t, rot_deg):
    law = ServoLaw(gain=ConstantGain(0.5))
    X0 = se3.pose(t, np.radians(rot_deg))
    f = MomentFeatures(TRAP, GOAL, full_turn=False, invariants="s_pair")
    task = FeatureTask([f], X_CdO=GOAL, law=law)
    X, steps, _, out = _servo(task, X0, 1500)
    dt, dr = se3.pose_error(X, GOAL)
    print(f"s_pair trapezoid from {t}, {rot_deg}: {steps} steps, final error {dt:.1e} m "
          f"{np.degrees(dr):.1e} deg")
    assert steps < 1500 and out.details["rank"] == 6
    assert dt < 1e-4 and dr < 1e-4
