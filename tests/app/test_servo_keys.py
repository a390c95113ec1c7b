"""Every servo key a scheme accepts changes that scheme's run; a key it cannot honour is
refused at load time with the key named (nothing is accepted and ignored)."""
import numpy as np
import pytest

from drake_vs.app import runner
from drake_vs.app.scenario import ScenarioError, load_scenario

from support import scenario_path

BASE = scenario_path("ibvs_four_points.yaml")
SCHEMES = {"ibvs": "!Ibvs {}", "pbvs": "!Pbvs {}", "hybrid25d": "!Hybrid25d {}",
           "partitioned": "!Partitioned {}"}

#: key=value overrides, and the schemes that honour them (the others must refuse them)
VARIATIONS = {
    "servo.interaction=desired": SCHEMES,
    "servo.interaction=mean": SCHEMES,
    "servo.gain=!AdaptiveGain {gain_at_zero: 2.0, gain_at_infinity: 0.2, slope_at_zero: 10.0}": SCHEMES,
    "servo.inverse=!DampedLeastSquares {damping: 0.5}": SCHEMES,
    "servo.continuity_mu=2.0": SCHEMES,
    "servo.saturation={max_linear: 0.01, max_angular: 0.05}": SCHEMES,
    "servo.depth=!ConstantDepth {value: 0.4}": ("ibvs", "partitioned"),
    "servo.depth=!EstimatedDepth {initial: 2.0}": ("ibvs", "partitioned"),
    "servo.units=pixels": ("ibvs",),
}
#: a key that matters only with another one: pixel units change the law through the damping
#: (in task units) -- with a plain pseudo-inverse and fx = fy they give the same twist
CONTEXT = {"servo.units=pixels": ["servo.inverse=!DampedLeastSquares {damping: 0.05}"]}


def _run(scheme, *overrides):
    sc = load_scenario(BASE, overrides=[f"servo.scheme={SCHEMES[scheme]}", "stop.max_steps=40",
                                        "stop.stop_at_threshold=false", *overrides])
    return runner.run(scenario=sc).log


@pytest.fixture(scope="module")
def baselines():
    return {s: _run(s) for s in SCHEMES}


@pytest.mark.slow
@pytest.mark.parametrize("scheme", SCHEMES)
@pytest.mark.parametrize("override", VARIATIONS)
def test_a_key_changes_the_run_or_is_refused(baselines, scheme, override):
    key = override.split("=")[0]
    if scheme not in VARIATIONS[override]:
        with pytest.raises(ScenarioError, match=key.replace(".", r"\.")):
            load_scenario(BASE, overrides=[f"servo.scheme={SCHEMES[scheme]}", override])
        return
    context = CONTEXT.get(override, [])
    log = _run(scheme, override, *context)
    base = _run(scheme, *context) if context else baselines[scheme]
    twist = np.column_stack([log[c] for c in ("vx", "vy", "vz", "wx", "wy", "wz")])
    twist0 = np.column_stack([base[c] for c in ("vx", "vy", "vz", "wx", "wy", "wz")])
    assert twist.shape == twist0.shape
    assert np.abs(twist - twist0).max() > 1e-6, f"{override} changed nothing for {scheme}"


@pytest.mark.slow
def test_adaptive_gain_under_partitioned_varies_along_the_run():
    """The adaptive gain is the law's for every scheme (it once became the constant
    lambda(0) under partitioned): along a partitioned run the logged gain rises from near
    gain_at_infinity toward gain_at_zero as the error falls."""
    sc = load_scenario(BASE, overrides=[
        f"servo.scheme={SCHEMES['partitioned']}", "stop.max_steps=300", "stop.stop_at_threshold=false",
        "servo.gain=!AdaptiveGain {gain_at_zero: 2.0, gain_at_infinity: 0.2, slope_at_zero: 10.0}"])
    r = runner.run(scenario=sc)
    gain = np.asarray(r.log["gain"])
    assert r.summary["converged"], r.summary["message"]
    assert gain[0] < 0.3 and gain[-1] > 1.9
    assert np.all((gain > 0.2 - 1e-12) & (gain < 2.0 + 1e-12))
