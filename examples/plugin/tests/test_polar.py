"""The plugin's interaction matrix against finite differences, with the helper drake-vs's
own features are checked by."""
import numpy as np
import pytest
from pydrake.math import RigidTransform, RollPitchYaw

from drake_vs.extend import finite_difference_interaction_matrix
from drake_vs_polar import PolarPointFeature


@pytest.mark.parametrize("seed", range(5))
def test_interaction_matrix_matches_finite_differences(seed):
    rng = np.random.default_rng(seed)
    X_CO = RigidTransform(RollPitchYaw(rng.uniform(-0.3, 0.3, 3)), [*rng.uniform(-0.1, 0.1, 2), 1.0])
    f = PolarPointFeature(rng.uniform(-0.2, 0.2, 3) * [1, 1, 0])
    s = f.measure(X_CO)
    np.testing.assert_allclose(f.interaction_matrix(s, X_CO), finite_difference_interaction_matrix(f, X_CO),
                               atol=1e-7)


def test_theta_error_wraps():
    f = PolarPointFeature([0.1, 0.0, 0.0])
    e = f.error(np.array([0.1, np.pi - 0.01]), np.array([0.1, -np.pi + 0.01]))
    np.testing.assert_allclose(e, [0.0, -0.02], atol=1e-12)


def test_principal_point_is_refused():
    with pytest.raises(ValueError, match="principal point"):
        PolarPointFeature([0.0, 0.0, 0.0]).measure(RigidTransform([0.0, 0.0, 1.0]))
