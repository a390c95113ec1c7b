"""Points, 3D point, theta u and translation as Feature objects: L vs finite differences."""
import numpy as np
import pytest

from drake_vs.core import se3
from drake_vs.core.features.base import finite_difference_interaction_matrix, wrap_angle
from drake_vs.core.features.three_d import ImagePoints, Point3dFeature, ThetaUFeature, TranslationFeature

SQUARE = np.array([[-0.1, -0.1, 0.0], [0.1, -0.1, 0.0], [0.1, 0.1, 0.0], [-0.1, 0.1, 0.0]])


def _random_pose(rng):
    return se3.pose(rng.uniform([-0.1, -0.1, 0.6], [0.1, 0.1, 1.2]), rng.uniform(-25, 25, 3))


@pytest.mark.parametrize("seed", range(5))
@pytest.mark.parametrize("make", [lambda g: ImagePoints(SQUARE), lambda g: Point3dFeature([0.05, -0.02, 0.01]),
                                  lambda g: ThetaUFeature(g), lambda g: TranslationFeature(g)],
                         ids=["points", "point3d", "theta_u", "translation"])
def test_interaction_matrix_matches_finite_differences(make, seed):
    rng = np.random.default_rng(seed)
    goal = se3.pose([0.0, 0.0, 0.75], [0.0, 0.0, 0.0])
    f = make(goal)
    X_CO = _random_pose(rng)
    s = f.measure(X_CO)
    L = f.interaction_matrix(s, X_CO)
    L_fd = finite_difference_interaction_matrix(f, X_CO)
    assert L.shape == (f.size, 6)
    np.testing.assert_allclose(L, L_fd, rtol=1e-5, atol=1e-6 * np.abs(L_fd).max())


def test_goal_values_and_wrap():
    goal = se3.pose([0.02, 0.0, 0.75], [0.0, 10.0, 30.0])
    np.testing.assert_allclose(ThetaUFeature(goal).measure(goal), 0.0, atol=1e-12)
    np.testing.assert_allclose(TranslationFeature(goal).measure(goal), 0.0, atol=1e-12)
    np.testing.assert_allclose(wrap_angle([np.pi + 0.1, -np.pi - 0.1, 0.3]), [-np.pi + 0.1, np.pi - 0.1, 0.3])
    with pytest.raises(ValueError, match="behind"):
        ImagePoints(SQUARE).measure(se3.pose([0, 0, -1.0]))
