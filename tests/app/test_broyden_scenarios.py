"""The shipped uncalibrated (Broyden) scenarios, run: the free-flying camera from 0.7x the true
Jacobian, and the arm with intrinsics 20 % and hand-eye 10 deg wrong against the IBVS that
believes the same wrong model.  Errors are measured in the true camera / against the true
goal pose (not in the law's model)."""
import numpy as np
import pytest

from drake_vs.app import runner
from drake_vs.app.scenario import load_scenario

from support import scenario_path

FREE = scenario_path("broyden_free_flying.yaml")
ROBOT = scenario_path("broyden_robot.yaml")


@pytest.mark.slow
def test_free_flying_from_a_jacobian_at_0_7x_reaches_one_pixel_in_13_to_20_steps():
    r = runner.run(scenario=load_scenario(FREE), make_plots=False)
    s = r.summary
    assert s["converged"]
    assert 13 <= s["steps_to_threshold"] <= 20, s["steps_to_threshold"]
    first = int(np.argmax(r.log["pixel_error_norm"] < 1.0))
    assert first == s["steps_to_threshold"]
    # the start: ||0.7 J - J|| / ||J|| = 0.3 against the true pixel interaction matrix
    assert r.log["jacobian_error"][0] == pytest.approx(0.3, abs=1e-9)
    assert r.log["pixel_error_norm"][0] > 100.0
    assert s["final_pixel_error_norm"] < 1e-3
    assert s["final_position_error"] < 1e-4 and s["final_rotation_error_deg"] < 1e-2


@pytest.mark.slow
def test_free_flying_law_uses_no_intrinsics():
    """Exploration init: the law sees the measured pixels only, so a 20 % wrong camera model
    (which only converts the pixels to normalised coordinates and back) changes nothing."""
    base = ["servo.scheme=!Broyden {init: explore, explore_step: 0.005}", "stop.max_steps=60"]
    right = runner.run(scenario=load_scenario(FREE, overrides=base), make_plots=False)
    wrong = runner.run(scenario=load_scenario(FREE, overrides=base + [
        "servo.camera_model={fx: 960.0, fy: 960.0, cx: 300.0, desired: computed}"]), make_plots=False)
    assert right.summary["converged"] and right.summary["final_pixel_error_norm"] < 1e-3
    for c in ("vx", "vy", "vz", "wx", "wy", "wz", "pixel_error_norm"):
        np.testing.assert_allclose(wrong.log[c], right.log[c], rtol=1e-9, atol=1e-12)
    # its own view is the goal image's error (the taught goal, whatever `desired` says)
    assert wrong.summary["final_law_pixel_error_norm"] == pytest.approx(
        wrong.summary["final_pixel_error_norm"], abs=1e-9)


@pytest.mark.slow
def test_robot_with_a_wrong_model_broyden_converges_where_ibvs_ends_off_goal():
    sc = load_scenario(ROBOT)
    model = sc.servo.camera_model
    assert model.fx == pytest.approx(1.2 * sc.camera.fx) and model.fy == pytest.approx(1.2 * sc.camera.fy)
    broyden = runner.run(scenario=sc, make_plots=False).summary
    ibvs = runner.run(scenario=load_scenario(ROBOT, overrides=["servo.scheme=!Ibvs {}"]),
                      make_plots=False).summary
    for s in (broyden, ibvs):         # both were given the 10 deg hand-eye error
        assert s["law_model"]["hand_eye_rotation_error_deg"] == pytest.approx(10.0, abs=1e-6)
    # Broyden: converged in the true image and at the true goal pose
    assert broyden["converged"]
    assert broyden["final_pixel_error_norm"] < 1.0
    assert broyden["final_true_pixel_error_norm"] < 1.0
    assert broyden["final_position_error"] < 5e-3 and broyden["final_rotation_error_deg"] < 0.5
    assert broyden["final_law_pixel_error_norm"] == pytest.approx(broyden["final_pixel_error_norm"])
    # IBVS believing the wrong model: converged in its own view, off the goal in truth
    assert ibvs["final_law_pixel_error_norm"] < 1.0
    assert not ibvs["converged"]
    assert ibvs["final_true_pixel_error_norm"] > 10.0 * max(broyden["final_true_pixel_error_norm"], 1.0)
    assert ibvs["final_position_error"] > 10.0 * broyden["final_position_error"]
