"""AprilTag model, detection and the TagDetector system, checked on RenderEngineVtk renders.

The camera is the world frame (RgbdSensor on the world frame, identity poses), so
X_CO = X_WO.  Ground truth is the analytic projection of ``tag_corners_O`` through
``CameraIntrinsics.from_camera_info`` (OpenCV pixel convention, half-pixel shift
verified in tests/test_render_convention.py).  Run with ``-s`` to see the numbers.
"""
import math
import pathlib

import numpy as np
import pytest
from pydrake.geometry import (ClippingRange, ColorRenderCamera, DepthRange, DepthRenderCamera,
                              MakeRenderEngineVtk, RenderCameraCore, RenderEngineVtkParams,
                              SceneGraph)
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import VectorLogSink
from pydrake.systems.sensors import (CameraInfo, ImageDepth32F, ImageRgba8U, RgbdSensor,
                                     RgbdSensorAsync)

from drake_vs.core.camera import CameraIntrinsics, project_points
from drake_vs.perception.detection import (apriltag_pixel_offset, detect_tag_corners,
                                refine_corners_by_edges, sample_depth, to_gray)
from drake_vs.systems.tag_detector import TagDetector
from drake_vs.diagrams.scene import add_tag
from drake_vs.perception.tag import (TAG36H11_CELLS, plate_side, tag_corners_O, tag_image,
                          write_tag_model)

W, H = 640, 480
INFO = CameraInfo(W, H, math.radians(50))
CAMERA = CameraIntrinsics.from_camera_info(INFO)
SIZE = 0.1          # marker (black square) side, m
TAG_ID = 7

# (distance m, tilt deg, tilt azimuth deg, in-plane rotation deg, x offset m, y offset m)
POSES = [
    (0.30, 0, 0, 0, 0.0, 0.0),
    (0.35, 20, 0, 30, 0.03, -0.02),
    (0.40, 30, 90, -60, -0.05, 0.03),
    (0.45, 40, 45, 135, 0.06, 0.05),
    (0.50, 35, 200, 170, -0.08, -0.06),
    (0.60, 25, 300, -150, -0.10, -0.08),
    (0.55, 40, 130, 90, 0.0, 0.10),
    (0.32, 30, 250, 10, -0.04, 0.0),
]


def X_CO(dist, tilt, azimuth, roll, x, y) -> RigidTransform:
    """Tag facing the camera upright (R = RotX(pi)), rolled about its normal, then tilted
    by ``tilt`` about an in-plane axis at ``azimuth``."""
    az, tl = math.radians(azimuth), math.radians(tilt)
    R = (RotationMatrix.MakeXRotation(math.pi) @ RotationMatrix.MakeZRotation(math.radians(roll))
         @ RotationMatrix.MakeZRotation(az) @ RotationMatrix.MakeXRotation(tl)
         @ RotationMatrix.MakeZRotation(-az))
    return RigidTransform(R, [x, y, dist])


def truth(X):
    """Projected corners (4, 2) px and their depths (4,) m."""
    p_C = tag_corners_O(SIZE) @ X.rotation().matrix().T + X.translation()
    proj = project_points(CAMERA, p_C)
    assert proj.visible.all()
    return proj.uv, proj.depth


def _cameras():
    core = RenderCameraCore("vtk", INFO, ClippingRange(0.05, 10.0), RigidTransform())
    return ColorRenderCamera(core, False), DepthRenderCamera(core, DepthRange(0.05, 10.0))


@pytest.fixture(scope="module")
def renders(tmp_path_factory):
    """Colour + depth renders of a floating tag (add_tag(floating=True)) at POSES."""
    import time
    cache = tmp_path_factory.mktemp("tags")
    builder = DiagramBuilder()
    plant, sg = AddMultibodyPlantSceneGraph(builder, 0.0)
    sg.AddRenderer("vtk", MakeRenderEngineVtk(RenderEngineVtkParams()))
    tag = add_tag(plant, None, RigidTransform(), SIZE, TAG_ID, "tag", floating=True,
                  cache_dir=str(cache))
    plant.Finalize()
    color, depth = _cameras()
    sensor = builder.AddSystem(RgbdSensor(sg.world_frame_id(), RigidTransform(), color, depth))
    builder.Connect(sg.get_query_output_port(), sensor.query_object_input_port())
    diagram = builder.Build()
    ctx = diagram.CreateDefaultContext()
    plant_ctx = plant.GetMyContextFromRoot(ctx)
    sensor_ctx = sensor.GetMyContextFromRoot(ctx)
    out = []
    t_color, t_depth = [], []
    for pose in POSES:
        X = X_CO(*pose)
        plant.SetFreeBodyPose(plant_ctx, tag.body, X)
        t0 = time.perf_counter()
        rgba = sensor.color_image_output_port().Eval(sensor_ctx).data.copy()
        t1 = time.perf_counter()
        dep = sensor.depth_image_32F_output_port().Eval(sensor_ctx).data.copy()
        t2 = time.perf_counter()
        t_color.append(t1 - t0)
        t_depth.append(t2 - t1)
        out.append((X, rgba, dep))
    print(f"\nrender 640x480: colour first {1e3 * t_color[0]:.0f} ms, then median "
          f"{1e3 * np.median(t_color[1:]):.1f} ms; depth median {1e3 * np.median(t_depth):.1f} ms")
    return out


# --- tag model -----------------------------------------------------------------------
def test_tag_corners_follow_opencv_marker_frame():
    c = tag_corners_O(0.2)
    np.testing.assert_allclose(c, [[-0.1, 0.1, 0], [0.1, 0.1, 0], [0.1, -0.1, 0], [-0.1, -0.1, 0]])
    with pytest.raises(ValueError):
        tag_corners_O(0.0)


def test_tag_image_is_the_marker_with_a_quiet_zone():
    img = tag_image(TAG_ID, pixels_per_cell=10, quiet_zone_cells=1)
    assert img.shape == (100, 100) and img.dtype == np.uint8
    assert np.all(img[:10] == 255) and np.all(img[:, -10:] == 255)      # quiet zone
    assert np.all(img[10:20, 10:90] == 0)                               # black border
    det = detect_tag_corners(np.pad(img, 20, constant_values=255), TAG_ID)
    assert det.found
    # Black square covers pixels 30..109 -> OpenCV-convention edges at 29.5 and 109.5.
    np.testing.assert_allclose(det.corners, [[29.5, 29.5], [109.5, 29.5], [109.5, 109.5],
                                             [29.5, 109.5]], atol=0.05)
    assert plate_side(0.08, 1) == pytest.approx(0.08 * (TAG36H11_CELLS + 2) / TAG36H11_CELLS)


def test_model_files_are_deterministic(tmp_path):
    a = write_tag_model(3, 0.05, str(tmp_path / "a"))
    b = write_tag_model(3, 0.05, str(tmp_path / "b"))
    for fa, fb in [(a.png, b.png), (a.obj, b.obj), (a.mtl, b.mtl), (a.sdf, b.sdf)]:
        assert pathlib.Path(fa).read_bytes() == pathlib.Path(fb).read_bytes()
    assert pathlib.Path(a.obj).stat().st_mode & 0o444 == 0o444      # readable by all
    assert a.plate_side == pytest.approx(0.0625)


def test_apriltag_refinement_offset_is_measured():
    # OpenCV's AprilTag corner code puts pixel centres at (0.5, 0.5).
    assert apriltag_pixel_offset() == 0.5


# --- detection accuracy --------------------------------------------------------------
def test_corner_accuracy_on_renders(renders):
    errors = {}
    for refine in ("edges", "apriltag", "subpix", "none"):
        e = []
        for X, rgba, _ in renders:
            det = detect_tag_corners(rgba, TAG_ID, refine=refine)
            assert det.found, (refine, X)
            assert det.valid.all()
            e.append(np.linalg.norm(det.corners - truth(X)[0], axis=1))
        errors[refine] = np.array(e)
        print(f"corner error [{refine:8s}] mean {errors[refine].mean():.3f} px, "
              f"max {errors[refine].max():.3f} px (head-on pose: {errors[refine][0].max():.3f} px) "
              f"over {len(renders)} poses")
    best = errors["edges"]              # = refine=True
    assert best.mean() < 0.5            # the requirement
    assert best.mean() < 0.05 and best.max() < 0.2
    assert best[0].max() < 0.1          # fronto-parallel, axis-aligned edges too
    assert errors["apriltag"].mean() < 0.3
    assert errors["subpix"].mean() < 0.6
    assert errors["none"].mean() > 3 * best.mean()
    # refine=True is the edge fit; it converges from the crude unrefined corners as well.
    X, rgba, _ = renders[3]
    refined = detect_tag_corners(rgba, TAG_ID, refine=True).corners
    np.testing.assert_array_equal(refined, detect_tag_corners(rgba, TAG_ID, refine="edges").corners)
    crude = detect_tag_corners(rgba, TAG_ID, refine=False).corners
    np.testing.assert_allclose(refine_corners_by_edges(to_gray(rgba), crude), refined, atol=0.02)


def test_depth_sampling_matches_corner_depths(renders):
    fitted, medians = [], []
    for X, rgba, dep in renders:
        uv, z = truth(X)
        det = detect_tag_corners(rgba, TAG_ID)
        fitted.append(sample_depth(dep, det.corners) - z)
        medians.append(sample_depth(dep, det.corners, extrapolate=False) - z)
    fitted, medians = np.abs(fitted), np.abs(medians)
    print(f"corner depth error: plane fit mean {1e3 * fitted.mean():.2f} mm, max "
          f"{1e3 * fitted.max():.2f} mm; window median mean {1e3 * medians.mean():.2f} mm, "
          f"max {1e3 * medians.max():.2f} mm")
    assert fitted.max() < 1e-3
    assert medians.max() < 8e-3


def test_sample_depth_invalid_cases():
    d = np.full((H, W), 0.5, np.float32)
    corners = np.array([[100.0, 100.0], [200.0, 100.0], [200.0, 200.0], [np.nan, np.nan]])
    z = sample_depth(d, corners)
    np.testing.assert_allclose(z[:3], 0.5, rtol=1e-6)
    assert np.isnan(z[3])
    # Out of the image.
    assert np.isnan(sample_depth(d, [[-5.0, -5.0], [700.0, 10.0]])).all()
    # No returns (inf = too far, 0 = too close in Drake's depth images).
    d[:] = np.inf
    assert np.isnan(sample_depth(d, corners[:3])).all()
    d[:] = 0.0
    assert np.isnan(sample_depth(d, corners[:3])).all()


def test_blank_and_wrong_id(renders):
    blank = np.full((H, W, 4), 255, np.uint8)
    det = detect_tag_corners(blank, TAG_ID)
    assert not det.found and np.isnan(det.corners).all() and not det.valid.any()
    X, rgba, _ = renders[1]
    wrong = detect_tag_corners(rgba, TAG_ID + 1)
    assert not wrong.found and np.isnan(wrong.corners).all()
    assert wrong.num_other_markers == 1
    assert to_gray(rgba).shape == (H, W)


# --- the TagDetector system ----------------------------------------------------------
def _fixed_detector_context(det_sys, rgba, depth, t):
    ctx = det_sys.CreateDefaultContext()
    img = ImageRgba8U(W, H)
    img.mutable_data[:] = rgba
    dimg = ImageDepth32F(W, H)
    dimg.mutable_data[:] = depth
    det_sys.get_color_image_input_port().FixValue(ctx, img)
    det_sys.get_depth_image_input_port().FixValue(ctx, dimg)
    det_sys.get_image_time_input_port().FixValue(ctx, [t])
    return ctx


def _outputs(det_sys, ctx):
    return {name: det_sys.GetOutputPort(name).Eval(ctx).copy()
            for name in ("corners", "corner_valid", "corner_depths", "capture_time", "detected")}


def test_detector_system_fixed_inputs(renders):
    X, rgba, dep = renders[2]
    uv, z = truth(X)
    sys_ = TagDetector(TAG_ID, W, H)
    ctx = _fixed_detector_context(sys_, rgba, dep, 0.25)
    out = _outputs(sys_, ctx)
    assert out["detected"][0] == 1.0 and out["capture_time"][0] == 0.25
    np.testing.assert_allclose(out["corners"].reshape(4, 2), uv, atol=0.2)
    np.testing.assert_array_equal(out["corner_valid"], np.ones(4))
    np.testing.assert_allclose(out["corner_depths"], z, atol=1e-3)
    # Detection is cached: more evaluations (and later times) do not re-detect ...
    _outputs(sys_, ctx)
    ctx.SetTime(1.0)
    _outputs(sys_, ctx)
    assert sys_.num_detections_run == 1
    # ... nor does an identical image with a new capture time (whose time is reported).
    sys_.get_image_time_input_port().FixValue(ctx, [0.3])
    out = _outputs(sys_, ctx)
    assert sys_.num_detections_run == 1 and out["capture_time"][0] == 0.3
    assert out["detected"][0] == 1.0

    # A new frame without the tag: explicit "not detected", never the old corners.
    blank = np.full((H, W, 4), 200, np.uint8)
    img = ImageRgba8U(W, H)
    img.mutable_data[:] = blank
    sys_.get_color_image_input_port().FixValue(ctx, img)
    sys_.get_image_time_input_port().FixValue(ctx, [0.35])
    out = _outputs(sys_, ctx)
    assert out["detected"][0] == 0.0 and out["capture_time"][0] == 0.35
    assert np.isnan(out["corners"]).all() and np.isnan(out["corner_depths"]).all()
    np.testing.assert_array_equal(out["corner_valid"], np.zeros(4))
    assert sys_.num_detections_run == 2

    # Wrong id on the tag image.
    other = TagDetector(TAG_ID + 1, W, H)
    out = _outputs(other, _fixed_detector_context(other, rgba, dep, 0.25))
    assert out["detected"][0] == 0.0 and np.isnan(out["corners"]).all()

    # No frame yet (image_time NaN): nothing detected, capture time NaN.
    out = _outputs(sys_, _fixed_detector_context(sys_, rgba, dep, math.nan))
    assert out["detected"][0] == 0.0 and np.isnan(out["capture_time"][0])
    assert np.isnan(out["corners"]).all()

    with pytest.raises(ValueError):
        TagDetector(TAG_ID, 0, H)


def test_detector_system_with_async_sensor(tmp_path):
    """A floating tag falling slowly (g = 0.5 m/s^2, toward the camera) seen by RgbdSensorAsync
    at 10 fps with a 50 ms output delay: one detection per frame, and the outputs describe
    the tag at the frame's capture time."""
    g = 0.5
    X0 = X_CO(*POSES[4])
    builder = DiagramBuilder()
    plant, sg = AddMultibodyPlantSceneGraph(builder, 0.001)
    plant.mutable_gravity_field().set_gravity_vector([0.0, 0.0, -g])
    sg.AddRenderer("vtk", MakeRenderEngineVtk(RenderEngineVtkParams()))
    add_tag(plant, None, X0, SIZE, TAG_ID, "tag", floating=True, cache_dir=str(tmp_path))
    plant.Finalize()
    color, depth = _cameras()
    sensor = builder.AddSystem(RgbdSensorAsync(sg, sg.world_frame_id(), RigidTransform(), 10.0,
                                               0.0, 0.05, color, depth))
    builder.Connect(sg.get_query_output_port(), sensor.GetInputPort("geometry_query"))
    det = builder.AddSystem(TagDetector(TAG_ID, W, H))
    builder.Connect(sensor.GetOutputPort("color_image"), det.get_color_image_input_port())
    builder.Connect(sensor.GetOutputPort("depth_image_32f"), det.get_depth_image_input_port())
    builder.Connect(sensor.GetOutputPort("image_time"), det.get_image_time_input_port())
    logs = {}
    for name, n in [("detected", 1), ("capture_time", 1)]:
        logs[name] = builder.AddSystem(VectorLogSink(n, 0.02))
        builder.Connect(det.GetOutputPort(name), logs[name].get_input_port())
    diagram = builder.Build()
    sim = Simulator(diagram)
    ctx = sim.get_mutable_context()
    det_ctx = det.GetMyContextFromRoot(ctx)
    # Before the first frame (empty image, image_time NaN).
    assert det.GetOutputPort("detected").Eval(det_ctx)[0] == 0.0
    assert np.isnan(det.GetOutputPort("capture_time").Eval(det_ctx)[0])
    assert np.isnan(det.GetOutputPort("corners").Eval(det_ctx)).all()
    sim.AdvanceTo(0.26)
    # Frames captured at 0.0, 0.1, 0.2 are out at 0.05, 0.15, 0.25: one detection each.
    assert det.num_detections_run == 3
    t_c = det.GetOutputPort("capture_time").Eval(det_ctx)[0]
    assert t_c == pytest.approx(0.2)
    X_c = RigidTransform(X0.rotation(), X0.translation() - [0.0, 0.0, 0.5 * g * t_c ** 2])
    uv, z = truth(X_c)
    corners = det.GetOutputPort("corners").Eval(det_ctx).reshape(4, 2)
    np.testing.assert_allclose(corners, uv, atol=0.2)          # the tag as captured at 0.2 s
    assert np.abs(corners - truth(RigidTransform(
        X0.rotation(), X0.translation() - [0.0, 0.0, 0.5 * g * 0.26 ** 2]))[0]).max() > 0.5
    np.testing.assert_allclose(det.GetOutputPort("corner_depths").Eval(det_ctx), z, atol=1e-3)
    t = logs["detected"].FindLog(ctx).sample_times()
    detected = logs["detected"].FindLog(ctx).data()[0]
    capture = logs["capture_time"].FindLog(ctx).data()[0]
    assert np.all(detected[t < 0.05] == 0) and np.all(np.isnan(capture[t < 0.05]))
    assert np.all(detected[t > 0.06] == 1)


def test_sdf_model_loads_and_renders(tmp_path):
    """The SDFormat file written by write_tag_model (Parser route), welded at X_WO."""
    X = X_CO(*POSES[1])
    files = write_tag_model(TAG_ID, SIZE, str(tmp_path))
    builder = DiagramBuilder()
    plant, sg = AddMultibodyPlantSceneGraph(builder, 0.0)
    sg.AddRenderer("vtk", MakeRenderEngineVtk(RenderEngineVtkParams()))
    (model,) = Parser(plant).AddModels(files.sdf)
    plant.WeldFrames(plant.world_frame(), plant.GetFrameByName("tag", model), X)
    plant.Finalize()
    color, depth = _cameras()
    sensor = builder.AddSystem(RgbdSensor(sg.world_frame_id(), RigidTransform(), color, depth))
    builder.Connect(sg.get_query_output_port(), sensor.query_object_input_port())
    diagram = builder.Build()
    sensor_ctx = sensor.GetMyContextFromRoot(diagram.CreateDefaultContext())
    det = detect_tag_corners(sensor.color_image_output_port().Eval(sensor_ctx).data, TAG_ID)
    assert det.found
    np.testing.assert_allclose(det.corners, truth(X)[0], atol=0.2)


def test_scene_graph_only_route(tmp_path):
    """add_tag without a plant: anchored SceneGraph geometry, synchronous sensor."""
    X = X_CO(*POSES[0])
    builder = DiagramBuilder()
    sg = builder.AddSystem(SceneGraph())
    sg.AddRenderer("vtk", MakeRenderEngineVtk(RenderEngineVtkParams()))
    add_tag(None, sg, X, SIZE, TAG_ID, "tag", cache_dir=str(tmp_path))
    color, depth = _cameras()
    sensor = builder.AddSystem(RgbdSensor(sg.world_frame_id(), RigidTransform(), color, depth))
    builder.Connect(sg.get_query_output_port(), sensor.query_object_input_port())
    det = builder.AddSystem(TagDetector(TAG_ID, W, H))
    builder.Connect(sensor.color_image_output_port(), det.get_color_image_input_port())
    builder.Connect(sensor.depth_image_32F_output_port(), det.get_depth_image_input_port())
    diagram = builder.Build()
    ctx = diagram.CreateDefaultContext()
    ctx.SetTime(0.7)
    det_ctx = det.GetMyContextFromRoot(ctx)
    out = _outputs(det, det_ctx)
    uv, z = truth(X)
    assert out["detected"][0] == 1.0
    assert out["capture_time"][0] == 0.7          # image_time unconnected: context time
    np.testing.assert_allclose(out["corners"].reshape(4, 2), uv, atol=0.2)
    np.testing.assert_allclose(out["corner_depths"], z, atol=1e-3)


def test_detector_fault_injection_is_seeded_per_frame(renders):
    """corner_noise, dropout_rate and an outlier corner: drawn per capture time and seed, so
    a frame always gets the same faults; the outlier is exactly where it was put."""
    X, rgba, dep = renders[2]
    def corners(sys_, t):
        return _outputs(sys_, _fixed_detector_context(sys_, rgba, dep, t))

    clean = corners(TagDetector(TAG_ID, W, H), 0.1)

    noisy = TagDetector(TAG_ID, W, H, corner_noise=1.0, seed=3)
    a, b = corners(noisy, 0.1), corners(noisy, 0.1)
    np.testing.assert_array_equal(a["corners"], b["corners"])                # the same frame
    assert not np.allclose(a["corners"], corners(noisy, 0.2)["corners"])     # another frame
    d = np.concatenate([corners(noisy, 0.01 * k)["corners"] - clean["corners"] for k in range(60)])
    assert 0.8 < d.std() < 1.2                                               # 1 px std
    dropping = TagDetector(TAG_ID, W, H, dropout_rate=0.3, seed=1)
    lost = np.mean([corners(dropping, 0.01 * k)["detected"][0] == 0.0 for k in range(200)])
    assert 0.22 < lost < 0.38, lost
    outlier = TagDetector(TAG_ID, W, H, outlier_corner=1, outlier_px=(20.0, -5.0))
    shift = (corners(outlier, 0.1)["corners"] - clean["corners"]).reshape(4, 2)
    np.testing.assert_allclose(shift, [[0, 0], [20.0, -5.0], [0, 0], [0, 0]], atol=1e-12)
    with pytest.raises(ValueError, match="dropout_rate"):
        TagDetector(TAG_ID, W, H, dropout_rate=1.0)
    with pytest.raises(ValueError, match="outlier_corner"):
        TagDetector(TAG_ID, W, H, outlier_corner=4)


def test_an_identical_image_at_a_new_capture_time_gets_that_frames_faults(renders):
    """A still arm renders the same image frame after frame: detection is not run again, but
    each capture time draws its own noise and dropout (a dropout is not sticky)."""
    X, rgba, dep = renders[2]
    sys_ = TagDetector(TAG_ID, W, H, corner_noise=1.0, dropout_rate=0.5, seed=4)
    ctx = _fixed_detector_context(sys_, rgba, dep, 0.1)
    seen = []
    for k in range(40):
        sys_.get_image_time_input_port().FixValue(ctx, [0.1 + k / 30])
        out = _outputs(sys_, ctx)
        seen.append((out["detected"][0], out["corners"][0]))
    assert sys_.num_detections_run == 1
    detected = [d for d, _ in seen]
    assert 0 < sum(detected) < 40                        # both outcomes occur
    firsts = {round(c, 9) for d, c in seen if d == 1.0}
    assert len(firsts) == int(sum(detected))             # a new noise draw every frame


def test_detection_on_the_rendered_window_equals_the_whole_image(renders):
    """A camera that rendered only a window (the rest blank grey, as FrameCapture's region of
    interest leaves it): searching the window alone finds the corners the whole image gives,
    in the whole image's pixels, with the validity judged against the whole image."""
    from drake_vs.systems.frame_capture import RoiRenderer
    roi = RoiRenderer(CAMERA, None, None, roi_margin=30.0)
    for X, rgba, _ in renders:
        full = detect_tag_corners(rgba, TAG_ID)
        if not full.found:
            continue
        x0, y0, w, h = roi.roi(truth(X)[0])
        blank = np.full_like(rgba, 128)
        blank[..., 3] = 255
        blank[y0:y0 + h, x0:x0 + w] = rgba[y0:y0 + h, x0:x0 + w]
        whole = detect_tag_corners(blank, TAG_ID)
        windowed = detect_tag_corners(blank, TAG_ID, window=(x0, y0, w, h))
        assert windowed.found and np.array_equal(windowed.valid, whole.valid)
        # the same pixels; the edge refinement's fit near the window's border differs in the
        # last digits (measured: up to 1.1e-4 px, against a detection error of ~0.4 px)
        np.testing.assert_allclose(windowed.corners, whole.corners, atol=1e-3)
        np.testing.assert_allclose(windowed.corners, full.corners, atol=0.05)
    assert not detect_tag_corners(renders[0][1], TAG_ID, window=(0, 0, 20, 20)).found

