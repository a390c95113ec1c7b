"""The luminance feature's interaction matrix against central differences of images of a
textured plane under camera twists: an analytic intensity (exact), and the same images
sampled and differentiated by the 7-tap kernel (the kernel's own accuracy).  The texture
(tests/scenes.smooth_texture) has wavelengths of 30 px and more in these images, where the
7-tap kernel's gain is within 2 % of 1."""
import numpy as np
import pytest

from drake_vs.core import se3
from drake_vs.core.camera import CameraIntrinsics
from drake_vs.core.features.luminance import DERIVATIVE_KERNEL, Luminance, grey, image_gradient
from scenes import plane_image

CAMERA = CameraIntrinsics(96, 72, 120.0, 120.0, 47.5, 35.5)


def image(X_CO, du=0.0, dv=0.0):
    return plane_image(CAMERA, X_CO, du=du, dv=dv)


def moved(X_CO, k, h):
    e = np.zeros(6)
    e[k] = 1.0
    return se3.se3_exp(e, h).inverse() @ X_CO


def finite_difference_L(feature, X_CO, h=1e-5):
    cols = []
    for k in range(6):
        plus, _ = image(moved(X_CO, k, h))
        minus, _ = image(moved(X_CO, k, -h))
        cols.append((feature.value(plus) - feature.value(minus)) / (2 * h))
    return np.column_stack(cols)


def poses():
    rng = np.random.default_rng(3)
    for _ in range(4):
        yield se3.pose(rng.uniform(-0.05, 0.05, 3) + [0, 0, 0.6], np.radians(rng.uniform(-15, 15, 3)))


@pytest.mark.parametrize("X_CO", list(poses()))
def test_interaction_matrix_with_the_analytic_gradient_matches_finite_differences(X_CO):
    feature = Luminance(CAMERA, border=5)
    I, Z = image(X_CO)
    delta = 1e-4                             # the exact image gradient, by the continuous model
    Iu = (image(X_CO, du=delta)[0] - image(X_CO, du=-delta)[0]) / (2 * delta)
    Iv = (image(X_CO, dv=delta)[0] - image(X_CO, dv=-delta)[0]) / (2 * delta)
    L = feature.interaction_from_gradient(CAMERA.fx * feature.value(Iu), CAMERA.fy * feature.value(Iv), Z)
    L_fd = finite_difference_L(feature, X_CO)
    assert np.abs(L - L_fd).max() <= 1e-4 * np.abs(L_fd).max()


@pytest.mark.parametrize("X_CO", list(poses()))
def test_interaction_matrix_from_the_kernel_on_the_sampled_image(X_CO):
    # the 7-tap kernel on the sampled image: what remains is its own error on this texture
    # (it smooths as it differentiates: gain 0.98 at a 30 px wavelength, 0.84 at 11 px);
    # 3 % of the largest entry, column by column
    feature = Luminance(CAMERA, border=5)
    I, Z = image(X_CO)
    L = feature.interaction_matrix(I.astype(np.float32), Z)
    L_fd = finite_difference_L(feature, X_CO)
    for k in range(6):
        assert np.abs(L[:, k] - L_fd[:, k]).max() <= 0.03 * np.abs(L_fd[:, k]).max(), k


def test_kernel_is_exact_on_a_ramp_and_has_no_pre_blur():
    I = np.tile(np.arange(40, dtype=np.float32) * 1.5, (20, 1))
    Iu, Iv = image_gradient(I)
    assert np.allclose(Iu[:, 3:-3], 1.5, atol=1e-5)
    assert np.allclose(Iv, 0.0, atol=1e-5)
    assert DERIVATIVE_KERNEL.size == 7 and abs(DERIVATIVE_KERNEL @ np.arange(-3, 4) - 1.0) < 1e-12
    # a single bright pixel: the kernel acts along one axis only (no smoothing across it)
    spot = np.zeros((15, 15), np.float32)
    spot[7, 7] = 1.0
    Iu, _ = image_gradient(spot)
    assert np.count_nonzero(Iu[6]) == 0 and np.count_nonzero(Iu[8]) == 0
    assert np.allclose(Iu[7, 4:11], DERIVATIVE_KERNEL[::-1], atol=1e-7)


def test_region_value_and_bad_input():
    feature = Luminance(CAMERA, border=10)
    assert feature.shape == (52, 76) and feature.size == 52 * 76
    I = np.arange(CAMERA.width * CAMERA.height, dtype=np.float32).reshape(CAMERA.height, CAMERA.width)
    assert np.array_equal(feature.value(I), I[10:62, 10:86].ravel())
    with pytest.raises(ValueError, match="border"):
        Luminance(CAMERA, border=2)
    with pytest.raises(ValueError, match="no region"):
        Luminance(CAMERA, border=36)
    with pytest.raises(ValueError, match="expected a 96x72 image"):
        feature.value(np.zeros((10, 10)))
    with pytest.raises(ValueError, match="positive depths"):
        feature.interaction_matrix(I, 0.0)
    with pytest.raises(ValueError, match="positive depths"):
        feature.interaction_matrix(I, np.full(I.shape, np.nan))
    L = feature.interaction_matrix(I, np.full(I.shape, np.inf))      # points at infinity
    assert np.all(L[:, :3] == 0) and np.any(L[:, 3:])


def test_grey_conversion():
    rgba = np.zeros((4, 5, 4), np.uint8)
    rgba[..., 0], rgba[..., 3] = 255, 255
    g = grey(rgba)
    assert g.dtype == np.float32 and g.shape == (4, 5)
    assert np.allclose(g, 0.299 * 255, atol=0.6)        # ITU-R 601 luma of pure red
    assert grey(np.ones((4, 5, 1))).shape == (4, 5)
    with pytest.raises(ValueError):
        grey(np.zeros((4, 5, 2)))
