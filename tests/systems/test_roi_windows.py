"""The region of interest the flange camera renders: around where the last detection
predicts the tag (its motion since the capture before), with a safety margin; a smaller
depth window around the corners; the full frame without a usable hint."""
import numpy as np

from drake_vs.core.camera import CameraIntrinsics
from drake_vs.systems.frame_capture import DEPTH_MARGIN, RoiRenderer

CAMERA = CameraIntrinsics(640, 480, 600.0, 600.0, 319.5, 239.5)
#: a 100 px tag right of the image centre
HINT = np.array([[330.0, 200.0], [430.0, 200.0], [430.0, 300.0], [330.0, 300.0]])


def contains(window, pts, margin=0.0):
    x0, y0, w, h = window
    pts = np.asarray(pts)
    return bool(np.all(pts[:, 0] - margin >= x0) and np.all(pts[:, 0] + margin <= x0 + w)
                and np.all(pts[:, 1] - margin >= y0) and np.all(pts[:, 1] + margin <= y0 + h))


def test_a_still_tag_gets_the_margin_and_the_principal_point():
    roi = RoiRenderer(CAMERA, None, None, roi_margin=30.0, roi_share=0.15)
    colour, depth = roi.windows(HINT, HINT)
    assert contains(colour, HINT, 30.0) and not contains(colour, HINT, 32.5)     # max(30, 15 px) + 0
    assert contains(depth, HINT, DEPTH_MARGIN) and not contains(depth, HINT, DEPTH_MARGIN + 2.5)
    for x0, y0, w, h in (colour, depth):                  # Drake's CameraInfo needs the principal point
        assert x0 < CAMERA.cx < x0 + w and y0 < CAMERA.cy < y0 + h
    big = RoiRenderer(CAMERA, None, None, roi_margin=10.0, roi_share=0.5)
    assert contains(big.roi(HINT), HINT, 50.0)              # 0.5 x the 100 px tag


def test_a_moving_tag_gets_a_window_ahead_of_it():
    roi = RoiRenderer(CAMERA, None, None, roi_margin=30.0)
    motion = np.array([12.0, -5.0])
    before = HINT - motion
    colour, depth = roi.windows(HINT, before)
    ahead = HINT + motion
    assert contains(colour, ahead, 30.0 + 24.0) and contains(colour, HINT, 30.0 + 24.0)
    assert contains(colour, HINT - 2 * motion, 30.0)          # a reversal at twice the speed
    assert contains(depth, ahead, DEPTH_MARGIN + 24.0) and contains(depth, HINT - 2 * motion, DEPTH_MARGIN)
    assert colour[2] * colour[3] < 0.25 * CAMERA.width * CAMERA.height
    assert depth[2] * depth[3] < colour[2] * colour[3]
    still, _ = roi.windows(HINT, None)                      # no motion known: the still window
    assert still == roi.windows(HINT, HINT)[0]


def test_without_a_usable_hint_the_full_frame():
    full = (0, 0, CAMERA.width, CAMERA.height)
    roi = RoiRenderer(CAMERA, None, None, roi_margin=30.0)
    assert roi.windows(None) == (full, full)
    assert roi.windows(np.full(8, np.nan)) == (full, full)
    assert roi.windows(HINT, np.full(8, np.nan))[0] == roi.windows(HINT)[0]   # a bad previous hint: still
    assert RoiRenderer(CAMERA, None, None, roi_margin=None).windows(HINT) == (full, full)
