"""The LeafSystems on their own: ports, caching, and what they do with bad input."""
import numpy as np
import pytest
from pydrake.math import RigidTransform
from pydrake.systems.analysis import Simulator

from drake_vs.core import se3
from drake_vs.core.camera import CameraIntrinsics
from drake_vs.core.features.point import point_interaction_matrix
from drake_vs.core.ibvs import PointIbvs
from drake_vs.systems import FreeFlyingCamera, PointFeatureProjector, ServoController
from drake_vs.systems.servo_controller import DIAGNOSTIC_NAMES

CAM = CameraIntrinsics(640, 480, 800.0, 800.0, 319.5, 239.5)
XY_STAR = np.array([[-0.1, -0.1], [0.1, -0.1], [0.1, 0.1], [-0.1, 0.1]]) / 0.75


def _controller(**kw):
    task = PointIbvs(CAM, XY_STAR, np.full(4, 0.75), **kw)
    return task, ServoController([task], 0.04, desired_xy=XY_STAR, error_size=8)


def test_controller_output_and_feed_forward_port():
    task, ctrl = _controller()
    ctx = ctrl.CreateDefaultContext()
    xy = XY_STAR * 1.2 + [[0.02, -0.01]]
    xy[0] += 0.03
    Z = np.full(4, 0.7)
    ctrl.GetInputPort("features").FixValue(ctx, xy.reshape(-1))
    ctrl.GetInputPort("depths").FixValue(ctx, Z)
    ctrl.GetInputPort("visible").FixValue(ctx, np.ones(4))
    twist = ctrl.GetOutputPort("twist").Eval(ctx)
    L = point_interaction_matrix(xy, Z)
    np.testing.assert_allclose(twist, -0.5 * np.linalg.pinv(L) @ (xy - XY_STAR).reshape(-1), rtol=1e-10, atol=1e-14)
    diag = ctrl.GetOutputPort("diagnostics").Eval(ctx)
    assert diag[DIAGNOSTIC_NAMES.index("valid")] == 1.0 and ctrl.GetOutputPort("valid").Eval(ctx)[0] == 1.0
    assert ctrl.GetOutputPort("error_norm").Eval(ctx)[0] == pytest.approx(np.linalg.norm(xy - XY_STAR))
    assert diag[DIAGNOSTIC_NAMES.index("condition_number")] == pytest.approx(np.linalg.cond(L))
    w0 = np.array([0.01, 0.0, -0.02, 0.0, 0.05, 0.0])
    ctrl.GetInputPort("error_rate").FixValue(ctx, L @ w0)
    np.testing.assert_allclose(ctrl.GetOutputPort("twist").Eval(ctx), twist - w0, rtol=1e-9, atol=1e-12)


def test_controller_stops_when_a_feature_is_lost():
    _, ctrl = _controller()
    ctx = ctrl.CreateDefaultContext()
    ctrl.GetInputPort("features").FixValue(ctx, (XY_STAR * 1.2).reshape(-1))
    ctrl.GetInputPort("depths").FixValue(ctx, np.full(4, 0.7))
    ctrl.GetInputPort("visible").FixValue(ctx, np.array([1.0, 1.0, 0.0, 1.0]))
    np.testing.assert_array_equal(ctrl.GetOutputPort("twist").Eval(ctx), np.zeros(6))
    assert ctrl.GetOutputPort("diagnostics").Eval(ctx)[DIAGNOSTIC_NAMES.index("valid")] == 0.0
    assert ctrl.GetOutputPort("valid").Eval(ctx)[0] == 0.0


def test_projector_reports_points_behind_camera():
    p_W = np.array([[0.0, 0.0, 1.0], [0.1, 0.0, 1.0], [0.0, 0.0, -1.0]])
    proj = PointFeatureProjector(CAM, p_W)
    ctx = proj.CreateDefaultContext()
    proj.GetInputPort("X_WC").FixValue(ctx, RigidTransform())
    xy = proj.GetOutputPort("features").Eval(ctx).reshape(-1, 2)
    np.testing.assert_allclose(xy[:2], [[0.0, 0.0], [0.1, 0.0]])
    assert np.all(np.isnan(xy[2]))
    np.testing.assert_array_equal(proj.GetOutputPort("visible").Eval(ctx), [1.0, 1.0, 0.0])
    np.testing.assert_allclose(proj.GetOutputPort("depths").Eval(ctx), [1.0, 1.0, -1.0])


def test_free_flying_camera_integrates_exactly():
    X0 = se3.pose([0.1, 0.2, 0.3], [0.2, -0.1, 0.4])
    cam = FreeFlyingCamera(0.1, X0)
    ctx = cam.CreateDefaultContext()
    twist = np.array([0.3, -0.2, 0.1, 0.5, 0.2, -0.7])
    cam.GetInputPort("twist").FixValue(ctx, twist)
    sim = Simulator(cam, ctx)
    sim.AdvanceTo(0.1)             # one periodic update (at t = 0) has run
    X1 = cam.get_pose(ctx)
    np.testing.assert_allclose(X1.GetAsMatrix4(), (X0 @ se3.se3_exp(twist, 0.1)).GetAsMatrix4(), atol=1e-14)
    with pytest.raises(ValueError):
        FreeFlyingCamera(0.0)
