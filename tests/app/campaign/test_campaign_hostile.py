"""``drake-vs campaign`` under hostile input and faults (issue 23, items 1, 2, 3, 8, 9, 11, 12):
each case runs the command line (``cli.main``), checks its exit code (never 6), that the
message names the flag, key or path, that no traceback is printed, and that what was
written before is intact.  The batches run in this process (:class:`InlineClient`) unless a
case is about dask itself."""
import errno
import http.server
import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import threading
import time
import types

import pytest

from drake_vs.app import cli
from drake_vs.app.campaign import command as campaign
from drake_vs.app.output.folder import MARKER

from support import scenario_path

FOUR = scenario_path("ibvs_four_points.yaml")
#: 30 runs of the fast path in 3 batches of 10; the gain is drawn per run (rows depend on the seed)
THIRTY = f"""
name: thirty
scenario: {FOUR}
set: ["stop.max_steps=150"]
master_seed: 3
repeats: 15
parameters:
  initial.theta_u_deg[2]: !Grid {{values: [0.0, 30.0]}}
  servo.gain.value: !Uniform {{low: 0.5, high: 2.0}}
batch_size: 10
"""
WALL = 60.0        # s: a case still running after this has hung


class _Future:
    def __init__(self, compute, error):
        self.compute, self.error = compute, error

    def result(self):
        if self.error is not None:
            raise self.error
        return self.compute()

    def release(self):
        pass


class InlineClient:
    """A dask client stand-in: each batch runs in this process when its result is asked;
    ``fail``: {batch number: exception raised instead}."""
    dashboard_link = "(inline)"

    def __init__(self, fail=None):
        self.fail, self.submitted = fail or {}, 0

    def submit(self, fn, *args, key, pure):
        n, self.submitted = self.submitted, self.submitted + 1
        return _Future(lambda: fn(*args), self.fail.get(n))

    def close(self):
        pass


def _inline(monkeypatch) -> InlineClient:
    import distributed
    client = InlineClient()
    monkeypatch.setattr(distributed, "as_completed", lambda futures: iter(list(futures)))
    monkeypatch.setattr(campaign, "connect", lambda workers, scheduler: (client, None))
    return client


@pytest.fixture
def inline(monkeypatch):
    """Campaigns run on an :class:`InlineClient` (``inline.fail`` as for it)."""
    return _inline(monkeypatch)


def run(capsys, path, out, *extra):
    """``drake-vs campaign PATH --out OUT EXTRA``: (exit code, stdout, stderr)."""
    code = cli.main(["campaign", str(path), "--out", str(out), "--quiet", "--no-plots", *extra])
    o = capsys.readouterr()
    assert "Traceback" not in o.err and "please report" not in o.err, o.err
    assert code != 6, o.err
    return code, o.out, o.err


def rows(out):
    return campaign.read_rows(str(out)).drop(columns=["wall_time_s"])


def snapshot(folder):
    """{relative path: bytes} of every file under ``folder``."""
    out = {}
    for base, _, files in os.walk(folder):
        for name in files:
            path = os.path.join(base, name)
            with open(path, "rb") as f:
                out[os.path.relpath(path, folder)] = f.read()
    return out


@pytest.fixture(scope="module")
def _clean(tmp_path_factory):
    folder = tmp_path_factory.mktemp("clean")
    path = folder / "thirty.yaml"
    path.write_text(THIRTY)
    with pytest.MonkeyPatch.context() as m:
        _inline(m)
        assert cli.main(["campaign", str(path), "--out", str(folder / "clean"), "--quiet", "--no-plots"]) == 0
    assert len(sorted((folder / "clean" / "parts").glob("*.parquet"))) == 3
    return path, folder / "clean"


@pytest.fixture
def clean(_clean, inline):
    """(campaign file, the folder of its clean run) of :data:`THIRTY` (do not write there:
    :func:`copy_of` it); campaigns run inline."""
    return _clean


def copy_of(clean_out, tmp_path, name="copy"):
    dest = tmp_path / name
    shutil.copytree(clean_out, dest)
    return dest


def bounded(fn):
    """``fn()`` on a thread; fails (instead of hanging the suite) if it has not returned within WALL."""
    result = {}
    t = threading.Thread(target=lambda: result.update(value=fn()), daemon=True)
    t.start()
    t.join(WALL)
    assert not t.is_alive(), f"still running after {WALL} s: hung"
    return result["value"]


# --- item 1: a --scheduler that is not a dask scheduler ----------------------------------------

def _silent_server():
    """A TCP server on 127.0.0.1 that accepts and never says a word: its address."""
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    s.listen(8)
    held = []
    threading.Thread(target=lambda: [held.append(s.accept()) for _ in range(8)], daemon=True).start()
    return f"tcp://127.0.0.1:{s.getsockname()[1]}", s


def _http_server():
    h = http.server.ThreadingHTTPServer(("127.0.0.1", 0), http.server.SimpleHTTPRequestHandler)
    threading.Thread(target=h.serve_forever, daemon=True).start()
    return f"tcp://127.0.0.1:{h.server_address[1]}", h


@pytest.mark.parametrize("server", [_silent_server, _http_server], ids=["bare accept", "http.server"])
def test_a_scheduler_that_accepts_but_does_not_speak_dask_is_refused(tmp_path, capsys, monkeypatch, server):
    path = tmp_path / "thirty.yaml"
    path.write_text(THIRTY)
    monkeypatch.setattr(campaign, "CONNECT_TIMEOUT", 1.0)
    address, handle = server()
    try:
        code, _, err = bounded(lambda: run(capsys, path, tmp_path / "out", "--scheduler", address))
    finally:
        handle.shutdown() if hasattr(handle, "serve_forever") else handle.close()
    assert code == 2
    assert f"--scheduler {address}: cannot connect" in err and "no dask scheduler answered" in err
    assert not (tmp_path / "out").exists()                   # nothing written


@pytest.mark.parametrize("address, words", [
    ("", "--scheduler: give the scheduler's address"),
    ("   ", "--scheduler: give the scheduler's address"),
    ("tls://127.0.0.1:8786", "--scheduler tls://127.0.0.1:8786: a tls:// scheduler needs the client's certificates"),
    ("http://127.0.0.1:8786", "--scheduler http://127.0.0.1:8786: cannot connect"),
])
def test_an_empty_tls_or_unknown_scheduler_address_is_refused(tmp_path, capsys, monkeypatch, address, words):
    path = tmp_path / "thirty.yaml"
    path.write_text(THIRTY)
    monkeypatch.setattr(campaign, "CONNECT_TIMEOUT", 1.0)
    code, _, err = bounded(lambda: run(capsys, path, tmp_path / "out", "--scheduler", address))
    assert code == 2 and words in err, err
    assert not (tmp_path / "out").exists()


# --- item 2: the cluster lost mid-campaign -----------------------------------------------------

def _lost_errors():
    from distributed import KilledWorker
    from distributed.client import FutureCancelledError
    from distributed.comm import CommClosedError
    return [FutureCancelledError("drake-vs-batch-10", "scheduler-connection-lost"),
            KilledWorker("drake-vs-batch-10", types.SimpleNamespace(address="tcp://127.0.0.1:1"), allowed_failures=3),
            CommClosedError("in <TCP (closed)>: Stream is closed")]


@pytest.mark.parametrize("n", range(3), ids=["FutureCancelledError", "KilledWorker", "CommClosedError"])
def test_the_cluster_lost_mid_campaign_keeps_the_parts_and_resume_recovers_every_row(clean, tmp_path, capsys,
                                                                                     inline, n):
    path, clean_out = clean
    ex = _lost_errors()[n]
    inline.fail = {1: ex}
    inline.submitted = 0
    out = tmp_path / "lost"
    code, _, err = run(capsys, path, out)
    assert code == 2
    assert type(ex).__name__ in err and "after 10 of 30 runs" in err
    assert ("died repeatedly" if n == 1 else "scheduler or its workers were lost") in err
    assert f"kept in {out}/parts: the same command with --resume continues" in err
    assert len(list((out / "parts").glob("*.parquet"))) == 1   # batch 0 arrived before the loss
    inline.fail = {}
    assert run(capsys, path, out, "--resume")[0] == 0
    assert rows(out).equals(rows(clean_out))


# --- item 3: resume verifies what it finds -----------------------------------------------------

def _rewrite(part, edit):
    """Rewrite the parquet file ``part`` as ``edit(table)`` (its metadata kept)."""
    import pyarrow.parquet as pq
    table = pq.read_table(part)
    pq.write_table(edit(table).replace_schema_metadata(table.schema.metadata), part)


def _damage(case, part, tmp_path):
    import pyarrow as pa
    if case == "truncated":
        data = part.read_bytes()
        part.write_bytes(data[:len(data) // 2])
    elif case == "empty":
        part.write_bytes(b"")
    elif case == "column type":
        _rewrite(part, lambda t: t.set_column(t.schema.get_field_index("final_error_norm"), "final_error_norm",
                                              t.column("final_error_norm").cast(pa.string())))
    elif case == "another campaign":
        other = tmp_path / "other.yaml"
        other.write_text(THIRTY.replace("master_seed: 3", "master_seed: 4"))
        assert cli.main(["campaign", str(other), "--out", str(tmp_path / "other"), "--quiet", "--no-plots"]) == 0
        shutil.copy(tmp_path / "other" / "parts" / part.name, part)
    elif case == "forged seeds":        # this campaign's hash, another campaign's rows
        _rewrite(part, lambda t: t.set_column(t.schema.get_field_index("seed"), "seed",
                                              pa.array([s + 1 for s in t.column("seed").to_pylist()])))


@pytest.mark.parametrize("case, why", [
    ("truncated", "unreadable"), ("empty", "unreadable"), ("column type", "column final_error_norm is of type string"),
    ("another campaign", "not written by this campaign"), ("forged seeds", "run 10's cell and seed are not this campaign's"),
])
def test_resume_quarantines_a_damaged_or_foreign_part_and_runs_its_batch_again(clean, tmp_path, capsys, case, why):
    path, clean_out = clean
    out = copy_of(clean_out, tmp_path)
    part = sorted((out / "parts").glob("*.parquet"))[1]
    _damage(case, part, tmp_path)
    damaged = part.read_bytes()
    capsys.readouterr()
    code, _, err = run(capsys, path, out, "--resume")
    assert code == 0, err
    assert f"parts/{part.name}: {why}" in err and f"moved to quarantine/{part.name}" in err, err
    assert (out / "quarantine" / part.name).read_bytes() == damaged       # kept aside, as found
    assert rows(out).equals(rows(clean_out))


def test_resume_quarantines_a_part_holding_a_run_outside_the_campaign(clean, tmp_path, capsys):
    import pyarrow as pa
    import pyarrow.parquet as pq
    path, clean_out = clean
    out = copy_of(clean_out, tmp_path)
    source = sorted((out / "parts").glob("*.parquet"))[0]
    table = pq.read_table(source).slice(0, 1)
    meta = {**table.schema.metadata, campaign.PART_RUNS: b"[999]"}          # consistent with its row
    table = table.set_column(0, "run", pa.array([999])).replace_schema_metadata(meta)
    pq.write_table(table, out / "parts" / "runs-000000999-1.parquet")
    code, _, err = run(capsys, path, out, "--resume")
    assert code == 0
    assert "runs-000000999-1.parquet: holds run indices outside this campaign's 0..29" in err
    summary = json.loads((out / "summary.json").read_text())
    assert (summary["runs"], summary["rows"]) == (30, 30)
    assert rows(out).equals(rows(clean_out))


# --- item 8: disk and path errors --------------------------------------------------------------

def test_disk_full_during_resume_is_an_environment_error_and_earlier_outputs_stay(clean, tmp_path, capsys,
                                                                                  monkeypatch):
    import pyarrow.parquet as pq
    path, clean_out = clean
    out = copy_of(clean_out, tmp_path)
    os.remove(sorted((out / "parts").glob("*.parquet"))[1])
    before = snapshot(out)
    real = pq.write_table

    def full(*args, **kw):
        raise OSError(errno.ENOSPC, "No space left on device")
    monkeypatch.setattr(pq, "write_table", full)
    code, _, err = run(capsys, path, out, "--resume")
    assert code == 2
    assert f"--out {out}: cannot write parts/runs-000000010-10.parquet: the disk is full" in err
    assert "the same command with --resume continues" in err
    assert snapshot(out) == before                         # no .tmp left, every earlier file as it was
    monkeypatch.setattr(pq, "write_table", real)          # space again
    assert run(capsys, path, out, "--resume")[0] == 0
    assert rows(out).equals(rows(clean_out))


def test_a_read_only_out_is_refused_naming_it_and_nothing_is_written(tmp_path, capsys, monkeypatch, inline):
    """A read-only file system under --out (simulated: creating anything there raises EROFS)."""
    path = tmp_path / "thirty.yaml"
    path.write_text(THIRTY)
    out = tmp_path / "ro"
    real_makedirs, real_open = os.makedirs, os.open

    def read_only(real):
        def call(p, *args, **kw):
            if os.fspath(p).startswith(str(out)):
                raise OSError(errno.EROFS, "Read-only file system", os.fspath(p))
            return real(p, *args, **kw)
        return call
    monkeypatch.setattr(os, "makedirs", read_only(real_makedirs))
    monkeypatch.setattr(os, "open", read_only(real_open))
    code, _, err = run(capsys, path, out)
    assert code == 2
    assert f"--out {out}: cannot write .campaign.lock: the file system is read-only" in err
    assert not out.exists()


def test_the_second_campaign_on_one_out_is_refused_and_the_first_ones_files_stay(clean, tmp_path, capsys):
    path, clean_out = clean
    out = copy_of(clean_out, tmp_path)
    os.remove(sorted((out / "parts").glob("*.parquet"))[2])
    before = snapshot(out)
    with campaign.locked(str(out)):                        # the first campaign, still running
        code, _, err = run(capsys, path, out, "--resume")
    assert code == 2
    assert f"--out {out}: another campaign is writing there" in err and "--resume continues" not in err
    assert snapshot(out) == before
    assert run(capsys, path, out, "--resume")[0] == 0     # the lock ends with its holder
    assert rows(out).equals(rows(clean_out))


@pytest.mark.parametrize("kind", ["loop", "dangling"])
def test_an_out_that_is_a_symlink_loop_or_dangling_is_refused_before_any_run(tmp_path, capsys, monkeypatch, kind):
    path = tmp_path / "thirty.yaml"
    path.write_text(THIRTY)
    out = tmp_path / "link"
    os.symlink(out if kind == "loop" else tmp_path / "nowhere", out)

    def no_cluster(*args):
        raise AssertionError("connected before checking --out")
    monkeypatch.setattr(campaign, "connect", no_cluster)
    code, _, err = run(capsys, path, out)
    assert code == 2
    assert f"--out {out}: is " + ("a loop of symbolic links" if kind == "loop" else "a symbolic link to") in err, err
    assert os.path.islink(out) and not (tmp_path / "nowhere").exists()


# --- item 9: honest numbers and messages ------------------------------------------------------

def test_the_success_rate_is_converged_of_ran_and_refused_draws_are_counted_apart(tmp_path, capsys, inline):
    import pandas as pd
    path = tmp_path / "refused.yaml"     # 4 m to the side: the target is outside the image at the start
    path.write_text(THIRTY.replace("repeats: 15", "repeats: 3").replace(
        "initial.theta_u_deg[2]: !Grid {values: [0.0, 30.0]}",
        "initial.theta_u_deg[2]: !Grid {values: [0.0, 30.0]}\n  initial.translation[0]: !Grid {values: [0.0, 4.0]}"))
    code, stdout, err = run(capsys, path, tmp_path / "out")
    assert code == 0, err
    df = pd.read_parquet(tmp_path / "out" / "results.parquet")
    refused = int((df["status"] == "bad_parameters").sum())
    converged = int((df["status"] == "converged").sum())
    assert refused == 6 and len(df) == 12                   # every run at 4 m
    o = json.loads((tmp_path / "out" / "summary.json").read_text())["overall"]
    assert (o["runs"], o["ran"], o["refused"], o["converged"]) == (12, 6, 6, converged)
    assert o["success_rate"] == converged / 6
    assert f"succeeded      {converged} of 6 run ({100 * converged / 6:.1f} %" in stdout
    assert "6 refused (bad_parameters, not run)" in stdout


def test_all_draws_refused_is_a_rate_of_none_not_a_crash(tmp_path, capsys, inline):
    path = tmp_path / "refused.yaml"
    path.write_text(THIRTY.replace("repeats: 15", "repeats: 2").replace(
        "initial.theta_u_deg[2]: !Grid {values: [0.0, 30.0]}", "initial.translation[0]: !Grid {values: [4.0, 5.0]}"))
    code, stdout, _ = run(capsys, path, tmp_path / "out")
    assert code == 0
    o = json.loads((tmp_path / "out" / "summary.json").read_text())["overall"]
    assert (o["ran"], o["refused"], o["success_rate"]) == (0, 4, None)
    assert "succeeded      0 of 0 run (n/a" in stdout


@pytest.mark.parametrize("old, new, words", [
    ('set: ["stop.max_steps=150"]', 'set: ["stop.max_steps=150", "stop.max_stepz=3"]', "set: stop.max_stepz=3: the scenario refuses it"),
    ('set: ["stop.max_steps=150"]', 'set: ["stop.max_steps=-4"]', "set: stop.max_steps=-4: the scenario refuses it"),
    ("batch_size: 10", "batch_size: 10\nseed_keys: [servo.gain.value]", "seed_keys: servo.gain.value (set to each run's seed"),
    ("batch_size: 10", "batch_size: 10\nseed_keys: [platform.noise_sed]", "seed_keys: platform.noise_sed (set to each run's seed"),
])
def test_a_bad_set_item_or_seed_key_is_blamed_not_a_parameter(tmp_path, capsys, old, new, words):
    path = tmp_path / "bad.yaml"
    assert old in THIRTY
    path.write_text(THIRTY.replace(old, new))
    code, _, err = run(capsys, path, tmp_path / "out")
    assert code == 2 and words in err, err
    assert "parameters." not in err
    assert not (tmp_path / "out").exists()


_ANCHORS = "".join(f"  - &{chr(98 + k)} [{', '.join([f'*{chr(97 + k)}'] * 9)}]\n" for k in range(6))


@pytest.mark.parametrize("where, words", [
    ("parameters:\n  servo.gain.value: !Grid {values: [*g]}\n", "parameters.servo.gain.value.values[0]: a value of more than 10000 elements"),
    ("parameters:\n  servo.gain.value: !Choice {values: [1.0, *g]}\n", "parameters.servo.gain.value.values[1]: a value of more than"),
    ("metrics: [status, *g]\n", "metrics: unknown metric [[[[...], [...], "),
    ("master_seed: *g\n", "master_seed: a whole number in"),
    ("fast_path: *g\n", "fast_path: true or false, got [[[["),
])
def test_nested_yaml_anchors_give_a_short_message_naming_the_key(tmp_path, capsys, where, words):
    text = (f"name: bomb\nscenario: {FOUR}\ndescription:\n  - &a [1, 1, 1, 1, 1, 1, 1, 1, 1]\n{_ANCHORS}"
            + where)
    assert len(text.encode()) < 900                  # a few hundred bytes, 9^7 = 4.8 million elements
    path = tmp_path / "bomb.yaml"
    path.write_text(text)
    code, _, err = run(capsys, path, tmp_path / "out")
    assert code == 2 and words in err, err[:2000]
    assert len(err) < 2000


# --- item 11: absurd --out and --workers -------------------------------------------------------

@pytest.mark.parametrize("kind", ["user files", "run folder"])
def test_a_folder_of_the_users_files_or_of_a_run_is_refused_and_left_alone(tmp_path, capsys, inline, kind):
    path = tmp_path / "thirty.yaml"
    path.write_text(THIRTY)
    out = tmp_path / "mine"
    out.mkdir()
    (out / "thesis.tex").write_text("my own work\n")
    if kind == "run folder":
        (out / MARKER).write_text("written by drake-vs\n")
        (out / "summary.json").write_text("{}\n")
    before = snapshot(out)
    code, _, err = run(capsys, path, out)
    assert code == 2
    assert (f"--out {out}: holds a drake-vs run's results" if kind == "run folder"
            else f"--out {out}: exists and holds files that drake-vs did not write") in err, err
    assert snapshot(out) == before
    assert run(capsys, path, out, "--resume")[0] == 2       # nor with --resume: it is no campaign's


def test_workers_beyond_the_machines_bound_are_refused_naming_the_flag_and_the_bound(tmp_path, capsys, monkeypatch):
    """A 2-core, 23 GB machine: at most 4 workers (twice the cores; memory allows 23)."""
    path = tmp_path / "thirty.yaml"
    path.write_text(THIRTY)
    monkeypatch.setattr(os, "sched_getaffinity", lambda pid: {0, 1})
    pages = {"SC_PAGE_SIZE": 4096, "SC_PHYS_PAGES": 23 * 10**9 // 4096}
    monkeypatch.setattr(os, "sysconf", lambda name: pages[name])
    assert campaign.max_workers() == 4
    code, _, err = run(capsys, path, tmp_path / "out", "--workers", "256")
    assert code == 2 and "--workers must be in [1, 4] on this machine" in err and "got 256" in err
    assert run(capsys, path, tmp_path / "out", "--workers", "5")[0] == 2
    assert run(capsys, path, tmp_path / "out", "--workers", "4", "--dry-run")[0] == 0
    assert not (tmp_path / "out").exists()


@pytest.mark.slow
def test_a_real_scheduler_killed_mid_campaign_exits_2_and_resume_gives_the_clean_rows(tmp_path):
    """`dask scheduler` and one `dask worker` on loopback; SIGKILL the scheduler once the
    first part is written: the campaign says so and exits 2; --resume on a local cluster
    gives exactly the rows of a clean run."""
    path = tmp_path / "c.yaml"
    path.write_text(THIRTY.replace("repeats: 15", "repeats: 4").replace("batch_size: 10", "batch_size: 1\nfast_path: false"))
    dask = os.path.join(os.path.dirname(sys.executable), "dask")
    port = 30000 + (os.getpid() * 7) % 20000
    address = f"tcp://127.0.0.1:{port}"
    quiet = dict(stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    drake_vs = _cli(path)
    scheduler = subprocess.Popen([dask, "scheduler", "--host", "127.0.0.1", "--port", str(port),
                                  "--dashboard-address", ":0"], **quiet)
    procs = [scheduler]
    try:
        time.sleep(2.0)
        procs.append(subprocess.Popen([dask, "worker", address, "--nthreads", "1", "--nworkers", "1"], **quiet))
        time.sleep(3.0)
        out = tmp_path / "lost"
        proc = subprocess.Popen([*drake_vs, "--out", str(out), "--scheduler", address], stdout=subprocess.PIPE,
                                stderr=subprocess.PIPE, text=True)
        procs.append(proc)
        deadline = time.monotonic() + WALL
        while not list((out / "parts").glob("*.parquet")) and time.monotonic() < deadline and proc.poll() is None:
            time.sleep(0.1)
        scheduler.send_signal(signal.SIGKILL)
        _, err = proc.communicate(timeout=WALL)
    finally:
        for p in procs[::-1]:
            p.kill()
            p.wait(timeout=30)
    assert proc.returncode == 2, err
    assert "the dask scheduler or its workers were lost after" in err and "--resume continues" in err
    assert "Traceback" not in err and "please report" not in err
    kept = len(list((out / "parts").glob("*.parquet")))
    assert 1 <= kept < 8
    run_local = lambda folder, *extra: subprocess.run([*drake_vs, "--out", str(folder), "--workers", "1", *extra],  # noqa: E731
                                                      capture_output=True, text=True, timeout=300)
    assert run_local(out, "--resume").returncode == 0
    assert run_local(tmp_path / "clean").returncode == 0
    assert rows(out).equals(rows(tmp_path / "clean"))


def _cli(*args):
    return [sys.executable, "-m", "drake_vs.app.cli", "campaign", *map(str, args), "--quiet", "--no-plots"]


@pytest.mark.slow
def test_sigkill_of_the_process_group_leaves_no_lock_behind_and_resume_gives_the_clean_rows(tmp_path):
    """The lock is the kernel's: a campaign killed with its cluster (SIGKILL to the process
    group, after its first part) does not hold --out against the --resume that follows."""
    path = tmp_path / "c.yaml"
    path.write_text(THIRTY.replace("repeats: 15", "repeats: 4").replace("batch_size: 10", "batch_size: 1\nfast_path: false"))
    out = tmp_path / "killed"
    proc = subprocess.Popen(_cli(path, "--out", out, "--workers", "1"), start_new_session=True,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + WALL
        while not list((out / "parts").glob("*.parquet")) and time.monotonic() < deadline and proc.poll() is None:
            time.sleep(0.1)
    finally:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait(timeout=30)
    assert (out / campaign.LOCK).exists() and not (out / "results.parquet").exists()
    resumed = subprocess.run(_cli(path, "--out", out, "--workers", "1", "--resume"), capture_output=True,
                             text=True, timeout=300)
    assert resumed.returncode == 0, resumed.stderr
    assert subprocess.run(_cli(path, "--out", tmp_path / "clean", "--workers", "1"), timeout=300).returncode == 0
    assert rows(out).equals(rows(tmp_path / "clean"))


@pytest.mark.slow
def test_two_resumes_started_together_one_runs_the_other_is_refused_or_finds_it_done(tmp_path):
    path = tmp_path / "c.yaml"
    path.write_text(THIRTY.replace("repeats: 15", "repeats: 4").replace("batch_size: 10", "batch_size: 1\nfast_path: false"))
    assert subprocess.run(_cli(path, "--out", tmp_path / "clean", "--workers", "1"), timeout=300).returncode == 0
    out = copy_of(tmp_path / "clean", tmp_path, "both")
    for part in sorted((out / "parts").glob("*.parquet"))[2:]:
        os.remove(part)
    procs = [subprocess.Popen(_cli(path, "--out", out, "--workers", "1", "--resume"), stdout=subprocess.PIPE,
                              stderr=subprocess.PIPE, text=True) for _ in range(2)]
    results = [(p.wait(timeout=300), p.stderr.read()) for p in procs]
    codes = sorted(code for code, _ in results)
    assert codes in ([0, 0], [0, 2]), results
    for code, err in results:
        assert "Traceback" not in err
        if code == 2:
            assert f"--out {out}: another campaign is writing there" in err
    assert rows(out).equals(rows(tmp_path / "clean"))


def _deliverable_sigint():
    """In the child: SIGINT unblocked and at its default (a pytest-xdist worker may block it)."""
    signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})
    signal.signal(signal.SIGINT, signal.SIG_DFL)


@pytest.mark.slow
def test_sigint_mid_campaign_exits_130_keeps_the_parts_and_resume_gives_the_clean_rows(tmp_path):
    path = tmp_path / "c.yaml"
    path.write_text(THIRTY.replace("repeats: 15", "repeats: 4").replace("batch_size: 10", "batch_size: 1\nfast_path: false"))
    out = tmp_path / "interrupted"
    proc = subprocess.Popen(_cli(path, "--out", out, "--workers", "1"), stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, preexec_fn=_deliverable_sigint)
    deadline = time.monotonic() + WALL
    while not list((out / "parts").glob("*.parquet")) and time.monotonic() < deadline and proc.poll() is None:
        time.sleep(0.1)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=WALL)
    if proc.returncode == 0:
        pytest.skip("the campaign finished before the signal arrived")
    assert proc.returncode == 130, err
    assert "interrupted;" in err and "--resume continues" in err and "Traceback" not in err
    assert subprocess.run(_cli(path, "--out", out, "--workers", "1", "--resume"), timeout=300).returncode == 0
    assert subprocess.run(_cli(path, "--out", tmp_path / "clean", "--workers", "1"), timeout=300).returncode == 0
    assert rows(out).equals(rows(tmp_path / "clean"))


def test_a_dry_run_needs_no_out_and_a_run_without_out_is_refused(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    path = scenario_path("campaign_convergence_domain.yaml")
    assert cli.main(["campaign", path, "--dry-run"]) == 0
    assert "nothing run" in capsys.readouterr().out
    assert cli.main(["campaign", path]) == 2
    assert "--out DIR is required" in capsys.readouterr().err
    assert os.listdir(tmp_path) == []
