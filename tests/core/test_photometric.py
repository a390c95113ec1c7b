"""Direct VS in the one law: the normal-equations path equals the SVD path, the
Levenberg-Marquardt law equals its closed form, a textureless image gives a singular H and
no command, and the photometric task (luminance, PCA, DCT) converges on analytic images."""
import math

import numpy as np
import pytest

from drake_vs.core import se3
from drake_vs.core.camera import CameraIntrinsics
from drake_vs.core.features.luminance import Luminance
from drake_vs.core.features.subspace import DctBasis, PcaBasis, load_basis, zigzag_indices
from drake_vs.core.linalg import DampedLeastSquares, LevenbergMarquardt, PseudoInverse
from drake_vs.core.photometric import InvalidMeasurement, PhotometricTask
from drake_vs.core.task import ServoLaw
from drake_vs.core.gain import ConstantGain
from scenes import plane_image

CAMERA = CameraIntrinsics(96, 72, 120.0, 120.0, 47.5, 35.5)
GOAL = se3.pose([0.0, 0.0, 0.6])


@pytest.mark.parametrize("inverse", [PseudoInverse(), DampedLeastSquares(0.3)])
def test_tall_L_takes_the_normal_path_with_the_same_result(inverse):
    rng = np.random.default_rng(0)
    L = rng.normal(size=(2000, 6)) * [1, 2, 3, 1, 0.5, 4]
    e = rng.normal(size=2000)
    law = ServoLaw(inverse=inverse, gain=ConstantGain(2.0))
    out = law.compute(e, np.zeros_like(e), L)
    U, S, Vt = np.linalg.svd(L, full_matrices=False)
    f = 1 / S if isinstance(inverse, PseudoInverse) else S / (S ** 2 + inverse.damping ** 2)
    assert np.allclose(out.twist, -2.0 * (Vt.T * f) @ U.T @ e, rtol=1e-9, atol=1e-12)
    assert out.condition_number == pytest.approx(S[0] / S[-1], rel=1e-9)
    de_dt = rng.normal(size=2000)       # feed-forward through the same inverse
    ff = law.compute(e, np.zeros_like(e), L, de_dt=de_dt)
    assert np.allclose(ff.twist - out.twist, -(Vt.T * f) @ U.T @ de_dt, atol=1e-12)


def test_levenberg_marquardt_is_its_closed_form_with_the_mu_schedule():
    rng = np.random.default_rng(1)
    L = rng.normal(size=(300, 6)) * [1, 2, 3, 1, 0.5, 4]
    e = rng.normal(size=300)
    lm = LevenbergMarquardt(mu=0.01, schedule=((3.6, 1e-4),))
    law = ServoLaw(inverse=lm, gain=ConstantGain(30.0), interaction="desired")
    H = L.T @ L
    def expected(mu):
        return -30.0 * np.linalg.solve(H + mu * np.diag(np.diag(H)), L.T @ e)
    # the schedule's clock is the time since the servo's first valid step, t0 (a robot's
    # first sample is at an offset): t - t0
    for t, mu in ((0.5, 0.01), (4.06, 0.01), (4.1, 1e-4), (10.0, 1e-4)):
        v = law.compute(e, np.zeros_like(e), None, L, t=t, t0=0.5, e1_initial=np.zeros(6)).twist
        assert np.allclose(v, expected(mu), rtol=1e-9), t
    # the first valid step (e1_initial None: it defines t0) is at elapsed time 0
    assert np.allclose(law.compute(e, 0 * e, None, L, t=10.0).twist, expected(0.01), rtol=1e-9)
    # mu = 0 is Gauss-Newton: the pseudo-inverse
    v = ServoLaw(inverse=LevenbergMarquardt(0.0)).compute(e, 0 * e, L).twist
    assert np.allclose(v, -0.5 * np.linalg.pinv(L) @ e, rtol=1e-9)
    with pytest.raises(ValueError, match="ascending"):
        LevenbergMarquardt(schedule=((2.0, 0.1), (1.0, 0.1)))
    with pytest.raises(ValueError, match="mu"):
        LevenbergMarquardt(mu=-1.0)


@pytest.mark.parametrize("inverse", [LevenbergMarquardt(0.01), PseudoInverse()])
def test_textureless_image_is_a_singular_H_and_no_command(inverse):
    feature = Luminance(CAMERA, border=5)
    flat = np.full((CAMERA.height, CAMERA.width), 100.0, np.float32)
    with pytest.raises(ValueError, match="no texture"):
        PhotometricTask(feature, flat, ServoLaw(inverse=inverse))
    # a textured goal, a textureless current image (the light went out): the task gives no
    # command (the servo system marks the step invalid), with what it measured
    goal, _ = plane_image(CAMERA, GOAL)
    task = PhotometricTask(feature, goal.astype(np.float32), ServoLaw(inverse=inverse))
    with pytest.raises(InvalidMeasurement, match="flat") as info:
        task.compute(image=flat)
    assert info.value.details["image_error_rms"] > 10
    # and the law itself, given the zero L of a flat image: a singular H, no command
    out = ServoLaw(inverse=inverse).compute(np.ones(feature.size), np.zeros(feature.size),
                                            feature.interaction_matrix(flat, 1.0))
    assert math.isinf(out.condition_number)
    assert np.array_equal(out.twist, np.zeros(6))


def test_a_step_with_too_little_of_the_panel_gives_no_command():
    feature = Luminance(CAMERA, border=5)
    goal, Z = plane_image(CAMERA, GOAL)
    task = PhotometricTask(feature, goal.astype(np.float32), ServoLaw(interaction="desired"), depth=0.6)
    depth = Z.copy()
    depth[:, : CAMERA.width * 2 // 3] = np.inf           # two thirds of the view see nothing
    with pytest.raises(InvalidMeasurement, match="covers") as info:
        task.compute(image=goal.astype(np.float32), depth_image=depth)
    assert info.value.details["panel_coverage"] < 0.5
    assert task.compute(image=goal.astype(np.float32), depth_image=Z).details["panel_coverage"] == 1.0


def servo(task, X_CO, T=0.04, steps=200):
    """Close the loop on analytic images; returns the final pose and the errors."""
    errors = []
    for _ in range(steps):
        I, Z = plane_image(CAMERA, X_CO)
        out = task.compute(image=I.astype(np.float32), depth_image=Z)
        errors.append(out.details["image_error_rms"])
        X_CO = se3.se3_exp(out.twist, T).inverse() @ X_CO
    return X_CO, errors


def pose_error(X_CO):
    D = GOAL.inverse() @ X_CO
    return np.linalg.norm(D.translation()), math.degrees(np.linalg.norm(se3.theta_u(D.rotation())))


START = se3.pose([0.01, -0.01, 0.63], np.radians([2.0, -2.0, 4.0]))


@pytest.mark.parametrize("interaction,inverse", [("desired", LevenbergMarquardt(0.01)),
                                                 ("current", PseudoInverse()), ("mean", PseudoInverse())])
def test_luminance_task_converges_on_analytic_images(interaction, inverse):
    feature = Luminance(CAMERA, border=5)
    goal, Zg = plane_image(CAMERA, GOAL)
    law = ServoLaw(interaction=interaction, inverse=inverse, gain=ConstantGain(10.0))
    task = PhotometricTask(feature, goal.astype(np.float32), law, depth=0.6)
    X, errors = servo(task, START)
    dp, dr = pose_error(X)
    assert errors[-1] < 0.01 * errors[0]
    assert dp < 1e-4 and dr < 0.01


def training_regions(feature, n=60, seed=0):
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        X_CO = se3.pose(rng.uniform(-0.02, 0.02, 3) + [0, 0, 0.6], np.radians(rng.uniform(-4, 4, 3)))
        out.append(feature.value(plane_image(CAMERA, X_CO)[0]))
    return np.array(out)


def test_pca_and_dct_tasks_converge_and_L_s_is_U_T_L_I():
    feature = Luminance(CAMERA, border=4)                  # a 64 x 88 region (even sides)
    goal, _ = plane_image(CAMERA, GOAL)
    goal = goal.astype(np.float32)
    pca = PcaBasis.fit(training_regions(feature), 32, feature.shape)
    dct = DctBasis(32, feature.shape)
    for basis in (pca, dct):
        law = ServoLaw(interaction="desired", inverse=LevenbergMarquardt(0.01), gain=ConstantGain(10.0))
        task = PhotometricTask(feature, goal, law, depth=0.6, basis=basis)
        L_I = feature.interaction_matrix(goal, 0.6)
        assert np.allclose(task.L_star, basis.project(L_I))
        X, errors = servo(task, START, steps=300)       # the 32-coefficient DCT is the slowest
        dp, dr = pose_error(X)
        assert errors[-1] < 0.01 * errors[0], basis.kind
        assert dp < 1e-4 and dr < 0.01, basis.kind


def test_dct_is_the_orthonormal_dct_ii_in_zigzag_order(tmp_path):
    # JPEG's zig-zag of a 4 x 4 block
    assert zigzag_indices(4, 4).tolist() == [0, 1, 4, 8, 5, 2, 3, 6, 9, 12, 13, 10, 7, 11, 14, 15]
    h, w = 6, 8
    def C(N):
        k, n = np.meshgrid(np.arange(N), np.arange(N), indexing="ij")
        M = np.cos(np.pi * (2 * n + 1) * k / (2 * N)) * np.sqrt(2.0 / N)
        M[0] /= np.sqrt(2.0)
        return M
    rng = np.random.default_rng(2)
    img = rng.normal(size=(h, w))
    full = C(h) @ img @ C(w).T                    # the 2D DCT-II by its definition
    basis = DctBasis(10, (h, w))
    assert np.allclose(basis.value(img.ravel()), full.ravel()[zigzag_indices(h, w)[:10]])
    cols = rng.normal(size=(h * w, 3))
    assert np.allclose(basis.project(cols)[:, 1], basis.project(cols[:, 1]))
    with pytest.raises(ValueError, match="even"):
        DctBasis(4, (5, 8))
    basis.save(str(tmp_path / "b.npz"))
    assert load_basis(str(tmp_path / "b.npz")) == basis


def test_pca_recovers_a_low_rank_training_set(tmp_path):
    rng = np.random.default_rng(4)
    patterns = rng.normal(size=(3, 48))
    images = 10 + rng.normal(size=(40, 3)) @ patterns
    basis = PcaBasis.fit(images, 3, (6, 8))
    residual = (images - basis.mean) - (images - basis.mean) @ basis.U @ basis.U.T
    assert np.abs(residual).max() < 1e-9
    assert np.allclose(basis.U.T @ basis.U, np.eye(3))
    with pytest.raises(ValueError, match="fewer than k"):
        PcaBasis.fit(images, 5, (6, 8))
    basis.save(str(tmp_path / "p.npz"))
    again = load_basis(str(tmp_path / "p.npz"))
    assert np.array_equal(again.U, basis.U) and np.array_equal(again.mean, basis.mean)


def test_the_task_hands_the_law_H_of_its_fixed_L_star():
    feature = Luminance(CAMERA, border=5)
    goal, _ = plane_image(CAMERA, GOAL)
    law = ServoLaw(interaction="desired", inverse=LevenbergMarquardt(0.01), gain=ConstantGain(3.0))
    task = PhotometricTask(feature, goal.astype(np.float32), law, depth=0.6)
    H = task.L_star.T @ task.L_star
    assert np.allclose(task.gram_star[0], H, rtol=1e-12)
    assert not task.L_star.flags.writeable and task.L_star.base is None
    I, _ = plane_image(CAMERA, START)
    terms = task.terms(image=I.astype(np.float32))
    assert terms.gram is task.gram_star
    with_gram = task.compute(image=I.astype(np.float32)).twist
    without = law.compute(terms.s, terms.s_star, None, task.L_star).twist     # H computed afresh
    assert np.allclose(with_gram, without, rtol=1e-10, atol=1e-14)


@pytest.mark.parametrize("true_cond,resolved", [(1e5, True), (1e9, False)])
def test_the_normal_path_resolves_up_to_its_limit_and_says_so(true_cond, resolved):
    # H squares the condition number: up to about 1e7 the normal path is the pseudo-inverse
    # of L; beyond, the unresolved direction is dropped and cond reported infinite
    rng = np.random.default_rng(7)
    U, _ = np.linalg.qr(rng.normal(size=(5000, 6)))
    V, _ = np.linalg.qr(rng.normal(size=(6, 6)))
    S = np.array([1.0, 0.7, 0.5, 0.3, 0.2, 1.0 / true_cond])
    L = (U * S) @ V.T
    e = rng.normal(size=5000)
    out = ServoLaw(inverse=PseudoInverse(1e-12), gain=ConstantGain(1.0)).compute(e, 0 * e, L)
    if resolved:
        assert out.condition_number == pytest.approx(true_cond, rel=1e-3)
        assert np.allclose(out.e1, np.linalg.pinv(L, rcond=1e-12) @ e, rtol=1e-6)
    else:
        assert math.isinf(out.condition_number)
        keep = (U[:, :5] * S[:5]) @ V[:, :5].T          # L without its unresolved direction
        assert np.allclose(out.e1, np.linalg.pinv(keep) @ e, rtol=1e-6, atol=1e-9)
