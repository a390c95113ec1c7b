"""The free-flying diagram's command-delay state (FreeFlyingDiagram.delay_state) and the sampled-loop
map built on it (drake_vs.diagrams.sampled_loop)."""
import numpy as np
import pytest

from drake_vs.app import builders
from drake_vs.app.scenario import load_scenario
from drake_vs.diagrams.sampled_loop import SampledLoopMap

from support import scenario_path


def _loop(d):
    sc = load_scenario(scenario_path("latency_free_flying.yaml"))
    sc.platform.delay_steps = d
    return sc


@pytest.mark.parametrize("d", [0, 1, 2, 3])
def test_the_delay_state_holds_six_numbers_per_delayed_command(d):
    system = builders.make_diagram(_loop(d))
    assert (system.command_delay is None) == (d == 0)
    ctx = system.diagram.CreateDefaultContext()
    held = system.delay_state(ctx)
    assert held.shape == (6 * d,) and not held.any()
    system.set_delay_state(ctx, np.arange(6.0 * d))
    np.testing.assert_array_equal(system.delay_state(ctx), np.arange(6.0 * d))
    if d == 0:
        system.set_delay_state(ctx, [])
        with pytest.raises(ValueError, match="no command delay"):
            system.set_delay_state(ctx, np.ones(6))


@pytest.mark.parametrize("d", [0, 2])
def test_the_goal_is_a_fixed_point_of_the_sampled_map(d):
    sc = _loop(d)
    m = SampledLoopMap(builders.make_diagram(sc), builders.desired_X_WC(sc))
    assert m.size == 6 * (d + 1)
    np.testing.assert_allclose(m.step(np.zeros(m.size)), 0.0, atol=1e-12)
    x = np.r_[0.01, 0.0, 0.0, 0.0, 0.0, 0.02, np.zeros(6 * d)]
    assert np.linalg.norm(m.step(x)) > 0                    # off the goal, the loop moves
