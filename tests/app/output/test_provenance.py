"""Every run folder is enough to re-run and to cite (drake_vs.app.output.provenance, scenario.yaml)."""
import datetime
import json
import os
import pathlib
import shutil
import subprocess
import sys
import zipfile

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
    assert v["git_source"] in ("checkout", "build", "unknown") and {"git_commit", "git_dirty"} <= v.keys()
    assert p["command"] == ["drake-vs", *argv]
    started = datetime.datetime.fromisoformat(p["started_utc"])
    assert abs((datetime.datetime.now(datetime.timezone.utc) - started).total_seconds()) < 600
    assert p["wall_time_s"] > 0 and p["simulated_time_s"] == pytest.approx(299 * 0.04)
    assert p["real_time_factor"] == pytest.approx(p["simulated_time_s"] / p["wall_time_s"])


def test_seeds_are_found_by_their_key_path():
    sc = load_scenario(scenario_path("eye_in_hand_ibvs.yaml"), overrides=["platform.sensor.noise_seed=7"])
    assert provenance.seeds(sc) == {"platform.sensor.noise_seed": 7}


def test_git_commit_is_reported_from_a_checkout():
    provenance.source_identity.cache_clear()       # (cached per process)
    commit = provenance.git_commit()
    root = pathlib.Path(drake_vs.__file__).parents[1]
    head = subprocess.run(["git", "-C", str(root), "rev-parse", "--short=12", "HEAD"], capture_output=True,
                          text=True)
    if head.returncode != 0:
        assert commit is None                       # an installed copy without history
    else:
        dirty = subprocess.run(["git", "-C", str(root), "status", "--porcelain", "--untracked-files=no"],
                               capture_output=True, text=True).stdout.strip() != ""
        assert commit == head.stdout.strip() + ("-dirty" if dirty else "")
        v = provenance.versions()
        assert (v["git_commit"], v["git_dirty"], v["git_source"]) == (head.stdout.strip(), dirty, "checkout")
        assert provenance.version() == f"{drake_vs.__version__} (git {commit})"


def _git(where, *args):
    subprocess.run(["git", "-C", str(where), "-c", "user.name=t", "-c", "user.email=t@t", *args],
                   check=True, capture_output=True, text=True, timeout=60)
    return subprocess.run(["git", "-C", str(where), "rev-parse", "--short=12", "HEAD"],
                          capture_output=True, text=True, check=True).stdout.strip()


def _wheel(clone, out):
    """Build a wheel of ``clone`` as ``pip install .`` does (in the tree, no isolation)."""
    subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-q",
                    "-w", str(out), str(clone)], check=True, capture_output=True, text=True, timeout=600)
    (wheel,) = out.glob("drake_vs-*.whl")
    return wheel


def _installed(where):
    """The ``--version`` line and ``versions()`` of the copy installed in ``where``, run from
    another folder."""
    code = ("import json; from drake_vs.app.output import provenance as p; import drake_vs; "
            "print(drake_vs.__file__); print(json.dumps(p.versions()))")
    env = {**os.environ, "PYTHONPATH": str(where)}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env,
                         cwd=str(where.parent), timeout=120, check=True).stdout.splitlines()
    assert out[0].startswith(str(where))            # the installed copy, not the checkout
    line = subprocess.run([sys.executable, "-m", "drake_vs.app.cli", "--version"], capture_output=True,
                          text=True, env=env, cwd=str(where.parent), timeout=120, check=True).stdout
    return line.strip(), json.loads(out[1])


@pytest.mark.slow
def test_a_plain_install_carries_the_commit_it_was_built_from(tmp_path):
    """setup.py's build_py writes {commit, dirty} into the wheel; an installed copy (no checkout)
    reports it, and says "unknown" without it."""
    root = pathlib.Path(drake_vs.__file__).parents[1]
    clone = tmp_path / "clone"
    subprocess.run(["git", "clone", "-q", str(root), str(clone)], check=True, timeout=120)
    # the clone as this work tree is (its changes to tracked files and setup.py), committed
    changed = subprocess.run(["git", "-C", str(root), "ls-files", "--modified"], capture_output=True,
                             text=True, check=True).stdout.split()
    for name in {*changed, "setup.py"}:
        if (root / name).is_file():
            shutil.copy(root / name, clone / name)
    _git(clone, "add", "-A")
    clean = _git(clone, "commit", "-q", "--allow-empty", "-m", "as in the work tree")
    wheel = _wheel(clone, tmp_path / "clean")
    info = json.loads(zipfile.ZipFile(wheel).read("drake_vs/_build_info.json"))
    assert info == {"commit": clean, "dirty": False}
    zipfile.ZipFile(wheel).extractall(tmp_path / "site")      # a pure wheel's install
    line, v = _installed(tmp_path / "site")
    assert line == f"drake-vs {drake_vs.__version__} (git {clean})"
    assert (v["git_commit"], v["git_dirty"], v["git_source"]) == (clean, False, "build")

    (clone / "README.md").write_text((clone / "README.md").read_text() + "\nchanged\n")
    dirty = _wheel(clone, tmp_path / "dirty")
    assert json.loads(zipfile.ZipFile(dirty).read("drake_vs/_build_info.json")) == {"commit": clean,
                                                                                       "dirty": True}
    assert not (clone / "drake_vs" / "_build_info.json").exists()       # nothing written into the sources

    (tmp_path / "site" / "drake_vs" / "_build_info.json").unlink()      # a copy that cannot say
    line, v = _installed(tmp_path / "site")
    assert line == f"drake-vs {drake_vs.__version__} (git commit unknown)"
    assert (v["git_commit"], v["git_dirty"], v["git_source"]) == ("unknown", None, "unknown")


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
