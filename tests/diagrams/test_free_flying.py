"""Runs of the free-flying-camera diagram: the textbook decay and the effect of each setting."""
import math

import numpy as np
import pytest

from drake_vs.core import se3
from drake_vs.app import builders as setup
from drake_vs.app.runner import run
from drake_vs.app import scenario as S

pytestmark = pytest.mark.slow     # whole-diagram runs


def _decay_error(log, lam, T, steps=100):
    e = log["error_norm"][:steps + 1]
    k = np.arange(len(e))
    return np.max(np.abs(e / (e[0] * (1 - lam * T) ** k) - 1))


def test_textbook_exponential_decrease_and_convergence(four_points):
    r = run(scenario=four_points)
    assert r.summary["converged"]
    assert r.summary["steps"] == 300
    # ||e_k|| = ||e_0|| (1 - lambda T)^k within 1 % over the first 100 steps
    assert _decay_error(r.log, 0.5, 0.04) < 0.01
    # with the current matrix and true depth every feature moves on a nearly straight
    # line (exactly so in continuous time; the sampled law bends it by about a pixel)
    e = np.column_stack([r.log[f"e{i}"] for i in range(8)])
    direction = e / np.linalg.norm(e, axis=1, keepdims=True)
    assert np.max(np.abs(direction - direction[0])) < 0.03
    assert _straightness(r.log) < 2.0
    assert r.summary["final_position_error"] < 0.005


def test_first_row_is_initial_state(four_points):
    r = run(scenario=four_points)
    X0 = setup.initial_X_WC(four_points)
    np.testing.assert_allclose([r.log["X_WC_x"][0], r.log["X_WC_y"][0], r.log["X_WC_z"][0]],
                               X0.translation(), atol=1e-12)
    np.testing.assert_allclose([r.log["X_WC_rx"][0], r.log["X_WC_ry"][0], r.log["X_WC_rz"][0]],
                               se3.theta_u(X0.rotation()), atol=1e-12)
    # the command of row k moved the camera to the pose of row k+1 (no hidden delay)
    twist0 = np.array([r.log[c][0] for c in ("vx", "vy", "vz", "wx", "wy", "wz")])
    X1 = X0 @ se3.se3_exp(twist0, four_points.platform.period)
    np.testing.assert_allclose([r.log["X_WC_x"][1], r.log["X_WC_y"][1], r.log["X_WC_z"][1]],
                               X1.translation(), atol=1e-12)


def _straightness(log, n=4):
    """Largest distance (px) of an image path from the chord between its ends."""
    worst = 0.0
    for i in range(n):
        p = np.column_stack([log[f"u{i}"], log[f"v{i}"]])
        a, b = p[0], p[-1]
        d = (b - a) / np.linalg.norm(b - a)
        rel = p - a
        worst = max(worst, np.max(np.abs(rel[:, 0] * d[1] - rel[:, 1] * d[0])))
    return worst


def test_desired_and_mean_matrices_change_the_run(four_points):
    current = run(scenario=four_points)
    four_points.servo.interaction = "desired"
    desired = run(scenario=four_points)
    four_points.servo.interaction = "mean"
    mean = run(scenario=four_points)
    assert current.summary["converged"] and desired.summary["converged"] and mean.summary["converged"]
    assert _straightness(current.log) < 2.0
    assert _straightness(desired.log) > 20.0      # image paths curve with L*
    assert _straightness(mean.log) > 10.0
    assert _decay_error(desired.log, 0.5, 0.04) > 0.05


def _rotation_about_optical_axis(four_points, angle_deg, interaction):
    four_points.initial = S.ObjectInCamera(translation=[0.0, 0.0, 0.75], theta_u_deg=[0.0, 0.0, angle_deg])
    four_points.servo.interaction = interaction
    four_points.stop.max_steps = 600
    return run(scenario=four_points)


def test_rotation_about_optical_axis_retreat_advance_and_none(four_points):
    """Chaumette 1998: current L retreats (Z_max/Z* = 1/cos(theta/2)), desired L advances,
    mean L rotates in place."""
    cur = _rotation_about_optical_axis(four_points, 90.0, "current")
    assert cur.summary["max_depth"] / 0.75 == pytest.approx(1 / math.cos(math.radians(45)), rel=0.03)
    des = _rotation_about_optical_axis(four_points, 90.0, "desired")
    assert des.summary["min_depth"] < 0.75 * 0.95
    mean = _rotation_about_optical_axis(four_points, 90.0, "mean")
    assert mean.summary["max_depth"] < 0.75 * 1.01 and mean.summary["min_depth"] > 0.75 * 0.99
    assert mean.summary["converged"] and cur.summary["converged"]


def test_damped_least_squares_slows_convergence(four_points):
    plain = run(scenario=four_points)
    four_points.servo.inverse = S.DampedLeastSquares(damping=0.1)   # of the order of L's smallest singular value
    four_points.stop.max_steps = 1000
    damped = run(scenario=four_points)
    assert damped.summary["converged"]
    assert damped.summary["steps_to_threshold"] > 2 * plain.summary["steps_to_threshold"]
    assert max(abs(damped.log["vz"])) < max(abs(plain.log["vz"]))
    four_points.servo.inverse = S.DampedLeastSquares(damping=1e-9)
    four_points.stop.max_steps = 300
    tiny = run(scenario=four_points)
    np.testing.assert_allclose(tiny.log["error_norm"], plain.log["error_norm"], rtol=1e-6)


def test_adaptive_gain_converges_faster(four_points):
    four_points.servo.gain = S.ConstantGain(value=0.4)
    constant = run(scenario=four_points)
    four_points.servo.gain = S.AdaptiveGain(gain_at_zero=4.0, gain_at_infinity=0.4, slope_at_zero=30.0)
    adaptive = run(scenario=four_points)
    assert adaptive.summary["converged"]
    assert constant.summary["steps_to_threshold"] is None or (
        adaptive.summary["steps_to_threshold"] < 0.5 * constant.summary["steps_to_threshold"])
    # the gain rises as the error falls
    assert adaptive.log["gain"][0] < adaptive.log["gain"][50] < 4.0
    assert adaptive.log["gain"][0] > 0.4


def test_saturation_bounds_the_twist_and_keeps_converging(four_points):
    four_points.servo.saturation = S.Saturation(max_linear=0.02, max_angular=0.1)
    four_points.stop.max_steps = 600
    r = run(scenario=four_points)
    lin = np.column_stack([r.log[c] for c in ("vx", "vy", "vz")])
    ang = np.column_stack([r.log[c] for c in ("wx", "wy", "wz")])
    assert np.max(np.abs(lin)) <= 0.02 + 1e-12 and np.max(np.abs(ang)) <= 0.1 + 1e-12
    assert r.log["saturation_scale"][0] > 1.5
    assert r.summary["converged"]


def test_constant_depth_changes_the_run(four_points):
    four_points.servo.depth = S.ConstantDepth()        # Z* of each point
    zstar = run(scenario=four_points)
    assert zstar.summary["converged"]
    assert _decay_error(zstar.log, 0.5, 0.04) > 0.1   # no longer the exact exponential
    assert _straightness(zstar.log) > 10.0
    np.testing.assert_allclose(zstar.log["depth_used0"], 0.75)
    four_points.servo.depth = S.ConstantDepth(0.3)               # far too shallow: slow translation
    shallow = run(scenario=four_points)
    np.testing.assert_allclose(shallow.log["depth_used2"], 0.3)
    assert shallow.summary["status"] == "not_converged"
    assert shallow.summary["final_error_norm"] > 2 * zstar.summary["final_error_norm"]


def test_estimated_depth_tracks_true_depth(four_points):
    four_points.servo.depth = S.EstimatedDepth(initial=3.0)             # a bad first guess
    r = run(scenario=four_points)
    assert r.summary["converged"]
    used = np.column_stack([r.log[f"depth_used{i}"] for i in range(4)])
    true = np.column_stack([r.log[f"depth{i}"] for i in range(4)])
    np.testing.assert_allclose(used[0], 3.0)           # the guess, before any motion
    np.testing.assert_allclose(used[5:200], true[5:200], rtol=0.02)
    # after the first samples the decay is the true-depth one
    e = r.log["error_norm"]
    ratio = e[21:100] / e[20:99]
    np.testing.assert_allclose(ratio, 1 - 0.5 * 0.04, rtol=0.005)


def test_continuity_first_command_zero(four_points):
    four_points.servo.continuity_mu = 4.0
    r = run(scenario=four_points)
    first = np.array([r.log[c][0] for c in ("vx", "vy", "vz", "wx", "wy", "wz")])
    np.testing.assert_allclose(first, 0.0, atol=1e-15)
    assert np.linalg.norm([r.log[c][5] for c in ("vx", "vy", "vz")]) > 1e-3
    assert r.summary["converged"]


def _simulate_with_monitor(system, stop):
    """The previous ``simulate``: a Simulator monitor reads the logger's newest row after
    every step and runs the stop rule on it (the reference for the per-row check)."""
    from pydrake.systems.analysis import Simulator
    from pydrake.systems.framework import EventStatus
    from drake_vs.diagrams.stop_rule import Status
    simulator = Simulator(system.diagram)
    logger = system.logger
    ctx = logger.GetMyContextFromRoot(simulator.get_mutable_context())
    scale = np.array([system.intrinsics.fx, system.intrinsics.fy])

    def monitor(root_context):
        if logger.num_records(ctx) <= stop.steps:
            return EventStatus.Succeeded()
        row = logger.last_row(ctx)
        depths = row["depths"]
        e_px = ((row["features"].reshape(-1, 2) - system.desired_xy) * scale).ravel()
        status = stop.step(error_norm=float(row["diagnostics"][0]), pixel_error_norm=float(np.sqrt(e_px @ e_px)),
                           all_visible=bool(row["visible"].min() > 0.5),
                           all_in_front=bool(np.all(~(depths <= 0))),
                           max_depth=float(row.get("true_depths", depths).max()))
        if status is Status.RUNNING:
            return EventStatus.Succeeded()
        return EventStatus.ReachedTermination(system.diagram, stop.message)

    simulator.set_monitor(monitor)
    simulator.Initialize()
    simulator.AdvanceTo(system.servo_offset + (stop.max_steps + 1) * system.period)
    return logger.records(ctx), simulator.get_context().get_time()


@pytest.mark.parametrize("change", ["none", "stop_at_threshold", "max_steps_1", "max_steps_2",
                                    "diverges", "pixel_threshold", "leaves_view", "rotation",
                                    "rotation_runs_away"])
def test_per_row_stop_check_equals_a_per_step_monitor(four_points, change):
    import dataclasses
    from support import scenario_path
    from drake_vs.diagrams.simulation import simulate
    sc = {"leaves_view": "pbvs_leaves_view.yaml", "rotation": "rotation_about_optical_axis.yaml",
          "rotation_runs_away": "rotation_about_optical_axis.yaml"}.get(change)
    sc = S.load_scenario(scenario_path(sc)) if sc else four_points
    system = setup.make_diagram(sc)
    base = setup.make_stop_rule(sc)
    edits = {"none": {}, "stop_at_threshold": {"stop_at_threshold": True},
             "max_steps_1": {"max_steps": 1}, "max_steps_2": {"max_steps": 2},
             "diverges": {"divergence_factor": 0.5},          # "diverged" at step 0, then at step 1
             "pixel_threshold": {"error_threshold": None, "pixel_error_threshold": 5.0,
                                 "stop_at_threshold": True},
             "leaves_view": {}, "rotation": {},                 # its depth limit: 10x
             "rotation_runs_away": {"depth_limit_factor": 1.05}}[change]
    stop_a, stop_b = dataclasses.replace(base, **edits), dataclasses.replace(base, **edits)
    sim = simulate(system, stop_a)
    records, t_end = _simulate_with_monitor(system, stop_b)
    assert sim.records.keys() == records.keys()
    for name in records:
        np.testing.assert_array_equal(sim.records[name], records[name], err_msg=name)
    assert sim.simulator.get_context().get_time() == t_end
    assert (stop_a.status, stop_a.message, stop_a.steps_to_threshold, stop_a.steps) == \
        (stop_b.status, stop_b.message, stop_b.steps_to_threshold, stop_b.steps)
