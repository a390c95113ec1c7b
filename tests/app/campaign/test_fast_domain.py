"""The domain of the fast path's promise (docs/campaigns.md): its rows equal the diagram's to
1e-6 for starts up to 30 m from the target (30 times the goal depth of ibvs_four_points) --
tested at that edge.  Beyond about 100 m the two round differently: a 300 m start ended
not_converged on the fast path and behind_camera in the diagram (measured 2026-12-24), which
docs/campaigns.md states; a campaign of such starts sets ``fast_path: false``."""
import numpy as np
import pandas as pd
import pytest

from drake_vs.app.campaign import command as campaign
from drake_vs.app.campaign.schema import parse_campaign

from support import scenario_path

METRICS = ("status, steps, steps_to_threshold, final_error_norm, final_pixel_error_norm, "
           "final_position_error, final_rotation_error_deg, max_retreat, min_border_distance_px")


def _rows(depths, fast: bool) -> pd.DataFrame:
    text = (f"name: domain\nscenario: {scenario_path('ibvs_four_points.yaml')}\n"
            f"set: [\"stop.max_steps=300\"]\nmaster_seed: 5\nrepeats: 1\nparameters:\n"
            f"  initial.translation[2]: !Grid {{values: {list(depths)}}}\nmetrics: [{METRICS}]\n"
            f"fast_path: {'true' if fast else 'false'}\n")
    c = parse_campaign(text, ".", source="domain.yaml")
    assert campaign.plan(c).fast == fast
    return pd.DataFrame(campaign.run_batch(text, c.scenario_text, ".", "domain.yaml", list(range(c.n_runs))))


@pytest.mark.slow
def test_the_fast_path_equals_the_diagram_up_to_30_m():
    depths = [1.0, 3.0, 10.0, 30.0]
    fast, diagram = _rows(depths, True), _rows(depths, False)
    assert list(fast["status"]) == list(diagram["status"])
    for col in fast.columns:
        if col in ("wall_time_s", "status", "message"):
            continue
        np.testing.assert_allclose(fast[col].to_numpy(float), diagram[col].to_numpy(float),
                                   rtol=1e-6, atol=1e-7, err_msg=col)
