"""The photometric views (drake_vs.diagrams.photometric_views): the PCA's seeded look-at training
views and the basis trained on them, read back from its cache file or trained again."""
import numpy as np
import pytest
from pydrake.math import RigidTransform, RotationMatrix

from drake_vs.diagrams import photometric_views as pv

X_WO = RigidTransform(RotationMatrix.MakeXRotation(np.pi), [0.0, 0.0, 0.0])     # the panel in z = 0, seen from above
X_GOAL = RigidTransform(RotationMatrix.MakeXRotation(np.pi), [0.02, 0.01, 0.5])  # 0.5 m above, looking down


class _Scene:
    """Stands in for a TexturedScene: an image that depends smoothly on the camera pose."""
    renders = 0

    def render(self, X_WC):
        _Scene.renders += 1
        u, v = np.meshgrid(np.arange(8.0), np.arange(8.0))
        p, R = X_WC.translation(), X_WC.rotation().matrix()
        image = np.sin(u * (1 + 20 * p[0]) + v * (1 + 20 * p[1]) + R[0, 1] * 5) + np.cos(u * p[2] * 7 - v * R[1, 0] * 3)
        return image, None


class _Feature:
    shape = (8, 8)
    size = 64

    @staticmethod
    def value(image):
        return np.asarray(image, float).ravel()


def _views(seed=3, n=40):
    return pv.training_views(X_WO, X_GOAL, views=n, position_noise=0.02, roll_deg=10.0, seed=seed)


def test_training_views_are_seeded_and_look_at_the_goals_fixation_point():
    views = _views()
    assert len(views) == 40
    assert all(np.array_equal(a.GetAsMatrix4(), b.GetAsMatrix4()) for a, b in zip(views, _views()))
    assert not np.array_equal(views[0].GetAsMatrix4(), _views(seed=4)[0].GetAsMatrix4())
    fixation = np.array([0.02, 0.01, 0.0])           # the goal's optical axis meets the panel there
    for X in views:
        aim = fixation - X.translation()
        np.testing.assert_allclose(X.rotation().matrix()[:, 2], aim / np.linalg.norm(aim), atol=1e-12)
        assert np.all(np.abs(X.translation() - X_GOAL.translation()) <= 0.02 + 1e-12)


def test_the_basis_is_trained_once_then_read_from_its_cache(tmp_path):
    path = str(tmp_path / "bases" / "pca_test.npz")
    views = _views()
    _Scene.renders = 0
    basis, cached = pv.pca_basis(_Scene(), _Feature(), views, 6, path)
    assert not cached and _Scene.renders == len(views) and basis.U.shape == (64, 6)
    again, cached = pv.pca_basis(_Scene(), _Feature(), views, 6, path)
    assert cached and _Scene.renders == len(views)                       # nothing rendered
    np.testing.assert_array_equal(again.U, basis.U)
    other, cached = pv.pca_basis(_Scene(), _Feature(), views, 8, path)   # another k: trained again
    assert not cached and other.U.shape == (64, 8)
    (tmp_path / "bases" / "pca_test.npz").write_bytes(b"damaged")
    assert not pv.pca_basis(_Scene(), _Feature(), views, 6, path)[1]
    with pytest.raises(ValueError):                                      # fewer views than k
        pv.pca_basis(_Scene(), _Feature(), views[:3], 6)
