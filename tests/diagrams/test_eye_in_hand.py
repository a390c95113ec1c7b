"""The eye-in-hand robot diagram: convergence, calibration error, lost tag, rates, API."""
import copy
import json
import math
import os

import numpy as np
import pytest

from drake_vs.app import cli, runner, builders as setup
from drake_vs.core import se3
from drake_vs.app.output.results import read_log_csv
from drake_vs.app import scenario as S
from drake_vs.app.scenario import Pose, load_scenario
from drake_vs.app.builders import make_diagram, make_stop_rule
from drake_vs.diagrams.simulation import simulate
from drake_vs.systems import ServoController

from support import scenario_path

pytestmark = pytest.mark.slow     # whole-diagram runs


@pytest.fixture(scope="module")
def _robot():
    return load_scenario(scenario_path("eye_in_hand_ibvs.yaml"))


@pytest.fixture
def robot(_robot):
    sc = copy.deepcopy(_robot)
    sc.platform.meshcat = False
    return sc


def test_shipped_scenario_converges_and_writes_everything(tmp_path):
    out = str(tmp_path / "robot")
    code = cli.main(["run", scenario_path("eye_in_hand_ibvs.yaml"), "--out", out])
    summary = json.load(open(os.path.join(out, "summary.json")))
    assert code == 0, summary["message"]
    # under 1 px RMS corner error within 10 s of simulated time
    assert summary["converged"] and summary["time_to_threshold"] is not None
    assert summary["final_pixel_error_rms"] < 1.0
    assert summary["steps"] == 300 and summary["simulated_time"] <= 10.0 + 1e-9
    # final camera pose within 2 mm and 0.5 deg of the goal pose (plant ground truth)
    assert summary["final_position_error"] < 0.002
    assert summary["final_rotation_error_deg"] < 0.5
    for f in ("log.csv", "summary.json", "image_trajectories.png", "error.png", "twist.png",
              "camera_trajectory.png", "joints.png", "meshcat.html", "diagram.dot"):
        assert os.path.getsize(os.path.join(out, f)) > 0, f
    html = open(os.path.join(out, "meshcat.html"), encoding="utf-8").read()
    assert "<html" in html.lower() and len(html) > 100_000
    log = read_log_csv(os.path.join(out, "log.csv"))
    for c in ["q0", "q5", "qdot0", "capture_time", "u_true0", "depth_measured0", "cmd_vx"]:
        assert c in log, c
    # row k at t0 + k / fps, t0 = capture offset + output delay + processing delay (docs/outputs.md)
    np.testing.assert_allclose(log["t"], 0.0 + 0.01 + 0.005 + np.arange(300) / 30.0, atol=1e-12)
    with open(os.path.join(out, "log.csv"), encoding="utf-8") as f:
        header, row0 = f.readline().strip().split(","), f.readline().strip().split(",")
    cell = dict(zip(header, row0))
    assert cell["step"] == "0" and cell["valid"] == "1" and cell["visible0"] == "1", cell
    # detections agree with the analytic projection of the tag corners
    assert summary["detection_error_mean_px"] < 0.5


def test_rates_and_image_age(robot):
    robot.stop.max_steps = 45
    system = make_diagram(robot)
    assert system.plant.time_step() == pytest.approx(0.001)
    assert system.integrator.GetUniquePeriodicDiscreteUpdateAttribute().period_sec() == pytest.approx(0.001)
    attr = system.safety.GetUniquePeriodicDiscreteUpdateAttribute()
    assert attr.period_sec() == pytest.approx(1 / 30) and attr.offset_sec() == pytest.approx(0.015)
    sim = simulate(system, make_stop_rule(robot))
    t = sim.records["t"]
    capture = sim.records["capture_time"][:, 0]
    np.testing.assert_allclose(np.diff(t), 1 / 30, rtol=1e-9)           # servo at the camera rate
    np.testing.assert_allclose(np.diff(capture), 1 / 30, rtol=1e-9)     # one new frame per step
    age = t - capture
    assert np.all(age >= robot.platform.sensor.output_delay - 1e-9)              # at least the output delay
    np.testing.assert_allclose(age, robot.platform.sensor.output_delay + robot.platform.sensor.processing_delay, atol=1e-9)


def test_wrong_hand_eye_estimate_still_converges_in_the_image(robot):
    robot.platform.hand_eye_error = Pose(translation=[0.01, 0.0, 0.0], theta_u_deg=[0.0, 5.0, 0.0])
    robot.stop.stop_at_threshold = True
    r = runner.run(scenario=robot)
    assert r.summary["converged"], r.summary["message"]
    # the verdict is on the true image of the tag; the detected corners agree to ~0.1 px
    assert r.summary["final_true_pixel_error_rms"] < 1.0
    assert r.summary["final_pixel_error_rms"] < 1.1


def test_tag_out_of_view_from_the_start(robot, tmp_path):
    q0 = np.array(robot.initial.q)
    q0[0] += 1.2                                   # swing the base: the camera looks away
    robot.initial.q = q0.tolist()
    r = runner.run(scenario=robot)
    assert r.status.value == "target_not_detected"
    assert r.exit_code == runner.EXIT_NOT_DETECTED != 0
    q = np.column_stack([r.log[f"q{i}"] for i in range(6)])
    np.testing.assert_allclose(q, np.tile(q0, (len(q), 1)), atol=1e-4)   # the robot did not move
    assert "not detected" in r.summary["message"]


def test_tag_lost_mid_run_command_decays_and_servoing_resumes(robot):
    robot.platform.sensor.dropouts = [[1.0, 1.6]]
    robot.stop.max_steps = 180
    r = runner.run(scenario=robot)
    t = r.log["t"]
    cmd = np.linalg.norm(np.column_stack([r.log[f"cmd_{c}"] for c in ("vx", "vy", "vz", "wx", "wy", "wz")]),
                         axis=1)
    lost = r.log["valid"] < 0.5
    assert lost[(t > 1.05) & (t < 1.6)].all() and not lost[(t > 1.7)].any()
    timeout = robot.platform.command_timeout
    last_fresh = t[~lost & (t < 1.05)][-1]
    assert np.all(cmd[(t > last_fresh + timeout + 0.002) & (t < 1.6)] == 0.0)  # zero within the timeout
    assert cmd[(t > 1.0) & (t < last_fresh + timeout)].max() > 0               # decaying, not cut
    assert cmd[(t > 1.7) & (t < 2.0)].max() > 0                                 # resumes
    assert r.summary["converged"] or r.summary["final_pixel_error_rms"] < 2.0


def test_differential_ik_resolution_converges(robot):
    robot.platform.resolution = S.DiffIk()
    robot.stop.stop_at_threshold = True
    r = runner.run(scenario=robot)
    assert r.summary["converged"], r.summary["message"]


def test_python_api_swap_the_servo_law(robot):
    """Build the diagram in a few lines with a replacement servo law and simulate it."""
    robot.stop.max_steps = 30
    task = setup.make_task(robot)
    slow = ServoController([task.__class__(camera=task.camera, desired_xy=task.desired_xy,
                                           desired_depth=task.desired_depth,
                                           law=task.law.__class__(gain=task.law.gain.__class__(0.2)))],
                           1 / 30, desired_xy=task.desired_xy, error_size=8, offset=0.015)
    fast_run = simulate(make_diagram(robot), make_stop_rule(robot))
    slow_run = simulate(make_diagram(robot, controller=slow), make_stop_rule(robot))
    e_fast = fast_run.records["diagnostics"][-1, 0]
    e_slow = slow_run.records["diagnostics"][-1, 0]
    assert e_slow > 1.5 * e_fast         # the swapped law (lambda 0.2 instead of 1.0) is slower
    assert math.isfinite(e_slow)


def test_pnp_on_rendered_tag_recovers_the_pose(robot):
    """Pose from the detected corners of the rendered tag (robot diagram) at about 0.5 m."""
    from drake_vs.perception.pnp import pose_from_points
    robot.stop.max_steps = 3
    r = runner.run(scenario=robot)
    X_WO = setup.make_pose(robot.target.X_WO)
    P = setup.target_points_O(robot)
    for k in range(3):
        uv = np.array([[r.log[f"u{i}"][k], r.log[f"v{i}"][k]] for i in range(4)])
        X_WC = se3.pose([r.log[f"X_WC_{a}"][k] for a in "xyz"], [r.log[f"X_WC_r{a}"][k] for a in "xyz"])
        X_CO_true = X_WC.inverse() @ X_WO
        assert 0.45 < X_CO_true.translation()[2] < 0.55
        X_CO = pose_from_points(setup.make_camera(robot), uv, P)
        dp, dr = se3.pose_error(X_CO, X_CO_true)
        assert dp < 0.002 and math.degrees(dr) < 0.5, (dp, math.degrees(dr))


@pytest.mark.parametrize("scheme", [S.Pbvs(), S.Hybrid25d()])
def test_schemes_run_in_the_robot_diagram(robot, scheme):
    robot.servo.scheme = scheme
    robot.stop.stop_at_threshold = True
    r = runner.run(scenario=robot)
    assert r.summary["converged"], r.summary["message"]
    assert r.summary["final_position_error"] < 0.005


def test_moving_tag_feedforward_cuts_the_tracking_error():
    """The tag slides over the table; feed-forward of its image motion removes IBVS's lag."""
    sc = load_scenario(scenario_path("moving_tag.yaml"))
    plain = runner.run(scenario=sc)
    lag = np.nanmean(plain.log["pixel_error_norm"][-60:])
    assert lag > 10.0
    sc.servo.feedforward = S.GivenFeedforward()
    ff = runner.run(scenario=sc)
    assert ff.summary["converged"]
    assert np.nanmean(ff.log["pixel_error_norm"][-60:]) * 10 < lag
    # the detector saw the moving tag where the ground truth says it is
    assert ff.summary["detection_error_mean_px"] < 0.5
    # the pose error is against the goal where the tag is now (not where it was at t = 0,
    # 89 mm of travel away); plain IBVS lags a ramp by about 1 / lambda = 1 s
    assert plain.summary["tracking"]["lag"] == pytest.approx(1.0, abs=0.1)
    assert ff.summary["final_position_error"] < 1e-3
    assert ff.summary["tracking"]["position_error_rms"] < 1e-3
    assert ff.summary["tracking"]["lag"] < 0.05
    travel = np.hypot(plain.log["X_WO_x"][-1] - plain.log["X_WO_x"][0],
                      plain.log["X_WO_y"][-1] - plain.log["X_WO_y"][0])
    assert travel == pytest.approx(np.hypot(0.01, 0.005) * (plain.log["t"][-1] - plain.log["t"][0]))


@pytest.mark.slow
def test_seven_joint_arm_converges_within_its_limits():
    """Your own robot: the shipped 7-joint Panda-class arm (diagrams/eye_in_hand_panda.yaml),
    its redundancy resolved by DLS with null-space joint centering."""
    from drake_vs.app import builders
    from drake_vs.diagrams import station
    sc = load_scenario(scenario_path("eye_in_hand_panda.yaml"))
    sc.platform.meshcat = False
    r = runner.run(scenario=sc)
    s = r.summary
    assert s["converged"], s["message"]
    assert s["final_pixel_error_rms"] < 1.0
    assert s["final_position_error"] < 2e-3 and s["final_rotation_error_deg"] < 0.5
    limits = station.joint_limits(station.make_control_plant(builders.robot_config(sc)))
    q = np.column_stack([r.log[f"q{i}"] for i in range(7)])
    assert np.all(q >= limits.position_lower) and np.all(q <= limits.position_upper)


def test_the_arm_stays_within_its_limits_and_says_so(robot):
    """The shipped run stays within the velocity, acceleration and torque limits (reported
    as peak ratios); at gain 40 the loop shakes the arm past them: reported, non-zero exit."""
    r = runner.run(scenario=robot)
    L = r.summary["limits"]
    assert r.summary["limits_exceeded"] == [] and r.exit_code == 0, L
    assert L["peak_velocity_ratio"] < 0.5 and L["peak_acceleration_ratio"] <= 1.0 + 1e-9
    assert L["peak_torque_ratio"] <= 1.0 + 1e-9 and L["min_position_margin_rad"] > 0.1
    robot.servo.gain = type(robot.servo.gain)(value=40.0)
    robot.stop.max_steps = 120
    r = runner.run(scenario=robot)
    assert r.summary["limits_exceeded"], r.summary["limits"]
    assert r.exit_code != 0
    assert r.summary["limits"]["peak_torque_ratio"] <= 1.0 + 1e-9      # the drives' limit holds


@pytest.mark.parametrize("seed", range(5))
def test_image_noise_does_not_flip_the_verdict(robot, seed):
    """Noisy images (0.2 px mean corner error): the verdict, judged on the tag's true image,
    is the same for every noise seed."""
    robot.platform.sensor.image_noise = 40.0
    robot.platform.sensor.noise_seed = seed
    r = runner.run(scenario=robot)
    assert r.summary["status"] == "converged" and r.exit_code == 0, r.summary["message"]
    assert r.summary["detection_error_mean_px"] > 0.1          # the noise is there


@pytest.mark.slow
@pytest.mark.parametrize("seed", range(5))
def test_one_pixel_corner_noise_does_not_flip_the_verdict(robot, seed):
    """1 px (std) of corner noise: the closed loop low-passes it (true image error ~0.2 px),
    so the verdict, judged on the true image over the settling window, is the same each seed."""
    robot.platform.sensor.corner_noise = 1.0
    robot.platform.sensor.noise_seed = seed
    r = runner.run(scenario=robot)
    assert r.summary["status"] == "converged" and r.exit_code == 0, r.summary["message"]
    assert 0.9 < r.summary["detection_error_mean_px"] < 1.8    # E|n| = 1.25 px for 2D std 1


@pytest.mark.slow
def test_thirty_percent_random_frame_drops_still_converge(robot):
    """Issue 11's fault: 30 % of the frames lose their detection (independently, seeded)."""
    robot.platform.sensor.dropout_rate = 0.3
    r = runner.run(scenario=robot)
    lost = 1.0 - r.summary["detected_steps"] / r.summary["steps"]
    assert 0.2 < lost < 0.4, lost
    assert r.summary["status"] == "converged" and r.summary["final_position_error"] < 2e-3, r.summary["message"]


@pytest.mark.slow
def test_an_outlier_corner_is_reported_where_it_was_put(robot):
    """A corner displaced by (20, 0) px in every frame: the detection error says so, and the
    plain law, trusting it, ends off the goal (a robust law is the remedy)."""
    robot.platform.sensor.outlier_corner = 2
    robot.platform.sensor.outlier_px = [20.0, 0.0]
    robot.stop.max_steps = 150
    r = runner.run(scenario=robot)
    du = r.log["u2"] - r.log["u_true2"]
    ok = np.isfinite(du)
    assert np.allclose(du[ok], 20.0, atol=1.5)           # plus the detector's own (sub-px) error
    assert r.summary["final_true_pixel_error_norm"] > 5.0


@pytest.mark.slow
def test_the_kalman_filter_cuts_the_arm_jitter_of_1_px_corner_noise(robot):
    """1 px corner noise on the rendered, detected tag; the same gain with and without the
    Kalman filter: the camera's position jitter over the last 5 s (measured: 3.36 mm plain,
    0.49 mm filtered)."""
    def jitter(filt):
        sc = copy.deepcopy(robot)
        sc.platform.sensor.corner_noise = 1.0
        sc.stop.max_steps = 600
        sc.servo.feature_filter = filt
        r = runner.run(scenario=sc)
        assert r.summary["converged"], r.summary["message"]
        p = np.column_stack([r.log["X_WC_x"], r.log["X_WC_y"], r.log["X_WC_z"]])[-150:]
        return float(np.sqrt(np.mean(np.sum((p - p.mean(axis=0)) ** 2, axis=1))))
    assert jitter(None) > 3.0 * jitter(S.Kalman(q=1e-10, noise_px=1.0))


@pytest.mark.slow
def test_the_kalman_feedforward_tracks_the_moving_tag_from_the_images_alone():
    """No knowledge of the tag's motion: the Kalman filter's target-rate estimate from the
    detected corners (measured: 0.067 px RMS, lag 0.2 ms; the given feed-forward 0.071 px)."""
    sc = load_scenario(scenario_path("moving_tag.yaml"))
    sc.servo.feature_filter = S.Kalman(q=1e-3, noise_px=0.2)
    sc.servo.feedforward = S.KalmanFeedforward()
    r = runner.run(scenario=sc)
    assert r.summary["converged"] and r.summary["tracking"]["pixel_error_rms"] < 0.5
    assert r.summary["tracking"]["lag"] < 0.05 and r.summary["tracking"]["position_error_rms"] < 1e-3


@pytest.mark.slow
def test_a_box_over_part_of_the_tag(robot):
    """platform.occluders: a 3 cm box over the tag's centre hides some of its bits (the
    decoder corrects them: still detected, converged); over a corner it hides the border
    and the tag is never found: the run says so (exit 4), it does not move."""
    from drake_vs.app.scenario.schema import Occluder, Pose
    robot.stop.max_steps = 150
    robot.platform.occluders = [Occluder(size=[0.03, 0.03, 0.002], pose=Pose(translation=[0.55, 0.0, 0.205]))]
    centre = runner.run(scenario=copy.deepcopy(robot))
    assert centre.summary["status"] == "converged" and centre.summary["detected_steps"] == 150
    robot.platform.occluders = [Occluder(size=[0.03, 0.03, 0.002], pose=Pose(translation=[0.6, 0.05, 0.205]))]
    corner = runner.run(scenario=robot)
    assert corner.summary["status"] == "target_not_detected" and corner.exit_code == 4
    assert corner.summary["camera_path_length"] < 1e-6


def test_no_python_runs_at_the_joint_loop_rate(robot, monkeypatch):
    """With the default ``resolution_rate: servo`` the Python resolver and hand-eye side run
    once per servo sample (their outputs are cached between), and every system with a
    periodic event at the plant's rate is one of Drake's C++ systems."""
    from pydrake.systems.framework import LeafSystem
    from drake_vs.systems import robot_loop
    calls = {"resolver": 0}
    calc = robot_loop.JointVelocityResolver._Calc

    def counted(self, context, output):
        calls["resolver"] += 1
        calc(self, context, output)
    monkeypatch.setattr(robot_loop.JointVelocityResolver, "_Calc", counted)
    robot.stop.max_steps = 15
    system = make_diagram(robot)

    def leaves(diagram):
        for s in diagram.GetSystems():
            yield from (leaves(s) if hasattr(s, "GetSystems") else [s])
    tick = robot.platform.plant_period

    def updates_at_tick(s):
        attribute = s.GetUniquePeriodicDiscreteUpdateAttribute()
        return attribute is not None and abs(attribute.period_sec() - tick) < 1e-12
    at_tick = [s.get_name() for s in leaves(system.diagram) if updates_at_tick(s)]
    assert "state" in at_tick                  # the integrator's state (C++), seen by the check
    python = [s.get_name() for s in leaves(system.diagram)
              if isinstance(s, LeafSystem) and type(s).__module__.startswith("drake_vs")
              and s.get_name() in at_tick]
    assert python == [], python
    sim = simulate(system, make_stop_rule(robot))
    steps = len(sim.records["t"])
    t_end = sim.simulator.get_context().get_time()
    assert t_end > 0.4
    # once per servo sample (and once more for the first), not once per 1 ms tick
    assert calls["resolver"] <= steps + 2, (calls, steps)


def test_resolving_per_servo_sample_follows_the_joint_loop_trajectory(robot):
    """``resolution_rate: servo`` (joint velocities held over a frame) against ``joint_loop``
    (the flange twist held, resolved every 1 ms): the same verdict and time to threshold, and
    image trajectories within 0.5 px of each other over the whole run (measured: 0.17 px at
    most, the final errors 0.019 and 0.017 px)."""
    runs = {}
    for rate in ("servo", "joint_loop"):
        sc = copy.deepcopy(robot)
        sc.platform.resolution_rate = rate
        system = make_diagram(sc)
        runs[rate] = simulate(system, make_stop_rule(sc))
    a, b = runs["servo"], runs["joint_loop"]
    assert a.status == b.status and a.stop.steps == b.stop.steps
    assert a.stop.steps_to_threshold == b.stop.steps_to_threshold
    uv_a, uv_b = a.records["true_features"], b.records["true_features"]
    camera = a.system.intrinsics
    scale = np.tile([camera.fx, camera.fy], uv_a.shape[1] // 2)
    gap = np.abs((uv_a - uv_b) * scale).max()
    assert 1e-6 < gap < 0.5, gap          # different (held joint velocities), and close
