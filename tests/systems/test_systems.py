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


# --- the fast paths of the free-flying diagram's systems: same results as the core functions ---
def test_projector_projection_equals_project_points_bit_for_bit():
    from drake_vs.core.camera import project_points
    rng = np.random.default_rng(3)
    # in front, behind, on the camera plane, outside the image, on its border
    p_W = np.vstack([rng.normal([0.0, 0.0, 1.0], [0.5, 0.5, 0.8], size=(40, 3)),
                     [[0.0, 0.0, 0.0], [0.0, 0.0, 1e-7], [-0.4, 0.0, 1.0], [0.4, 0.3, 1.0], [0.4, 0.3000001, 1.0],
                      [1.0, 0.0, 0.5]]])
    proj = PointFeatureProjector(CAM, p_W)
    for X_WC in (RigidTransform(), se3.pose([0.05, -0.02, -0.3], [0.1, -0.2, 0.3])):
        ctx = proj.CreateDefaultContext()
        proj.GetInputPort("X_WC").FixValue(ctx, X_WC)
        got = proj.project(ctx)
        X_CW = X_WC.inverse()
        ref = project_points(CAM, p_W @ X_CW.rotation().matrix().T + X_CW.translation())
        for field in ("xy", "uv", "depth", "in_front", "visible"):
            np.testing.assert_array_equal(getattr(got, field), getattr(ref, field), err_msg=field)
    # all in front: the division without errstate gives the same numbers
    ctx = proj.CreateDefaultContext()
    front = PointFeatureProjector(CAM, p_W[p_W[:, 2] > 1e-3])
    ctx = front.CreateDefaultContext()
    front.GetInputPort("X_WC").FixValue(ctx, RigidTransform())
    np.testing.assert_array_equal(front.project(ctx).xy, project_points(CAM, p_W[p_W[:, 2] > 1e-3]).xy)


def test_camera_X_WC_output_equals_pose_from_vector():
    X0 = se3.pose([0.1, 0.2, 0.3], [0.2, -0.1, 0.4])
    cam = FreeFlyingCamera(0.1, X0)
    ctx = cam.CreateDefaultContext()
    ctx.SetDiscreteState(np.array([0.9, 0.1, -0.2, 0.3, 1.0, 2.0, 3.0]))     # not unit: renormalised
    np.testing.assert_array_equal(cam.GetOutputPort("X_WC").Eval(ctx).GetAsMatrix4(),
                                  se3.pose_from_vector(ctx.get_discrete_state_vector().value()).GetAsMatrix4())


def test_controller_diagnostics_record_layout():
    task, servo = _controller()
    ctx = servo.CreateDefaultContext()
    xy = XY_STAR * 1.1 + 0.01
    servo.GetInputPort("features").FixValue(ctx, xy.ravel())
    servo.GetInputPort("depths").FixValue(ctx, np.full(4, 0.8))
    servo.GetInputPort("visible").FixValue(ctx, np.ones(4))
    d = servo.GetOutputPort("diagnostics").Eval(ctx)
    out = task.compute(xy, np.full(4, 0.8), None)
    k = len(DIAGNOSTIC_NAMES)
    assert d[0] == float(np.linalg.norm(out.error))
    assert servo.GetOutputPort("error_norm").Eval(ctx)[0] == float(np.linalg.norm(out.error))
    np.testing.assert_array_equal(d[1:k], [out.condition_number, out.gain, out.saturation_scale, 1.0, 0.0,
                                           np.nan])            # rank: reported by feature tasks
    np.testing.assert_array_equal(d[k:k + 4], np.full(4, 0.8))
    np.testing.assert_array_equal(d[k + 4:], out.error)


def _logger_diagram(period=0.1):
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import ConstantVectorSource
    from drake_vs.systems import ServoLogger
    b = DiagramBuilder()
    a = b.AddSystem(ConstantVectorSource(np.array([1.0, 2.0])))
    c = b.AddSystem(ConstantVectorSource(np.array([3.0])))
    logger = b.AddSystem(ServoLogger(period, {"a": 2, "c": 1}))
    b.Connect(a.get_output_port(), logger.GetInputPort("a"))
    b.Connect(c.get_output_port(), logger.GetInputPort("c"))
    return b.Build(), logger


def test_logger_records_grow_past_their_initial_capacity():
    diagram, logger = _logger_diagram()
    sim = Simulator(diagram)
    ctx = logger.GetMyContextFromRoot(sim.get_mutable_context())
    assert logger.num_records(ctx) == 0 and logger.last_row(ctx) is None
    assert logger.records(ctx)["a"].shape == (0, 2)
    sim.AdvanceTo(20.0)                       # 201 rows: past 64 and 128
    rec = logger.records(ctx)
    assert logger.num_records(ctx) == 201
    np.testing.assert_allclose(rec["t"], 0.1 * np.arange(201), atol=1e-12)
    np.testing.assert_array_equal(rec["a"], np.tile([1.0, 2.0], (201, 1)))
    np.testing.assert_array_equal(rec["c"], np.full((201, 1), 3.0))
    row = logger.last_row(ctx)
    assert row["t"] == rec["t"][-1]
    np.testing.assert_array_equal(row["a"], [1.0, 2.0])
    assert logger.columns == {"t": slice(0, 1), "a": slice(1, 3), "c": slice(3, 4)}
    # records are per context: a fresh simulator starts empty
    sim2 = Simulator(diagram)
    assert logger.num_records(logger.GetMyContextFromRoot(sim2.get_context())) == 0


def test_logger_on_record_ends_the_run_at_that_row():
    diagram, logger = _logger_diagram()
    sim = Simulator(diagram)
    ctx = logger.GetMyContextFromRoot(sim.get_mutable_context())
    seen = []

    def on_record(row):
        seen.append(row.copy())
        return "enough" if len(seen) == 5 else None

    logger.set_on_record(ctx, on_record)
    sim.Initialize()
    status = sim.AdvanceTo(10.0)
    assert status.reason().name == "kReachedTerminationCondition"
    assert "enough" in status.FormatMessage()
    assert sim.get_context().get_time() == pytest.approx(0.4)
    assert logger.num_records(ctx) == 5
    np.testing.assert_array_equal(np.array(seen), np.column_stack([logger.records(ctx)["t"],
                                                                  np.tile([1.0, 2.0, 3.0], (5, 1))]))


def test_controller_takes_a_measured_feature_task_from_task_features():
    from drake_vs.core.feature_task import FeatureTask
    from drake_vs.core.features.three_d import ImagePoints
    from drake_vs.core.gain import ConstantGain
    from drake_vs.core.task import ServoLaw
    square = np.array([[-0.1, -0.1, 0.0], [0.1, -0.1, 0.0], [0.1, 0.1, 0.0], [-0.1, 0.1, 0.0]])
    goal = se3.pose([0.0, 0.0, 0.75])
    law = ServoLaw(gain=ConstantGain(0.5), interaction="desired")
    task = FeatureTask([ImagePoints(square[:3])], goal, law=law, measured=True)
    ctrl = ServoController([task], 0.04, desired_xy=XY_STAR, error_size=8)
    ctx = ctrl.CreateDefaultContext()
    ctrl.GetInputPort("features").FixValue(ctx, XY_STAR.reshape(-1))
    ctrl.GetInputPort("depths").FixValue(ctx, np.full(4, 0.75))
    ctrl.GetInputPort("visible").FixValue(ctx, np.ones(4))
    assert ctrl.GetOutputPort("valid").Eval(ctx)[0] == 0.0          # unconnected: no features
    s = XY_STAR[:3].reshape(-1) * 1.1
    ctrl.GetInputPort("task_features").FixValue(ctx, np.r_[s, np.nan, np.nan])
    assert ctrl.GetOutputPort("valid").Eval(ctx)[0] == 1.0           # no pose needed (L*)
    np.testing.assert_allclose(ctrl.GetOutputPort("twist").Eval(ctx), task.compute(s=s).twist)
    s[2] = np.nan
    ctrl.GetInputPort("task_features").FixValue(ctx, np.r_[s, 0.0, 0.0])
    assert ctrl.GetOutputPort("valid").Eval(ctx)[0] == 0.0
    assert not ctrl.GetOutputPort("twist").Eval(ctx).any()


def test_feature_detector_stacks_the_task_features_and_needs_a_pose():
    from pydrake.common.value import AbstractValue
    from pydrake.systems.sensors import ImageRgba8U
    from drake_vs.core.features.three_d import ImagePoints, ThetaUFeature
    from drake_vs.perception.tag import tag_corners_O
    from drake_vs.systems.feature_detector import FeatureDetector
    corners = tag_corners_O(0.1)
    goal = se3.pose([0.0, 0.0, 0.5])
    X_CO = se3.pose([0.01, 0.0, 0.6], [0.0, 0.0, 0.1])
    feats = [ImagePoints(corners[[2, 0]]), ThetaUFeature(goal)]
    det = FeatureDetector(feats, CAM, corners)
    assert det.size == 7 and det.GetOutputPort("features").size() == 7
    ctx = det.CreateDefaultContext()
    det.GetInputPort("color_image").FixValue(ctx, AbstractValue.Make(ImageRgba8U(640, 480)))
    det.GetInputPort("image_time").FixValue(ctx, [0.0])
    det.GetInputPort("X_CO").FixValue(ctx, AbstractValue.Make(X_CO))
    points = ImagePoints(corners).measure(X_CO)
    det.GetInputPort("points").FixValue(ctx, points)
    det.GetInputPort("pose_valid").FixValue(ctx, [0.0])
    assert np.isnan(det.GetOutputPort("features").Eval(ctx)).all()
    assert det.GetOutputPort("valid").Eval(ctx)[0] == 0.0
    det.GetInputPort("pose_valid").FixValue(ctx, [1.0])
    s = det.GetOutputPort("features").Eval(ctx)
    np.testing.assert_allclose(s[:4], points.reshape(-1, 2)[[2, 0]].reshape(-1))
    np.testing.assert_allclose(s[4:], ThetaUFeature(goal).measure(X_CO))
    assert det.GetOutputPort("valid").Eval(ctx)[0] == 1.0
    det.GetInputPort("image_time").FixValue(ctx, [np.nan])          # no frame yet
    assert np.isnan(det.GetOutputPort("features").Eval(ctx)).all()
    with pytest.raises(ValueError, match="object points"):
        FeatureDetector([ImagePoints([[0.3, 0.0, 0.0]])], CAM, corners)
