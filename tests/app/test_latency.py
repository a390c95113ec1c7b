"""Latency budget, measured latency, the gain limit and the sampled-loop eigenvalues."""
import json
import os

import numpy as np
import pytest

from drake_vs.app import cli
from drake_vs.app import latency
from drake_vs.core import stability
from drake_vs.app.scenario import ConstantDepth, ScenarioError, load_scenario
from drake_vs.app.builders import make_diagram, make_stop_rule
from drake_vs.diagrams.simulation import simulate

from support import scenario_path


@pytest.fixture
def loop():
    return load_scenario(scenario_path("latency_free_flying.yaml"))


def test_free_flying_budget(loop):
    loop.platform.delay_steps = 2
    b = latency.budget(loop)
    assert (b.d, b.tau) == (2, 0.0)
    assert (b.min_latency, b.mean_latency, b.max_latency) == pytest.approx((0.08, 0.10, 0.12))


@pytest.mark.parametrize("d", [0, 1, 2, 3])
def test_simulated_gain_limit_matches_the_analytic_bound(loop, d):
    """lambda T < 2 sin(pi / (2 (2d + 1))): the simulated loop stops converging within 5 %."""
    loop.platform.delay_steps = d
    bound = stability.max_stable_gain_closed_form(d) / loop.platform.period
    measured = latency.sweep_gain(loop, 0.5 * bound, 1.5 * bound)
    assert measured == pytest.approx(bound, rel=0.05)


def test_sweep_gain_is_the_transition_of_converges(loop):
    """The root of the continuous convergence measure is where the boolean converges() flips."""
    bound = stability.max_stable_gain_closed_form(1) / loop.platform.period
    measured = latency.sweep_gain(loop, 0.5 * bound, 1.5 * bound, rel_tol=0.005)
    assert latency.converges(loop, measured * (1 - 0.005))
    assert not latency.converges(loop, measured * (1 + 0.005))
    assert latency.convergence_measure(loop, 0.8 * bound) < 0 < latency.convergence_measure(loop, 1.2 * bound)


@pytest.mark.parametrize("d", [0, 1, 2])
def test_sampled_loop_eigenvalues_match_the_model(loop, d):
    loop.platform.delay_steps = d
    m = latency.sampled_loop_map(loop)
    eigs, _ = stability.eigenvalues_of_sampled_map(m.step, np.zeros(m.size))
    g = loop.servo.gain.value * loop.platform.period
    poles = stability.closed_loop_poles(g, d)
    assert len(eigs) == 6 * (d + 1)
    for z in eigs:                                     # each pole, once per decoupled mode
        assert min(abs(z - p) for p in poles) < 0.05 * abs(z)
    for p in poles:
        assert sum(abs(z - p) < 1e-4 for z in eigs) == 6


def test_wrong_constant_depth_shows_in_the_modal_eigenvalues(loop):
    loop.servo.depth = ConstantDepth(value=1.5)        # twice Z*
    mu = latency.modal_eigenvalues(loop)
    assert np.max(np.abs(mu)) > 1.2 and np.min(np.abs(mu)) < 1.0 + 1e-9


def test_robot_latency_predicted_and_measured_within_one_tick():
    sc = load_scenario(scenario_path("eye_in_hand_ibvs.yaml"))
    sc.platform.meshcat = False
    sc.stop.max_steps = 15
    predicted = latency.budget(sc)
    system = make_diagram(sc, latency_probe=True)
    sim = simulate(system, make_stop_rule(sc))
    measured = system.probe.latencies(system.probe.GetMyContextFromRoot(sim.simulator.get_context()))
    assert len(measured) >= 10
    tick = sc.platform.plant_period
    assert np.all(np.abs(measured[:, 1] - predicted.min_latency) <= tick + 1e-9)
    np.testing.assert_allclose(np.diff(measured[:, 0]), 1 / 30, rtol=1e-9)


def test_analyze_cli_writes_the_budget_and_plot(tmp_path, capsys):
    out = str(tmp_path / "an")
    assert cli.main(["analyze", scenario_path("latency_free_flying.yaml"), "--out", out]) == 0
    data = json.load(open(os.path.join(out, "latency.json")))
    assert data["latency"]["d"] == 1
    assert data["max_relative_eigenvalue_error"] < 0.05
    for name in ("stability.png", "root_locus.png", "bode.png"):
        assert os.path.getsize(os.path.join(out, name)) > 0
    printed = capsys.readouterr().out
    assert "lambda_max 25" in printed
    # python-control's margins beside ours: d = 1, lambda T = 0.2, g_max = 1
    assert "python-control: gain margin 5 (ours 5)" in printed
    pc = data["python_control"]["modes"][0]
    assert pc["gain_margin"] == pytest.approx(data["stability"]["modes"][0]["gain_margin"], rel=1e-6)
    assert pc["phase_margin"] == pytest.approx(stability.phase_margin_closed_form(0.2, 1), abs=1e-6)


def test_stability_plots(tmp_path):
    """The stability report's plots (app layer): lambda T_max versus delay and the poles, the
    root locus and the Bode plot of the sampled open loop."""
    import matplotlib.image
    from drake_vs.app.output import stability_plots
    rep = stability.analyze(5.0, 0.04, 2, mu_values=(1.0, 1.1 * np.exp(0.3j)), tau=0.01)
    path = str(tmp_path / "stability.png")
    assert stability_plots.plot_stability(rep, path, d_max=5) == path
    with open(path, "rb") as fh:
        assert fh.read(8) == b"\x89PNG\r\n\x1a\n"
    img = matplotlib.image.imread(path)
    assert img.shape[0] > 300 and img.shape[1] > 600 and img[..., :3].std() > 0.01
    paths = stability_plots.write_stability_plots(rep, str(tmp_path / "all"))
    assert sorted(paths) == sorted(stability_plots.STABILITY_PLOT_FILES)
    for p in paths.values():
        img = matplotlib.image.imread(p)
        assert img.shape[0] > 300 and img.shape[1] > 500 and img[..., :3].std() > 0.01


@pytest.mark.parametrize("key, value, word", [
    ("platform.delay_steps", "-1", "platform.delay_steps"),
    ("platform.sensor.output_delay", "-0.01", "platform.sensor.output_delay"),
    ("platform.sensor.fps", "0", "platform.sensor.fps"),
    ("platform.sensor.capture_offset", "0.05", "platform.sensor.capture_offset"),
    ("platform.plant_period", "0", "platform.plant_period"),
])
def test_bad_timing_is_rejected(key, value, word):
    path = scenario_path("latency_free_flying.yaml" if key == "platform.delay_steps" else "eye_in_hand_ibvs.yaml")
    with pytest.raises(ScenarioError, match=word.replace(".", r"\.")):
        load_scenario(path, overrides=[f"{key}={value}"])


@pytest.mark.slow
def test_robot_gain_limit_matches_the_prediction():
    """The budget's model assumes the arm follows its joint command: with the shipped
    joint loop (kp = 1e5, kd = 632: 316 rad/s, much faster than the camera's Nyquist
    rate) the simulated robot loop stops converging within 10 % of the predicted gain.
    (With kp = 400, kd = 40 the joint dynamics, absent from the budget, bring the limit
    below 30 1/s against 58.8 predicted.)"""
    sc = load_scenario(scenario_path("eye_in_hand_ibvs.yaml"))
    assert sc.platform.controller.kp == 1e5 and sc.platform.controller.kd == 632.0
    # the model assumes an arm that follows its command: lift the desired state's
    # acceleration limit (at the default 50 rad/s^2 the limit it adds lowers the simulated
    # gain limit to about 50 1/s: docs/latency.md)
    sc.platform.joint_acceleration_limit = 1e4
    b = latency.budget(sc)
    predicted = stability.max_stable_gain(b.d, 1.0, b.tau / b.period) / b.period
    measured = latency.sweep_gain(latency.near_goal(sc), 0.5 * predicted, 1.2 * predicted,
                                  rel_tol=0.02, steps=120)
    assert measured == pytest.approx(predicted, rel=0.10)


@pytest.mark.slow
def test_robot_gain_limit_with_a_softer_joint_loop_matches_the_joint_loop_model():
    """kp = 1e4, kd = 200 (100 rad/s): the pure-delay model says 58.8 1/s, the model with
    the joint controller's dynamics says 44.3; the simulated robot loop agrees with the
    latter within 10 %."""
    sc = load_scenario(scenario_path("eye_in_hand_ibvs.yaml"))
    sc.platform.controller.kp, sc.platform.controller.kd = 1e4, 200.0
    sc.platform.joint_acceleration_limit = 1e4          # as above: the model's arm follows its command
    b = latency.budget(sc)
    predicted = stability.max_stable_gain_joint_loop(b.period, b.d, b.tau / b.period, 1e4, 200.0) / b.period
    assert predicted < 0.85 * stability.max_stable_gain(b.d, 1.0, b.tau / b.period) / b.period
    measured = latency.sweep_gain(latency.near_goal(sc), 0.5 * predicted, 1.3 * predicted,
                                  rel_tol=0.02, steps=120)
    assert measured == pytest.approx(predicted, rel=0.10)


def test_a_constrained_law_s_solve_time_enters_the_budget():
    # the QP law's measured solve time (the log's qp_time_ms over a short run) delays the
    # command: free-flying it adds to the fixed delay; a plain law has none
    sc = load_scenario(scenario_path("qp_rotation_170.yaml"))
    out = latency.analyze(sc, linearize=False)
    solve = out["law_solve"]
    assert solve["steps"] == 40 and 0 < solve["median_ms"] <= solve["p90_ms"]
    assert out["latency"]["fixed_delay"] == pytest.approx(1e-3 * solve["p90_ms"])
    assert "measured" in out["_budget"].table()
    plain = latency.analyze(load_scenario(scenario_path("rotation_about_optical_axis.yaml")), linearize=False)
    assert "law_solve" not in plain and plain["latency"]["fixed_delay"] == 0.0
    robot = load_scenario(scenario_path("qp_panda_joint_margin.yaml"))
    b = latency.budget(robot, 0.02)                  # a 20 ms solve outlasts the 5 ms processing delay
    assert b.fixed_delay == pytest.approx(robot.platform.sensor.output_delay + 0.02 + 2 * robot.platform.plant_period)
