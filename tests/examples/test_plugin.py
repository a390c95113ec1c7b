"""The worked plugin (examples/plugin: the polar image-point feature ``!PolarPoint``) installed
from its own distribution into a folder of the test's: its tag is valid in a scenario through
the ``drake_vs.features`` entry point, and the feature runs through ``drake-vs run``,
``compare`` and ``campaign`` and the report like a built-in one; the run folder's
scenario.yaml records the plugin, repeats the run, and without the plugin is refused naming it."""
import json
import os
import pathlib
import subprocess
import sys

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]
PLUGIN = ROOT / "examples" / "plugin"
SCENARIO = PLUGIN / "polar_square.yaml"
DRAKE_VS = pathlib.Path(sys.executable).parent / "drake-vs"

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def site(tmp_path_factory):
    """A folder with the plugin installed (pip, from examples/plugin: what a user's
    ``pip install`` of their own package does, without touching the test environment)."""
    target = tmp_path_factory.mktemp("site")
    subprocess.run([sys.executable, "-m", "pip", "install", "-q", "--no-deps", "--target", str(target),
                    str(PLUGIN)], check=True, capture_output=True)
    assert (target / "drake_vs_polar").is_dir()
    return target


def drake_vs(args, site=None, cwd=None):
    env = dict(os.environ)
    env.pop("PYTHONPATH", None)
    if site is not None:
        env["PYTHONPATH"] = str(site)
    return subprocess.run([str(DRAKE_VS), *map(str, args)], capture_output=True, text=True, env=env,
                          cwd=cwd or ROOT, timeout=600)


def test_the_plugins_interaction_matrix_matches_finite_differences(site):
    env = dict(os.environ, PYTHONPATH=str(site))
    done = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider",
                           str(PLUGIN / "tests")], capture_output=True, text=True, env=env, cwd=PLUGIN)
    assert done.returncode == 0, done.stdout + done.stderr
    assert "7 passed" in done.stdout


def test_a_plugin_feature_runs_like_a_built_in_and_the_run_repeats(site, tmp_path):
    out = tmp_path / "run"
    done = drake_vs(["run", SCENARIO, "--out", out, "--quiet"], site)
    assert done.returncode == 0, done.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "converged" and summary["task_rank_min"] == 6
    assert summary["final_pixel_error_norm"] <= 0.5
    report = (out / "report.html").read_text()
    assert "polar_square" in report and "error.png" in report and (out / "error.png").exists()
    as_run = (out / "scenario.yaml").read_text()
    assert "plugins: [drake-vs-polar==0.1.0]" in as_run and "!PolarPoint" in as_run
    again = drake_vs(["run", out / "scenario.yaml", "--out", tmp_path / "again", "--quiet"], site)
    assert again.returncode == 0, again.stderr
    assert (tmp_path / "again" / "log.csv").read_bytes() == (out / "log.csv").read_bytes()
    # without the plugin: refused before anything runs, naming what is missing
    missing = drake_vs(["run", out / "scenario.yaml", "--out", tmp_path / "missing"])
    assert missing.returncode == 2 and "Traceback" not in missing.stderr
    assert "plugins[0]: drake-vs-polar is not installed" in missing.stderr
    unknown = drake_vs(["run", SCENARIO, "--out", tmp_path / "missing"])
    assert unknown.returncode == 2 and "unknown kind !PolarPoint" in unknown.stderr
    assert "no drake-vs plugin is installed" in unknown.stderr


def test_a_plugin_blocks_range_is_checked_at_load_time_naming_its_key(site, tmp_path):
    done = drake_vs(["run", SCENARIO, "--out", tmp_path / "x", "--set",
                     "servo.scheme.features=[!PolarPoint {point: [500, 0, 0]}]"], site)
    assert done.returncode == 2 and "Traceback" not in done.stderr
    assert "servo.scheme.features[0].point[0]: must be in [-100, 100], got 500" in done.stderr
    done = drake_vs(["run", SCENARIO, "--out", tmp_path / "x", "--set",
                     "servo.scheme.features=[!PolarPoint {point: [0.1, 0.0]}]"], site)
    assert done.returncode == 2 and "servo.scheme.features[0].point: a 3-vector" in done.stderr


def test_a_plugin_feature_in_analyze_compare_and_a_campaign(site, tmp_path):
    done = drake_vs(["analyze", SCENARIO], site)
    assert done.returncode == 0 and "sampled-loop eigenvalues" in done.stdout, done.stderr
    done = drake_vs(["compare", SCENARIO, "--schemes", "features,ibvs", "--out", tmp_path / "cmp", "--quiet"],
                    site)
    assert done.returncode == 0, done.stderr
    table = (tmp_path / "cmp" / "comparison.csv").read_text()
    assert table.count("converged") >= 2, table
    campaign = tmp_path / "polar_campaign.yaml"
    campaign.write_text(f"""
name: polar
scenario: {SCENARIO}
master_seed: 1
parameters:
  initial.theta_u_deg[2]: !Grid {{start: 0, stop: 30, num: 2}}
metrics: [status, steps_to_threshold, final_pixel_error_norm]
""")
    done = drake_vs(["campaign", campaign, "--out", tmp_path / "camp", "--workers", "1", "--quiet"], site)
    assert done.returncode == 0, done.stdout + done.stderr
    assert "converged" in (tmp_path / "camp").joinpath("summary.json").read_text()
