"""3D, 2.5D and scalar image features: every interaction matrix against central finite
differences of the feature under a camera motion X_WC <- X_WC * exp(v h), target fixed."""
import math

import numpy as np
import pytest
from pydrake.math import RigidTransform

from drake_vs.core import se3
from drake_vs.core.features import moments, pose
from drake_vs.core.features.point import point_interaction_matrix

H = 1e-6


def _fd(feature, X_WC: RigidTransform, h: float = H) -> np.ndarray:
    """Central finite-difference Jacobian (m, 6) of feature(X_WC) w.r.t. the camera twist."""
    cols = []
    for j in range(6):
        d = np.zeros(6)
        d[j] = 1.0
        plus = feature(X_WC @ se3.se3_exp(d, h))
        minus = feature(X_WC @ se3.se3_exp(d, -h))
        cols.append((plus - minus) / (2 * h))
    return np.column_stack(cols)


def _random_rotation_vector(rng, theta_min, theta_max):
    u = rng.normal(size=3)
    return rng.uniform(theta_min, theta_max) * u / np.linalg.norm(u)


def _random_pose(rng, theta_min=0.0, theta_max=math.pi - 0.05, scale=1.0) -> RigidTransform:
    return se3.pose(rng.uniform(-scale, scale, 3), _random_rotation_vector(rng, theta_min, theta_max))


# --- theta u ---------------------------------------------------------------------------
@pytest.mark.parametrize("seed", range(12))
@pytest.mark.parametrize("theta_range", [(0.0, 1e-3), (1e-3, 2e-2), (0.02, 1.5), (1.5, math.pi - 0.05)])
def test_theta_u_cdRc(seed, theta_range):
    rng = np.random.default_rng(seed)
    X_WC = _random_pose(rng)
    X_WCd = X_WC @ se3.pose(rng.uniform(-1, 1, 3), _random_rotation_vector(rng, *theta_range))

    def feature(X):
        return pose.theta_u_feature((X_WCd.inverse() @ X).rotation(), "cdRc")

    tu = feature(X_WC)
    L = pose.theta_u_interaction_matrix(tu, "cdRc")
    np.testing.assert_allclose(L, _fd(feature, X_WC), rtol=1e-6, atol=2e-7)


@pytest.mark.parametrize("seed", range(12))
@pytest.mark.parametrize("theta_range", [(0.0, 1e-3), (1e-3, 2e-2), (0.02, 1.5), (1.5, math.pi - 0.05)])
def test_theta_u_cRcd(seed, theta_range):
    rng = np.random.default_rng(100 + seed)
    X_WC = _random_pose(rng)
    X_WCd = X_WC @ se3.pose(rng.uniform(-1, 1, 3), _random_rotation_vector(rng, *theta_range))

    def feature(X):     # theta u of cRcd, computed from cRcd itself
        return se3.theta_u((X.inverse() @ X_WCd).rotation())

    tu = feature(X_WC)
    np.testing.assert_allclose(tu, pose.theta_u_feature((X_WCd.inverse() @ X_WC).rotation(), "cRcd"),
                               atol=1e-12)
    L = pose.theta_u_interaction_matrix(tu, "cRcd")
    np.testing.assert_allclose(L, _fd(feature, X_WC), rtol=1e-6, atol=2e-7)


def test_theta_u_sign_trap():
    """'I - (theta/2)[u]x + a[u]x^2' is wrong for cdRc with w in C (by O(theta)); it is the
    matrix w.r.t. w expressed in Cd: J_l^-1(theta u) cdRc = J_r^-1(theta u)."""
    rng = np.random.default_rng(3)
    X_WC = _random_pose(rng)
    X_WCd = X_WC @ se3.pose([0.1, 0.2, 0.3], [0.3, -0.5, 0.4])
    R_CdC = (X_WCd.inverse() @ X_WC).rotation().matrix()

    def feature(X):
        return pose.theta_u_feature((X_WCd.inverse() @ X).rotation(), "cdRc")

    tu = feature(X_WC)
    J = _fd(feature, X_WC)[:, 3:]
    W = se3.skew(tu)
    c = pose.sinc_ratio_a(np.linalg.norm(tu)) / np.linalg.norm(tu) ** 2
    wrong = np.eye(3) - 0.5 * W + c * W @ W
    assert np.abs(wrong - J).max() > 0.3
    np.testing.assert_allclose(wrong @ R_CdC, J, atol=1e-7)


def test_a_coefficient():
    """a = 1 - sinc(theta)/sinc^2(theta/2); the direct formula cancels near 0 (abs. error ~1e-16)."""
    for theta in [1e-8, 1e-4, 5e-3, 1e-2, 4.999e-2, 5e-2, 5.0001e-2, 0.3, 1.0, 2.5, math.pi]:
        sinc = math.sin(theta) / theta
        sinc_half = math.sin(theta / 2) / (theta / 2)
        direct = 1.0 - sinc / sinc_half ** 2
        assert pose.sinc_ratio_a(theta) == pytest.approx(direct, rel=1e-9, abs=1e-15)
        if theta < 0.1:
            assert pose.sinc_ratio_a(theta) == pytest.approx(theta ** 2 / 12 + theta ** 4 / 720, rel=1e-6)
    assert pose.sinc_ratio_a(0.0) == 0.0
    assert pose.sinc_ratio_a(math.pi) == pytest.approx(1.0, abs=1e-15)
    t = pose._SMALL_ANGLE          # series and closed form agree at the switch
    assert pose._a_over_theta2(t * (1 - 1e-12)) == pytest.approx(pose._a_over_theta2(t * (1 + 1e-12)),
                                                                rel=2e-12)


@pytest.mark.parametrize("theta", [0.0, 1e-9, 0.5, 2.0, math.pi])
def test_theta_u_jacobian_determinant_and_fixed_point(theta):
    """det Lw = 1/sinc^2(theta/2) (invertible up to and at pi) and Lw theta u = theta u."""
    u = np.array([0.3, -0.4, 0.5])
    tu = theta * u / np.linalg.norm(u)
    Lw = pose.theta_u_jacobian(tu, "cdRc")
    sinc_half = 1.0 if theta == 0 else math.sin(theta / 2) / (theta / 2)
    assert np.linalg.det(Lw) == pytest.approx(1.0 / sinc_half ** 2, rel=1e-12)
    np.testing.assert_allclose(Lw @ tu, tu, atol=1e-15)
    np.testing.assert_allclose(pose.theta_u_jacobian(-tu, "cRcd") @ (-tu), tu, atol=1e-15)


def test_theta_u_rejects_bad_input():
    with pytest.raises(ValueError, match="convention"):
        pose.theta_u_jacobian([0, 0, 0.1], "cRc")
    with pytest.raises(ValueError, match=r"\[0, pi\]"):
        pose.theta_u_jacobian([0, 0, 3.5])


# --- translations ------------------------------------------------------------------------
@pytest.mark.parametrize("seed", range(10))
def test_cd_t_c(seed):
    rng = np.random.default_rng(200 + seed)
    X_WC, X_WCd = _random_pose(rng), _random_pose(rng)

    def feature(X):
        return (X_WCd.inverse() @ X).translation()

    L = pose.cd_t_c_interaction_matrix((X_WCd.inverse() @ X_WC).rotation())
    np.testing.assert_allclose(L, _fd(feature, X_WC), rtol=1e-6, atol=1e-7)


@pytest.mark.parametrize("seed", range(10))
def test_c_t_cd_and_c_t_o(seed):
    rng = np.random.default_rng(300 + seed)
    X_WC, X_WCd, X_WO = _random_pose(rng), _random_pose(rng), _random_pose(rng)

    def c_t_cd(X):
        return (X.inverse() @ X_WCd).translation()

    def c_t_o(X):
        return (X.inverse() @ X_WO).translation()

    np.testing.assert_allclose(pose.c_t_cd_interaction_matrix(c_t_cd(X_WC)), _fd(c_t_cd, X_WC),
                               rtol=1e-6, atol=1e-7)
    np.testing.assert_allclose(pose.c_t_o_interaction_matrix(c_t_o(X_WC)), _fd(c_t_o, X_WC),
                               rtol=1e-6, atol=1e-7)


# --- 2.5D ---------------------------------------------------------------------------------
def _scene_25d(rng):
    """Camera C, desired camera Cd and a reference point P in front of both; returns Z*."""
    def in_front():
        return np.array([*rng.uniform(-0.4, 0.4, 2), 1.0]) * rng.uniform(0.4, 2.5)
    X_WC = _random_pose(rng)
    P_W = X_WC @ in_front()
    R_WCd = se3.rotation_from_theta_u(_random_rotation_vector(rng, 0.0, math.pi - 0.05))
    p_Cd = in_front()
    X_WCd = RigidTransform(R_WCd, P_W - R_WCd.matrix() @ p_Cd)
    return X_WC, X_WCd, P_W, p_Cd[2]


@pytest.mark.parametrize("seed", range(15))
def test_hybrid25d_interaction_matrix(seed):
    rng = np.random.default_rng(400 + seed)
    X_WC, X_WCd, P_W, Z_star = _scene_25d(rng)

    def feature(X):
        p = X.inverse() @ P_W
        tu = pose.theta_u_feature((X_WCd.inverse() @ X).rotation(), "cdRc")
        return pose.hybrid25d_features(p[0] / p[2], p[1] / p[2], p[2] / Z_star, tu)

    p = X_WC.inverse() @ P_W
    s = feature(X_WC)
    L = pose.hybrid25d_interaction_matrix(s[0], s[1], p[2], s[3:])
    np.testing.assert_allclose(L, _fd(feature, X_WC), rtol=1e-6, atol=2e-7)


@pytest.mark.parametrize("seed", range(10))
def test_hybrid25d_law_is_exact_inverse(seed):
    """Malis' closed form v = -Lv^-1 (lambda e_v + Lvw w), w = -lambda theta u, written out
    here, is what the one law gives on the 2.5D matrix, and L v = -lambda e exactly."""
    from drake_vs.core.gain import ConstantGain
    from drake_vs.core.task import ServoLaw
    rng = np.random.default_rng(500 + seed)
    x, y = rng.uniform(-0.5, 0.5, 2)
    Z = rng.uniform(0.3, 3.0)
    e = np.concatenate([rng.normal(size=3), _random_rotation_vector(rng, 0.0, 3.0)])
    lam = rng.uniform(0.1, 2.0)
    L = pose.hybrid25d_interaction_matrix(x, y, Z, e[3:])
    Lv, Lvw = pose.hybrid25d_translation_blocks(x, y, Z)
    w = -lam * e[3:]
    Lv_inv = Z * np.array([[-1.0, 0.0, -x], [0.0, -1.0, -y], [0.0, 0.0, -1.0]])   # closed form
    np.testing.assert_allclose(Lv_inv @ Lv, np.eye(3), atol=1e-14)
    closed = np.concatenate([-Lv_inv @ (lam * e[:3] + Lvw @ w), w])
    v = ServoLaw(gain=ConstantGain(lam)).compute(e, np.zeros(6), L).twist
    np.testing.assert_allclose(v, closed, rtol=1e-9, atol=1e-10)
    np.testing.assert_allclose(L @ v, -lam * e, atol=1e-10)


# --- segment angle, area, sqrt(area) ---------------------------------------------------------
def _point_scene(rng, n):
    X_WC = _random_pose(rng, theta_max=1.0)
    p_C = np.column_stack([rng.uniform(-0.5, 0.5, (n, 2)), np.ones(n)]) * rng.uniform(0.4, 3.0, (n, 1))
    return X_WC, p_C @ X_WC.rotation().matrix().T + X_WC.translation()


def _xy_after(P_W, X):
    p = (P_W - X.translation()) @ X.rotation().matrix()
    return p[:, :2] / p[:, 2:3], p[:, 2]


@pytest.mark.parametrize("seed", range(12))
def test_segment_angle_row(seed):
    rng = np.random.default_rng(600 + seed)
    X_WC, P_W = _point_scene(rng, 5)
    i, j = rng.choice(5, 2, replace=False)

    def feature(X):
        return np.array([moments.segment_angle(_xy_after(P_W, X)[0], i, j)])

    xy, Z = _xy_after(P_W, X_WC)
    row = moments.segment_angle_interaction_row(xy, Z, i, j)
    np.testing.assert_allclose(row[None], _fd(feature, X_WC), rtol=1e-6, atol=1e-6)
    assert row[5] == pytest.approx(-1.0, abs=1e-14)


@pytest.mark.parametrize("seed", range(12))
@pytest.mark.parametrize("n", [3, 4, 7])
def test_area_and_sqrt_area_rows(seed, n):
    rng = np.random.default_rng(700 + seed)
    X_WC, P_W = _point_scene(rng, n)

    def area(X):
        return np.array([moments.polygon_area(_xy_after(P_W, X)[0])])

    def sigma(X):
        return np.array([moments.sqrt_area(_xy_after(P_W, X)[0])])

    xy, Z = _xy_after(P_W, X_WC)
    np.testing.assert_allclose(moments.polygon_area_interaction_row(xy, Z)[None], _fd(area, X_WC),
                               rtol=1e-6, atol=1e-7)
    np.testing.assert_allclose(moments.sqrt_area_interaction_row(xy, Z)[None], _fd(sigma, X_WC),
                               rtol=1e-6, atol=1e-7)


def test_shoelace_values():
    sq = np.array([[-1.0, -1.0], [1.0, -1.0], [1.0, 1.0], [-1.0, 1.0]])    # TL, TR, BR, BL (y down)
    assert moments.polygon_area(sq) == 4.0
    assert moments.polygon_area(sq[::-1]) == -4.0
    assert moments.sqrt_area(sq[::-1]) == 2.0
    g = moments.polygon_area_gradient(sq)
    eps = 1e-7
    for k in range(8):
        d = np.zeros(8)
        d[k] = eps
        dd = d.reshape(4, 2)
        num = (moments.polygon_area(sq + dd) - moments.polygon_area(sq - dd)) / (2 * eps)
        assert g[k] == pytest.approx(num, abs=1e-8)


@pytest.mark.parametrize("seed", range(8))
def test_area_row_matches_chaumette_moment_formula(seed):
    """For a polygon on a plane 1/Z = A x + B y + C, the chain-rule row equals Chaumette's (2004) La."""
    rng = np.random.default_rng(800 + seed)
    n = 5
    # a plane in the camera frame, points on it, seen in front
    normal = np.array([*rng.uniform(-0.5, 0.5, 2), 1.0])
    d = rng.uniform(0.5, 2.0)              # plane normal . X = d
    ang = np.sort(rng.uniform(0, 2 * np.pi, n))
    xy = np.column_stack([0.3 * np.cos(ang), 0.3 * np.sin(ang)]) + rng.uniform(-0.1, 0.1, 2)
    inv_Z = (xy @ normal[:2] + normal[2]) / d
    A, B, C = normal[0] / d, normal[1] / d, normal[2] / d
    a = moments.polygon_area(xy)
    # centroid of the polygon region (not of the vertices)
    x, y = xy[:, 0], xy[:, 1]
    cross = x * np.roll(y, -1) - np.roll(x, -1) * y
    xg = np.sum((x + np.roll(x, -1)) * cross) / (6 * a)
    yg = np.sum((y + np.roll(y, -1)) * cross) / (6 * a)
    inv_Zg = A * xg + B * yg + C
    La = a * np.array([-A, -B, 3 * inv_Zg - C, 3 * yg, -3 * xg, 0.0])
    np.testing.assert_allclose(moments.polygon_area_interaction_row(xy, 1.0 / inv_Z), La,
                               rtol=1e-10, atol=1e-12)


def test_wrap_angle():
    assert moments.wrap_angle(math.pi) == math.pi
    assert moments.wrap_angle(-math.pi) == math.pi
    assert moments.wrap_angle(3 * math.pi / 2) == pytest.approx(-math.pi / 2)
    assert moments.wrap_angle(-0.1) == pytest.approx(-0.1)


def test_partitioned_task_structure():
    """v_z from the scalar laws; L_xy v_xy = -proj_{range L_xy}(lambda e + L_z v_z)
    (the partitioned task of the one law, drake_vs.core.schemes.PartitionedIbvs)."""
    from drake_vs.core.gain import ConstantGain
    from drake_vs.core.schemes import PartitionedIbvs
    from drake_vs.core.task import ServoLaw
    rng = np.random.default_rng(9)
    xy_star = np.array([[-0.1, -0.1], [0.1, -0.1], [0.1, 0.1], [-0.1, 0.1]])
    xy = xy_star @ np.array([[0.9, -0.3], [0.3, 0.9]]).T + rng.normal(0, 0.02, (4, 2))
    Z = rng.uniform(0.6, 0.9, 4)
    part = PartitionedIbvs(xy_star, law=ServoLaw(gain=ConstantGain(0.4)), gain_z=0.7, gain_wz=0.9,
                           segment=(0, 2))
    twist = part.compute(xy=xy, Z=Z).twist
    th = moments.segment_angle(xy, 0, 2) - moments.segment_angle(xy_star, 0, 2)
    assert twist[5] == pytest.approx(0.9 * moments.wrap_angle(th))
    assert twist[2] == pytest.approx(0.7 * math.log(moments.sqrt_area(xy_star) / moments.sqrt_area(xy)))
    L = point_interaction_matrix(xy, Z)
    Lxy, Lz = L[:, [0, 1, 3, 4]], L[:, [2, 5]]
    rhs = 0.4 * (xy - xy_star).reshape(-1) + Lz @ twist[[2, 5]]
    P = Lxy @ np.linalg.pinv(Lxy)
    np.testing.assert_allclose(Lxy @ twist[[0, 1, 3, 4]], -P @ rhs, atol=1e-12)


@pytest.mark.parametrize("seed", range(10))
@pytest.mark.parametrize("n", [3, 5])
def test_centroid_rows(seed, n):
    rng = np.random.default_rng(900 + seed)
    X_WC, P_W = _point_scene(rng, n)
    xy, Z = _xy_after(P_W, X_WC)
    # keep a simple polygon: sort the vertices by angle about their mean
    order = np.argsort(np.arctan2(*(xy - xy.mean(axis=0)).T[::-1]))
    P_W, xy, Z = P_W[order], xy[order], Z[order]

    def mean(X):
        return moments.points_centroid(_xy_after(P_W, X)[0])

    def region(X):
        return moments.polygon_centroid(_xy_after(P_W, X)[0])

    np.testing.assert_allclose(moments.points_centroid_interaction_matrix(xy, Z), _fd(mean, X_WC),
                               rtol=1e-6, atol=1e-7)
    np.testing.assert_allclose(moments.polygon_centroid_interaction_matrix(xy, Z), _fd(region, X_WC),
                               rtol=1e-6, atol=1e-7)


def test_polygon_moments_of_a_rectangle():
    r = np.array([[0.0, 0.0], [2.0, 0.0], [2.0, 1.0], [0.0, 1.0]])       # clockwise as displayed
    m = moments.polygon_moments(r)
    assert m["a"] == pytest.approx(2.0)
    assert (m["xg"], m["yg"]) == pytest.approx((1.0, 0.5))
    assert m["mu20"] == pytest.approx(2.0 * 4 / 12) and m["mu02"] == pytest.approx(2.0 / 12)
    assert m["mu11"] == pytest.approx(0.0, abs=1e-15)
    m = moments.polygon_moments(r[::-1])              # the signs follow a's orientation
    assert m["a"] == pytest.approx(-2.0) and m["mu20"] == pytest.approx(-2.0 * 4 / 12)
    assert (m["xg"], m["yg"]) == pytest.approx((1.0, 0.5))


@pytest.mark.parametrize("seed", range(8))
def test_centroid_rows_match_chaumette_moment_formula(seed):
    """Chaumette's (2004) Lxg, Lyg for a polygon on a plane 1/Z = A x + B y + C."""
    rng = np.random.default_rng(1000 + seed)
    n = 6
    normal = np.array([*rng.uniform(-0.5, 0.5, 2), 1.0])
    d = rng.uniform(0.5, 2.0)
    ang = np.sort(rng.uniform(0, 2 * np.pi, n))
    xy = np.column_stack([0.3 * np.cos(ang), 0.2 * np.sin(ang)]) + rng.uniform(-0.1, 0.1, 2)
    inv_Z = (xy @ normal[:2] + normal[2]) / d
    A, B, C = normal / d
    m = moments.polygon_moments(xy)
    a, xg, yg = m["a"], m["xg"], m["yg"]
    n20, n11, n02 = m["mu20"] / a, m["mu11"] / a, m["mu02"] / a
    iZg = A * xg + B * yg + C
    Lxg = [-iZg, 0, xg * iZg + 4 * (A * n20 + B * n11), xg * yg + 4 * n11, -(1 + xg ** 2 + 4 * n20), yg]
    Lyg = [0, -iZg, yg * iZg + 4 * (A * n11 + B * n02), 1 + yg ** 2 + 4 * n02, -xg * yg - 4 * n11, -xg]
    np.testing.assert_allclose(moments.polygon_centroid_interaction_matrix(xy, 1.0 / inv_Z),
                               np.array([Lxg, Lyg]), rtol=1e-9, atol=1e-12)
