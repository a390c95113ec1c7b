import math

import numpy as np
import pytest
from pydrake.systems.sensors import CameraInfo

from drake_vs.core.camera import CameraIntrinsics, project_points


def test_normalize_roundtrip_and_values():
    cam = CameraIntrinsics(640, 480, 800.0, 700.0, 319.5, 239.5)
    uv = np.array([[0.0, 0.0], [319.5, 239.5], [639.0, 479.0]])
    xy = cam.normalize(uv)
    np.testing.assert_allclose(xy[1], [0.0, 0.0])
    np.testing.assert_allclose(xy[0], [-319.5 / 800.0, -239.5 / 700.0])
    np.testing.assert_allclose(cam.unnormalize(xy), uv)


def test_project_points_flags_behind_and_outside():
    cam = CameraIntrinsics(100, 100, 100.0, 100.0, 49.5, 49.5)
    p_C = np.array([[0.0, 0.0, 1.0],      # centre
                    [0.1, -0.2, 2.0],     # inside
                    [1.0, 0.0, 1.0],      # outside (u = 149.5)
                    [0.0, 0.0, -1.0]])    # behind
    proj = project_points(cam, p_C)
    np.testing.assert_allclose(proj.uv[0], [49.5, 49.5])
    np.testing.assert_allclose(proj.xy[1], [0.05, -0.1])
    assert proj.visible.tolist() == [True, True, False, False]
    assert proj.in_front.tolist() == [True, True, True, False]
    assert np.all(np.isnan(proj.xy[3])), "a point behind the camera must not be projected"
    np.testing.assert_allclose(proj.depth, [1.0, 2.0, 1.0, -1.0])


def test_image_bounds_follow_pixel_centre_convention():
    cam = CameraIntrinsics(10, 8, 10.0, 10.0, 4.5, 3.5)
    assert cam.in_image([[-0.5, -0.5], [9.5, 7.5]]).all()
    assert not cam.in_image([[-0.51, 0.0]]).any()
    assert not cam.in_image([[0.0, 7.51]]).any()
    np.testing.assert_allclose(cam.border_distance([[4.5, 3.5]]), [4.0])


def test_camera_info_half_pixel_shift():
    info = CameraInfo(640, 480, math.radians(60))
    cam = CameraIntrinsics.from_camera_info(info)
    # Drake's CameraInfo(w, h, fov) puts the principal point at w/2 - 0.5 measured from
    # the image corner; in OpenCV's pixel-centre convention that is w/2 - 1.
    assert cam.cx == pytest.approx(info.center_x() - 0.5)
    assert cam.cy == pytest.approx(info.center_y() - 0.5)
    assert cam.fx == pytest.approx(240 / math.tan(math.radians(30)))
    back = cam.to_camera_info()
    assert back.center_x() == pytest.approx(info.center_x())
    assert back.focal_y() == pytest.approx(info.focal_y())


@pytest.mark.parametrize("kwargs", [dict(width=0), dict(fx=-1.0), dict(height=-5)])
def test_bad_intrinsics_rejected(kwargs):
    args = dict(width=640, height=480, fx=800.0, fy=800.0, cx=320.0, cy=240.0)
    args.update(kwargs)
    with pytest.raises(ValueError):
        CameraIntrinsics(**args)
