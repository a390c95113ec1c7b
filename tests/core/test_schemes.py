"""PBVS, 2.5D and partitioned IBVS schemes, in tiny numpy loops.

The camera is free-flying: X_CO <- exp(v T)^-1 X_CO (the same as X_WC <- X_WC exp(v T)
with the object fixed), the twist held constant over each period T.
"""
import math

import numpy as np
import pytest
from pydrake.math import RigidTransform, RotationMatrix

from drake_vs.core import se3
from drake_vs.core.features import moments
from drake_vs.core.features.point import point_interaction_matrix
from drake_vs.core.ibvs import PointIbvs
from drake_vs.core.schemes import Hybrid25D, PartitionedIbvs, Pbvs, SchemeOutput
from drake_vs.core.gain import ConstantGain
from drake_vs.core.task import ServoLaw, ServoOutput
from scenes import (CAM, SQUARE_O, X_CdO_VISP, X_CO_VISP, in_camera as _in_camera,
                    looking_pose as _looking_pose, project as _project, step as _step)


def law(gain=0.5, **kw) -> ServoLaw:
    """The one servo law with a constant gain (1/s)."""
    return ServoLaw(gain=ConstantGain(gain), **kw)

@pytest.mark.parametrize("form", ["cdtc", "cto"])
@pytest.mark.parametrize("seed", range(5))
def test_pbvs_law_and_interaction_matrix(form, seed):
    rng = np.random.default_rng(10 + seed)
    X_CdO = _looking_pose(rng, 30, 0.5, 1.0)
    X_CO = _looking_pose(rng, 120, 0.3, 2.0)
    pb = Pbvs(X_CdO, form=form, law=law(0.7))
    out = pb.compute(X_CO=X_CO)
    assert isinstance(out, ServoOutput) and isinstance(out, SchemeOutput)
    X_CdC = X_CdO @ X_CO.inverse()
    R, t_cdc, tu = X_CdC.rotation().matrix(), X_CdC.translation(), se3.theta_u(X_CdC.rotation())
    if form == "cdtc":
        np.testing.assert_allclose(out.twist[:3], -0.7 * R.T @ t_cdc, atol=1e-12)
    else:
        t_co, t_cdo = X_CO.translation(), X_CdO.translation()
        np.testing.assert_allclose(out.twist[:3], -0.7 * ((t_cdo - t_co) + se3.skew(t_co) @ tu), atol=1e-12)
    np.testing.assert_allclose(out.twist[3:], -0.7 * tu, atol=1e-12)
    # the same as the generic law -lambda L^+ e with the scheme's L
    s, s_star = pb.features(X_CO)
    L = pb.interaction_matrix(X_CO)
    generic = ServoLaw(gain=pb.law.gain).compute(s, s_star, L)
    np.testing.assert_allclose(out.twist, generic.twist, atol=1e-10)
    assert out.condition_number == pytest.approx(generic.condition_number, rel=1e-9)

    # L against finite differences of the scheme's own features
    def feature(X_WC):
        return pb.features(X_WC.inverse())[0]

    X_WC = X_CO.inverse()          # the object frame as world
    cols = []
    for j in range(6):
        d = np.zeros(6)
        d[j] = 1.0
        cols.append((feature(X_WC @ se3.se3_exp(d, 1e-6)) - feature(X_WC @ se3.se3_exp(d, -1e-6))) / 2e-6)
    np.testing.assert_allclose(L, np.column_stack(cols), rtol=1e-6, atol=2e-7)


def _rk4_camera(law, X_CO0, h, t_final):
    """Continuous-time check: RK4 on (R_OC, p_OC) in R^12 with w, v = law(X_CO)."""
    def proj_so3(R):
        U, _, Vt = np.linalg.svd(R)
        return U @ Vt

    def f(y):
        R = y[:9].reshape(3, 3)
        X_OC = RigidTransform(RotationMatrix(proj_so3(R)), y[9:])
        tw = law(X_OC.inverse())
        return np.concatenate([(R @ se3.skew(tw[3:])).ravel(), R @ tw[:3]])

    X_OC = X_CO0.inverse()
    y = np.concatenate([X_OC.rotation().matrix().ravel(), X_OC.translation()])
    out = [y]
    for _ in range(int(round(t_final / h))):
        k1 = f(y)
        k2 = f(y + h / 2 * k1)
        k3 = f(y + h / 2 * k2)
        k4 = f(y + h * k3)
        y = y + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        out.append(y)
    Y = np.array(out)
    poses = [RigidTransform(RotationMatrix(proj_so3(r.reshape(3, 3))), p).inverse()
             for r, p in zip(Y[:, :9], Y[:, 9:])]
    return Y[:, 9:], poses


def _chord_deviation(points, a, b) -> float:
    d = (b - a) / np.linalg.norm(b - a)
    r = points - a
    return float(np.linalg.norm(r - np.outer(r @ d, d), axis=1).max() / np.linalg.norm(b - a))


def _pbvs_discrete(pb, T, t_final):
    X_CO = X_CO_VISP
    centres = [X_CO.inverse().translation()]
    for _ in range(int(round(t_final / T))):
        X_CO = _step(X_CO, pb.compute(X_CO=X_CO).twist, T)
        centres.append(X_CO.inverse().translation())
    return np.array(centres), X_CO


def test_pbvs_cdtc_straight_line():
    """The camera centre moves on the chord to the goal: exactly in continuous time; with the
    exp integration over T, the rotation drags it sideways by O(lambda T theta) (the SE(3)
    exponential's [w]x v term), 0.13% at T = 0.04 here, halving with T."""
    pb = Pbvs(X_CdO_VISP, "cdtc", law=law(0.5))
    a = X_CO_VISP.inverse().translation()
    b = X_CdO_VISP.inverse().translation()
    centres, poses = _rk4_camera(lambda X: pb.compute(X_CO=X).twist, X_CO_VISP, 0.05, 30.0)
    assert _chord_deviation(centres, a, b) < 1e-6
    assert np.linalg.norm(centres[-1] - b) < 1e-5
    dev = {}
    for T in (0.04, 0.02):
        centres, X_end = _pbvs_discrete(pb, T, 24.0)
        dev[T] = _chord_deviation(centres, a, b)
        assert se3.pose_error(X_end, X_CdO_VISP)[0] < 1e-4
    assert dev[0.04] < 0.01
    assert dev[0.04] / dev[0.02] == pytest.approx(2.0, rel=0.05)      # first order in T
    # the other form does not move the camera straight
    pb_cto = Pbvs(X_CdO_VISP, "cto", law=law(0.5))
    centres, _ = _rk4_camera(lambda X: pb_cto.compute(X_CO=X).twist, X_CO_VISP, 0.05, 30.0)
    assert _chord_deviation(centres, a, b) > 0.05


def test_pbvs_cto_object_origin_straight_in_image():
    pb = Pbvs(X_CdO_VISP, "cto", law=law(0.5))
    _, poses = _rk4_camera(lambda X: pb.compute(X_CO=X).twist, X_CO_VISP, 0.05, 30.0)
    img = np.array([X.translation()[:2] / X.translation()[2] for X in poses])
    a, b = img[0], np.zeros(2)                       # the goal: the origin on the optical axis
    assert np.linalg.norm(img[-1] - b) < 1e-6
    n = np.array([-(b - a)[1], (b - a)[0]]) / np.linalg.norm(b - a)
    assert np.abs((img - a) @ n).max() / np.linalg.norm(b - a) < 1e-6
    pb_cdtc = Pbvs(X_CdO_VISP, "cdtc", law=law(0.5))
    _, poses = _rk4_camera(lambda X: pb_cdtc.compute(X_CO=X).twist, X_CO_VISP, 0.05, 30.0)
    img = np.array([X.translation()[:2] / X.translation()[2] for X in poses])
    assert np.abs((img - a) @ n).max() / np.linalg.norm(b - a) > 0.05


def test_pbvs_validation():
    pb = Pbvs(X_CdO_VISP)
    assert pb.inputs == ("X_CO",)
    with pytest.raises(ValueError, match="X_CO"):
        pb.compute(xy=np.zeros((4, 2)))
    with pytest.raises(ValueError, match="form"):
        Pbvs(X_CdO_VISP, form="ctcd")
    with pytest.raises(ValueError, match="desired pose"):
        Pbvs(None)


# =============================================================================
# Homography and its decomposition
# =============================================================================
# =============================================================================
# 2.5D
# =============================================================================
def _run_25d(scheme, X_CO, T, steps, record=None):
    for _ in range(steps):
        pr = _project(X_CO)
        assert np.all(pr.in_front)
        out = scheme.compute(xy=pr.xy, Z=pr.depth, X_CO=X_CO)
        if record is not None:
            record.append((X_CO, out))
        X_CO = _step(X_CO, out.twist, T)
    return X_CO


@pytest.mark.parametrize("source", ["pose", "homography"])
def test_hybrid25d_rotation_decays_geometrically(source):
    """theta_k / theta_0 = (1 - lambda T)^k to 1e-9: the rotation part of exp(v T) is
    exp([w T]x) whatever v is, and w = -lambda theta u keeps the axis, so
    cdRc(k+1) = exp((1 - lambda T)[theta u]x) exactly.  (With OpenCV 5's float32
    findHomography alone the floor would be ~1e-7: the float64 refinement is needed.)"""
    lam, T = 0.5, 0.04
    h = Hybrid25D(law=law(lam), depth_ratio_source=source, desired_pose=X_CdO_VISP, object_points=SQUARE_O)
    rec = []
    _run_25d(h, X_CO_VISP, T, 150, rec)
    theta0 = rec[0][1].details["theta"]
    u0 = rec[0][1].error[3:] / theta0
    for k, (X_CO, out) in enumerate(rec):
        true_tu = se3.theta_u((X_CdO_VISP @ X_CO.inverse()).rotation())
        assert np.linalg.norm(true_tu) / theta0 == pytest.approx((1 - lam * T) ** k, abs=1e-9)
        np.testing.assert_allclose(out.error[3:], true_tu, atol=1e-9)
        np.testing.assert_allclose(true_tu / np.linalg.norm(true_tu), u0, atol=1e-9)


def test_hybrid25d_translation_error_is_geometric_only_to_first_order():
    """e_v = (x - x*, y - y*, log rho) is not exactly (1 - lambda T)^k e_v(0): v and w act
    together over T (Lv, Lvw vary within the step), 0.19% off at T = 0.04, O(T)."""
    dev = {}
    for T in (0.04, 0.01):
        h = Hybrid25D(law=law(0.5), depth_ratio_source="pose", desired_pose=X_CdO_VISP,
                      object_points=SQUARE_O)
        rec = []
        _run_25d(h, X_CO_VISP, T, int(round(6.0 / T)), rec)
        e0 = rec[0][1].error[:3]
        dev[T] = max(np.linalg.norm(out.error[:3] - (1 - 0.5 * T) ** k * e0)
                     for k, (_, out) in enumerate(rec)) / np.linalg.norm(e0)
    assert 1e-4 < dev[0.04] < 5e-3
    assert dev[0.04] / dev[0.01] == pytest.approx(4.0, rel=0.1)


@pytest.mark.parametrize("source", ["pose", "homography"])
@pytest.mark.parametrize("factor", [0.5, 1.0, 2.0, 5.0, 10.0])
def test_hybrid25d_converges_with_wrong_Zstar(source, factor):
    """ViSP's start cMo = (0.15, -0.1, 1; theta u = (10, -10, 50) deg), goal 0.75 m ahead;
    Z*^ = factor Z* only scales the translational gain: converges for 0.5x .. 10x."""
    h = Hybrid25D(law=law(0.5), depth_ratio_source=source, Zstar_estimate=factor * 0.75,
                  desired_pose=X_CdO_VISP, object_points=SQUARE_O)
    rec = []
    X_end = _run_25d(h, X_CO_VISP, 0.04, 1000, rec)
    dt, dr = se3.pose_error(X_end, X_CdO_VISP)
    assert dt < 1e-4 and dr < 1e-6
    assert all(np.all(_project(X).visible) for X, _ in rec)
    # the depth ratio is measured, not estimated
    X0, out0 = rec[0]
    assert out0.details["rho"] == pytest.approx(_in_camera(X0, SQUARE_O)[0, 2] / 0.75, rel=1e-9)


def test_hybrid25d_homography_and_pose_sources_agree():
    rng = np.random.default_rng(30)
    for ref in (0, 2, "centroid"):
        hh = Hybrid25D(law=law(0.5), depth_ratio_source="homography", desired_pose=X_CdO_VISP,
                       object_points=SQUARE_O, reference=ref)
        hp = Hybrid25D(law=law(0.5), depth_ratio_source="pose", desired_pose=X_CdO_VISP,
                       object_points=SQUARE_O, reference=ref)
        for _ in range(20):
            X_CO = _looking_pose(rng, 60, 0.4, 1.5)
            a = hh.compute(xy=_project(X_CO).xy)
            b = hp.compute(X_CO=X_CO)
            np.testing.assert_allclose(a.twist, b.twist, atol=1e-9)
            np.testing.assert_allclose(a.error, b.error, atol=1e-9)
            assert a.condition_number == pytest.approx(b.condition_number, rel=1e-6)


def test_hybrid25d_reference_point_moves_straight_in_image():
    """With Z*^ = Z*, e_v = (x - x*, y - y*, log rho) decays as exp(-lambda t) in continuous
    time: the reference point's image goes straight to its goal (RK4 check)."""
    h = Hybrid25D(law=law(0.5), depth_ratio_source="pose", desired_pose=X_CdO_VISP,
                  object_points=SQUARE_O, reference=1)
    _, poses = _rk4_camera(lambda X: h.compute(X_CO=X).twist, X_CO_VISP, 0.05, 30.0)
    img = np.array([_in_camera(X, SQUARE_O)[1, :2] / _in_camera(X, SQUARE_O)[1, 2] for X in poses])
    a, b = img[0], h._ref_star[:2]
    n = np.array([-(b[1] - a[1]), b[0] - a[0]]) / np.linalg.norm(np.subtract(b, a))
    assert np.abs((img - a) @ n).max() / np.linalg.norm(np.subtract(b, a)) < 1e-6


def test_hybrid25d_validation():
    xd = _project(X_CdO_VISP).xy
    with pytest.raises(ValueError, match="at least 4 points"):
        Hybrid25D(desired_xy=xd[:3], Zstar_estimate=0.75)
    with pytest.raises(ValueError, match="Zstar_estimate"):
        Hybrid25D(desired_xy=xd)
    with pytest.raises(ValueError, match="desired_pose"):
        Hybrid25D(depth_ratio_source="pose", Zstar_estimate=0.75, desired_xy=xd)
    with pytest.raises(ValueError, match="depth_ratio_source"):
        Hybrid25D(depth_ratio_source="depth", desired_xy=xd, Zstar_estimate=0.75)
    with pytest.raises(ValueError, match="reference"):
        Hybrid25D(desired_xy=xd, Zstar_estimate=0.75, reference=4)
    with pytest.raises(ValueError, match="coplanar"):
        Hybrid25D(desired_pose=X_CdO_VISP, object_points=SQUARE_O + [[0, 0, 0], [0, 0, 0.1], [0, 0, 0],
                                                                    [0, 0, 0]])
    h = Hybrid25D(desired_xy=xd, Zstar_estimate=0.75)
    assert h.inputs == ("xy",)
    with pytest.raises(ValueError, match="xy"):
        h.compute(X_CO=X_CO_VISP)
    with pytest.raises(ValueError, match="4 points"):
        h.compute(xy=xd[:3])
    hp = Hybrid25D(depth_ratio_source="pose", desired_pose=X_CdO_VISP, object_points=SQUARE_O)
    assert hp.inputs == ("X_CO",)
    with pytest.raises(ValueError, match="X_CO"):
        hp.compute(xy=xd)


# =============================================================================
# Partitioned IBVS
# =============================================================================
def _run_points(compute, X_CO, T, steps):
    """Loop returning (final X_CO, max retreat of the target origin depth beyond Z*, max lateral
    offset of the camera centre from the target normal axis, all points stayed visible)."""
    Zs = X_CdO_VISP.translation()[2]
    retreat, lateral, visible = 0.0, 0.0, True
    for _ in range(steps):
        pr = _project(X_CO)
        if not np.all(pr.in_front):
            return X_CO, math.inf, lateral, False
        visible &= bool(np.all(pr.visible))
        X_CO = _step(X_CO, compute(pr), T)
        retreat = max(retreat, X_CO.translation()[2] - Zs)
        lateral = max(lateral, float(np.linalg.norm(X_CO.inverse().translation()[:2])))
    return X_CO, retreat, lateral, visible


def _rotated_about_axis(deg):
    return se3.pose([0, 0, 0], [0, 0, math.radians(deg)]).inverse() @ X_CdO_VISP


@pytest.mark.parametrize("deg", [90, 170, 180])
@pytest.mark.parametrize("depth,interaction", [("true", "current"), ("Z*", "current"),
                                               ("true", "desired")])
def test_partitioned_pure_rotation_about_optical_axis(deg, depth, interaction):
    """Converges with no retreat beyond 1% of Z*.  A pure rotation in exact arithmetic; with
    the current L_xy and per-point true depths, round-off (1e-16 depth differences) grows
    into an orbiting excursion at 170-180 deg (tilt ~50 deg, lateral ~0.5 m, retreat
    < 0.03%), which equal depths or the desired L_xy do not excite."""
    Zs = 0.75
    xd = _project(X_CdO_VISP).xy
    part = PartitionedIbvs(xd, law=law(0.5, interaction=interaction), gain_z=0.5, gain_wz=0.5,
                           desired_depth=Zs)
    assert part.segment == (0, 2)                     # the longest: a diagonal

    def compute(pr):
        Z = pr.depth if depth == "true" else np.full(4, Zs)
        return part.compute(xy=pr.xy, Z=Z).twist

    X_end, retreat, lateral, visible = _run_points(compute, _rotated_about_axis(deg), 0.04, 1000)
    dt, dr = se3.pose_error(X_end, X_CdO_VISP)
    assert dt < 1e-6 and dr < 1e-6
    assert retreat < 0.01 * Zs
    assert visible
    if not (depth == "true" and interaction == "current" and deg > 90):
        assert lateral < 1e-9


@pytest.mark.parametrize("deg", [90, 170])
def test_classical_ibvs_retreats_on_the_same_task(deg):
    """The check above can fail: point IBVS retreats by 42% (90 deg) and 11x Z* (170 deg)."""
    xd = _project(X_CdO_VISP).xy
    ibvs = PointIbvs(CAM, xd, np.full(4, 0.75))
    _, retreat, _, _ = _run_points(lambda pr: ibvs.compute(pr.xy, pr.depth).twist,
                                   _rotated_about_axis(deg), 0.04, 400)
    assert retreat > 0.3 * 0.75


def test_partitioned_converges_from_visp_start():
    xd = _project(X_CdO_VISP).xy
    part = PartitionedIbvs(xd, law=law(0.5), gain_z=0.5, gain_wz=0.5)
    X_end, retreat, _, visible = _run_points(lambda pr: part.compute(xy=pr.xy, Z=pr.depth).twist,
                                             X_CO_VISP, 0.04, 1500)
    dt, dr = se3.pose_error(X_end, X_CdO_VISP)
    assert dt < 1e-5 and dr < 1e-5 and visible


def test_partitioned_z_laws_signs():
    """Closer than desired -> vz < 0 (back off); image turned by +phi -> wz turns it back."""
    xd = _project(X_CdO_VISP).xy
    part = PartitionedIbvs(xd, law=law(0.5), gain_z=0.5, gain_wz=0.5)
    near = se3.pose([0, 0, -0.2]) @ X_CdO_VISP
    out = part.compute(xy=_project(near).xy, Z=0.55)
    assert out.twist[2] < 0 and abs(out.twist[5]) < 1e-12
    turned = _rotated_about_axis(20)
    out = part.compute(xy=_project(turned).xy, Z=0.75)
    # one step of the command reduces the image angle error
    e0 = abs(out.details["theta_error"])
    e1 = abs(part.compute(xy=_project(_step(turned, out.twist, 0.04)).xy, Z=0.75).details["theta_error"])
    assert e1 < e0
    assert out.details["theta_error"] == pytest.approx(
        moments.wrap_angle(moments.segment_angle(_project(turned).xy, 0, 2) - part.theta_star))


def test_partitioned_validation():
    xd = _project(X_CdO_VISP).xy
    with pytest.raises(ValueError, match="at least 3 points"):
        PartitionedIbvs(xd[:2])
    with pytest.raises(ValueError, match="segment"):
        PartitionedIbvs(xd, segment=(1, 1))
    with pytest.raises(ValueError, match="segment"):
        PartitionedIbvs(xd, segment=(0, 4))
    with pytest.raises(ValueError, match="gain_z"):
        PartitionedIbvs(xd, gain_z=0.0)
    with pytest.raises(ValueError, match="area"):
        PartitionedIbvs(np.array([[0.0, 0.0], [0.1, 0.0], [0.2, 0.0]]))
    with pytest.raises(ValueError, match="desired_depth"):
        PartitionedIbvs(xd, law=law(interaction="desired"))
    with pytest.raises(ValueError, match="desired_depth"):
        PartitionedIbvs(xd, law=law(interaction="mean"))
    part = PartitionedIbvs(xd)
    assert part.inputs == ("xy", "Z")
    with pytest.raises(ValueError, match="Z"):
        part.compute(xy=xd)
    with pytest.raises(ValueError, match="xy"):
        part.compute(Z=np.full(4, 0.75))
    with pytest.raises(ValueError, match="4 points"):
        part.compute(xy=xd[:3], Z=0.75)


@pytest.mark.parametrize("axis", [(1.0, 0.0, 0.0), (0.0, 0.0, 1.0), (0.3, -0.5, 0.8)])
def test_pbvs_from_theta_pi(axis):
    """At theta = pi the axis sign of theta u is arbitrary; either one decreases theta."""
    u = np.asarray(axis) / np.linalg.norm(axis)
    X_CO = se3.pose([0.05, 0.02, 0.1], math.pi * u) @ X_CdO_VISP
    pb = Pbvs(X_CdO_VISP, "cdtc", law=law(0.5))
    assert pb.compute(X_CO=X_CO).details["theta"] == pytest.approx(math.pi, abs=1e-9)
    for _ in range(700):
        X_CO = _step(X_CO, pb.compute(X_CO=X_CO).twist, 0.04)
    dt, dr = se3.pose_error(X_CO, X_CdO_VISP)
    assert dt < 1e-5 and dr < 1e-5


def test_partitioned_with_the_one_law_matches_the_papers_formula():
    """The partitioned task through ServoLaw equals the paper's law computed by hand:
    wz = gain_wz wrap(theta - theta*), vz = gain_z ln(sigma*/sigma),
    (vx, vy, wx, wy) = -L_xy_hat^+ (lambda e + L_z (vz, wz)), for current, desired and mean L_xy."""
    xd = _project(X_CdO_VISP).xy
    X = se3.pose([0.03, -0.02, 0.9], np.radians([5.0, -4.0, 60.0]))
    pr = _project(X)
    Z, Zs = pr.depth, _project(X_CdO_VISP).depth
    for interaction in ("current", "desired", "mean"):
        part = PartitionedIbvs(xd, law=law(0.4, interaction=interaction), gain_z=0.7, gain_wz=0.9,
                               desired_depth=Zs)
        out = part.compute(xy=pr.xy, Z=Z)
        i, j = part.segment
        e_theta = moments.wrap_angle(moments.segment_angle(pr.xy, i, j) - moments.segment_angle(xd, i, j))
        vz = 0.7 * math.log(moments.sqrt_area(xd) / moments.sqrt_area(pr.xy))
        wz = 0.9 * e_theta
        L = point_interaction_matrix(pr.xy, Z)
        Ls = point_interaction_matrix(xd, Zs)
        L_hat = {"current": L, "desired": Ls, "mean": 0.5 * (L + Ls)}[interaction]
        xy_cols = [0, 1, 3, 4]
        rhs = 0.4 * (pr.xy - xd).reshape(-1) + L[:, [2, 5]] @ [vz, wz]
        v_xy = -np.linalg.pinv(L_hat[:, xy_cols]) @ rhs
        np.testing.assert_allclose(out.twist[[2, 5]], [vz, wz], atol=1e-12)
        np.testing.assert_allclose(out.twist[xy_cols], v_xy, atol=1e-10)
        assert out.condition_number == pytest.approx(np.linalg.cond(L_hat[:, xy_cols]), rel=1e-9)


def test_partitioned_adaptive_gain_scales_every_axis():
    """An adaptive law gain lambda(||e1||) scales the decoupled axes too (ratios to lambda(0))."""
    from drake_vs.core.gain import AdaptiveGain
    xd = _project(X_CdO_VISP).xy
    g = AdaptiveGain(gain_at_zero=2.0, gain_at_infinity=0.2, slope_at_zero=20.0)
    part = PartitionedIbvs(xd, law=ServoLaw(gain=g))
    near = _project(se3.pose([0.0, 0.0, 0.01]) @ X_CdO_VISP)
    far = _project(se3.pose([0.05, 0.0, 0.3], np.radians([0, 0, 40.0])) @ X_CdO_VISP)
    a, b = part.compute(xy=near.xy, Z=near.depth), part.compute(xy=far.xy, Z=far.depth)
    assert a.gain > b.gain and a.gain == pytest.approx(g(float(np.abs(a.e1).max())))
    assert b.gain == pytest.approx(g(float(np.abs(b.e1).max())))


def test_hybrid25d_interaction_choice_changes_the_law_and_each_matches_its_formula():
    """2.5D through the one law: the current L gives Malis' closed form
    w = -lambda theta u, v = -Lv^-1 (lambda e_v + Lvw w); the desired L* (at x*, y*, Z*,
    theta u = 0, written out from the rows of Chaumette & Hutchinson 2006) gives v = -lambda L*^-1 e; they differ."""
    lam = 0.6
    X_CO = se3.pose([0.05, -0.04, 0.9], np.radians([8.0, -6.0, 40.0]))
    out = {}
    for interaction in ("current", "desired"):
        h = Hybrid25D(law=law(lam, interaction=interaction), depth_ratio_source="pose",
                      desired_pose=X_CdO_VISP, object_points=SQUARE_O, reference="centroid")
        out[interaction] = o = h.compute(X_CO=X_CO)
        x, y = o.details["reference_xy"]
        Z = o.details["Z_used"]
        e = o.error
        xs, ys, Zs = h.s_star[0], h.s_star[1], h.Zstar_used
        if interaction == "current":
            w = -lam * e[3:]
            Lv = np.array([[-1, 0, x], [0, -1, y], [0, 0, -1]]) / Z
            Lvw = np.array([[x * y, -(1 + x * x), y], [1 + y * y, -x * y, -x], [-y, x, 0]])
            expected = np.concatenate([-np.linalg.solve(Lv, lam * e[:3] + Lvw @ w), w])
        else:
            Ls = np.zeros((6, 6))
            Ls[:3, :3] = np.array([[-1, 0, xs], [0, -1, ys], [0, 0, -1]]) / Zs
            Ls[:3, 3:] = np.array([[xs * ys, -(1 + xs * xs), ys], [1 + ys * ys, -xs * ys, -xs], [-ys, xs, 0]])
            Ls[3:, 3:] = np.eye(3)
            expected = -lam * np.linalg.solve(Ls, e)
        np.testing.assert_allclose(o.twist, expected, rtol=1e-9, atol=1e-12)
    assert np.abs(out["current"].twist - out["desired"].twist).max() > 1e-3
