"""servo.depth: !ObservedDepth -- the inverse-depth observer in a scenario: it is checked at
load time, tracks the true depth (the simulator's) within 1 % while the camera translates,
the servo converges with it, and its convergence condition (translation across the ray) is
reported in the summary, also when it fails (motion along a point's ray)."""
import numpy as np
import pytest

from drake_vs.app import runner
from drake_vs.app.scenario import ScenarioError, load_scenario

from support import scenario_path

OBSERVER = scenario_path("depth_observer.yaml")


def _errors(log, n):
    used = np.column_stack([log[f"depth_used{i}"] for i in range(n)])
    true = np.column_stack([log[f"depth{i}"] for i in range(n)])
    return np.abs(used / true - 1.0)


@pytest.mark.parametrize("override, key", [
    ("servo.depth=!ObservedDepth {gamma: -1.0}", "servo.depth.gamma"),
    ("servo.depth=!ObservedDepth {gain: 0.0}", "servo.depth.gain"),
    ("servo.depth=!ObservedDepth {initial: -2.0}", "servo.depth.initial"),
    ("servo.depth=!ObservedDepth {min_time_constants: .inf}", "servo.depth.min_time_constants"),
    ("servo.scheme=!Pbvs {}", "servo.depth"),        # a scheme without point depths refuses it
])
def test_bad_observer_settings_are_refused_with_the_key_named(override, key):
    with pytest.raises(ScenarioError, match=key.replace(".", r"\.")):
        load_scenario(OBSERVER, overrides=[override])


@pytest.mark.slow
def test_observer_scenario_converges_and_tracks_the_true_depth_while_translating():
    r = runner.run(scenario=load_scenario(OBSERVER), make_plots=False)
    s, log = r.summary, r.log
    assert s["converged"]
    assert s["final_pixel_error_norm"] < 1.0 and s["final_position_error"] < 5e-3
    err = _errors(log, 4)
    assert err[0].min() > 0.9                      # the 2 m first guess (true ~1.0 m)
    speed = np.linalg.norm(np.column_stack([log[c] for c in ("vx", "vy", "vz")]), axis=1)
    within = np.flatnonzero(err.max(axis=1) < 0.01)
    assert within.size and within[0] < 20
    k = within[0]
    assert speed[k] > 0.02                          # reached while the camera still translates
    assert np.all(err[k:].max(axis=1) < 0.01)       # and kept
    obs = s["depth_observer"]
    assert all(obs["converged"]) and obs["min_time_constants"] == 5.0
    assert min(obs["excitation"]) > 5.0 and max(obs["final_relative_error"]) < 1e-3
    # a claim is never early: from each point's claim on, its estimate is within 1 %
    for i, t_claim in enumerate(obs["converged_at"]):
        assert np.all(err[log["t"] >= t_claim - 1e-9, i] < 0.01)
    # and the same run with the window least squares converges too (the alternative)
    ls = runner.run(scenario=load_scenario(OBSERVER, overrides=["servo.depth=!EstimatedDepth {initial: 2.0}"]),
                    make_plots=False)
    assert ls.summary["converged"] and "depth_observer" not in ls.summary


@pytest.mark.slow
def test_motion_along_a_ray_is_reported_as_not_observed():
    """A straight approach to a square with a centre point: the camera translates along the
    centre point's ray (a = 0), whose depth the observer cannot see; it says so.  (The corners
    see only x vz across their rays: gamma 4e5 makes that enough; at the default 1e5 they
    get 2.9 time constants, are 3 % off and, rightly, not claimed either.)"""
    sc = load_scenario(OBSERVER, overrides=[
        "target.points=[[-0.1, -0.1, 0.0], [0.1, -0.1, 0.0], [0.1, 0.1, 0.0], [-0.1, 0.1, 0.0], [0.0, 0.0, 0.0]]",
        "initial=!ObjectInCamera {translation: [0.0, 0.0, 1.0]}",
        "servo.depth=!ObservedDepth {gamma: 4.0e+5, initial: 2.0}"])
    r = runner.run(scenario=sc, make_plots=False)
    s, log = r.summary, r.log
    assert s["final_pixel_error_norm"] < 1.0
    obs = s["depth_observer"]
    assert obs["converged"] == [True, True, True, True, False]
    assert obs["excitation"][4] < 1e-6 and min(obs["excitation"][:4]) > 5.0
    err = _errors(log, 5)
    for i, t_claim in enumerate(obs["converged_at"][:4]):
        assert np.all(err[log["t"] >= t_claim - 1e-9, i] < 0.01)
    assert err[-1, 4] > 0.5                        # the centre's depth: still the first guess's error
    assert err[-1, :4].max() < 0.01
