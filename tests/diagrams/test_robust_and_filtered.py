"""A law that survives bad measurements, in the free-flying diagram (issue 11's acceptance):
M-estimator weights against a gross outlier, the Kalman filter against corner noise.  The
log and the verdict keep the true image (platform faults act on the measured features)."""
import numpy as np
import pytest

from drake_vs.app import builders, runner
from drake_vs.app.scenario import ScenarioError, load_scenario
from support import scenario_path

#: two 0.2 m squares side by side: eight points
EIGHT = ("target.points=[[-0.25,-0.1,0],[-0.05,-0.1,0],[-0.05,0.1,0],[-0.25,0.1,0],"
         "[0.05,-0.1,0],[0.25,-0.1,0],[0.25,0.1,0],[0.05,0.1,0]]")
#: the verdict on the true image (a task-unit threshold would judge the law's measured error)
TRUE_VERDICT = ["stop.error_threshold=null", "stop.pixel_error_threshold=1.0"]
OUTLIER = TRUE_VERDICT + [EIGHT, "platform.outlier_point=5", "platform.outlier_px=[20.0, 0.0]", "stop.max_steps=600",
           "stop.stop_at_threshold=false", "initial.translation=[0.05,-0.05,1.2]",
           "initial.theta_u_deg=[5,-5,20]"]


def _final_true_errors(r, sc):
    goal = builders.make_camera(sc).unnormalize(builders.desired_features(sc)[0])
    n = len(goal)
    uv = np.column_stack([r.log[f"{a}{i}"] for i in range(n) for a in "uv"]).reshape(-1, n, 2)[-1]
    return np.linalg.norm(uv - goal, axis=1)


def test_tukey_weights_reject_a_20_px_outlier_that_biases_the_plain_law():
    plain_sc = load_scenario(scenario_path("ibvs_four_points.yaml"), overrides=OUTLIER)
    plain = runner.run(scenario=plain_sc)
    bias = _final_true_errors(plain, plain_sc)
    # measured: the plain law ends 99 mm from the goal pose, the worst true point 13.6 px off
    assert plain.summary["final_position_error"] > 0.05 and bias.max() > 5.0
    sc = load_scenario(scenario_path("ibvs_four_points.yaml"), overrides=OUTLIER + ["servo.robust={kind: tukey}"])
    r = runner.run(scenario=sc)
    err = _final_true_errors(r, sc)
    assert np.delete(err, 5).max() < 0.5, err                   # the seven true points at their goal
    assert r.summary["final_position_error"] < 2e-3             # and the camera at the goal pose


def _jitter(filt, seed):
    o = TRUE_VERDICT + ["platform.feature_noise_px=1.0", f"platform.noise_seed={seed}", "stop.max_steps=1000",
         "stop.stop_at_threshold=false", "initial.translation=[0.01,-0.01,0.76]", "initial.theta_u_deg=[1,-1,3]"]
    if filt:
        o.append(f"servo.feature_filter={filt}")
    r = runner.run(scenario=load_scenario(scenario_path("ibvs_four_points.yaml"), overrides=o))
    p = np.column_stack([r.log["X_WC_x"], r.log["X_WC_y"], r.log["X_WC_z"]])[-100:]
    return float(np.sqrt(np.mean(np.sum((p - p.mean(axis=0)) ** 2, axis=1))))


def test_the_kalman_filter_cuts_the_pose_jitter_of_1_px_noise_threefold():
    """Same gain (0.5 1/s), 1 px noise, 40 s; jitter = RMS of the camera position about its
    mean over the last 100 steps, averaged over 4 seeds (measured: 2.33 mm plain, 0.61 mm
    filtered, ratio 3.8).  q = 1e-10 trusts the still-target model: the filter is slower than
    the loop (its 1/(lambda T) = 50-sample averaging), the camera's own motion predicted."""
    plain = np.mean([_jitter(None, s) for s in range(4)])
    kalman = np.mean([_jitter("!Kalman {q: 1.0e-10, noise_px: 1.0}", s) for s in range(4)])
    assert plain > 3.0 * kalman, (plain, kalman)


def test_without_faults_a_filter_changes_nothing_and_keys_are_checked():
    sc = load_scenario(scenario_path("ibvs_four_points.yaml"))
    base = runner.run(scenario=sc)
    filtered = runner.run(scenario=load_scenario(scenario_path("ibvs_four_points.yaml"), overrides=TRUE_VERDICT + [
        "servo.feature_filter=!Kalman {q: 1.0e-10}"]))
    # the camera's own image motion is predicted exactly: noise-free features pass unchanged
    np.testing.assert_allclose(filtered.log["X_WC_x"], base.log["X_WC_x"], atol=1e-9)
    lowpass = runner.run(scenario=load_scenario(scenario_path("ibvs_four_points.yaml"), overrides=TRUE_VERDICT + [
        "servo.feature_filter=!LowPass {time_constant: 1.0}"]))
    for k in ("X_WC_x", "X_WC_y", "X_WC_z", "X_WC_rz"):
        np.testing.assert_allclose(filtered.log[k], base.log[k], atol=1e-9)
        np.testing.assert_allclose(lowpass.log[k], base.log[k], atol=1e-9)
    for override, key in (("servo.robust={kind: median}", "servo.robust.kind"),
                          ("servo.robust={per: corner}", "servo.robust.per"),
                          ("platform.outlier_point=9", "platform.outlier_point"),
                          ("servo.feature_filter=!Kalman {noise_px: 0}", "servo.feature_filter.noise_px"),
                          ("servo.scheme=!Pbvs {}", None)):
        if key is None:      # robust weights are for the ibvs and features schemes only
            with pytest.raises(ScenarioError, match="servo.robust"):
                load_scenario(scenario_path("ibvs_four_points.yaml"),
                              overrides=TRUE_VERDICT + [override, "servo.robust={kind: tukey}"])
            continue
        with pytest.raises(ScenarioError, match=key):
            load_scenario(scenario_path("ibvs_four_points.yaml"), overrides=TRUE_VERDICT + [override])
    # nothing accepted and ignored: faults on a scheme that reads only the true pose, and a
    # task-unit threshold with faults
    with pytest.raises(ScenarioError, match="platform.feature_noise_px.*reads no image"):
        load_scenario(scenario_path("ibvs_mixed.yaml"), overrides=["platform.feature_noise_px=1.0"])
    with pytest.raises(ScenarioError, match="stop.error_threshold"):
        load_scenario(scenario_path("ibvs_four_points.yaml"), overrides=["platform.feature_noise_px=1.0"])


def test_ransac_replaces_the_outlier_before_the_law():
    """servo.outlier_rejection: !Ransac -- the point that disagrees with the inliers' pose is
    replaced by where that pose puts it: the plain law then reaches the goal."""
    sc = load_scenario(scenario_path("ibvs_four_points.yaml"),
                       overrides=OUTLIER + ["servo.outlier_rejection={threshold_px: 3.0}"])
    r = runner.run(scenario=sc)
    err = _final_true_errors(r, sc)
    assert err.max() < 0.5 and r.summary["final_position_error"] < 2e-3, (err, r.summary["message"])
    with pytest.raises(ScenarioError, match="at least 5 points"):
        load_scenario(scenario_path("ibvs_four_points.yaml"), overrides=TRUE_VERDICT + ["servo.outlier_rejection={}"])


def test_ransac_inliers_flags_the_displaced_point():
    from drake_vs.core import se3
    from drake_vs.perception.outliers import ransac_inliers
    P = np.array([[-0.25, -0.1, 0], [-0.05, -0.1, 0], [-0.05, 0.1, 0], [-0.25, 0.1, 0],
                  [0.05, -0.1, 0], [0.25, -0.1, 0], [0.25, 0.1, 0], [0.05, 0.1, 0]])
    X = se3.pose([0.02, -0.01, 0.9], [5.0, -3.0, 10.0])
    p = X.multiply(P.T).T
    xy = p[:, :2] / p[:, 2:]
    bad = xy.copy()
    bad[5, 0] += 20 / 800
    mask, model = ransac_inliers(bad, P, threshold=3 / 800)
    assert mask.tolist() == [True] * 5 + [False] + [True] * 2
    np.testing.assert_allclose(model, xy, atol=1e-9)
    mask, _ = ransac_inliers(bad[:4], P[:4], threshold=3 / 800)      # no redundancy: all in
    assert mask.all()
