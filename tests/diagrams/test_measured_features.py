"""Mixed features measured on the robot's rendered images (servo.scheme: !Features
{measure: image}): the printed plate, the measurement of the goal view against the
analytic features of the same pose, the scenario keys, and (slow) the two shipped scenarios
converging on the arm.

Measured on the goal views of the shipped scenarios (f = 600 px, 0.40 m; px-equivalent:
normalised x f, or m x f / Z* for (xn, yn, an)): the pentagon's (xn, yn, an) within 0.11 px,
alpha 0.02 deg, r1, r2 0.25 %; the tag's corners 0.003 px, its edges' rho 0.02 px, the disc's
centroid 0.002 px.
"""
import math

import numpy as np
import pytest

from drake_vs.app import builders, runner
from drake_vs.app.scenario import ScenarioError, load_scenario
from drake_vs.core.features.ellipse import ImageEllipse
from drake_vs.core.features.image_moments import MomentFeatures, polygon_region_moments, weighted_image_moments
from drake_vs.core.features.line import ImageLine
from drake_vs.core.features.three_d import ImagePoints
from drake_vs.diagrams.eye_in_hand import MeasureDesiredFeatures
from drake_vs.perception.plate import plate_image

from support import scenario_path

F = 600.0


def _load(name, overrides=()):
    sc = load_scenario(scenario_path(name), overrides=list(overrides))
    sc.platform.meshcat = False
    return sc


def test_plate_texture_holds_the_polygon_to_a_hundredth_of_a_texel():
    P = np.array([[0.081, -0.048], [0.225, -0.056], [0.193, 0.04], [0.129, 0.072], [0.073, 0.016]])
    img = plate_image([0.18, 0.18], [0.145, 0.0], [P])
    w = (255.0 - img) / (255.0 - 25.0)
    # texel (u, v) centre at x = 0.055 + (u + 0.5) mm, y = 0.09 - (v + 0.5) mm
    M = weighted_image_moments(w, 1000.0, -1000.0, -0.5 - 55.0, 89.5)
    T = polygon_region_moments(P, 3)
    assert abs(M.xg - T.xg) < 2e-5 and abs(M.yg - T.yg) < 2e-5        # m: 0.02 texel
    assert abs(abs(M.a) / T.a - 1) < 1e-3


def _px_equivalent(task, e):
    """|e| per feature row in px-equivalent at the goal."""
    out, k = [], 0
    for f in task.features:
        ei = np.abs(e[k:k + f.size])
        if isinstance(f, MomentFeatures):
            M = f.region_moments(task.X_CdO, order=3)
            radius = math.sqrt(M.n(2, 0) + M.n(0, 2))
            out += list(ei[:3] * F / f.Z_star) + [ei[3] * F * radius]
        elif isinstance(f, ImageLine):
            out += [ei[0] * F]                  # rho; theta: below
        elif isinstance(f, (ImagePoints, ImageEllipse)):
            out += list(ei[:f.size if isinstance(f, ImagePoints) else 2] * F)
        k += f.size
    return np.array(out)


@pytest.mark.parametrize("name", ["eye_in_hand_moments.yaml", "eye_in_hand_mixed.yaml"])
def test_goal_view_measurement_matches_the_analytic_features(name):
    sc = _load(name)
    setup, spec = builders.make_eye_in_hand_setup(sc), builders.make_servo_config(sc)
    task = spec.tasks[0]
    assert task.inputs == ("s", "X_CO")
    s = MeasureDesiredFeatures(setup, spec, sc.goal.q)
    e = task.error(s)                    # against s* at the goal pose (analytic)
    assert np.all(_px_equivalent(task, e) < 0.15), _px_equivalent(task, e)
    k = 0
    for f in task.features:
        ei = e[k:k + f.size]
        if isinstance(f, MomentFeatures):
            assert abs(ei[3]) < math.radians(0.05)
            np.testing.assert_allclose(s[k + 4:k + 6], task.s_star[k + 4:k + 6], rtol=5e-3)
        if isinstance(f, ImageLine):
            assert abs(ei[1]) < math.radians(0.05)
        if isinstance(f, ImageEllipse):
            np.testing.assert_allclose(s[k + 2:k + 5], task.s_star[k + 2:k + 5], atol=5e-3 * task.s_star[k + 2])
        k += f.size


@pytest.mark.parametrize("override, key", [
    ("platform.sensor.roi_margin=60", "platform.sensor.roi_margin"),
    ("stop.max_steps=10", None),
    ("servo.scheme.desired=magic", "servo.scheme.desired"),
    ("servo.scheme.measure=magic", "servo.scheme.measure"),
    ("target.plate=null", "servo.scheme.features[0]"),
    ("target.plate.center=[0.05, 0.0]", "target.plate"),
    ("target.plate.size=[0.1, 0.1]", "servo.scheme.features[0]"),
    ("target.plate.size=[0.0, 0.1]", "target.plate.size"),
])
def test_scenario_keys_are_checked(override, key):
    if key is None:
        _load("eye_in_hand_moments.yaml", [override])       # accepted
        return
    with pytest.raises(ScenarioError, match=key.replace("[", r"\[").replace("]", r"\]")):
        _load("eye_in_hand_moments.yaml", [override])


def test_image_measurement_on_the_free_flying_camera_needs_the_printed_plate():
    # measured on the free-flying camera's renders of target.plate: the polygon is printed
    with pytest.raises(ScenarioError, match=r"servo.scheme.features\[0\].polygon: the polygon printed"):
        load_scenario(scenario_path("ibvs_moments.yaml"), overrides=["servo.scheme.measure=image"])
    polygon = "[[-0.08, -0.06, 0.0], [0.1, -0.07, 0.0], [0.06, 0.05, 0.0], [-0.02, 0.09, 0.0], [-0.09, 0.02, 0.0]]"
    with pytest.raises(ScenarioError, match="give target.plate"):
        load_scenario(scenario_path("ibvs_moments.yaml"), overrides=[
            "servo.scheme.measure=image", f"servo.scheme.features[0].polygon={polygon}"])
    with pytest.raises(ScenarioError, match="servo.scheme.desired"):
        _load("eye_in_hand_moments.yaml", ["servo.scheme.measure=pose"])


def _final_task_error(r, task, last=10):
    E = np.column_stack([r.log[f"e{i}"] for i in range(task.size)])[-last:]
    E = E[np.all(np.isfinite(E), axis=1)]
    return np.abs(E).max(axis=0) / task.row_weights


@pytest.mark.slow
def test_moments_on_rendered_images_from_170_deg_about_the_optical_axis():
    sc = _load("eye_in_hand_moments.yaml")
    task = builders.make_servo_config(sc).tasks[0]
    r = runner.run(scenario=sc)
    s = r.summary
    assert s["converged"], s["message"]
    # the start: alpha 170 deg from its goal value (the turn about the optical axis)
    assert abs(abs(r.log["e3"][0]) - math.radians(170.0)) < math.radians(2.0)
    assert np.all(_px_equivalent(task, _final_task_error(r, task)) < 0.5)
    assert s["final_pixel_error_norm"] < 0.5                 # the tag's true corners
    assert s["final_position_error"] < 0.002 and s["final_rotation_error_deg"] < 0.2
    assert s["max_depth"] < 1.15 * 0.44                       # no retreat


@pytest.mark.slow
def test_mixed_points_lines_ellipse_on_rendered_images():
    sc = _load("eye_in_hand_mixed.yaml")
    task = builders.make_servo_config(sc).tasks[0]
    r = runner.run(scenario=sc)
    s = r.summary
    assert s["converged"], s["message"]
    assert np.all(_px_equivalent(task, _final_task_error(r, task)) < 0.5)
    assert s["final_pixel_error_norm"] < 0.5
    assert s["final_position_error"] < 0.002 and s["final_rotation_error_deg"] < 0.2


def test_a_replacement_law_needs_the_task_features_port():
    from drake_vs.app.custom_controller import make_controller
    from drake_vs.systems.servo_controller import ServoController
    sc = _load("eye_in_hand_mixed.yaml")

    def law(request):                    # the built-in law has the port
        spec = request.spec
        return ServoController(spec.tasks, request.period, desired_xy=spec.desired_xy,
                               error_size=spec.error_size, offset=request.offset)

    assert make_controller(law, sc).GetInputPort("task_features").size() == 17

    class Without:
        """The built-in law with its task_features port hidden."""
        def __init__(self, c):
            self._c = c

        def HasInputPort(self, name):
            return name != "task_features" and self._c.HasInputPort(name)

        def __getattr__(self, name):
            return getattr(self._c, name)

    with pytest.raises(ScenarioError, match="task_features"):
        make_controller(lambda request: Without(law(request)), sc)
