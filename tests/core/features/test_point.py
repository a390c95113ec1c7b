"""Every interaction matrix against central finite differences of the projection."""
import numpy as np
import pytest

from drake_vs.core import se3
from drake_vs.core.features.point import point_interaction_matrix, point_interaction_matrix_pixels


def _project(p_C):
    return p_C[:, :2] / p_C[:, 2:3]


def _points_after_motion(p_C, twist, h):
    """Camera moves by exp(twist*h); the fixed points, re-expressed in the new camera frame."""
    X = se3.se3_exp(twist, h).inverse()
    return p_C @ X.rotation().matrix().T + X.translation()


def _finite_difference(p_C, h=1e-6, fx=1.0, fy=1.0):
    n = p_C.shape[0]
    J = np.zeros((2 * n, 6))
    scale = np.tile([fx, fy], n)
    for j in range(6):
        d = np.zeros(6)
        d[j] = 1.0
        plus = _project(_points_after_motion(p_C, d, h)).reshape(-1)
        minus = _project(_points_after_motion(p_C, d, -h)).reshape(-1)
        J[:, j] = scale * (plus - minus) / (2 * h)
    return J


def _random_points(rng, n):
    return np.column_stack([rng.uniform(-0.5, 0.5, (n, 2)), rng.uniform(0.3, 3.0, n)])


@pytest.mark.parametrize("seed", range(10))
@pytest.mark.parametrize("n", [1, 4, 7, 40])     # 40 exercises the vectorised build
def test_point_interaction_matrix_normalised(seed, n):
    rng = np.random.default_rng(seed)
    p_C = _random_points(rng, n)
    L = point_interaction_matrix(_project(p_C), p_C[:, 2])
    np.testing.assert_allclose(L, _finite_difference(p_C), rtol=1e-6, atol=1e-7)


@pytest.mark.parametrize("seed", range(5))
@pytest.mark.parametrize("n", [4, 40])
def test_point_interaction_matrix_pixels(seed, n):
    rng = np.random.default_rng(100 + seed)
    p_C = _random_points(rng, n)
    fx, fy = 812.0, 640.0
    L = point_interaction_matrix_pixels(_project(p_C), p_C[:, 2], fx, fy)
    np.testing.assert_allclose(L, _finite_difference(p_C, fx=fx, fy=fy), rtol=1e-6, atol=1e-4)


def test_batched_build_equals_single():
    rng = np.random.default_rng(7)
    xy = rng.normal(size=(5, 4, 2)) * 0.3
    Z = rng.uniform(0.5, 2.0, size=(5, 4))
    batched = point_interaction_matrix(xy, Z)
    for r in range(5):
        np.testing.assert_allclose(batched[r], point_interaction_matrix(xy[r], Z[r]), rtol=1e-15)
