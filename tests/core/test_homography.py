"""The two-view homography and its decomposition (drake_vs.core.homography)."""
import math

import numpy as np
import pytest

from drake_vs.core import se3
from drake_vs.core.homography import decompose_homography, euclidean_homography

from scenes import (SQUARE_O, X_CdO_VISP, in_camera as _in_camera, looking_pose as _looking_pose,
                    rot_err as _rot_err)


def test_euclidean_homography_exact_and_normalised():
    P_O = np.vstack([SQUARE_O, [[0.03, 0.07, 0.0]]])
    rng = np.random.default_rng(20)
    for _ in range(50):
        X_CdO = _looking_pose(rng, 40, 0.5, 1.0)
        X_CO = _looking_pose(rng, 60, 0.3, 2.0)
        pd, pc = _in_camera(X_CdO, P_O), _in_camera(X_CO, P_O)
        H = euclidean_homography(pd[:, :2] / pd[:, 2:], pc[:, :2] / pc[:, 2:])
        X_CCd = X_CO @ X_CdO.inverse()
        n = X_CdO.rotation().matrix()[:, 2]
        d = n @ X_CdO.translation()
        H_true = X_CCd.rotation().matrix() + np.outer(X_CCd.translation(), n) / d
        np.testing.assert_allclose(H, H_true, atol=1e-11)
        # (H p*)_3 = Z / Z*
        q = np.column_stack([pd[:, :2] / pd[:, 2:], np.ones(len(P_O))]) @ H.T
        np.testing.assert_allclose(q[:, 2], pc[:, 2] / pd[:, 2], rtol=1e-11)


@pytest.mark.parametrize("desired", ["fronto", "tilted"])
def test_homography_decomposition_picks_the_truth(desired):
    """Visibility leaves 2 solutions (sometimes 1); the desired-plane normal picks the truth:
    the default prior (0, 0, 1) for a fronto-parallel desired view, the model's normal otherwise."""
    P_O = np.vstack([SQUARE_O, [[0.03, 0.07, 0.0]]])
    rng = np.random.default_rng(21)
    visible_counts = []
    for _ in range(300):
        X_CdO = X_CdO_VISP if desired == "fronto" else _looking_pose(rng, 40, 0.5, 1.0)
        X_CO = _looking_pose(rng, 70, 0.3, 2.0)
        pd, pc = _in_camera(X_CdO, P_O), _in_camera(X_CO, P_O)
        xd, xc = pd[:, :2] / pd[:, 2:], pc[:, :2] / pc[:, 2:]
        H = euclidean_homography(xd, xc)
        n_true = X_CdO.rotation().matrix()[:, 2]
        prior = (0.0, 0.0, 1.0) if desired == "fronto" else n_true
        R, t, n, info = decompose_homography(H, xd, xc, prior)
        X_CCd = X_CO @ X_CdO.inverse()
        assert _rot_err(R, X_CCd.rotation()) < 1e-9
        np.testing.assert_allclose(n, n_true, atol=1e-8)
        np.testing.assert_allclose(t, X_CCd.translation() / (n_true @ X_CdO.translation()), atol=1e-8)
        visible_counts.append(info["num_visible"])
    assert set(visible_counts) <= {1, 2} and 2 in visible_counts


@pytest.mark.parametrize("t_over_d", [1e-5, 3e-4])
def test_homography_near_pure_rotation(t_over_d):
    """OpenCV returns R = H (not a rotation) when |H^T H - I| < 1e-3; the fallback fits R on the
    plane directions: exact with the true normal, within |t/d*| x (prior error) otherwise."""
    P_O = np.vstack([SQUARE_O, [[0.03, 0.07, 0.0]]])
    rng = np.random.default_rng(40)
    for _ in range(20):
        X_CdO = _looking_pose(rng, 40, 0.5, 1.0)
        n_true = X_CdO.rotation().matrix()[:, 2]
        d = n_true @ X_CdO.translation()
        u = rng.normal(size=3)
        X_CCd = se3.pose(t_over_d * d * u / np.linalg.norm(u), rng.normal(size=3) * 0.2)
        X_CO = X_CCd @ X_CdO
        pd, pc = _in_camera(X_CdO, P_O), _in_camera(X_CO, P_O)
        xd, xc = pd[:, :2] / pd[:, 2:], pc[:, :2] / pc[:, 2:]
        H = euclidean_homography(xd, xc)
        R, t, n, info = decompose_homography(H, xd, xc, n_true)
        assert info["near_pure_rotation"]
        assert _rot_err(R, X_CCd.rotation()) < 1e-10
        np.testing.assert_allclose(t, X_CCd.translation() / d, atol=1e-10)
        R, *_ = decompose_homography(H, xd, xc, (0.0, 0.0, 1.0))          # a wrong prior
        delta = math.acos(n_true[2])
        assert _rot_err(R, X_CCd.rotation()) < 2 * t_over_d * max(delta, 1e-3)


def _view(points, X_OC):
    X_CO = X_OC.inverse()
    p = np.array([X_CO.multiply(q) for q in points])
    return p[:, :2] / p[:, 2:]


def _camera(theta_deg, distance, dx=0.0, tilt=0.0):
    """A camera looking down -z of the target plane z = 0, rotated about its optical axis."""
    from pydrake.math import RigidTransform, RotationMatrix
    R = RotationMatrix.MakeXRotation(np.pi + tilt) @ RotationMatrix.MakeZRotation(np.radians(theta_deg))
    return RigidTransform(R, [dx, 0.0, distance])


@pytest.mark.parametrize("dx, tilt", [(1e-7, 0.0), (0.0, 1e-8), (0.0, 0.0)])
def test_decomposition_when_t_is_parallel_to_n(dx, tilt):
    """A fronto-parallel view rotated about the optical axis and approached along the
    normal (t nearly parallel to n): OpenCV 4.x's decomposeHomographyMat returns NaN there;
    the result is still the true displacement (the SVD method), not NaN."""
    P = np.array([[-0.1, -0.1, 0.0], [0.1, -0.1, 0.0], [0.1, 0.1, 0.0], [-0.1, 0.1, 0.0]])
    X_OCd, X_OC = _camera(0.0, 0.75), _camera(14.4, 0.97, dx, tilt)
    desired, current = _view(P, X_OCd), _view(P, X_OC)
    H = euclidean_homography(desired, current)
    R, t, n, _ = decompose_homography(H, desired, current)
    X_CCd = X_OC.inverse() @ X_OCd
    np.testing.assert_allclose(R, X_CCd.rotation().matrix(), atol=1e-6)
    np.testing.assert_allclose(t, X_CCd.translation() / 0.75, atol=1e-6)
    np.testing.assert_allclose(n, [0.0, 0.0, 1.0], atol=1e-6)


def test_svd_decomposition_equals_opencv_where_opencv_is_finite():
    import cv2

    from drake_vs.core.homography import _decompose_svd
    P = np.array([[-0.1, -0.1, 0.0], [0.1, -0.1, 0.0], [0.1, 0.1, 0.0], [-0.1, 0.1, 0.0]])
    compared = 0
    for theta, distance, dx, tilt in [(14.4, 0.97, 0.1, 0.2), (30.0, 1.0, 0.1, 0.2), (60.0, 0.9, -0.05, 0.3),
                                      (120.0, 1.1, 0.2, -0.1)]:
        X_OCd, X_OC = _camera(0.0, 0.75), _camera(theta, distance, dx, tilt)
        desired, current = _view(P, X_OCd), _view(P, X_OC)
        H = euclidean_homography(desired, current)
        # whichever path decompose_homography takes, the true displacement
        R, t, n, _ = decompose_homography(H, desired, current)
        X_CCd = X_OC.inverse() @ X_OCd
        np.testing.assert_allclose(R, X_CCd.rotation().matrix(), atol=1e-9)
        np.testing.assert_allclose(t, X_CCd.translation() / 0.75, atol=1e-9)
        _, Rs, ts, ns = cv2.decomposeHomographyMat(H, np.eye(3))
        if not all(np.all(np.isfinite(R)) for R in Rs):
            continue
        compared += 1
        ours = _decompose_svd(H)
        for R, t, n in zip(Rs, ts, ns):
            best = min(ours, key=lambda s: np.abs(s[0] - R).max() + np.abs(s[2] - n.ravel()).max())
            np.testing.assert_allclose(best[0], R, atol=1e-9)
            np.testing.assert_allclose(best[1], t.ravel(), atol=1e-9)
            np.testing.assert_allclose(best[2], n.ravel(), atol=1e-9)
    assert compared >= 1
