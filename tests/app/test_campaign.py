"""Campaign files and ``drake-vs campaign``: run parameters derived from the master seed and
the run index only; bad input refused before any work; identical rows with 1 and 2 workers,
across a resume, and through a separate scheduler with two worker processes."""
import os
import shutil
import subprocess
import sys
import time
import types

import numpy as np
import pytest

from drake_vs.app import campaign
from drake_vs.app.campaign_schema import Grid, parse_campaign
from drake_vs.app.scenario import ScenarioError

from support import scenario_path

FOUR = scenario_path("ibvs_four_points.yaml")
SMALL = f"""
name: small
scenario: {FOUR}
set: ["stop.error_threshold=null", "stop.pixel_error_threshold=1.0", "stop.max_steps=200"]
master_seed: 7
repeats: 2
parameters:
  initial.theta_u_deg[2]: !Grid {{start: 0, stop: 90, num: 2}}
  servo.scheme: !Grid {{values: ["!Ibvs {{}}", "!Partitioned {{}}"]}}
  servo.gain.value: !Uniform {{low: 0.5, high: 2.0}}
  platform.feature_noise_px: !Normal {{mean: 0.2, std: 0.1, low: 0.0}}
seed_keys: [platform.noise_seed]
metrics: [status, steps_to_threshold, final_pixel_error_norm, final_position_error, max_retreat]
batch_size: 3
"""


def _campaign(text=SMALL, tmp_path=None):
    return parse_campaign(text, str(tmp_path or "."), source="small.yaml")


def test_runs_are_the_grid_product_in_file_order_with_repeats():
    c = _campaign()
    assert (c.n_cells, c.repeats, c.n_runs) == (4, 2, 8)
    cells = [c.run_parameters(i) for i in range(c.n_runs)]
    grid = [(v["initial.theta_u_deg[2]"], v["servo.scheme"]) for _, v, _ in cells]
    assert grid == [(0.0, "!Ibvs {}")] * 2 + [(0.0, "!Partitioned {}")] * 2 + \
                   [(90.0, "!Ibvs {}")] * 2 + [(90.0, "!Partitioned {}")] * 2
    assert [cell for cell, _, _ in cells] == [0, 0, 1, 1, 2, 2, 3, 3]


def test_a_runs_values_depend_on_the_master_seed_and_its_index_only():
    c = _campaign()
    _, v3, seed3 = c.run_parameters(3)
    rng = np.random.default_rng(np.random.SeedSequence(7, spawn_key=(3,)))
    assert v3["servo.gain.value"] == rng.uniform(0.5, 2.0)
    assert v3["platform.feature_noise_px"] == max(0.0, rng.normal(0.2, 0.1))
    assert seed3 == int(np.random.SeedSequence(7, spawn_key=(3,)).generate_state(1)[0])
    # asked in any order, the same; another master seed, other values
    forward = [c.run_parameters(i) for i in range(c.n_runs)]
    fresh = _campaign()
    assert [fresh.run_parameters(i) for i in reversed(range(c.n_runs))] == forward[::-1]
    other = _campaign(SMALL.replace("master_seed: 7", "master_seed: 8"))
    assert other.run_parameters(3)[1]["servo.gain.value"] != v3["servo.gain.value"]
    # each run's --set items: fixed ones, then the parameters, then the seed keys
    items = c.overrides(v3, seed3)
    assert items[:3] == ["stop.error_threshold=null", "stop.pixel_error_threshold=1.0", "stop.max_steps=200"]
    assert items[-1] == f"platform.noise_seed={seed3}"


def test_grid_from_start_stop_num_includes_both_ends():
    d = _campaign().parameters["initial.theta_u_deg[2]"]
    assert d == Grid((0.0, 90.0))


@pytest.mark.parametrize("edit, words", [
    (("initial.theta_u_deg[2]: !Grid", "initial.theta_u_dg[2]: !Grid"), "initial.theta_u_dg"),
    (("servo.gain.value:", "servo.gain.valu:"), "servo.gain.valu"),
    (("num: 2", "num: 0"), "zero points"),
    (("{values: [\"!Ibvs {}\", \"!Partitioned {}\"]}", "{values: []}"), "zero points"),
    (("{low: 0.5, high: 2.0}", "{low: 2.0, high: 0.5}"), "low must be below high"),
    (("std: 0.1", "std: -0.1"), "std: must be positive"),
    (("!Uniform", "!Beta"), "unknown distribution !Beta"),
    (("repeats: 2", "repeats: 0"), "repeats"),
    (("batch_size: 3", "batch_size: 3\nworkers: 2"), "workers: unknown key"),
    (("metrics: [status,", "metrics: [statuss,"), "unknown metric 'statuss'"),
    (("{low: 0.5, high: 2.0}", "{low: -3.0, high: 2.0}"), "servo.gain.value = -3.0: the scenario refuses it"),
])
def test_bad_campaigns_are_refused_naming_the_key(edit, words):
    old, new = edit
    assert old in SMALL
    with pytest.raises(ScenarioError, match=words.replace("[", r"\[").replace("!", "!")):
        _campaign(SMALL.replace(old, new))


def _args(path, out, **kw):
    d = dict(campaign=str(path), out=str(out), workers=1, scheduler=None, resume=False, quiet=True)
    d.update(kw)
    return types.SimpleNamespace(**d)


def test_unreachable_scheduler_is_refused_before_any_work(tmp_path, monkeypatch, capsys):
    path = tmp_path / "small.yaml"
    path.write_text(SMALL)
    monkeypatch.setattr(campaign, "CONNECT_TIMEOUT", 1.0)
    code = campaign.cmd(_args(path, tmp_path / "out", workers=None, scheduler="tcp://127.0.0.1:9"))
    assert code == 2
    assert "--scheduler tcp://127.0.0.1:9: cannot connect" in capsys.readouterr().err
    assert not any((tmp_path / "out" / "parts").glob("*.parquet"))


def _rows(out):
    df = campaign.read_rows(str(out))
    return df.drop(columns=["wall_time_s"])


@pytest.mark.slow
def test_same_rows_with_one_and_two_workers_and_across_a_resume(tmp_path):
    path = tmp_path / "small.yaml"
    path.write_text(SMALL)
    assert campaign.cmd(_args(path, tmp_path / "one", workers=1)) == 0
    assert campaign.cmd(_args(path, tmp_path / "two", workers=2)) == 0
    one, two = _rows(tmp_path / "one"), _rows(tmp_path / "two")
    assert len(one) == 8 and list(one["run"]) == list(range(8))
    assert one.equals(two)
    # the runs are real: IBVS from 0 deg converges, statuses come from the simulation
    assert (one["status"][:2] == "converged").all()
    # interrupted after some batches: drop a part, resume, the same rows again
    parts = sorted((tmp_path / "one" / "parts").glob("*.parquet"))
    assert len(parts) == 3                       # batches of 3: runs 0-2, 3-5, 6-7
    shutil.copytree(tmp_path / "one", tmp_path / "resumed")
    os.remove(tmp_path / "resumed" / "parts" / parts[1].name)
    os.remove(tmp_path / "resumed" / "results.parquet")
    assert campaign.cmd(_args(path, tmp_path / "resumed", workers=2)) == 2      # needs --resume
    assert campaign.cmd(_args(path, tmp_path / "resumed", workers=2, resume=True)) == 0
    assert _rows(tmp_path / "resumed").equals(one)
    # a different campaign is not resumed into that folder
    path.write_text(SMALL.replace("master_seed: 7", "master_seed: 9"))
    assert campaign.cmd(_args(path, tmp_path / "resumed", resume=True)) == 2


@pytest.mark.slow
def test_a_separate_scheduler_and_two_worker_processes(tmp_path):
    """The --scheduler path: `dask scheduler` and two `dask worker` processes on loopback."""
    path = tmp_path / "small.yaml"
    path.write_text(SMALL)
    dask = os.path.join(os.path.dirname(sys.executable), "dask")
    port = 30000 + os.getpid() % 20000
    address = f"tcp://127.0.0.1:{port}"
    procs = [subprocess.Popen([dask, "scheduler", "--host", "127.0.0.1", "--port", str(port),
                               "--dashboard-address", ":0"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)]
    try:
        time.sleep(2.0)
        for _ in range(2):
            procs.append(subprocess.Popen([dask, "worker", address, "--nthreads", "1", "--nworkers", "1"],
                                          stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
        time.sleep(3.0)
        assert campaign.cmd(_args(path, tmp_path / "cluster", workers=None, scheduler=address)) == 0
        assert campaign.cmd(_args(path, tmp_path / "local", workers=1)) == 0
        assert _rows(tmp_path / "cluster").equals(_rows(tmp_path / "local"))
    finally:
        for p in procs[::-1]:
            p.terminate()
        for p in procs:
            p.wait(timeout=30)
