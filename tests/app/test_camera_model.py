"""The law's camera model against the true camera (``servo.camera_model``) and the
law's hand-eye estimate (``platform.hand_eye_estimate``): what the law is given, and what
the summary reports (the true errors and the law's own view)."""
from __future__ import annotations

import numpy as np
import pytest

from drake_vs.app import builders, runner
from drake_vs.app.errors import ScenarioError
from drake_vs.app.scenario import load_scenario

FOUR = "diagrams/ibvs_four_points.yaml"
ROBOT = "diagrams/eye_in_hand_ibvs.yaml"


def test_null_fields_are_the_true_camera():
    sc = load_scenario(FOUR, ["servo.camera_model={fx: 960}"])
    law, true = builders.make_law_camera(sc), builders.make_camera(sc)
    assert (law.fx, law.fy, law.cx, law.cy) == (960.0, true.fy, true.cx, true.cy)
    assert builders.law_camera_differs(sc)
    assert not builders.law_camera_differs(load_scenario(FOUR, ["servo.camera_model={}"]))


def test_taught_goal_is_the_true_image_read_through_the_model():
    """s* taught: the model's pixels of s* are the true camera's pixels at the goal pose."""
    sc = load_scenario(FOUR, ["servo.camera_model={fx: 960, fy: 700, cx: 330, distortion: [0.1, 0, 0, 0, 0]}"])
    xy, _ = builders.desired_features(sc)
    true_uv = builders.project_from(sc, builders.desired_X_WC(sc)).uv
    np.testing.assert_allclose(builders.make_law_camera(sc).unnormalize(xy), true_uv, atol=1e-9)
    np.testing.assert_allclose(builders.goal_pixels(sc), true_uv)
    # computed: the goal pose's own normalised coordinates, whatever the model
    xy_c, _ = builders.desired_features(load_scenario(FOUR, ["servo.camera_model={fx: 960, desired: computed}"]))
    np.testing.assert_allclose(xy_c, builders.make_camera(sc).normalize(true_uv), atol=1e-12)


@pytest.mark.parametrize("override, key", [
    ("servo.camera_model={fx: -1}", "servo.camera_model.fx"),
    ("servo.camera_model={fy: .nan}", "servo.camera_model.fy"),
    ("servo.camera_model={desired: guessed}", "servo.camera_model.desired"),
    ("servo.camera_model={distortion: [0.1, 0]}", "servo.camera_model.distortion"),
    ("servo.camera_model={distortion: [5, 0, 0, 0, 0]}", "servo.camera_model.distortion"),
    ("servo.camera_model={distortion: [0.1, 0, 0.5, 0, 0]}", "servo.camera_model.distortion"),
    ("servo.camera_model={distortion: [-1.5, 0, 0, 0, 0]}", "servo.camera_model.distortion"),  # folds
])
def test_bad_model_refused_with_its_key(override, key):
    with pytest.raises(ScenarioError, match=key.replace(".", r"\.")):
        load_scenario(FOUR, [override])


def test_model_refused_for_photometric():
    with pytest.raises(ScenarioError, match="servo.camera_model"):
        load_scenario("diagrams/photometric_plane.yaml", ["servo.camera_model={fx: 900}"])


def test_hand_eye_estimate_is_what_the_law_uses():
    sc = load_scenario(ROBOT, ["platform.hand_eye_estimate={translation: [0.01, 0.02, 0.1], theta_u_deg: [0, 0, 5]}"])
    X = builders.hand_eye_estimate(sc)
    np.testing.assert_allclose(X.translation(), [0.01, 0.02, 0.1])
    assert builders.make_eye_in_hand_setup(sc).X_EC_estimate.IsExactlyEqualTo(X)
    report = builders.model_report(sc)
    mount = builders.robot_config(sc).camera_mount.transform()
    assert report["hand_eye_translation_error_mm"] == pytest.approx(
        1e3 * np.linalg.norm((mount.inverse() @ X).translation()))
    assert builders.model_report(load_scenario(ROBOT)) is None


def test_hand_eye_estimate_and_error_not_both():
    with pytest.raises(ScenarioError, match="platform.hand_eye_estimate"):
        load_scenario(ROBOT, ["platform.hand_eye_estimate={translation: [0, 0, 0.1]}",
                              "platform.hand_eye_error={theta_u_deg: [0, 0, 2]}"])


@pytest.mark.slow
def test_computed_goal_with_wrong_focal_converges_off_goal_in_closed_form():
    """fx, fy 20 % high and s* computed from the goal pose: the law converges where the
    model reads the goal's normalised coordinates, i.e. the true image of the (centred,
    fronto-parallel) square magnified 1.2x: the camera at 0.75 / 1.2 m instead of 0.75 m,
    12.5 cm off, the true image ~30 px RMS off while the law sees its own error vanish."""
    sc = load_scenario(FOUR, ["servo.camera_model={fx: 960, fy: 960, desired: computed}",
                              "stop.max_steps=600"])
    r = runner.run(scenario=sc, out_dir=None, make_plots=False)
    s = r.summary
    assert s["final_law_pixel_error_rms"] < 0.2
    assert s["final_position_error"] == pytest.approx(0.75 - 0.75 / 1.2, abs=2e-3)
    goal = builders.goal_pixels(sc)
    c = np.array([319.5, 239.5])
    expected = c + 1.2 * (goal - c)
    final = np.array([[r.log[f"u{i}"][-1], r.log[f"v{i}"][-1]] for i in range(4)])
    np.testing.assert_allclose(final, expected, atol=0.5)
    assert s["final_pixel_error_rms"] == pytest.approx(np.sqrt(np.mean(np.sum((expected - goal) ** 2, axis=1))), rel=0.02)
    # the loop's verdict is the law's (its task error reached stop.error_threshold); the
    # summary puts the true errors beside it
    assert s["status"] == "converged" and s["final_error_norm"] < 0.002
    assert s["law_model"]["camera"]["fx"] == 960.0 and s["law_model"]["true_camera"]["fx"] == 800.0
    assert f"true image ends {s['final_pixel_error_norm']:.3g} px from the goal" in s["message"]


@pytest.mark.slow
def test_taught_goal_with_wrong_focal_reaches_the_true_goal():
    """Teach by showing: IBVS with fx, fy 20 % off still brings the true image to the goal
    (the model error only scales the gain), so the pose error vanishes too."""
    sc = load_scenario(FOUR, ["servo.camera_model={fx: 960, fy: 960}", "stop.max_steps=600"])
    s = runner.run(scenario=sc, out_dir=None, make_plots=False).summary
    assert s["final_pixel_error_rms"] < 0.5 and s["final_position_error"] < 2e-3
