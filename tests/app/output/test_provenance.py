"""Every run folder is enough to re-run and to cite (drake_vs.app.output.provenance, scenario.yaml)."""
import datetime
import json
import subprocess
import sys

import cv2
import numpy as np
import pytest
from importlib import metadata

import drake_vs
from drake_vs.app import cli
from drake_vs.app.output import provenance
from drake_vs.app.scenario import load_scenario
from support import scenario_path


def _summary(folder):
    return json.loads((folder / "summary.json").read_text())


def test_version_flag():
    out = subprocess.run([sys.executable, "-m", "drake_vs.app.cli", "--version"], capture_output=True,
                         text=True, timeout=120)
    assert out.returncode == 0 and out.stdout.startswith(f"drake-vs {drake_vs.__version__}"), out


def test_summary_cites_versions_command_seeds_and_timing(tmp_path):
    argv = ["run", scenario_path("ibvs_four_points.yaml"), "--out", str(tmp_path / "r"), "--no-plots",
            "--set", "servo.gain.value=0.7"]
    assert cli.main(argv) in (0, 1)
    p = _summary(tmp_path / "r")["provenance"]
    v = p["versions"]
    assert v["drake_vs"] == drake_vs.__version__ and v["drake"] == metadata.version("drake")
    assert v["numpy"] == np.__version__ and v["opencv"] == cv2.__version__
    assert v["python"] == ".".join(map(str, sys.version_info[:3]))
    assert p["command"] == ["drake-vs", *argv]
    started = datetime.datetime.fromisoformat(p["started_utc"])
    assert abs((datetime.datetime.now(datetime.timezone.utc) - started).total_seconds()) < 600
    assert p["wall_time_s"] > 0 and p["simulated_time_s"] == pytest.approx(299 * 0.04)
    assert p["real_time_factor"] == pytest.approx(p["simulated_time_s"] / p["wall_time_s"])


def test_seeds_are_found_by_their_key_path():
    sc = load_scenario(scenario_path("eye_in_hand_ibvs.yaml"), overrides=["platform.sensor.noise_seed=7"])
    assert provenance.seeds(sc) == {"platform.sensor.noise_seed": 7}


def test_git_commit_is_reported_from_a_checkout():
    provenance.git_commit.cache_clear()           # (cached per process)
    commit = provenance.git_commit()
    head = subprocess.run(["git", "-C", str(__import__("pathlib").Path(drake_vs.__file__).parents[1]),
                           "rev-parse", "--short=12", "HEAD"], capture_output=True, text=True)
    if head.returncode != 0:
        assert commit is None                       # an installed copy without history
    else:
        assert commit.split("-")[0] == head.stdout.strip()


def _rerun_gives_the_same_log(tmp_path, scenario, overrides):
    first, again = tmp_path / "first", tmp_path / "again"
    argv = ["run", scenario_path(scenario), "--out", str(first), "--no-plots"]
    for o in overrides:
        argv += ["--set", o]
    code = cli.main(argv)
    as_run = first / "scenario.yaml"
    text = as_run.read_text()
    assert text.startswith("# The scenario as run") and "drake-vs run" in text
    assert cli.main(["run", str(as_run), "--out", str(again), "--no-plots"]) == code
    assert (first / "log.csv").read_bytes() == (again / "log.csv").read_bytes()
    # defaults filled in, the override applied
    return load_scenario(str(as_run))


def test_scenario_as_run_repeats_a_free_flying_run(tmp_path):
    sc = _rerun_gives_the_same_log(tmp_path, "moving_target.yaml",
                                   ["servo.feedforward=!EstimatedFeedforward {}", "stop.max_steps=120"])
    assert sc.stop.max_steps == 120 and type(sc.servo.feedforward).__name__ == "EstimatedFeedforward"
    assert "wall_time_limit: 3600.0" in (tmp_path / "first" / "scenario.yaml").read_text()


@pytest.mark.slow
def test_scenario_as_run_repeats_a_robot_run(tmp_path):
    sc = _rerun_gives_the_same_log(tmp_path, "eye_in_hand_ibvs.yaml",
                                   ["platform.meshcat=false", "stop.max_steps=90",
                                    "platform.sensor.corner_noise=0.5"])
    assert sc.platform.sensor.corner_noise == 0.5
