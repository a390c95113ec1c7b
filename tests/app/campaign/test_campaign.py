"""Campaign files and ``drake-vs campaign``: run parameters derived from the master seed and
the run index only; bad input refused before any work; identical rows with 1 and 2 workers,
across a resume, and through a separate scheduler with two worker processes."""
import dataclasses
import os
import shutil
import subprocess
import sys
import time
import types

import numpy as np
import pytest

from drake_vs.app.campaign import command as campaign
from drake_vs.app.campaign.schema import Grid, parse_campaign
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
    d = dict(campaign=str(path), out=str(out), workers=1, scheduler=None, resume=False, quiet=True,
             no_plots=False, dry_run=False)
    d.update(kw)
    return types.SimpleNamespace(**d)


def test_unreachable_scheduler_is_refused_before_any_work(tmp_path, monkeypatch, capsys):
    path = tmp_path / "small.yaml"
    path.write_text(SMALL)
    monkeypatch.setattr(campaign, "CONNECT_TIMEOUT", 1.0)
    code = campaign.cmd(_args(path, tmp_path / "out", workers=None, scheduler="tcp://127.0.0.1:9"))
    assert code == 2
    assert "--scheduler tcp://127.0.0.1:9: cannot connect" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()                # nothing written: a plain rerun works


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
    assert all((tmp_path / "one" / f).stat().st_size > 10_000
               for f in ("convergence_time.png", "sensitivity.png"))
    assert not (tmp_path / "one" / "domain.png").exists()       # one numeric grid only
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


@pytest.mark.slow
def test_a_worker_killed_mid_campaign_every_run_exactly_once(tmp_path):
    """SIGKILL one of two worker processes after the first batch arrives: dask reschedules
    its batches (the nanny restarts it) and every run is in the results once."""
    import signal

    from drake_vs.app.campaign.schema import load_campaign
    path = tmp_path / "small.yaml"
    path.write_text(SMALL.replace("repeats: 2", "repeats: 4").replace("batch_size: 3", "batch_size: 1"))
    c = load_campaign(str(path))
    client, cluster = campaign.connect(2, None)
    killed = []
    try:
        pids = client.run(os.getpid)                      # worker address -> its process id

        def progress(done, total, failed):
            if done >= 1 and not killed:
                victim = sorted(pids.values())[0]
                os.kill(victim, signal.SIGKILL)
                killed.append(victim)
        campaign.run_campaign(c, str(tmp_path / "out"), client=client, campaign_dir=str(tmp_path),
                              source=str(path), progress=progress)
        after = client.run(os.getpid)
    finally:
        client.close()
        cluster.close()
    assert killed and killed[0] not in after.values()     # the process really died
    rows = campaign.read_rows(str(tmp_path / "out"))
    assert sorted(rows["run"]) == list(range(c.n_runs))   # every run, once
    import pandas as pd
    whole = pd.read_parquet(tmp_path / "out" / "results.parquet")
    assert len(whole) == c.n_runs and whole["run"].is_unique
    parts = [pd.read_parquet(f) for f in (tmp_path / "out" / "parts").glob("*.parquet")]
    assert sum(len(p) for p in parts) == c.n_runs         # no batch written twice


def test_domain_rates_are_the_converged_share_per_cell_one_panel_per_other_grid(tmp_path):
    import pandas as pd

    from drake_vs.app.campaign import plots as campaign_plots
    text = SMALL.replace("servo.gain.value: !Uniform {low: 0.5, high: 2.0}",
                         "initial.translation[0]: !Grid {start: -0.1, stop: 0.1, num: 3}")
    c = _campaign(text)
    rows = []
    for i in range(c.n_runs):
        cell, v, seed = c.run_parameters(i)
        x = v["initial.translation[0]"]
        # converged: the left column always, the right column only for the first repeat
        status = "converged" if x < 0 or (x > 0 and i % 2 == 0) else "not_converged"
        rows.append({"run": i, "cell": cell, "status": status, "steps_to_threshold": 10.0 + i,
                     **{f"param:{k}": c.column_value(k, val) for k, val in v.items()}})
    df = pd.DataFrame(rows)
    xk, yk, xs, ys, panels = campaign_plots.domain_rates(c, df)
    assert (xk, yk) == ("initial.theta_u_deg[2]", "initial.translation[0]")
    assert list(xs) == [0.0, 90.0] and list(ys) == [-0.1, 0.0, 0.1]
    assert [label for label, _ in panels] == ["!Ibvs {}", "!Partitioned {}"]
    for _, rate in panels:
        np.testing.assert_array_equal(rate, [[1, 1], [0, 0], [0.5, 0.5]])
    files = campaign_plots.write_plots(c, df, str(tmp_path), period=0.04)
    assert [os.path.basename(f) for f in files] == list(campaign_plots.PLOT_FILES)
    assert all(os.path.getsize(f) > 10_000 for f in files)


def test_dry_run_checks_the_file_and_writes_nothing(tmp_path, capsys):
    path = tmp_path / "small.yaml"
    path.write_text(SMALL)
    assert campaign.cmd(_args(path, tmp_path / "out", dry_run=True)) == 0
    assert "8 runs (4 cells x 2)" in capsys.readouterr().out
    assert not (tmp_path / "out").exists()
    path.write_text(SMALL.replace("num: 2", "num: 0"))           # still refused, exit 2
    assert campaign.cmd(_args(path, tmp_path / "out", dry_run=True)) == 2
    assert "zero points" in capsys.readouterr().err


FAST_ONLY = f"""
name: fast
scenario: {FOUR}
set: ["stop.max_steps=400"]
parameters:
  initial.theta_u_deg[2]: !Grid {{values: [0.0, 30.0]}}
"""


def test_default_metrics_keep_the_fast_path_and_every_row_has_status_and_message():
    c = _campaign(FAST_ONLY)
    assert campaign.plan(c).why is None          # no metrics: key: still the fast path
    c = _campaign(FAST_ONLY + "metrics: [final_pixel_error_norm]\n")
    rows = campaign.run_batch(c.text, c.scenario_text, ".", "fast.yaml", [0, 1])
    assert all(r["status"] == "converged" and "fast path" in r["message"] for r in rows)
    # asking for a metric only the diagram gives sends the campaign to the diagram
    c = _campaign(FAST_ONLY + "metrics: [max_condition_number]\n")
    assert campaign.plan(c).why == "a metric only the diagram gives"


def test_truncating_pseudo_inverse_is_not_the_fast_path():
    c = _campaign(FAST_ONLY.replace('set: ["stop.max_steps=400"]', 'set: ["stop.max_steps=400", "servo.inverse.rcond=0.5"]'))
    assert "rcond" in campaign.plan(c).why


def test_the_base_start_is_not_checked_for_the_fast_path():
    text = FAST_ONLY.replace('set: ["stop.max_steps=400"]', 'set: ["initial.translation=[2.0, 0.0, 1.0]"]')
    text = text.replace("initial.theta_u_deg[2]: !Grid {values: [0.0, 30.0]}",
                        "initial.translation[0]: !Grid {values: [0.0, 0.05]}")
    assert campaign.plan(_campaign(text)).why is None


def test_a_grid_mixing_numbers_and_text_is_one_text_column():
    c = _campaign(FAST_ONLY + "  servo.continuity_mu: !Grid {values: [0.5, \"null\"]}\n")
    assert [c.column_value("servo.continuity_mu", v) for v in (0.5, "null")] == ["0.5", "null"]
    assert c.column_value("initial.theta_u_deg[2]", 30.0) == 30.0


def test_normal_draws_and_seed_keys_are_tried_at_load_time():
    # the mean of a noise draw needs stop.error_threshold: null: refused before any run
    with pytest.raises(ScenarioError, match="platform.feature_noise_px"):
        _campaign(FAST_ONLY + "  platform.feature_noise_px: !Normal {mean: 0.5, std: 0.3, low: 0.0}\n")
    no_parameters = FAST_ONLY.split("parameters:")[0] + "repeats: 3\n"
    with pytest.raises(ScenarioError, match="seed_keys: platform.noise_sed"):
        _campaign(no_parameters + "seed_keys: [platform.noise_sed]\n")


def test_resume_refuses_a_changed_base_scenario_and_a_folder_without_campaign_file(tmp_path):
    c = _campaign(FAST_ONLY)
    out = tmp_path / "out"
    campaign.prepare_out(c, str(out), resume=False)
    assert (out / "scenario.yaml").read_text() == c.scenario_text
    campaign.check_out(c, str(out), resume=True)                  # the same: accepted
    changed = dataclasses.replace(c, scenario_text=c.scenario_text + "\n# edited\n")
    with pytest.raises(campaign.CampaignError, match="base scenario differs"):
        campaign.check_out(changed, str(out), resume=True)
    (out / "parts" / "runs-000000000-1.parquet").write_bytes(b"")
    os.remove(out / "campaign.yaml")
    with pytest.raises(campaign.CampaignError, match="campaign.yaml is missing"):
        campaign.check_out(c, str(out), resume=True)


def test_summary_cells_hold_numbers_not_text():
    from drake_vs.app.campaign.summary import _plain
    assert _plain(np.int64(5)) == 5 and isinstance(_plain(np.int64(5)), int)
    assert _plain(np.float64(0.5)) == 0.5 and _plain("IBVS") == "IBVS"


def test_a_worker_runs_learned_networks_on_one_thread(monkeypatch):
    """run_batch caps every learned network's torch threads at one (a worker per core),
    whatever its scenario asks; the cap ends with the batch."""
    from drake_vs.perception import learned_threads
    seen = []
    monkeypatch.setattr(campaign, "run_one", lambda *a: seen.append(learned_threads.effective(8)) or {})
    c = _campaign(FAST_ONLY + "metrics: [max_condition_number]\n")          # the diagram's path
    campaign.run_batch(c.text, c.scenario_text, ".", "fast.yaml", [0, 1])
    assert seen == [campaign.WORKER_THREADS] * 2 == [1, 1]
    assert learned_threads.effective(8) == 8


@pytest.mark.slow
def test_constrained_laws_run_on_the_diagram_path(tmp_path):
    # !QpServo and !PredictiveServo in a campaign: the batch fast path refuses them (its
    # stepper is plain point IBVS), the diagram path runs them and the rows hold their figures
    text = f"""
name: constrained
scenario: {scenario_path("qp_pbvs_leaves_view.yaml")}
set: ["stop.max_steps=60", "stop.stop_at_threshold=false"]
master_seed: 3
parameters:
  servo.scheme: !Grid {{values: ["!QpServo {{scheme: !Pbvs {{form: cdtc, pose: pnp}}, margin_px: 20}}",
                                 "!PredictiveServo {{scheme: !Pbvs {{form: cdtc, pose: pnp}}, margin_px: 20, horizon: 3}}"]}}
metrics: [status, min_border_distance_px, final_pixel_error_norm]
"""
    c = parse_campaign(text, str(tmp_path), source="constrained.yaml")
    assert campaign.plan(c).why == "the scheme is not !Ibvs"
    path = tmp_path / "constrained.yaml"
    path.write_text(text)
    assert campaign.cmd(_args(path, tmp_path / "out", workers=1, no_plots=True)) == 0
    rows = _rows(tmp_path / "out")
    assert len(rows) == 2 and (rows["min_border_distance_px"] >= 20.0 - 0.5).all()
