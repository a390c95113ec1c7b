"""Our ChArUco board (drake_vs.perception.charuco): its geometry against OpenCV's board and the
closed form, the cornerSubPix window rule, and detection on Drake renders against the
analytic projection (cv2.projectPoints) -- which checks the half-pixel convention end to end
(Drake's pixel centres at +0.5, OpenCV's at integers: a slip shows as a 0.5 px bias)."""
import math

import cv2
import numpy as np
import pytest

from drake_vs.core.calibration_views import make_views
from drake_vs.core.camera import CameraIntrinsics
from drake_vs.perception.charuco import (DEFAULT_BOARD, MAX_WINDOW, MIN_WINDOW, B_to_O, BoardSpec, board_image,
                                         corners_O, detect_board, make_board, window_half_sizes)

S = DEFAULT_BOARD
PINHOLE = CameraIntrinsics(640, 480, 800.0, 800.0, 319.5, 239.5)
DISTORTED = CameraIntrinsics(640, 480, 800.0, 800.0, 319.5, 239.5, (-0.2, 0.05, 0.0, 0.0, 0.0))


def test_corners_in_the_panel_frame_match_the_closed_form():
    sx, sy = S.squares
    L = S.square_length
    expect = np.array([[(i + 1) * L - sx * L / 2, (j + 1) * L - sy * L / 2, 0.0]
                       for j in range(sy - 1) for i in range(sx - 1)])        # ids row by row
    np.testing.assert_allclose(corners_O(S), expect, atol=1e-7)   # OpenCV keeps float32
    np.testing.assert_allclose(corners_O(S) - B_to_O(S),
                               np.asarray(make_board(S).getChessboardCorners()).reshape(-1, 3), atol=1e-7)


def test_board_texture_size_margin_and_first_square():
    img = board_image(S)
    m = int(round(S.margin_squares * S.px_per_square))
    assert img.shape == (S.squares[1] * S.px_per_square + 2 * m, S.squares[0] * S.px_per_square + 2 * m)
    assert (img[:m - 1, :] == 255).all() and (img[:, :m - 1] == 255).all()     # white margin
    c = m + S.px_per_square // 2
    assert img[c, c] == 0                                                       # top-left square black
    assert img[m + 2, m + S.px_per_square + 2] == 255        # the next square white (its marker inset)


def test_board_spec_refuses_bad_values():
    with pytest.raises(ValueError, match="3 x 3"):
        BoardSpec(squares=(2, 5))
    with pytest.raises(ValueError, match="marker"):
        BoardSpec(marker_length=0.05)
    with pytest.raises(ValueError, match="dictionary"):
        BoardSpec(dictionary="DICT_NOPE")
    with pytest.raises(ValueError, match="too few markers"):
        BoardSpec(squares=(12, 12), dictionary="DICT_4X4_50")


def test_window_keeps_clear_of_other_edges():
    corners = np.array([[100.0, 100.0], [130.0, 100.0], [100.0, 130.0]])
    np.testing.assert_array_equal(window_half_sizes(corners), [MAX_WINDOW] * 3)
    # a marker whose corner is 4 px (Chebyshev) from the first chessboard corner
    marker = np.array([[[104.0, 103.0], [120.0, 103.0], [120.0, 120.0], [104.0, 120.0]]])
    half = window_half_sizes(corners, marker)
    assert half[0] == 2                                       # floor(4 - 1.5), inside [MIN, MAX]
    assert half[0] + 1.5 <= 4.0
    # nothing closer than MIN_WINDOW is ever asked of cornerSubPix
    near = np.array([[[101.0, 101.0], [110.0, 101.0], [110.0, 110.0], [101.0, 110.0]]])
    assert window_half_sizes(corners, near)[0] == MIN_WINDOW


@pytest.fixture(scope="module")
def scenes():
    from drake_vs.app.calibrate_camera import BoardScene
    return {"pinhole": BoardScene(PINHOLE, S, 2), "distorted": BoardScene(DISTORTED, S, 2)}


def cv_truth(camera, view, p_O):
    R_CO = view.R_OC.T
    K = np.array([[camera.fx, 0, camera.cx], [0, camera.fy, camera.cy], [0, 0, 1.0]])
    uv, _ = cv2.projectPoints(p_O.reshape(-1, 1, 3), cv2.Rodrigues(R_CO)[0], -R_CO @ view.p_OC, K,
                              np.asarray(camera.distortion, float))
    return uv.reshape(-1, 2)


@pytest.mark.parametrize("name", ["pinhole", "distorted"])
def test_detected_corners_sit_at_the_analytic_projection(scenes, name):
    """Six seeded views (tilts 5-55 deg): the detected corners against cv2.projectPoints of
    the board corners, in OpenCV's pixel convention: no bias (a half-pixel slip would be 0.5 px),
    RMS under 0.06 px, none off by more than 0.25 px."""
    camera = scenes[name].camera
    errors = []
    for view in make_views(camera, corners_O(S), S.board_size[0], 6, seed=1):
        det = detect_board(scenes[name].render(view), S)
        assert det.count >= 12
        errors.append(det.image_points - cv_truth(camera, view, det.object_points))
    e = np.concatenate(errors)
    assert np.abs(e.mean(axis=0)).max() < 0.02, e.mean(axis=0)
    assert math.sqrt((e ** 2).sum(axis=1).mean()) < 0.06
    assert np.linalg.norm(e, axis=1).max() < 0.25


def test_steep_sheared_board_corner_is_not_pulled_by_a_marker(scenes):
    """View 42 of 50 (seed 0): 54.5 deg tilt, squares squashed to rhombi; a window from the
    corner spacing alone put corner 6 off by 1.9 px (a marker edge inside the window)."""
    camera = scenes["distorted"].camera
    view = make_views(camera, corners_O(S), S.board_size[0], 50, seed=0)[42]
    assert view.tilt_deg > 54
    det = detect_board(scenes["distorted"].render(view), S)
    err = np.linalg.norm(det.image_points - cv_truth(camera, view, det.object_points), axis=1)
    assert det.count >= 30 and err.max() < 0.25, err.max()


def test_nothing_to_detect_gives_empty_arrays():
    det = detect_board(np.full((480, 640), 128, np.uint8), S)
    assert det.count == 0 and det.image_points.shape == (0, 2) and det.object_points.shape == (0, 3)
