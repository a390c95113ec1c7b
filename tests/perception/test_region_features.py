"""Region features measured on images (drake_vs.perception.region_features): the image moments
of a dark non-symmetric pentagon and the ellipse of a dark disc, against the analytic features
of the same pose (MomentFeatures.measure, ImageEllipse.measure).

The images are area-sampled renders: the projected polygon (the disc as a 720-gon) filled on
a 16x supersampled grid, reduced by ``cv2.resize`` INTER_AREA (as
tests/perception/test_line_detection.py draws them), then blurred and noised for the second
test.
"""
import math

import cv2
import numpy as np
import pytest

from drake_vs.core import se3
from drake_vs.core.camera import CameraIntrinsics
from drake_vs.core.features.ellipse import ImageEllipse, ellipse_features_from_moments
from drake_vs.core.features.image_moments import MomentFeatures
from drake_vs.perception.region_features import measure_region
from scenes import inset as _inset

CAMERA = CameraIntrinsics(640, 480, 600.0, 600.0, 319.5, 239.5)
PENTAGON = 0.5 * np.array([[-0.08, -0.06, 0.0], [0.1, -0.07, 0.0], [0.06, 0.05, 0.0],
                           [-0.02, 0.09, 0.0], [-0.09, 0.02, 0.0]])
DISC = (np.array([0.0, 0.0, 0.0]), np.array([0.0, 0.0, 1.0]), 0.03)


def render(camera, polygons_uv, k: int = 16, fg: int = 30, bg: int = 230) -> np.ndarray:
    """A grey image of the convex polygons (each (n, 2), OpenCV pixels) by area sampling.  Fine
    pixel centres at integers: fine = k (u + 0.5) - 0.5; fillPoly LINE_8 grows a polygon by
    half a fine pixel, so each is inset by that much first (without it the areas come out
    0.1-0.25 % large here)."""
    fine = np.full((camera.height * k, camera.width * k), bg, np.uint8)
    for uv in polygons_uv:
        P = _inset(k * (np.asarray(uv) + 0.5) - 0.5, 0.5)
        cv2.fillPoly(fine, [np.round(P * 256).astype(np.int32)], int(fg), lineType=cv2.LINE_8, shift=8)
    return cv2.resize(fine, (camera.width, camera.height), interpolation=cv2.INTER_AREA)


def _uv(points_O, X_CO):
    p = X_CO.multiply(np.asarray(points_O).T).T
    return np.column_stack([CAMERA.fx * p[:, 0] / p[:, 2] + CAMERA.cx, CAMERA.fy * p[:, 1] / p[:, 2] + CAMERA.cy])


def _circle_O(center, radius, n=720):
    t = np.linspace(0, 2 * np.pi, n, endpoint=False)
    return center + radius * np.column_stack([np.cos(t), np.sin(t), np.zeros(n)])


POSES = [se3.pose([0.01, -0.02, 0.5], np.radians([0.0, 0.0, 170.0])),
         se3.pose([-0.03, 0.02, 0.6], np.radians([10.0, -8.0, 40.0])),
         se3.pose([0.04, 0.03, 0.8], np.radians([-15.0, 5.0, -100.0]))]


@pytest.mark.parametrize("X_CO", POSES)
def test_pentagon_moments_match_the_analytic_features(X_CO):
    goal = se3.pose([0.0, 0.0, 0.5])
    feature = MomentFeatures(PENTAGON, goal)
    # the disc beside it is another region: the prediction picks the pentagon
    disc_O = _circle_O(np.array([0.12, 0.0, 0.0]), 0.02)
    img = render(CAMERA, [_uv(PENTAGON, X_CO), _uv(disc_O, X_CO)])
    truth = feature.region_moments(X_CO, order=3)
    M = measure_region(img, CAMERA, (truth.xg, truth.yg), truth.a)
    assert M is not None
    f = CAMERA.fx
    assert abs(M.xg - truth.xg) * f < 0.02 and abs(M.yg - truth.yg) * f < 0.02
    assert M.a == pytest.approx(truth.a, rel=1e-3)
    s, s_true = feature.value_from_moments(M), feature.measure(X_CO)
    e = feature.error(s, s_true)
    # (xn, yn, an) in m at the goal depth 0.5 m: within 0.3 px-equivalent there (an: the
    # area's relative error times Z/2, a few 1e-4 here)
    assert np.all(np.abs(e[:3]) * f / 0.5 < 0.3), e
    assert abs(e[3]) < math.radians(0.2), e                  # alpha
    np.testing.assert_allclose(s[4:], s_true[4:], rtol=1e-2)   # the invariants


@pytest.mark.parametrize("X_CO", POSES)
@pytest.mark.parametrize("noisy", [False, True])
def test_disc_ellipse_matches_the_analytic_features(X_CO, noisy):
    ellipse = ImageEllipse(*DISC)
    img = render(CAMERA, [_uv(_circle_O(DISC[0], DISC[2]), X_CO), _uv(PENTAGON + [0.1, 0.0, 0.0], X_CO)])
    if noisy:
        img = cv2.GaussianBlur(img, (0, 0), 0.8).astype(float)
        img = np.clip(img + np.random.default_rng(1).normal(0, 4.0, img.shape), 0, 255).astype(np.uint8)
    s_true = ellipse.measure(X_CO)
    area = math.pi * 4 * math.sqrt(s_true[2] * s_true[4] - s_true[3] ** 2)
    M = measure_region(img, CAMERA, s_true[:2], area)
    assert M is not None
    s = ellipse_features_from_moments(M)
    f = CAMERA.fx
    assert np.all(np.abs(s[:2] - s_true[:2]) * f < (0.05 if noisy else 0.02))
    # n_ij ~ (r/Z)^2 / 4: relative error of the second-order moments; a blur of sigma px adds
    # sigma^2 px^2 to n20 and n02 (a convolution adds its variance: 0.4 % at 0.8 m here)
    np.testing.assert_allclose(s[2:], s_true[2:], atol=(1e-2 if noisy else 2e-3) * s_true[2])


def test_no_region_near_the_prediction_is_none():
    img = render(CAMERA, [_uv(PENTAGON, POSES[0])])
    assert measure_region(img, CAMERA, (0.3, 0.2), None) is None
    assert measure_region(np.full((480, 640), 200, np.uint8), CAMERA, (0.0, 0.0)) is None
