"""``drake-vs calibrate camera``: a rendered ChArUco board, OpenCV's detector and
calibrateCamera, checked against the scenario's true camera (the truth is this file's
constants and the scenario file, not what the command reports about itself)."""
import json

import cv2
import numpy as np
import pytest
import yaml

from drake_vs.app import builders, calibrate_camera, cli
from drake_vs.app.scenario import load_scenario
from drake_vs.core.camera import CameraIntrinsics

from support import scenario_path

FOUR = scenario_path("ibvs_four_points.yaml")           # camera 640 x 480, f 800, c (319.5, 239.5)
ROBOT = scenario_path("eye_in_hand_ibvs.yaml")          # camera 640 x 480, f 600
TRUE = {"fx": 800.0, "fy": 800.0, "cx": 319.5, "cy": 239.5}
LENS = [-0.2, 0.05, 0.0, 0.0, 0.0]


def calibrate(tmp_path, *flags, scenario=FOUR, name="out"):
    out = tmp_path / name
    code = cli.main(["calibrate", "camera", scenario, "--out", str(out), "--quiet", *flags])
    assert code == 0
    with open(out / "calibration.json", encoding="utf-8") as f:
        return out, json.load(f)


def test_truth_constants_are_the_scenario_camera():
    c = load_scenario(FOUR).camera
    assert {k: getattr(c, k) for k in TRUE} == TRUE and list(c.distortion) == [0.0] * 5


@pytest.mark.slow
def test_pinhole_noise_free_recovers_the_intrinsics(tmp_path):
    """No distortion, no noise, 50 views (the default): fx, fy within 0.2 %, cx, cy within 0.3 px of the
    truth, reprojection RMS < 0.1 px (an unhandled half pixel would shift cx, cy by 0.5)."""
    out, r = calibrate(tmp_path)
    est = r["estimate"]
    for k in ("fx", "fy"):
        assert abs(est[k] / TRUE[k] - 1) < 0.002, (k, est[k])
    for k in ("cx", "cy"):
        assert abs(est[k] - TRUE[k]) < 0.3, (k, est[k])
    assert r["reprojection_rms_px"] < 0.1
    assert np.abs(est["distortion"][:4]).max() < 0.01           # no lens found where there is none
    assert r["views_used"] == r["views"] == calibrate_camera.DEFAULT_VIEWS == 50
    assert all(0 < v < 0.1 for v in r["per_view_rms_px"])
    assert all(n > 0 for row in r["coverage_3x3"] for n in row)  # corners in every ninth of the image
    for name in calibrate_camera.CALIBRATION_FILES:
        assert (out / name).stat().st_size > 0, name
    rows = (out / "views.csv").read_text().strip().splitlines()
    assert len(rows) == 51 and rows[0].startswith("view,tilt_deg")
    assert cv2.imread(str(out / "coverage.png")) is not None


@pytest.mark.slow
def test_known_lens_distortion_recovered(tmp_path):
    """k1 = -0.2, k2 = 0.05 applied to the renders (cv2.remap): with k3 held at 0 (the lens
    has none) and 100 views, k1 and k2 within 5 %; fx, fy, cx, cy as without the lens."""
    _, r = calibrate(tmp_path, "--views", "100", "--fix-k3", "--set", f"camera.distortion={LENS}")
    est = r["estimate"]
    k1, k2, p1, p2, k3 = est["distortion"]
    assert abs(k1 / LENS[0] - 1) < 0.05, k1
    assert abs(k2 / LENS[1] - 1) < 0.05, k2
    assert abs(p1) < 1e-3 and abs(p2) < 1e-3 and k3 == 0.0
    for k in ("fx", "fy"):
        assert abs(est[k] / TRUE[k] - 1) < 0.002, (k, est[k])
    for k in ("cx", "cy"):
        assert abs(est[k] - TRUE[k]) < 0.3, (k, est[k])
    assert r["reprojection_rms_px"] < 0.1
    # the estimate maps the true camera's pixels to within a fraction of a pixel over the image
    true = CameraIntrinsics(640, 480, **TRUE, distortion=tuple(LENS))
    assert calibrate_camera.model_error_px(true, builders.make_law_camera(
        load_scenario(FOUR, [r["set_argument"]])))["max_px"] < 0.5


@pytest.mark.slow
def test_k1_with_the_full_model(tmp_path):
    """k3 estimated too (OpenCV's default), 25 views: k1 still within 5 %; k2, correlated with
    k3, is only required within 3 of OpenCV's std devs (about 0.016, a third of k2)."""
    _, r = calibrate(tmp_path, "--views", "25", "--set", f"camera.distortion={LENS}")
    k1, k2 = r["estimate"]["distortion"][:2]
    assert abs(k1 / LENS[0] - 1) < 0.05, k1
    assert abs(k2 - LENS[1]) < 3 * r["std"]["k2"], (k2, r["std"]["k2"])


@pytest.mark.slow
def test_corner_noise_errors_within_the_reported_uncertainty(tmp_path):
    """0.5 px Gaussian corner noise: each of fx, fy, cx, cy within 3 of the std devs that
    cv2.calibrateCameraExtended reports, and those std devs grow with the noise (the RMS
    follows the noise: sqrt(2) 0.5 px per corner, less the fitted degrees of freedom)."""
    _, r = calibrate(tmp_path, "--views", "25", "--corner-noise", "0.5", "--seed", "7")
    est, std = r["estimate"], r["std"]
    for k in ("fx", "fy", "cx", "cy"):
        assert abs(est[k] - TRUE[k]) < 3 * std[k], (k, est[k], std[k])
        assert std[k] > 0.3, (k, std[k])                      # noise-free: about 0.1-0.2
    assert 0.6 < r["reprojection_rms_px"] < 0.75


@pytest.mark.slow
def test_reported_uncertainty_matches_the_spread_over_noise_draws():
    """Monte Carlo: 25 views rendered once, 40 draws of 0.5 px corner noise.  OpenCV's std
    devs are the spread of the estimates (the sample std of 40 draws is within 11 % of the
    true std, so 35 % is three of its own std devs), the estimates are centred on the truth,
    and at most 2 of the 40 fall outside 3 reported std devs for any parameter."""
    import dataclasses
    from drake_vs.core.calibration_views import make_views
    from drake_vs.perception.charuco import DEFAULT_BOARD, corners_O, detect_board
    cam = CameraIntrinsics(640, 480, **TRUE)
    scene = calibrate_camera.BoardScene(cam, DEFAULT_BOARD, 2)
    dets = [detect_board(scene.render(v), DEFAULT_BOARD)
            for v in make_views(cam, corners_O(DEFAULT_BOARD), DEFAULT_BOARD.board_size[0], 25, seed=2)]
    rng = np.random.default_rng(11)
    names = ("fx", "fy", "cx", "cy")
    est, std = [], []
    for _ in range(40):
        noisy = [dataclasses.replace(d, image_points=d.image_points + rng.normal(0.0, 0.5, d.image_points.shape))
                 for d in dets]
        c = calibrate_camera.calibrate(noisy, 640, 480)
        est.append([getattr(c.camera, n) for n in names])
        std.append([c.std[n] for n in names])
    est, std = np.array(est), np.array(std)
    truth = np.array([TRUE[n] for n in names])
    spread, reported = est.std(axis=0, ddof=1), std.mean(axis=0)
    np.testing.assert_allclose(spread / reported, 1.0, atol=0.35)
    assert (np.abs(est.mean(axis=0) - truth) < 3 * reported / np.sqrt(40)).all()
    assert ((np.abs(est - truth) > 3 * std).sum(axis=0) <= 2).all()


@pytest.mark.slow
def test_robot_scenario_camera_calibrated(tmp_path):
    _, r = calibrate(tmp_path, scenario=ROBOT)
    est = r["estimate"]
    assert abs(est["fx"] / 600 - 1) < 0.002 and abs(est["fy"] / 600 - 1) < 0.002
    assert abs(est["cx"] - 319.5) < 0.3 and abs(est["cy"] - 239.5) < 0.3


def test_calibration_yaml_is_a_camera_model_for_a_scenario(tmp_path):
    """The written calibration.yaml (and the printed --set argument) load as a scenario's
    servo.camera_model: the law's camera is the estimate, the true camera untouched."""
    est = CameraIntrinsics(640, 480, 801.25, 799.5, 320.125, 238.75, (-0.19, 0.04, 1e-4, -2e-4, 0.0))
    text = calibrate_camera.calibration_yaml(est)
    model = yaml.safe_load(text)["servo"]["camera_model"]
    flow = yaml.safe_dump(model, default_flow_style=True, width=10_000).strip()
    for override in (f"servo.camera_model={flow}", calibrate_camera.camera_model_override(est)):
        sc = load_scenario(FOUR, [override])
        assert builders.make_law_camera(sc) == est
        assert builders.make_camera(sc) == CameraIntrinsics(640, 480, **TRUE)


@pytest.mark.slow
def test_written_calibration_loads_into_the_scenario(tmp_path):
    out, r = calibrate(tmp_path, "--views", "8", scenario=ROBOT)
    model = yaml.safe_load((out / "calibration.yaml").read_text())["servo"]["camera_model"]
    flow = yaml.safe_dump(model, default_flow_style=True, width=10_000).strip()
    law = builders.make_law_camera(load_scenario(ROBOT, [f"servo.camera_model={flow}"]))
    e = r["estimate"]
    assert (law.fx, law.fy, law.cx, law.cy, list(law.distortion)) == (
        e["fx"], e["fy"], e["cx"], e["cy"], e["distortion"])


@pytest.mark.parametrize("flags, named", [
    (["--views", "2"], "--views"),
    (["--views", "501"], "--views"),
    (["--seed", "-1"], "--seed"),
    (["--supersample", "0"], "--supersample"),
    (["--supersample", "5"], "--supersample"),
    (["--corner-noise", "-0.1"], "--corner-noise"),
    (["--corner-noise", "nan"], "--corner-noise"),
    (["--set", "camera.distortion=[-1.5, 0, 0, 0, 0]"], "camera.distortion"),     # folds over
    (["--set", "camera.distortion=[0.1, 0]"], "camera.distortion"),
    (["--set", "camera.fx=-5"], "camera.fx"),
])
def test_bad_input_refused_with_its_name(tmp_path, capsys, flags, named):
    out = tmp_path / "out"
    code = cli.main(["calibrate", "camera", FOUR, "--out", str(out), *flags])
    assert code == calibrate_camera.EXIT_BAD_INPUT == 2
    assert named in capsys.readouterr().err
    assert not out.exists()                                       # refused before anything is written


def test_bad_out_and_scenario_refused(tmp_path, capsys):
    (tmp_path / "file").write_text("x")
    assert cli.main(["calibrate", "camera", FOUR, "--out", str(tmp_path / "file")]) == 2
    assert "--out" in capsys.readouterr().err
    assert cli.main(["calibrate", "camera", str(tmp_path / "missing.yaml"), "--out", str(tmp_path / "o")]) == 2
    assert "missing.yaml" in capsys.readouterr().err


def test_too_few_usable_views_is_a_calibration_failure():
    from drake_vs.perception.charuco import BoardDetection
    few = [BoardDetection(np.arange(4), np.zeros((4, 2)), np.zeros((4, 3)))] * 10
    with pytest.raises(calibrate_camera.CalibrationFailed, match="at least 6 board corners"):
        calibrate_camera.calibrate(few, 640, 480)


def test_supersampled_camera_keeps_the_rays():
    """Pixel (u, v) of the camera is the centre of its s x s block in the supersampled image
    (OpenCV convention: s u + (s - 1)/2): the same ray through both."""
    cam = CameraIntrinsics(640, 480, 800.0, 790.0, 319.5, 241.0, tuple(LENS))
    for s in (1, 2, 3):
        big = calibrate_camera.supersampled(cam, s)
        uv = np.array([[0.0, 0.0], [639.0, 479.0], [100.25, 300.5]])
        np.testing.assert_allclose(big.normalize(s * uv + (s - 1) / 2), cam.normalize(uv), atol=1e-9)
        # block edges: the pixel edge -0.5 of the camera is the edge -0.5 of the big image
        np.testing.assert_allclose(big.normalize(np.array([-0.5, -0.5])), cam.normalize(np.array([-0.5, -0.5])),
                                   atol=1e-9)
