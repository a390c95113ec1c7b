"""The schemes in the diagrams, against the behaviours the literature reports."""
import copy
import json
import math

import numpy as np
import pytest

from drake_vs.app import cli, compare, runner
from drake_vs.app import scenario as S
from drake_vs.app.scenario import ScenarioError, load_scenario, parse_scenario

from support import scenario_path

pytestmark = pytest.mark.slow     # whole-diagram runs

Z_STAR = 0.75


@pytest.fixture(scope="module")
def _rotation():
    return load_scenario(scenario_path("rotation_about_optical_axis.yaml"))


#: A lateral offset of the start (m) far below any tolerance: it seeds the instability of a
#: pure-rotation path that is unstable, instead of relying on round-off to do it.
NUDGE = 1e-9


def _rot(base, angle_deg, scheme="ibvs", interaction=None, period=None, **stop):
    """Partitioned IBVS inverts L_xy at the desired view unless told (see the test below)."""
    sc = copy.deepcopy(base)
    sc.initial.theta_u_deg = [0.0, 0.0, float(angle_deg)]
    sc.initial.translation[0] += NUDGE
    sc.servo.scheme = S.scheme_kinds()[scheme]()
    sc.servo.interaction = interaction or ("desired" if scheme == "partitioned" else "current")
    if period is not None:
        sc.platform.period = period
    sc.stop.depth_limit_factor = 30.0
    for k, v in stop.items():
        setattr(sc.stop, k, v)
    return runner.run(scenario=sc)


@pytest.mark.parametrize("angle", [90.0, 150.0, 170.0])
def test_ibvs_retreat_follows_closed_form(_rotation, angle):
    """Chaumette 1998: with the current L, Z_max / Z* = 1 / cos(theta / 2).

    The closed form is the continuous-time one; the sampled loop retreats further by
    O(lambda T) (at 170 deg: 12.55 at lambda T = 0.02, 11.73 at 0.005, 11.58 at 0.002,
    against 11.47), so this runs at lambda T = 0.005 (T = 10 ms)."""
    r = _rot(_rotation, angle, period=0.01, max_steps=12000)
    assert r.summary["converged"], r.summary["message"]
    ratio = r.summary["max_depth"] / Z_STAR
    assert ratio == pytest.approx(1 / math.cos(math.radians(angle / 2)), rel=0.03)


def test_ibvs_at_180_degrees_fails_loudly(_rotation):
    r = _rot(_rotation, 180.0, max_steps=3000)
    assert not r.summary["converged"]
    assert r.status.failed and r.exit_code != 0
    assert r.summary["status"] in ("camera_ran_away", "not_converged")
    assert r.summary["max_depth"] > 5 * Z_STAR          # it was running away, and said so


def test_desired_matrix_advances_mean_matrix_rotates_in_place(_rotation):
    des = _rot(_rotation, 150.0, interaction="desired", max_steps=3000)
    assert des.summary["min_depth"] < 0.9 * Z_STAR and des.summary["max_depth"] <= Z_STAR * 1.001
    mean = _rot(_rotation, 150.0, interaction="mean", max_steps=3000)
    assert mean.summary["converged"]
    assert mean.summary["max_depth"] < 1.01 * Z_STAR and mean.summary["min_depth"] > 0.99 * Z_STAR


@pytest.mark.parametrize("scheme", ["partitioned", "hybrid25d"])
@pytest.mark.parametrize("angle", [90.0, 170.0, 180.0])
def test_partitioned_and_25d_converge_without_retreat(_rotation, scheme, angle):
    """Partitioned with L_xy at the desired view (see the next test), 2.5D with the
    centroid as reference point (a corner reference sweeps the other corners out of
    the image at 170 deg)."""
    r = _rot(_rotation, angle, scheme=scheme, max_steps=3000)
    assert r.summary["converged"], r.summary["message"]
    assert r.summary["max_depth"] < 1.01 * Z_STAR


def test_partitioned_with_current_matrix_is_unstable_near_180(_rotation):
    """With the paper's current L_xy the pure-rotation path at 170 deg is unstable: a
    1e-9 m offset of the start grows into an excursion that retreats by several % before
    converging (the same offset stays invisible with the desired L_xy, the test above)."""
    r = _rot(_rotation, 170.0, scheme="partitioned", interaction="current", max_steps=3000,
             depth_limit_factor=10.0)
    assert r.summary["converged"]
    assert r.summary["max_depth"] > 1.02 * Z_STAR


def test_pbvs_moves_the_camera_on_a_straight_line(four_points):
    four_points.servo.scheme = S.Pbvs(pose="truth")
    four_points.stop.error_threshold = None
    four_points.stop.pixel_error_threshold = 0.5
    four_points.stop.max_steps = 600
    r = runner.run(scenario=four_points)
    assert r.summary["converged"]
    p = np.column_stack([r.log["X_WC_x"], r.log["X_WC_y"], r.log["X_WC_z"]])
    chord = p[-1] - p[0]
    length = np.linalg.norm(chord)
    d = chord / length
    rel = p - p[0]
    deviation = np.linalg.norm(rel - np.outer(rel @ d, d), axis=1).max()
    assert deviation < 0.01 * length
    # PnP from the (exact) projected points gives the same run
    four_points.servo.scheme.pose = "pnp"
    r2 = runner.run(scenario=four_points)
    np.testing.assert_allclose(r2.log["X_WC_x"], r.log["X_WC_x"], atol=1e-5)


def test_pbvs_leaves_the_view_where_ibvs_does_not(tmp_path):
    sc = load_scenario(scenario_path("pbvs_leaves_view.yaml"))
    rows = {row["scheme"]: row for row in compare.compare(sc, ["ibvs", "pbvs"], str(tmp_path))}
    assert rows["pbvs"]["left_image"] and rows["pbvs"]["status"] == "feature_left_image"
    assert not rows["ibvs"]["left_image"] and rows["ibvs"]["status"] == "converged"
    assert rows["ibvs"]["min_border_distance_px"] > 0
    for f in ("comparison.md", "comparison.csv", "compare_image.png", "compare_camera.png",
              "compare_error.png", "ibvs/log.csv", "pbvs/summary.json"):
        assert (tmp_path / f).exists(), f


def test_compare_judges_every_scheme_by_one_pixel_threshold(tmp_path):
    """The four schemes' task errors have different units; compare judges them all by
    ||uv - uv*|| in the image: the scenario's task threshold 0.002 (normalised) times
    f = 800 px = 1.6 px, or --pixel-threshold.  A scheme converged iff it got there."""
    sc = load_scenario(scenario_path("ibvs_four_points.yaml"))
    rows = compare.compare(sc, ["ibvs", "pbvs", "hybrid25d", "partitioned"], str(tmp_path / "c"))
    for row in rows:
        assert (row["status"] == "converged") == (row["final_pixel_error_norm"] <= 1.6), row
    assert {r["scheme"] for r in rows if r["status"] == "converged"} == {"ibvs", "pbvs", "hybrid25d"}
    md = (tmp_path / "c" / "comparison.md").read_text()
    assert "||uv - uv*|| <= 1.6 px" in md and "stop.error_threshold" in md
    assert json.loads((tmp_path / "c" / "comparison.json").read_text())["criterion"].startswith("Every")
    strict = compare.compare(sc, ["ibvs", "pbvs"], pixel_threshold_px=0.5)
    assert [r["status"] for r in strict] == ["not_converged", "not_converged"]
    assert sc.stop.error_threshold == 0.002            # the caller's scenario is untouched


def test_25d_rotation_decays_exactly_and_tolerates_wrong_depth(_rotation):
    sc = copy.deepcopy(_rotation)
    sc.initial.translation = [0.15, -0.1, 1.0]          # ViSP's start, as ibvs_four_points
    sc.initial.theta_u_deg = [10.0, -10.0, 50.0]
    sc.servo.scheme = S.Hybrid25d()
    # a 60 deg vertical field of view: with Z*^ = 10 Z* the translation is 10x too fast
    # and overshoots, which the 33 deg of the f = 800 px camera does not contain
    sc.camera.fx = sc.camera.fy = 240 / math.tan(math.radians(30))
    r = runner.run(scenario=sc)
    assert r.summary["converged"]
    theta = np.linalg.norm(np.column_stack([r.log["e3"], r.log["e4"], r.log["e5"]]), axis=1)
    k = np.arange(100)
    np.testing.assert_allclose(theta[:100] / theta[0], (1 - 0.5 * 0.04) ** k, rtol=1e-6)
    for factor in (0.5, 3.0, 10.0):
        sc.servo.scheme.zstar_factor = factor
        sc.stop.max_steps = 3000
        rf = runner.run(scenario=sc)
        assert rf.summary["converged"], (factor, rf.summary["message"])
        thf = np.linalg.norm(np.column_stack([rf.log["e3"], rf.log["e4"], rf.log["e5"]]), axis=1)
        np.testing.assert_allclose(thf[:100] / thf[0], (1 - 0.5 * 0.04) ** k, rtol=1e-6)


def test_switching_records_the_scheme_and_switches_once(four_points):
    four_points.servo.scheme = S.Switching(far=S.Pbvs(pose="truth"), switch_below=0.1, switch_above=0.2)
    r = runner.run(scenario=four_points)
    used = r.log["scheme"]
    assert used[0] == 0 and used[-1] == 1                   # far scheme first, IBVS at the end
    assert np.count_nonzero(np.diff(used)) == 1             # hysteresis: no chattering
    k = int(np.argmax(used == 1))
    e_px = np.column_stack([r.log[f"e{i}"] for i in range(8)])   # not used: the far scheme's errors
    del e_px
    assert r.summary["converged"] or r.summary["final_pixel_error_norm"] < 2.0
    assert k > 0


def test_unknown_or_unfit_schemes_are_rejected(tmp_path, capsys):
    text = open(scenario_path("ibvs_four_points.yaml"), encoding="utf-8").read()
    with pytest.raises(ScenarioError, match="servo.scheme: unknown kind !Vbps"):
        parse_scenario(text.replace("scheme: !Ibvs {}", "scheme: !Vbps {}"))
    three = text.replace("  - [-0.1, 0.1, 0.0]\n", "")
    assert three != text
    with pytest.raises(ScenarioError, match="hybrid25d needs at least 4 points"):
        parse_scenario(three.replace("scheme: !Ibvs {}", "scheme: !Hybrid25d {}"))
    pixels = open(scenario_path("ibvs_pixels.yaml"), encoding="utf-8").read()
    with pytest.raises(ScenarioError, match="needs the desired pose"):
        parse_scenario(pixels.replace("scheme: !Ibvs {}", "scheme: !Pbvs {}"))
    assert cli.main(["compare", scenario_path("ibvs_four_points.yaml"), "--schemes", "ibvs,xyz"]) == 2
    assert "unknown scheme" in capsys.readouterr().err


def test_cli_set_override(tmp_path):
    code = cli.main(["run", scenario_path("rotation_about_optical_axis.yaml"), "--no-plots",
                     "--set", "initial.theta_u_deg=[0, 0, 30]", "--set", "servo.scheme=!Partitioned {}",
                     "--out", str(tmp_path)])
    assert code == 0
    with pytest.raises(ScenarioError, match="perod"):
        load_scenario(scenario_path("ibvs_four_points.yaml"), overrides=["perod=1"])
    with pytest.raises(ScenarioError, match="platform.perod"):
        load_scenario(scenario_path("ibvs_four_points.yaml"), overrides=["platform.perod=1"])
