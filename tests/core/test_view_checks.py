"""The load-time view checks refuse, naming the key, what cannot be servoed on."""
import numpy as np
import pytest
from pydrake.math import RigidTransform

from drake_vs.core import view_checks
from drake_vs.core.camera import CameraIntrinsics, project_points
from drake_vs.core.features.point import point_interaction_matrix
from drake_vs.core.registry import ConfigError

CAMERA = CameraIntrinsics(640, 480, 800.0, 800.0, 319.5, 239.5)
SQUARE = np.array([[-0.1, -0.1, 0.0], [0.1, -0.1, 0.0], [0.1, 0.1, 0.0], [-0.1, 0.1, 0.0]])


def test_points_behind_or_outside_the_image_are_refused():
    view_checks.check_start_view(project_points(CAMERA, SQUARE + [0, 0, 1.0]), "initial")
    with pytest.raises(ConfigError, match=r"initial: target points \[0, 1, 2, 3\] are behind the camera"):
        view_checks.check_start_view(project_points(CAMERA, SQUARE + [0, 0, -1.0]), "initial")
    with pytest.raises(ConfigError, match=r"goal: target points are outside the image at the goal"):
        view_checks.check_goal_view(project_points(CAMERA, SQUARE + [1.0, 0, 1.0]), "goal")


def test_coincident_and_collinear_targets_are_refused():
    view_checks.check_point_spread(SQUARE)
    with pytest.raises(ConfigError, match="target.points: all points coincide"):
        view_checks.check_point_spread(np.zeros((4, 3)))
    with pytest.raises(ConfigError, match="target.points: the points are collinear"):
        view_checks.check_point_spread(np.outer(np.arange(4.0), [1.0, 2.0, 0.5]))


def test_a_singular_interaction_matrix_is_refused():
    xy = SQUARE[:, :2]
    view_checks.check_conditioning(point_interaction_matrix(xy, np.ones(4)), "goal")
    one_point = point_interaction_matrix(np.array([[0.1, 0.1]] * 4), np.ones(4))    # rank 2
    with pytest.raises(ConfigError, match=r"initial: the interaction matrix .* is singular there"):
        view_checks.check_conditioning(one_point, "initial")


def test_reprojection_rms_is_zero_at_the_true_pose_and_inf_behind():
    X = RigidTransform([0.02, -0.01, 0.8])
    uv = project_points(CAMERA, SQUARE + X.translation()).uv
    assert view_checks.reprojection_rms(CAMERA, uv, SQUARE, X) == pytest.approx(0.0, abs=1e-9)
    assert view_checks.reprojection_rms(CAMERA, uv, SQUARE, RigidTransform([0, 0, -1.0])) == float("inf")
