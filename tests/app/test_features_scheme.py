"""servo.scheme: !Features -- mixed features from a scenario file (drake_vs.app.builders)."""
import numpy as np
import pytest

from drake_vs.app import builders, runner
from drake_vs.app.scenario import ScenarioError, load_scenario
from drake_vs.core.feature_task import FeatureTask
from support import scenario_path


def test_the_mixed_scenario_builds_its_features_and_converges_without_retreat():
    sc = load_scenario(scenario_path("ibvs_mixed.yaml"))
    task = builders.make_scheme(sc)
    assert isinstance(task, FeatureTask)
    assert [f.name for f in task.features] == ["points"] + ["line"] * 4 + ["ellipse"]
    np.testing.assert_allclose(task.weights, [1.0, 1, 1, 1, 1, 2.0])
    assert task.size == 4 + 8 + 5
    r = runner.run(scenario=sc)
    assert r.summary["converged"] and r.summary["final_position_error"] < 2e-3
    # the lines and the ellipse keep the camera from backing away (points alone: 11 mm)
    assert r.summary["max_depth"] <= 1.0 * max(r.log["depth0"][0], r.log["depth1"][0],
                                               r.log["depth2"][0], r.log["depth3"][0]) + 1e-9


@pytest.mark.parametrize("override, key", [
    ("servo.scheme=!Features {features: [!Points {weight: 0}]}", "servo.scheme.features[0].weight"),
    ("servo.scheme=!Features {features: [!Point3d {point: [1, 2]}]}", "servo.scheme.features[0].point"),
    ("servo.scheme=!Features {features: []}", "servo.scheme.features"),
    ("servo.scheme=!Features {features: [!Lattice {}]}", "servo.scheme.features[0]"),
    ("servo.scheme=!Features {pose: magic}", "servo.scheme.pose"),
    ("servo.depth=!ConstantDepth {value: 1.0}", "servo.depth"),
])
def test_bad_feature_settings_are_refused_with_their_key(override, key):
    with pytest.raises(ScenarioError, match=key.replace("[", r"\[").replace("]", r"\]")):
        load_scenario(scenario_path("ibvs_mixed.yaml"), overrides=[override])


def test_features_need_a_goal_pose():
    with pytest.raises(ScenarioError, match="needs the desired pose"):
        load_scenario(scenario_path("ibvs_pixels.yaml"), overrides=["servo.scheme=!Features {}"])


def test_moments_turn_170_degrees_without_the_retreat_of_points():
    """Issue 11's acceptance: from 170 deg about the optical axis the moment features keep the
    camera within 5 % of its start depth; point IBVS on the same start runs away (x 10)."""
    from drake_vs.app import compare
    sc = load_scenario(scenario_path("ibvs_moments.yaml"))
    rows = {r["scheme"]: r for r in compare.compare(sc, ["ibvs", "features"])}
    m = rows["features"]
    assert m["status"] == "converged" and m["max_retreat"] < 0.05 * 0.75, m
    assert rows["ibvs"]["status"] == "camera_ran_away" and rows["ibvs"]["max_retreat"] > 5.0


def test_the_disc_converges_with_one_rim_mark():
    sc = load_scenario(scenario_path("ibvs_ellipse.yaml"))
    task = builders.make_scheme(sc)
    assert [f.name for f in task.features] == ["ellipse", "points"] and task.size == 7
    r = runner.run(scenario=sc)
    assert r.summary["converged"] and r.summary["final_position_error"] < 2e-3, r.summary["message"]
    # the ellipse alone leaves the turn about the disc's axis free: rank 5 (at the start)
    sc.servo.scheme.features = sc.servo.scheme.features[:1]
    alone = builders.make_scheme(sc)
    assert alone.terms(X_CO=builders.make_pose(sc.initial)).details["rank"] == 5


def test_a_symmetric_polygon_is_refused_for_moments():
    with pytest.raises(ScenarioError, match=r"servo.scheme.features\[0\]"):
        load_scenario(scenario_path("ibvs_four_points.yaml"),
                      overrides=["servo.scheme=!Features {features: [!Moments {}]}"])


def test_four_lines_converge_and_one_line_constrains_two_directions():
    sc = load_scenario(scenario_path("ibvs_lines.yaml"))
    r = runner.run(scenario=sc)
    assert r.summary["converged"] and r.summary["final_position_error"] < 2e-3, r.summary["message"]
    one = load_scenario(scenario_path("ibvs_lines.yaml"), overrides=[
        "servo.scheme=!Features {features: [!Line {p1: [-0.1, -0.1, 0.0], p2: [0.1, -0.1, 0.0]}]}",
        "stop.max_steps=200"])
    task = builders.make_scheme(one)
    start = builders.make_pose(one.initial)
    assert task.terms(X_CO=start).details["rank"] == 2
    r1 = runner.run(scenario=one)
    # the law says so: the rank of the task it inverted, in the log and the summary
    assert np.all(r1.log["rank"] == 2) and r1.summary["task_rank_min"] == r1.summary["task_rank_max"] == 2
    assert r.summary["task_rank_min"] == 6
    assert r1.summary["status"] == "not_converged"             # the points are not all fixed ...
    e = np.linalg.norm(np.column_stack([r1.log["e0"], r1.log["e1"]]), axis=1)
    # ... but the line's own error decays at the law's rate, (1 - lambda T) per step
    assert e[-1] / e[0] == pytest.approx((1 - 0.5 * 0.04) ** (len(e) - 1), rel=0.1)
