"""Region features measured on the free-flying camera's renders of target.plate
(drake_vs/diagrams/plate_view.py): the goal view's measured moments against the model
polygon's, the two pixel models on the same render, L from the measured moments, the
scenario keys, and (slow) the shipped scenario converging on renders.

Measured here (diagrams/ibvs_moments_rendered.yaml, f = 800 px, 0.75 m): the goal view's s
within 1.4e-4 (an) and 2e-4 rad (alpha) of the model's, its L within 2e-4 of the model's
(entries up to 1).
"""
import numpy as np
import pytest

from drake_vs.app import builders, runner
from drake_vs.app.scenario import ScenarioError, load_scenario
from drake_vs.core.features.image_moments import RegionMoments
from drake_vs.diagrams.free_flying import MakeFreeFlyingDiagram, MeasureDesiredFeatures

from support import scenario_path

NAME = "ibvs_moments_rendered.yaml"


def _setup(overrides=()):
    sc = load_scenario(scenario_path(NAME), overrides=list(overrides))
    return sc, builders.make_free_flying_setup(sc), builders.make_servo_config(sc)


def test_the_goal_view_measures_the_model_moments():
    sc, setup, spec = _setup()
    f = spec.tasks[0].features[0]
    X_WC = builders.desired_X_WC(sc)
    X_CO = X_WC.inverse() @ setup.X_WO
    s, data = MeasureDesiredFeatures(setup, spec, X_WC)
    err = np.abs(s - f.measure(X_CO))
    assert err[:3].max() < 3e-4 and err[3] < 5e-4 and err[4:].max() < 2e-4, err
    M = data[0]
    assert isinstance(M, RegionMoments) and M.order == 4          # interaction_moments: measured
    L_meas = f.interaction_matrix_from_moments(M, X_CO)
    L_model = f.interaction_matrix(None, X_CO)
    assert np.abs(L_meas - L_model).max() < 1e-3
    assert not np.array_equal(L_meas, L_model)                    # they are the measured ones


def test_the_pixel_models_differ_by_a_twelfth_of_the_area_on_the_same_render():
    sc, setup, spec = _setup()
    X_WC = builders.desired_X_WC(sc)
    M = {}
    for pixel in ("square", "point"):
        spec.pixel = pixel
        M[pixel] = MeasureDesiredFeatures(setup, spec, X_WC)[1][0]
    sq, pt = M["square"], M["point"]
    fx = sc.camera.fx
    assert sq.a == pt.a and sq.xg == pt.xg
    assert sq.mu[2, 0] - pt.mu[2, 0] == pytest.approx(sq.a / (12 * fx ** 2), rel=1e-6)
    assert sq.mu[0, 2] - pt.mu[0, 2] == pytest.approx(sq.a / (12 * fx ** 2), rel=1e-6)
    assert sq.mu[1, 1] == pytest.approx(pt.mu[1, 1], rel=1e-9)


def test_order_three_without_the_measured_interaction():
    sc, setup, spec = _setup(["servo.scheme.features[0].interaction_moments=model"])
    _, data = MeasureDesiredFeatures(setup, spec, builders.desired_X_WC(sc))
    assert data[0].order == 3
    assert spec.tasks[0].inputs == ("s", "X_CO")


def test_the_diagram_renders_and_measures():
    sc, setup, spec = _setup()
    built = MakeFreeFlyingDiagram(setup, spec)
    assert built.fused is None and built.feature_detector is not None
    names = {s.get_name() for s in built.diagram.GetSystems()}
    assert {"scene_graph", "plate_camera", "feature_detector", "true_pose"} <= names
    with pytest.raises(ValueError, match="printed plate"):
        MakeFreeFlyingDiagram(builders.make_free_flying_setup(sc).__class__(
            **{**setup.__dict__, "plate": None}), spec)


@pytest.mark.parametrize("override, key", [
    ("target.motion={velocity: [0.01, 0, 0], amplitude: [0, 0, 0], frequency_hz: 0}", "target.plate"),
    ("servo.scheme.measure=pose", "interaction_moments"),
    ("servo.scheme.desired=pose", "goal_area"),
    ("servo.scheme.pixel=disc", "servo.scheme.pixel"),
    ("target.plate.size=[0.1, 0.1]", r"servo.scheme.features\[0\]: the shape is not within target.plate"),
])
def test_scenario_keys_are_checked(override, key):
    with pytest.raises(ScenarioError, match=key):
        load_scenario(scenario_path(NAME), overrides=[override])


def test_a_plate_the_free_flying_camera_does_not_measure_is_refused():
    with pytest.raises(ScenarioError, match="target.plate: the free-flying camera renders the plate only"):
        load_scenario(scenario_path("ibvs_moments.yaml"),
                      overrides=["target.plate={size: [0.3, 0.3], center: [0.0, 0.0]}"])
    with pytest.raises(ScenarioError, match="servo.scheme.pixel"):
        load_scenario(scenario_path("ibvs_moments.yaml"), overrides=["servo.scheme.pixel=point"])


@pytest.mark.slow
def test_the_rendered_moment_task_converges_without_retreat():
    sc = load_scenario(scenario_path(NAME), overrides=["stop.stop_at_threshold=false", "stop.max_steps=600"])
    s = runner.run(scenario=sc, make_plots=False).summary
    assert s["converged"] and s["steps_to_threshold"] < 450
    assert 0.748 < s["min_depth"] and s["max_depth"] < 0.752             # no retreat from 170 deg
    assert s["final_position_error"] < 5e-3 and s["final_rotation_error_deg"] < 0.4


# --- a ball over the plate (!Sphere measured on the images) -------------------------------------

def test_the_rendered_ball_measures_the_sphere_image():
    # free-flying: the ball's region against the exact sphere image at the goal view; the
    # renderer's ball is a tessellated one, imaged 0.4 % smaller in n20 and n02
    sc = load_scenario(scenario_path("ibvs_sphere_rendered.yaml"))
    setup, spec = builders.make_free_flying_setup(sc), builders.make_servo_config(sc)
    assert setup.plate.spheres == (([0.0, 0.0, -0.1], 0.1),)
    f = spec.tasks[0].features[0]
    X_WC = builders.desired_X_WC(sc)
    s, _ = MeasureDesiredFeatures(setup, spec, X_WC)
    model = f.measure(X_WC.inverse() @ setup.X_WO)
    assert np.abs(s[:2] - model[:2]).max() < 1e-6                  # centred: xg, yg = 0
    assert abs(s[2] / model[2] - 1) < 6e-3 and abs(s[4] / model[4] - 1) < 6e-3
    assert abs(s[2] / model[2] - 1) > 1e-3                          # (the tessellation shows)


def test_the_robot_renders_the_ball_beside_the_tag():
    from drake_vs.diagrams.eye_in_hand import MeasureDesiredFeatures as MeasureOnRobot
    sc = load_scenario(scenario_path("eye_in_hand_moments.yaml"), overrides=[
        "servo.scheme.features=[!Sphere {center: [0.145, 0.0, 0.03], radius: 0.03}, !Points {}]"])
    sc.platform.meshcat = False
    setup, spec = builders.make_eye_in_hand_setup(sc), builders.make_servo_config(sc)
    assert setup.plate.spheres == (([0.145, 0.0, 0.03], 0.03),)
    s, data = MeasureOnRobot(setup, spec, sc.goal.q, with_measurements=True)
    f = spec.tasks[0].features[0]
    X_CO = builders.camera_pose_at(sc, sc.goal.q).inverse() @ builders.make_pose(sc.target.X_WO)
    model = f.measure(X_CO)
    F = sc.camera.fx
    assert np.abs(s[:2] - model[:2]).max() * F < 0.1                # the centroid within 0.1 px
    assert abs(s[2] / model[2] - 1) < 1e-2 and abs(s[4] / model[4] - 1) < 1e-2


@pytest.mark.parametrize("center, ok", [([0.0, 0.0, -0.1], True), ([0.0, 0.0, 0.1], True),
                                        ([0.0, 0.0, -0.05], False), ([0.0, 0.0, 0.0], False)])
def test_the_ball_stands_over_the_plate(center, ok):
    override = f"servo.scheme.features[0].center={center}"
    if ok:
        load_scenario(scenario_path("ibvs_sphere_rendered.yaml"), overrides=[override])
        return
    with pytest.raises(ScenarioError, match=r"servo.scheme.features\[0\].center: .* at least its radius"):
        load_scenario(scenario_path("ibvs_sphere_rendered.yaml"), overrides=[override])


@pytest.mark.slow
def test_the_ball_and_the_tag_converge_on_the_robot():
    # the ball measured on the arm's renders with the tag's four detected corners (6 DOF),
    # from eye_in_hand_mixed's start; s* taught on the goal view
    sc = load_scenario(scenario_path("eye_in_hand_mixed.yaml"), overrides=[
        "servo.scheme.features=[!Sphere {center: [0.145, 0.0, 0.03], radius: 0.03}, !Points {}]"])
    sc.platform.meshcat = False
    s = runner.run(scenario=sc, make_plots=False).summary
    assert s["converged"], s["message"]
    assert s["final_position_error"] < 2e-3 and s["final_rotation_error_deg"] < 0.3


def test_lines_are_not_measured_on_the_free_flying_renders():
    with pytest.raises(ScenarioError, match=r"servo.scheme.features\[1\]: !Line is not measured"):
        load_scenario(scenario_path(NAME), overrides=[
            "servo.scheme.features=[!Moments {polygon: [[-0.08, -0.06, 0.0], [0.1, -0.07, 0.0], "
            "[0.06, 0.05, 0.0], [-0.02, 0.09, 0.0], [-0.09, 0.02, 0.0]]}, !Line {}]",
            "servo.scheme.desired=pose"])
