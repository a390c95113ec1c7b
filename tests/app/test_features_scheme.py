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
    assert [f.name for f in task.features] == ["points", "point3d", "theta_u"]
    np.testing.assert_allclose(task.weights, [1.0, 0.5, 0.5])
    r = runner.run(scenario=sc)
    assert r.summary["converged"] and r.summary["final_position_error"] < 2e-3
    # the 3D and rotation rows keep the camera from backing away (points alone: 11 mm)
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
