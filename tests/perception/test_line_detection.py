"""Line detection on synthetic images of a dark square: the four detected lines against the
projected edges, the pixel <-> normalised conversions, and the matcher.

The images are rendered by area sampling: ``cv2.fillPoly`` (LINE_8, sub-pixel corners) on a
16x supersampled grid, reduced by ``cv2.resize`` INTER_AREA.  LINE_8 fills the pixels whose
centres lie up to the rounded edge, so the filled polygon is 0.5 fine pixel larger on every
side; :func:`render_polygon` insets the polygon by that much (without it the edges sit
0.45/16 px outside).  At the image's own resolution, fillPoly is not exact (LINE_8: +0.5 px,
LINE_AA: about +0.7 px on every side).

Measured on the 8 poses of the first test (640x480, fx = 515 px, the square at 0.6-0.9 m
tilted up to 30 deg): rho error x fx at most 0.03 px, distance of the true edge's endpoints
to the detected line at most 0.04 px, theta error at most 0.02 deg (100 poses and the noisy
case: the table in drake_vs/perception/line_detection.py).
"""
import math

import cv2
import numpy as np
import pytest

from drake_vs.core import se3
from drake_vs.core.camera import CameraIntrinsics
from drake_vs.core.features.base import wrap_angle
from drake_vs.core.features.line import square_edges
from drake_vs.perception.line_detection import (DetectedLine, detect_lines, match_lines,
                                                normalized_line_to_pixel, orient_like,
                                                pixel_line_to_normalized)
from scenes import inset as _inset

CAMERA = CameraIntrinsics.from_fov(640, 480, math.radians(50.0))
SQUARE = np.array([[-0.1, -0.1, 0.0], [0.1, -0.1, 0.0], [0.1, 0.1, 0.0], [-0.1, 0.1, 0.0]])


def render_polygon(camera, uv, k: int = 16, fg: int = 30, bg: int = 255) -> np.ndarray:
    """A grey image (H, W) uint8 of the convex polygon with corners ``uv`` (n, 2), OpenCV
    pixels, filled with ``fg`` on ``bg``, by area sampling (module docstring)."""
    img = np.full((camera.height, camera.width), bg, np.uint8)
    u0, v0 = np.maximum(np.floor(uv.min(axis=0)).astype(int) - 2, 0)
    u1, v1 = np.minimum(np.ceil(uv.max(axis=0)).astype(int) + 3, (camera.width, camera.height))
    fine = np.full(((v1 - v0) * k, (u1 - u0) * k), bg, np.uint8)
    P = _inset(k * (uv - (u0, v0) + 0.5) - 0.5, 0.5)     # fine pixel centres at integers
    cv2.fillPoly(fine, [np.round(P * 256).astype(np.int32)], int(fg), lineType=cv2.LINE_8, shift=8)
    img[v0:v1, u0:u1] = cv2.resize(fine, (int(u1 - u0), int(v1 - v0)), interpolation=cv2.INTER_AREA)
    return img


def _poses(n, seed=3):
    rng = np.random.default_rng(seed)
    yield se3.pose([0.0, 0.0, 0.75])                       # fronto-parallel, axis-aligned edges
    for _ in range(n - 1):
        yield se3.pose(rng.uniform([-0.05, -0.05, 0.6], [0.05, 0.05, 0.9]),
                       np.radians(rng.uniform(-30, 30, 3)))


def _scene(X_CO):
    P = X_CO.multiply(SQUARE.T).T
    uv = CAMERA.unnormalize(P[:, :2] / P[:, 2:3])
    return uv, np.array([f.measure(X_CO) for f in square_edges(SQUARE)])


def _errors(s, predicted, uv):
    """(|rho error| fx (px), |theta error| (rad), max distance of the true edge's endpoints
    to the detected line (px)) per line."""
    d_rho = np.abs(s[:, 0] - predicted[:, 0]) * CAMERA.fx
    d_theta = np.abs(wrap_angle(s[:, 1] - predicted[:, 1]))
    ends = []
    for k in range(4):
        r, phi = normalized_line_to_pixel(s[k, 0], s[k, 1], CAMERA)
        n = np.array([math.cos(phi), math.sin(phi)])
        ends.append(max(abs(uv[k] @ n - r), abs(uv[(k + 1) % 4] @ n - r)))
    return d_rho, d_theta, np.array(ends)


def test_four_lines_of_a_square_within_half_a_pixel():
    worst = np.zeros(3)
    for X_CO in _poses(8):
        uv, predicted = _scene(X_CO)
        detections = detect_lines(render_polygon(CAMERA, uv), CAMERA)
        assert len(detections) == 4
        assert all(isinstance(d, DetectedLine) and d.length_px > 100 for d in detections)
        s, index = match_lines(detections, predicted)
        assert sorted(index) == [0, 1, 2, 3]
        # a dark polygon on white: the detector's own normals already point outward
        np.testing.assert_allclose(np.array([detections[j].s for j in index]), s, atol=1e-12)
        d_rho, d_theta, d_end = _errors(s, predicted, uv)
        assert np.all(d_rho < 0.5) and np.all(d_end < 0.5) and np.all(d_theta < math.radians(0.1))
        worst = np.maximum(worst, [d_rho.max(), d_end.max(), d_theta.max()])
        # the pixel line of a detection is the normalised one
        for d in detections:
            np.testing.assert_allclose(pixel_line_to_normalized(d.rho_px, d.phi_px, CAMERA),
                                       (d.rho, d.theta), atol=1e-12)
            n = np.array([math.cos(d.phi_px), math.sin(d.phi_px)])
            np.testing.assert_allclose(d.endpoints_px @ n, d.rho_px, atol=1e-9)
    # what the module docstring reports (a regression guard well inside the 0.5 px asked)
    assert worst[0] < 0.1 and worst[1] < 0.1 and worst[2] < math.radians(0.05), worst


@pytest.mark.parametrize("variant", ["inverted", "rgb", "noisy", "hough"])
def test_variants(variant):
    rng = np.random.default_rng(11)
    for X_CO in list(_poses(3, seed=7))[1:]:
        uv, predicted = _scene(X_CO)
        img = render_polygon(CAMERA, uv)
        kwargs = {}
        if variant == "inverted":
            img = 255 - img                             # a bright square on a dark ground
        elif variant == "rgb":
            img = np.dstack([img, img, img])
        elif variant == "noisy":
            img = cv2.GaussianBlur(img, (0, 0), 0.8).astype(float) + rng.normal(0.0, 8.0, img.shape)
            img = np.clip(img, 0, 255).astype(np.uint8)
        else:
            kwargs["segments"] = "hough"
        detections = detect_lines(img, CAMERA, **kwargs)
        s, index = match_lines(detections, predicted)
        assert sorted(index) == [0, 1, 2, 3]
        d_rho, d_theta, d_end = _errors(s, predicted, uv)
        assert np.all(d_rho < 0.5) and np.all(d_end < 0.5) and np.all(d_theta < math.radians(0.2))
        if variant == "inverted":                       # normals to the bright side: inward,
            for i, j in enumerate(index):               # and the matcher turned them round
                assert math.cos(detections[j].theta - predicted[i, 1]) < -0.99
                flipped = [-detections[j].rho, wrap_angle(detections[j].theta + math.pi)]
                np.testing.assert_allclose(s[i], flipped, atol=1e-12)


def test_blank_image_has_no_lines():
    assert detect_lines(np.full((120, 160), 200, np.uint8), CAMERA) == []
    with pytest.raises(ValueError, match="segments"):
        detect_lines(np.full((120, 160), 200, np.uint8), CAMERA, segments="magic")


def test_pixel_normalized_round_trip_with_unequal_focal_lengths():
    cam = CameraIntrinsics(640, 480, 500.0, 430.0, 321.3, 238.7)
    rng = np.random.default_rng(0)
    for _ in range(20):
        rho, theta = rng.uniform(-0.5, 0.5), rng.uniform(-math.pi, math.pi)
        r, phi = normalized_line_to_pixel(rho, theta, cam)
        np.testing.assert_allclose(pixel_line_to_normalized(r, phi, cam), (rho, theta), atol=1e-12)
        # two points of the normalised line land on the pixel line
        n = np.array([math.cos(theta), math.sin(theta)])
        t = np.array([-n[1], n[0]])
        uv = cam.unnormalize(np.array([rho * n - t, rho * n + 2 * t]))
        np.testing.assert_allclose(uv @ [math.cos(phi), math.sin(phi)], r, atol=1e-9)
        # orientation kept: the normals agree in sign once mapped to pixels
        assert np.array([math.cos(phi), math.sin(phi)]) @ (n / (cam.fx, cam.fy)) > 0


def test_match_lines_orientation_gates_and_assignment():
    predicted = np.array([[0.10, 0.0], [0.10, math.pi / 2], [0.2, math.pi - 0.01]])
    detections = [(0.101, math.pi / 2 + 0.01),          # line 1
                  (-0.099, math.pi + 0.005),            # line 0, the other representation
                  (-0.2, -0.02),                        # line 2 across the wrap, flipped
                  (0.5, 1.0)]                           # nothing near
    s, index = match_lines(detections, predicted)
    np.testing.assert_array_equal(index, [1, 0, 2])
    np.testing.assert_allclose(s[0], [0.099, 0.005], atol=1e-12)
    np.testing.assert_allclose(s[1], detections[0], atol=1e-12)
    np.testing.assert_allclose(s[2], [0.2, math.pi - 0.02], atol=1e-12)
    # one detection for two close predictions: the nearer gets it, the other none
    s, index = match_lines([(0.1, 0.0)], [[0.1, 0.01], [0.1, 0.05]])
    np.testing.assert_array_equal(index, [0, -1])
    assert np.all(np.isnan(s[1]))
    # gates
    s, index = match_lines([(0.1, 0.0)], [[0.1, math.radians(20)]])
    np.testing.assert_array_equal(index, [-1])
    s, index = match_lines([], predicted)
    assert s.shape == (3, 2) and np.all(index == -1)
    np.testing.assert_allclose(orient_like((0.3, math.pi), (-0.3, 0.1)), (-0.3, 0.0), atol=1e-12)
