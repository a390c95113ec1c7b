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


def _plain(xy, Z, fx=1.0, fy=1.0):
    """The formula of the module docstring, one point at a time."""
    xy = np.asarray(xy, dtype=float).reshape(-1, 2)
    Z = np.broadcast_to(np.asarray(Z, dtype=float), (xy.shape[0],))
    rows = []
    for (x, y), z in zip(xy, Z):
        rows.append(fx * np.array([-1 / z, 0, x / z, x * y, -(1 + x * x), y]))
        rows.append(fy * np.array([0, -1 / z, y / z, 1 + y * y, -x * y, -x]))
    return np.array(rows).reshape(-1, 6)


@pytest.mark.parametrize("n", [0, 1, 3, 4, 31, 32, 33, 40])
@pytest.mark.parametrize("scale", [(1.0, 1.0), (812.0, 640.0), (1.0, 2.0)])
def test_point_interaction_matrix_equals_formula(n, scale):
    """Both builds (Python below 32 points, numpy above) against the formula, for array,
    list and scalar depth inputs; a fresh, writable (2n, 6) float array each call."""
    rng = np.random.default_rng(n)
    xy = rng.uniform(-0.5, 0.5, (n, 2))
    Z = rng.uniform(0.3, 3.0, n)
    for args in [(xy, Z), (xy.tolist(), Z.tolist()), (xy, 1.7), (xy.astype(np.float32), Z),
                 (np.asfortranarray(xy), Z[::-1].copy()[::-1])]:
        if n == 0 and isinstance(args[0], list):
            continue                     # [] has no (0, 2) shape
        L = point_interaction_matrix(*args, *scale)
        want = _plain(*args, *scale)
        assert L.shape == (2 * n, 6) and L.dtype == np.float64 and L.flags.writeable
        np.testing.assert_allclose(L, want, rtol=1e-15, atol=1e-15)
    assert point_interaction_matrix(xy, Z) is not point_interaction_matrix(xy, Z)
