"""Calibration view generation (drake_vs.core.calibration_views): seeded, stratified tilts, the
board's centre spread over the image, every kept view showing enough well-spaced corners --
checked with OpenCV's own projection (cv2.projectPoints), not the module's camera model."""
import math

import cv2
import numpy as np
import pytest

from drake_vs.core.calibration_views import coverage, grid_shape, make_views
from drake_vs.core.camera import CameraIntrinsics

CAM = CameraIntrinsics(640, 480, 800.0, 800.0, 319.5, 239.5)
DIST = CameraIntrinsics(640, 480, 800.0, 800.0, 319.5, 239.5, (-0.2, 0.05, 0.0, 0.0, 0.0))
# a 10 x 7 board of 30 mm squares: its 9 x 6 inner corners about the centre (frame O)
SQ = 0.03
BOARD = np.array([[(i - 5) * SQ, (j - 3.5) * SQ, 0.0] for j in range(1, 7) for i in range(1, 10)])
WIDTH = 10 * SQ


def cv_project(camera, view, p_O):
    """Pixels of board points by cv2.projectPoints (X_CO from the view's X_OC)."""
    R_CO = view.R_OC.T
    t_CO = -R_CO @ view.p_OC
    K = np.array([[camera.fx, 0, camera.cx], [0, camera.fy, camera.cy], [0, 0, 1.0]])
    uv, _ = cv2.projectPoints(p_O.reshape(-1, 1, 3), cv2.Rodrigues(R_CO)[0], t_CO, K,
                              np.asarray(camera.distortion, float))
    return uv.reshape(-1, 2), (p_O - view.p_OC) @ view.R_OC


def test_views_are_seeded():
    a = make_views(CAM, BOARD, WIDTH, 12, seed=3)
    b = make_views(CAM, BOARD, WIDTH, 12, seed=3)
    c = make_views(CAM, BOARD, WIDTH, 12, seed=4)
    assert all(np.array_equal(x.X_OC, y.X_OC) for x, y in zip(a, b))
    assert not any(np.allclose(x.X_OC, y.X_OC) for x, y in zip(a, c))


@pytest.mark.parametrize("camera", [CAM, DIST], ids=["pinhole", "distorted"])
def test_every_view_shows_half_the_board_well_spaced(camera):
    views = make_views(camera, BOARD, WIDTH, 25, seed=0)
    assert len(views) == 25
    for v in views:
        uv, p_C = cv_project(camera, v, BOARD)
        assert (p_C[:, 2] > 0).all()                                    # the board is in front
        inside = ((uv >= 8 - 0.5) & (uv <= np.array([camera.width, camera.height]) - 0.5 - 8)).all(axis=1)
        assert inside.mean() >= 0.5
        d = np.linalg.norm(uv[inside][:, None] - uv[inside][None], axis=-1)
        np.fill_diagonal(d, np.inf)
        assert d.min() >= 20.0
        # the recorded tilt is the angle between the optical axis and the board normal
        axis_O = v.R_OC[:, 2]
        assert math.degrees(math.acos(axis_O[2])) == pytest.approx(v.tilt_deg, abs=1e-9)
        # the board centre is seen at the drawn target pixel, at the drawn distance
        centre_uv, centre_C = cv_project(camera, v, np.zeros((1, 3)))
        np.testing.assert_allclose(centre_uv[0], v.target_px, atol=1e-6)
        assert np.linalg.norm(centre_C) == pytest.approx(v.distance, rel=1e-12)


def test_tilts_are_stratified_and_corners_cover_the_image():
    n = 25
    views = make_views(CAM, BOARD, WIDTH, n, seed=0)
    tilts = np.array([v.tilt_deg for v in views])
    strata = np.floor((tilts - 5.0) / (50.0 / n)).astype(int)
    assert sorted(strata) == list(range(n))                            # one view per tilt stratum
    pts = np.concatenate([cv_project(CAM, v, BOARD)[0] for v in views])
    pts = pts[CAM.in_image(pts)]
    assert (coverage(CAM, pts) > 20).all()                               # no empty ninth of the image
    cols, rows = grid_shape(n, CAM.width / CAM.height)
    cells = {(int((v.target_px[0] + 0.5) * cols / CAM.width), int((v.target_px[1] + 0.5) * rows / CAM.height))
             for v in views}
    assert len(cells) >= 0.8 * n                                          # targets spread over the grid


def test_many_views_fall_back_when_a_grid_cell_cannot_hold_the_board():
    # 100 cells: the corner cells cannot hold the board's centre with half the board visible
    views = make_views(DIST, BOARD, WIDTH, 100, seed=0)
    assert len(views) == 100


def test_coverage_counts_points_per_ninth():
    # cells: columns split at 640/3 - 0.5 = 212.83 px and 426.17 px (OpenCV pixel edges)
    pts = np.array([[-0.5, -0.5], [212.0, 0.0], [214.0, 479.4], [639.4, 479.4], [320.0, 240.0]])
    np.testing.assert_array_equal(coverage(CAM, pts), [[2, 0, 0], [0, 1, 0], [0, 1, 1]])
    assert coverage(CAM, np.zeros((0, 2))).sum() == 0


def test_bad_arguments_are_refused():
    with pytest.raises(ValueError, match="at least 1"):
        make_views(CAM, BOARD, WIDTH, 0)
    with pytest.raises(ValueError, match="tilt range"):
        make_views(CAM, BOARD, WIDTH, 5, tilt_range_deg=(10.0, 85.0))
    with pytest.raises(ValueError, match="stratum"):                    # a board far too large
        make_views(CAM, BOARD * 50, WIDTH * 50, 3, max_tries=10, fill_range=(3.0, 4.0))
