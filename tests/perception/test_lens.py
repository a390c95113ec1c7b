"""The true camera's lens: the pinhole render warped with cv2.remap puts every ray where the
distortion model (CameraIntrinsics.unnormalize, cv2.projectPoints) says it is."""
import numpy as np
import pytest

from drake_vs.core.camera import CameraIntrinsics
from drake_vs.perception.lens import (LensWarp, check_invertible, distort_image, distortion_maps,
                                      render_camera)

BARREL = CameraIntrinsics(640, 480, 600.0, 610.0, 322.3, 236.8, (-0.15, 0.05, 0.001, -0.002, 0.0))
PINCUSHION = CameraIntrinsics(640, 480, 600.0, 600.0, 319.5, 239.5, (0.12, 0.02, 0.0, 0.0, 0.0))


def _blobs(shape, centres, sigma=1.6):
    """float32 image of Gaussian blobs at ``centres`` (n, 2) px, OpenCV convention."""
    v, u = np.mgrid[0:shape[0], 0:shape[1]].astype(float)
    img = np.zeros(shape)
    for cu, cv in centres:
        img += np.exp(-((u - cu) ** 2 + (v - cv) ** 2) / (2 * sigma ** 2))
    return img.astype(np.float32)


def _centroids(img, guesses, half=6):
    out = []
    for gu, gv in guesses:
        u0, v0 = int(round(gu)), int(round(gv))
        win = img[v0 - half:v0 + half + 1, u0 - half:u0 + half + 1].astype(float)
        v, u = np.mgrid[v0 - half:v0 + half + 1, u0 - half:u0 + half + 1]
        out.append([(win * u).sum() / win.sum(), (win * v).sum() / win.sum()])
    return np.array(out)


def _grid_xy(camera, n=9, inset=20.0):
    """Normalised coordinates of a grid of points seen by the distorted ``camera`` well inside it."""
    u, v = np.meshgrid(np.linspace(inset, camera.width - 1 - inset, n),
                       np.linspace(inset, camera.height - 1 - inset, n))
    return camera.normalize(np.column_stack([u.ravel(), v.ravel()]))


@pytest.mark.parametrize("camera", [BARREL, PINCUSHION], ids=["barrel", "pincushion"])
def test_a_point_of_the_pinhole_render_appears_where_the_lens_model_puts_it(camera):
    xy = _grid_xy(camera)
    render = render_camera(camera)
    pinhole_img = _blobs((render.height, render.width), render.unnormalize(xy))
    out = distort_image(pinhole_img, distortion_maps(camera, render))
    expected = camera.unnormalize(xy)
    found = _centroids(out, expected)
    err = np.linalg.norm(found - expected, axis=1)
    assert err.max() < 0.1, err.max()
    # the lens moved them: the pinhole positions are far off near the border
    assert np.max(np.linalg.norm(camera.pinhole().unnormalize(xy) - expected, axis=1)) > 10.0


def test_default_maps_sample_the_same_size_pinhole_image():
    xy = _grid_xy(BARREL, n=5, inset=60.0)
    pinhole = BARREL.pinhole()
    out = distort_image(_blobs((480, 640), pinhole.unnormalize(xy)), distortion_maps(BARREL))
    expected = BARREL.unnormalize(xy)
    assert np.linalg.norm(_centroids(out, expected) - expected, axis=1).max() < 0.1


def test_the_render_camera_covers_every_ray_of_the_distorted_image():
    render = render_camera(BARREL)
    assert render.width > 640 and render.height > 480 and not render.distorted
    assert (render.fx, render.fy) == (BARREL.fx, BARREL.fy)
    map_x, map_y = distortion_maps(BARREL, render)
    assert map_x.shape == (480, 640) and map_x.dtype == np.float32
    assert map_x.min() >= 1 and map_x.max() <= render.width - 2
    assert map_y.min() >= 1 and map_y.max() <= render.height - 2
    warp = LensWarp.of(BARREL)
    color = np.full((render.height, render.width, 4), 200, np.uint8)
    depth = np.full((render.height, render.width, 1), 1.5, np.float32)
    c, d = warp.apply(color, depth)
    assert c.shape == (480, 640, 4) and d.shape == (480, 640, 1)
    assert np.all(c == 200) and np.all(d == 1.5)           # no blank border
    # pincushion: the image needs fewer rays than the pinhole image; that image is kept
    assert render_camera(PINCUSHION).width >= 640


def test_depth_is_sampled_nearest():
    render = render_camera(BARREL)
    depth = np.where(np.arange(render.width)[None, :, None] < render.width // 2, 1.0, 2.0)
    depth = np.broadcast_to(depth, (render.height, render.width, 1)).astype(np.float32)
    _, d = LensWarp.of(BARREL).apply(np.zeros((render.height, render.width, 4), np.uint8), depth)
    assert set(np.unique(d)) == {1.0, 2.0}                  # no depth invented across the edge


def test_zero_distortion_leaves_the_image_byte_identical():
    cam = CameraIntrinsics(64, 48, 50.0, 50.0, 31.5, 23.5)
    rng = np.random.default_rng(0)
    img = rng.integers(0, 256, (48, 64, 4), dtype=np.uint8)
    assert render_camera(cam) == cam
    out = distort_image(img, distortion_maps(cam))
    assert out.dtype == img.dtype and np.array_equal(out, img)
    depth = rng.random((48, 64, 1)).astype(np.float32)
    assert np.array_equal(distort_image(depth, distortion_maps(cam), nearest=True), depth)


@pytest.mark.parametrize("distortion", [(-1.5, 0, 0, 0, 0), (0.0, -1.5, 0, 0, 0), (0.3, 0, 0, 0, -2.0)])
def test_folding_distortions_are_refused(distortion):
    with pytest.raises(ValueError, match="not monotonic"):
        check_invertible(CameraIntrinsics(640, 480, 600.0, 600.0, 319.5, 239.5, distortion))


def test_usual_distortions_are_accepted():
    for cam in (BARREL, PINCUSHION, BARREL.pinhole()):
        check_invertible(cam)


@pytest.mark.slow
def test_detected_tag_corners_in_a_distorted_render_match_the_analytic_projection():
    """The robot diagram's true features (PointFeatureProjector's normalised coordinates in
    pixels of the true, distorted camera, as the log's u_true) against the tag corners
    detected in its distorted render, the tag off-axis where the lens moves it by pixels."""
    import cv2
    from drake_vs.app import builders
    from drake_vs.app.scenario import load_scenario
    from drake_vs.perception.detection import detect_tag_corners
    from support import scenario_path

    errors, shifts, back = {}, None, None
    for name, distortion in (("pinhole", [0.0] * 5), ("barrel", [-0.15, 0.05, 0.001, -0.001, 0.0])):
        sc = load_scenario(scenario_path("eye_in_hand_ibvs.yaml"), overrides=[
            f"camera.distortion={distortion}", "platform.meshcat=false",
            "target.X_WO.translation=[0.45, -0.08, 0.2005]",      # off-axis: lower right
            "goal.q=[2.820022, -1.631548, 1.087002, -1.292759, -1.475705, 0.121669]"])
        camera = builders.make_camera(sc)
        diagram = builders.make_diagram(sc).diagram
        ctx = diagram.CreateDefaultContext()
        sg = diagram.GetSubsystemByName("scene_graph")
        query = sg.get_query_output_port().Eval(sg.GetMyContextFromRoot(ctx))
        renderer = diagram.GetSubsystemByName("frame_capture")._renderer
        assert renderer.camera == camera
        color, depth = renderer.render(query)
        assert color.shape == (480, 640, 4) and depth.shape == (480, 640, 1)
        projector = diagram.GetSubsystemByName("true_features")
        xy = projector.GetOutputPort("features").Eval(projector.GetMyContextFromRoot(ctx)).reshape(-1, 2)
        truth = camera.unnormalize(xy)
        X_WC = builders.camera_pose_at(sc, sc.initial.q)
        np.testing.assert_allclose(truth, builders.project_from(sc, X_WC).uv, atol=1e-6)
        det = detect_tag_corners(color, sc.target.tag.id)
        assert det.found
        errors[name] = np.linalg.norm(det.corners - truth, axis=1)
        if name == "barrel":
            shifts = np.linalg.norm(camera.pinhole().unnormalize(xy) - truth, axis=1)
            # OpenCV's own undistortion of our distorted render gives back the pinhole view
            mx, my = cv2.initUndistortRectifyMap(camera.K, np.array(camera.distortion), None, camera.K,
                                                 (camera.width, camera.height), cv2.CV_32FC1)
            det = detect_tag_corners(cv2.remap(color, mx, my, cv2.INTER_LINEAR), sc.target.tag.id)
            back = np.linalg.norm(det.corners - camera.pinhole().unnormalize(xy), axis=1)
    assert shifts.max() > 5.0, shifts                       # the lens matters here
    assert errors["pinhole"].max() < 0.05, errors
    # the edge-line refinement assumes straight edges: curved ones bias it by a few tenths
    assert errors["barrel"].max() < 0.45 and errors["barrel"].mean() < 0.3, errors
    assert back.max() < 0.1, back
