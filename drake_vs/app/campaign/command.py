"""``drake-vs campaign CAMPAIGN --out DIR [--workers N] [--scheduler ADDRESS] [--resume]``:
Monte Carlo runs of one scenario on ``dask.distributed``.

The client splits the runs into batches of ``batch_size`` consecutive run indices and
sends each batch to a worker as plain data (the scenario's text and each run's ``--set``
items); the worker parses the scenario, builds its own diagram, runs it and returns one row
of plain numbers per run (nothing pydrake crosses a process boundary).  A
``LocalCluster`` of worker processes by default; an existing cluster with ``--scheduler``
(the same code path).  Dask reschedules a batch whose worker died; the client keeps the
first result of each batch, so every run appears exactly once.

Files in ``--out``: ``campaign.yaml`` (the campaign as run), ``parts/runs-FIRST-COUNT.parquet``
(one per finished batch, written atomically as it arrives, its metadata holding the
campaign's hash and its run indices: an interrupted campaign resumes with ``--resume``,
which moves a part that is unreadable, of another campaign or of other runs into
``quarantine/`` and runs its batch again), ``results.parquet`` (all rows, by run index),
``summary.json`` (success rate, converged of the runs that ran, with a 95 % Clopper-Pearson
interval per grid cell; refused draws counted apart) and the plots of
:mod:`drake_vs.app.campaign.plots` (``domain.png``, ``convergence_time.png``,
``sensitivity.png``; ``--no-plots``: none), ``report.html`` (one page: the success table, the
plots, the worst runs) and ``worst/<label>-<run>/`` (``--worst K``: the K worst runs re-run
whole, each a run's results folder with its own report, :mod:`drake_vs.app.campaign.report`).
``.campaign.lock``: held (``flock``) by the
campaign writing there, so a second one on the same ``--out`` is refused.

Exit codes: 0 every run done (whatever its status), 2 bad campaign file, ``--out``,
``--workers`` or ``--scheduler``, or stopped by the environment (disk full or read-only
``--out``, another campaign on ``--out``, the scheduler or workers lost: the parts written
are kept and the message ends with the ``--resume`` line), 130 interrupted (parts kept).

A run that fails (its sampled values refused by the scenario, or an internal error) is a
row with ``status`` ``bad_parameters`` or ``error`` and its ``message``; it never stops the
campaign.  ``wall_time_s`` is the only column that differs between repetitions of a
campaign.
"""
from __future__ import annotations

import asyncio
import concurrent.futures
import contextlib
import ctypes
import dataclasses
import errno
import fcntl
import glob
import hashlib
import importlib.util
import json
import logging
import math
import os
import sys
import time

import numpy as np

from drake_vs.app import builders
from drake_vs.app.campaign.fast import PATH_METRICS, eligible, log_path_metrics, run_batch_fast
from drake_vs.app.campaign import fast_planar
from drake_vs.app.campaign.fast_planar import run_batch_planar
from drake_vs.app.campaign.schema import (DIAGRAM_BATCH, FAST_BATCH, ROBOT_BATCH, Campaign, cut, load_campaign,
                                          parse_campaign)
from drake_vs.app.campaign.summary import results_table, summarize
from drake_vs.app.campaign import report as campaign_report
from drake_vs.app.campaign.report import WORST_DEFAULT, WORST_DIR, WORST_MAX
from drake_vs.app.errors import EXIT_BAD_SCENARIO, ScenarioError
from drake_vs.app.output.folder import MARKER, OutputError, check_out_dir, resolve_link
from drake_vs.app.progress import Progress
from drake_vs.app.scenario import parse_scenario
from drake_vs.perception import learned_threads

EXIT_OK, EXIT_BAD_INPUT = 0, EXIT_BAD_SCENARIO
#: a campaign stopped by its environment (disk, --out, the cluster): the same code as bad input
EXIT_ENVIRONMENT = EXIT_BAD_SCENARIO
#: torch threads of a learned network on a worker (one per worker: a worker per core)
WORKER_THREADS = 1
#: s: how long to wait for ``--scheduler`` before refusing it
CONNECT_TIMEOUT = 10.0


#: bytes of memory a worker process is given when bounding ``--workers``
WORKER_MEMORY = 1 << 30
#: the lock file in ``--out`` (held by the campaign writing there; released when it ends or dies)
LOCK = ".campaign.lock"
#: where ``--resume`` moves a damaged or foreign part (beside ``parts/``)
QUARANTINE = "quarantine"
#: the parquet metadata keys of a part: the campaign's hash and the part's run indices
PART_HASH, PART_RUNS = b"drake-vs-campaign", b"drake-vs-runs"


class CampaignError(RuntimeError):
    """A campaign that cannot start or go on (its --out, its scheduler, its disk);
    ``resumable``: the parts written so far are kept and ``--resume`` continues."""

    def __init__(self, message: str, resumable: bool = False):
        super().__init__(message)
        self.resumable = resumable


# --- one run, on a worker ---------------------------------------------------------------------

def _row_metrics(summary: dict, log: dict, camera, metrics: tuple) -> dict:
    row, path = {}, None
    depth_cols = sorted(k for k in log if k.startswith("depth") and k[5:].isdigit())
    for m in metrics:
        if m == "max_retreat":
            D = np.column_stack([log[k] for k in depth_cols]) if depth_cols else np.empty((0, 0))
            seen = np.isfinite(D).any(axis=1) if D.size else np.zeros(0, bool)
            if seen.any():     # the mean depth of the steps where some depth is known
                mean_depth = np.array([np.nanmean(r) for r in D[seen]])
                row[m] = float(max(0.0, mean_depth.max() - mean_depth[0]))
            else:
                row[m] = math.nan
        elif m == "min_border_distance_px":
            us = [log[k] for k in log if k[:1] == "u" and k[1:].isdigit()]
            vs = [log[k] for k in log if k[:1] == "v" and k[1:].isdigit()]
            if us:
                d = camera.border_distance(np.stack([np.column_stack(us), np.column_stack(vs)], axis=-1))
                row[m] = float(np.nanmin(d)) if np.isfinite(d).any() else math.nan
            else:
                row[m] = math.nan
        elif m in PATH_METRICS:                         # Gans et al.'s, from the log
            path = path or log_path_metrics(log, camera)
            row[m] = path[m]
        elif m.startswith("peak_"):
            row[m] = float(summary.get("limits", {}).get(m, math.nan))
        elif m == "wall_time_s":
            continue                                    # set by the caller
        else:
            v = summary.get(m)
            row[m] = math.nan if v is None and m not in ("status", "message") else v
    return row


def run_one(scenario_text: str, source: str, overrides: list[str], metrics: tuple,
            out_dir: str | None = None, command: list[str] | None = None) -> dict:
    """One run: parse the scenario with ``overrides``, simulate, and return its metrics
    (``out_dir``: also write its results folder there, plots and report.html included, with
    ``command`` as its command line: a worst run's re-run, :mod:`drake_vs.app.campaign.report`)."""
    from drake_vs.app import runner
    t0 = time.perf_counter()
    try:
        sc = parse_scenario(scenario_text, source=source, overrides=overrides)
    except ScenarioError as ex:
        row = {m: math.nan for m in metrics}
        row.update(status="bad_parameters", message=str(ex))
    else:
        try:
            result = runner.run(scenario=sc, out_dir=out_dir, make_plots=out_dir is not None, command=command)
            row = _row_metrics(result.summary, result.log, builders.make_camera(sc), metrics)
        except Exception as ex:  # noqa: BLE001 - a run's failure is a row, not the campaign's end
            row = {m: math.nan for m in metrics}
            row.update(status="error", message=f"{type(ex).__name__}: {ex}")
    row["wall_time_s"] = time.perf_counter() - t0
    return {k: row.get(k) for k in (*metrics, "wall_time_s") if k in row}


_MALLOC_TUNED = False


def _tune_malloc() -> None:
    """On a worker: undo dask's ``MALLOC_TRIM_THRESHOLD_=65536`` (distributed's
    ``nanny.pre-spawn-environ``), which fixes glibc's mmap threshold at 128 KiB, so every
    array of a batch above it is mmapped and page-faulted anew at each step: the fast path's
    10 000-run batch took 6-7 s in a worker against 2.1 s in a plain process
    (benchmarks/RESULTS.md, "Campaigns").  ``mallopt`` sets a 1 GiB trim threshold and the
    largest mmap threshold (32 MiB) in the running process, whatever cluster started it;
    a C library without ``mallopt`` is left alone."""
    global _MALLOC_TUNED
    if _MALLOC_TUNED:
        return
    _MALLOC_TUNED = True
    try:
        libc = ctypes.CDLL("libc.so.6")
        M_TRIM_THRESHOLD, M_MMAP_THRESHOLD = -1, -3
        libc.mallopt(M_TRIM_THRESHOLD, 1 << 30)
        libc.mallopt(M_MMAP_THRESHOLD, 32 << 20)
    except (OSError, AttributeError):
        pass


def run_batch(campaign_text: str, scenario_text: str, base_dir: str, source: str,
              indices: list[int], repeats: int | None = None) -> list[dict]:
    """The rows of runs ``indices`` (executed on a worker; plain data in and out: the
    campaign's and the base scenario's texts as the client read them).  A learned network
    runs on one torch thread here, whatever its scenario's ``threads`` key says
    (:func:`drake_vs.perception.learned_threads.at_most`): a cluster has a worker per core."""
    _tune_malloc()
    c = parse_campaign(campaign_text, base_dir, source=source, try_values=False, scenario_text=scenario_text,
                       repeats=repeats)
    p = plan(c)
    if p.planar:
        with learned_threads.at_most(WORKER_THREADS):       # (a cell the planar path leaves: its diagram)
            return run_batch_planar(c, indices, diagram=lambda values, seed: run_one(
                c.scenario_text, c.scenario_path, c.overrides(values, seed), c.metrics))
    if p.fast:
        return run_batch_fast(p.base, [(i, *c.run_parameters(i)) for i in indices], c.metrics,
                              column_value=c.column_value)
    rows = []
    with learned_threads.at_most(WORKER_THREADS):
        for i in indices:
            cell, values, seed = c.run_parameters(i)
            row = {"run": i, "cell": cell, "seed": seed}
            row.update({f"param:{k}": c.column_value(k, v) for k, v in values.items()})
            row.update(run_one(c.scenario_text, c.scenario_path, c.overrides(values, seed), c.metrics))
            rows.append(row)
    return rows


@dataclasses.dataclass(frozen=True)
class Plan:
    """How a campaign runs, from its base scenario parsed once: ``base`` (the scenario with
    the ``set:`` items; its start is not checked: every run sets its own, an unseen one is
    that run's ``bad_parameters``), ``why`` (None: a fast path, else why not), ``batch``
    (runs per task: the campaign's ``batch_size``, else by the path) and ``planar`` (the
    fast path is the planar one, :mod:`drake_vs.app.campaign.fast_planar`)."""
    base: object
    why: str | None
    batch: int
    planar: bool = False

    @property
    def fast(self) -> bool:
        return self.why is None

    @property
    def label(self) -> str:
        """The path in words: what the campaign prints."""
        if self.planar:
            return "the planar fast path (texture warps, the diagram's law)"
        return "the fast path (batched stepper)" if self.fast else f"full diagrams ({self.why})"


def plan(c: Campaign) -> Plan:
    """The :class:`Plan` of ``c``: a photometric scenario is judged by
    :func:`drake_vs.app.campaign.fast_planar.eligible`, the others by
    :func:`drake_vs.app.campaign.fast.eligible`."""
    sc = parse_scenario(c.scenario_text, source=c.scenario_path, overrides=list(c.fixed), check_start=False)
    planar = sc.servo.scheme.textured
    judge = fast_planar.eligible if planar else eligible
    why = (judge(sc, list(c.parameters), c.metrics if c.metrics_explicit else ()) if c.fast_path
           else "fast_path: false")
    planar = planar and why is None
    batch = c.batch_size or (fast_planar.BATCH if planar else FAST_BATCH if why is None
                             else ROBOT_BATCH if sc.is_robot else DIAGRAM_BATCH)
    return Plan(sc, why, batch, planar)


# --- the client --------------------------------------------------------------------------------

def batches(c: Campaign, done: set[int], size: int) -> list[list[int]]:
    """Consecutive run indices of the runs to do (:meth:`Campaign.run_indices`: every run, or
    ``--only``'s cells) in batches of ``size``, skipping the ``done`` ones (batch k holds the
    selection's runs [k size, (k + 1) size))."""
    runs = c.run_indices()
    out = []
    for start in range(0, len(runs), size):
        todo = [i for i in runs[start:start + size] if i not in done]
        if todo:
            out.append(todo)
    return out


def _parts_dir(out_dir: str) -> str:
    return os.path.join(out_dir, "parts")


def campaign_hash(c: Campaign) -> str:
    """The hash of a campaign: its file, its base scenario's text and a ``--repeats`` given
    (each part carries it)."""
    extra = "" if c.repeats_override is None else f"\0--repeats {c.repeats_override}"
    extra += "".join(f"\0--only {x}" for x in c.only)
    return hashlib.sha256((c.text + "\0" + c.scenario_text + extra).encode()).hexdigest()


def read_rows(out_dir: str):
    """All rows written so far (a pandas DataFrame, by run index; empty without parts)."""
    import pandas as pd
    files = sorted(glob.glob(os.path.join(_parts_dir(out_dir), "*.parquet")))
    if not files:
        return pd.DataFrame()
    df = pd.concat([pd.read_parquet(f) for f in files], ignore_index=True)
    return df.drop_duplicates("run").sort_values("run").reset_index(drop=True)


@contextlib.contextmanager
def _writing(out_dir: str, path: str):
    """Turn an OSError while writing ``path`` into a :class:`CampaignError` naming it
    (resumable: the parts already written are whole)."""
    try:
        yield
    except OSError as ex:
        why = "the disk is full" if ex.errno in (errno.ENOSPC, errno.EDQUOT) else \
            "the file system is read-only" if ex.errno == errno.EROFS else ex.strerror or str(ex)
        raise CampaignError(f"--out {out_dir}: cannot write {os.path.relpath(path, out_dir)}: {why}",
                            resumable=True) from None


def _atomic(out_dir: str, path: str, write) -> str:
    """``write(tmp)`` then rename ``tmp`` to ``path``: the file is whole or absent (and an
    earlier ``path`` untouched when writing fails)."""
    tmp = path + ".tmp"
    with _writing(out_dir, path):
        try:
            write(tmp)
            os.replace(tmp, path)
        except BaseException:
            with contextlib.suppress(OSError):
                os.remove(tmp)
            raise
    return path


def _write_part(out_dir: str, rows: list[dict], tag: str = "") -> str:
    """Write one batch's rows as ``parts/runs-FIRST-COUNT.parquet``, atomically, with the
    campaign's hash ``tag`` and the run indices in the file's metadata."""
    import pandas as pd
    import pyarrow as pa
    import pyarrow.parquet as pq
    first = min(r["run"] for r in rows)
    path = os.path.join(_parts_dir(out_dir), f"runs-{first:09d}-{len(rows)}.parquet")
    table = pa.Table.from_pandas(pd.DataFrame(rows), preserve_index=False)
    meta = {**(table.schema.metadata or {}), PART_HASH: tag.encode(),
            PART_RUNS: json.dumps([int(r["run"]) for r in rows]).encode()}
    return _atomic(out_dir, path, lambda tmp: pq.write_table(table.replace_schema_metadata(meta), tmp))


def _part_fault(c: Campaign, tag: str, path: str) -> str | None:
    """Why the part ``path`` is not one of this campaign's (None: it is): unreadable,
    another campaign's (its hash), run indices outside the campaign or not the ones its
    metadata lists, a column missing or of another type, a first or last row whose cell
    and seed are not that run's."""
    import pyarrow as pa
    import pyarrow.parquet as pq
    try:
        table = pq.read_table(path)
    except (pa.ArrowException, OSError, ValueError) as ex:
        return f"unreadable ({cut(str(ex), 200)})"
    meta = table.schema.metadata or {}
    if meta.get(PART_HASH) != tag.encode():
        return "not written by this campaign (its campaign hash differs or is missing)"
    types = {f.name: f.type for f in table.schema}
    expected = {"run", "cell", "seed", *(f"param:{k}" for k in c.parameters), *c.metrics, "wall_time_s"}
    if set(types) != expected:
        return f"its columns are not this campaign's ({', '.join(sorted(set(types) ^ expected))})"
    for name, t in types.items():
        if name in ("run", "cell", "seed"):
            ok = pa.types.is_integer(t)
        elif name in ("status", "message"):
            ok = pa.types.is_string(t) or pa.types.is_large_string(t) or pa.types.is_null(t)
        else:
            ok = (pa.types.is_floating(t) or pa.types.is_integer(t) or pa.types.is_boolean(t)
                  or pa.types.is_null(t) or (name.startswith("param:") and pa.types.is_string(t)))
        if not ok:
            return f"column {name} is of type {t}"
    runs = table.column("run").to_pylist()
    try:
        listed = json.loads(meta.get(PART_RUNS, b"null"))
    except ValueError:
        listed = None
    if listed != runs:
        return "its run indices are not the ones its metadata lists"
    if not runs or not all(isinstance(i, int) and 0 <= i < c.n_runs for i in runs):
        return f"holds run indices outside this campaign's 0..{c.n_runs - 1}"
    for j in {0, len(runs) - 1}:
        cell, _, seed = c.run_parameters(runs[j])
        if (table.column("cell")[j].as_py(), table.column("seed")[j].as_py()) != (cell, seed):
            return f"run {runs[j]}'s cell and seed are not this campaign's"
    return None


def _quarantine(c: Campaign, out_dir: str) -> list[str]:
    """Move every part of ``out_dir`` that is not this campaign's (:func:`_part_fault`)
    into ``quarantine/``; one message per part moved (its runs run again).  Removes
    leftover ``.tmp`` files of an interrupted write."""
    tag, moved = campaign_hash(c), []
    for tmp in glob.glob(os.path.join(_parts_dir(out_dir), "*.tmp")):
        with _writing(out_dir, tmp):
            os.remove(tmp)
    for path in sorted(glob.glob(os.path.join(_parts_dir(out_dir), "*.parquet"))):
        why = _part_fault(c, tag, path)
        if why is None:
            continue
        dest_dir = os.path.join(out_dir, QUARANTINE)
        name = os.path.basename(path)
        dest = os.path.join(dest_dir, name)
        k = 1
        while os.path.exists(dest):
            dest, k = os.path.join(dest_dir, f"{name}.{k}"), k + 1
        with _writing(out_dir, dest):
            os.makedirs(dest_dir, exist_ok=True)
            os.replace(path, dest)
        moved.append(f"parts/{name}: {why}; moved to {os.path.relpath(dest, out_dir)}, its runs run again")
    return moved


def _check_path(out_dir: str) -> None:
    """Refuse an empty ``--out``, or one that is a symbolic link to nothing, a loop or a file
    (:func:`drake_vs.app.output.folder.resolve_link`; before any work)."""
    if not isinstance(out_dir, str) or not out_dir.strip():
        raise CampaignError("--out: give a folder name (got an empty string)")
    try:
        resolve_link(out_dir)
    except OutputError as ex:
        raise CampaignError(str(ex)) from None


def check_out(c: Campaign, out_dir: str, resume: bool) -> None:
    """Refuse ``out_dir`` unless it is new or empty, or (``resume``) holds this campaign:
    the same campaign file and the same base scenario text.  A folder of other files or of
    a ``drake-vs run`` is refused, as ``run`` refuses them
    (:func:`drake_vs.app.output.folder.check_out_dir`).  Writes nothing."""
    _check_path(out_dir)
    saved = os.path.join(out_dir, "campaign.yaml")
    saved_scenario = os.path.join(out_dir, "scenario.yaml")
    has_parts = bool(glob.glob(os.path.join(_parts_dir(out_dir), "*.parquet")))
    listing = set(os.listdir(out_dir)) if os.path.isdir(out_dir) else set()
    if not (os.path.exists(saved) or has_parts):
        if MARKER in listing:
            raise CampaignError(f"--out {out_dir}: holds a drake-vs run's results; a campaign needs a new "
                                "or empty folder (or its own, with --resume)")
        if listing != {LOCK} and listing != {LOCK, "parts"}:     # a campaign's folder before its first file
            try:
                check_out_dir(out_dir)
            except OutputError as ex:
                raise CampaignError(str(ex)) from None
        return
    if not resume:
        raise CampaignError(f"--out {out_dir}: holds a campaign's results; --resume continues it "
                            "(or choose another folder)")
    if not os.access(out_dir, os.W_OK | os.X_OK):
        raise CampaignError(f"--out {out_dir}: cannot write there (permission denied or a read-only file system)")
    for path, text, what in ((saved, c.text, "campaign file"), (saved_scenario, c.scenario_text, "base scenario")):
        try:
            with open(path, encoding="utf-8") as f:
                same = f.read() == text
        except (OSError, UnicodeDecodeError):
            raise CampaignError(f"--resume: {path} is missing or unreadable: {out_dir} is not a campaign "
                                "folder this version wrote; choose another --out") from None
        if not same:
            raise CampaignError(f"--resume: the {what} differs from {path}; a resumed campaign must "
                                "be the same (or choose another --out)")


@contextlib.contextmanager
def locked(out_dir: str):
    """Hold ``out_dir``'s lock file for the block (creating ``out_dir``); a second campaign
    on the same folder is refused, naming ``--out``.  The lock is the kernel's (``flock``):
    it ends with the process, however it ends, so a killed campaign resumes."""
    path = os.path.join(out_dir, LOCK)
    with _writing(out_dir, path):
        os.makedirs(out_dir, exist_ok=True)
        fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise CampaignError(f"--out {out_dir}: another campaign is writing there (it holds {path}); "
                                "wait for it, or choose another folder") from None
        yield
    finally:
        os.close(fd)


def prepare_out(c: Campaign, out_dir: str, resume: bool) -> set[int]:
    """Under :func:`locked`: :func:`check_out` again, move damaged or foreign parts aside
    (printed on stderr), then write the campaign file and the base scenario as run
    (``campaign.yaml``, ``scenario.yaml``); the runs already done."""
    check_out(c, out_dir, resume)
    for line in _quarantine(c, out_dir) if resume else ():
        print(f"drake-vs: --resume: {line}", file=sys.stderr)
    with _writing(out_dir, _parts_dir(out_dir)):
        os.makedirs(_parts_dir(out_dir), exist_ok=True)
    for name, text in (("campaign.yaml", c.text), ("scenario.yaml", c.scenario_text)):
        _atomic(out_dir, os.path.join(out_dir, name), lambda tmp: _write_text(tmp, text))
    done = read_rows(out_dir)
    return set() if done.empty else set(int(i) for i in done["run"])


def _write_text(path: str, text: str) -> None:
    with open(path, "w", encoding="utf-8") as f:
        f.write(text)


def _probe(address: str, timeout: float, connection_args: dict) -> None:
    """Connect to ``address`` and complete dask's handshake within ``timeout`` s, then
    close (``distributed.comm.connect`` bounds the TCP connect but not the handshake:
    a server that accepts and never answers would hold it forever, dask/distributed#8071)."""
    from distributed.comm import connect as comm_connect

    async def handshake():
        # dask's own connect timeout first (its message says why), then the handshake's bound
        comm = await asyncio.wait_for(comm_connect(address, timeout=timeout, **connection_args), 2 * timeout)
        await comm.close()
    asyncio.run(handshake())


def check_scheduler(address: str) -> None:
    """Refuse an empty ``--scheduler`` or a ``tls://`` one without the client's TLS
    configuration (dask's ``distributed.comm.tls``), naming the flag."""
    if not address.strip():
        raise CampaignError("--scheduler: give the scheduler's address, e.g. tcp://host:8786 (got an empty "
                            "string; without --scheduler a local cluster starts)")
    if address.startswith("tls://"):
        import dask
        tls = dask.config.get("distributed.comm.tls", {})
        if not (tls.get("ca-file") and (tls.get("client") or {}).get("cert")):
            raise CampaignError(f"--scheduler {address}: a tls:// scheduler needs the client's certificates in "
                                "dask's configuration (distributed.comm.tls.ca-file and "
                                "distributed.comm.tls.client.cert / .key); none are set")


def max_workers() -> int:
    """The most ``--workers`` accepted: twice the usable cores, and one per
    :data:`WORKER_MEMORY` of the machine's memory (at least 1)."""
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1
    try:
        memory = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (ValueError, OSError, AttributeError):
        memory = WORKER_MEMORY * 2 * cores
    return max(1, min(2 * cores, memory // WORKER_MEMORY))


def connect(workers: int | None, scheduler: str | None):
    """A dask Client: on ``scheduler`` (refused with a message if it does not connect and
    answer dask's handshake within :data:`CONNECT_TIMEOUT`) or on a new LocalCluster of
    ``workers`` processes."""
    from distributed import Client, LocalCluster
    if scheduler is not None:
        check_scheduler(scheduler)
        try:
            from distributed.security import Security
            _probe(scheduler, CONNECT_TIMEOUT, Security().get_connection_args("client"))
            return Client(scheduler, timeout=CONNECT_TIMEOUT), None
        except (asyncio.TimeoutError, TimeoutError):
            raise CampaignError(f"--scheduler {scheduler}: cannot connect: no dask scheduler answered "
                                f"within {2 * CONNECT_TIMEOUT:g} s (it accepts connections but does not "
                                "speak dask's protocol?)") from None
        except Exception as ex:  # noqa: BLE001 - whatever the address does, it is the flag's fault
            raise CampaignError(f"--scheduler {scheduler}: cannot connect ({type(ex).__name__}: "
                                f"{cut(str(ex), 300)})") from None
    n = workers or os.cpu_count() or 1
    cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address=":0")
    return Client(cluster), cluster


def _lost(ex: BaseException, finished: int, total: int) -> CampaignError:
    """The error of a campaign whose scheduler or workers went away."""
    from distributed import KilledWorker
    what = ("a batch's worker died repeatedly (dask gave up on it)" if isinstance(ex, KilledWorker)
            else "the dask scheduler or its workers were lost")
    said = cut(" ".join(str(ex).split()), 300)
    return CampaignError(f"{what} after {finished} of {total} runs ({type(ex).__name__}: {said})", resumable=True)


def run_campaign(c: Campaign, out_dir: str, *, client, campaign_dir: str, source: str,
                 resume: bool = False, progress=None, plots: bool = True, plan_: Plan | None = None,
                 worst: int = 0) -> dict:
    """Run the runs not yet in ``out_dir`` on ``client`` (``resume``: ``out_dir`` may hold
    this campaign's earlier rows); write parts as they arrive, then ``results.parquet``,
    ``summary.json`` and (``plots``) the figures of :mod:`drake_vs.app.campaign.plots`,
    re-run the ``worst`` worst runs into ``worst/`` and write ``report.html``
    (:mod:`drake_vs.app.campaign.report`);
    return the summary (``plan_``: the campaign's :func:`plan`, if the caller has it).
    Raises :class:`CampaignError` when ``out_dir`` is taken or cannot be written, or the
    cluster is lost (the parts written stay)."""
    from distributed import KilledWorker, as_completed
    from distributed.comm import CommClosedError
    with locked(out_dir):
        p = plan_ or plan(c)
        done = prepare_out(c, out_dir, resume)
        todo = batches(c, done, p.batch)
        full_tag = campaign_hash(c)
        tag = full_tag[:12]
        # keys unique to this campaign: another campaign on a shared scheduler never gets these rows
        futures = [client.submit(run_batch, c.text, c.scenario_text, campaign_dir, source, b, c.repeats_override,
                                 pure=False, key=f"drake-vs-{tag}-batch-{b[0]}")
                   for b in todo]
        finished, failed = len(done), 0
        if progress is not None:
            progress(finished, c.n_selected, failed)
        for fut in as_completed(futures):
            try:
                rows = fut.result()
            except (concurrent.futures.CancelledError, asyncio.CancelledError, KilledWorker, CommClosedError,
                    TimeoutError) as ex:
                for f in futures:
                    f.release()
                raise _lost(ex, finished, c.n_selected) from None
            _write_part(out_dir, rows, full_tag)
            finished += len(rows)
            failed += sum(r.get("status") not in ("converged",) for r in rows)
            if progress is not None:
                progress(finished, c.n_selected, failed)
        df = read_rows(out_dir)
        _atomic(out_dir, os.path.join(out_dir, "results.parquet"), lambda tmp: df.to_parquet(tmp, index=False))
        summary = summarize(c, df)
        _atomic(out_dir, os.path.join(out_dir, "table.md"), lambda tmp: _write_text(tmp, results_table(c, summary)))
        if plots and len(df):
            from drake_vs.app.campaign.plots import write_plots
            with _writing(out_dir, os.path.join(out_dir, "*.png")):
                summary["plots"] = [os.path.basename(f) for f in write_plots(c, df, out_dir, p.base.servo_period)]
        summary["worst"] = campaign_report.rerun_worst(         # 0: none (and the old ones gone)
            c, df, out_dir, worst, lambda items, folder, argv: run_one(c.scenario_text, c.scenario_path, items,
                                                                       c.metrics, out_dir=folder, command=argv))
        text = json.dumps(summary, indent=2, allow_nan=False, default=_json_default)
        _atomic(out_dir, os.path.join(out_dir, "summary.json"), lambda tmp: _write_text(tmp, text))
        page = campaign_report.render_report(c, summary, df, out_dir, p.label)
        _atomic(out_dir, os.path.join(out_dir, "report.html"), lambda tmp: _write_text(tmp, page))
        return summary


def _json_default(v):
    if isinstance(v, (np.integer,)):
        return int(v)
    if isinstance(v, (np.floating,)):
        return float(v)
    raise TypeError(type(v).__name__)


# --- command line ------------------------------------------------------------------------------

def add_parser(sub) -> None:
    p = sub.add_parser("campaign", help="Monte Carlo runs of a scenario on dask (a LocalCluster or --scheduler)",
                       description="Run a campaign file's runs on dask.distributed; write parquet rows "
                                   "incrementally, results.parquet and summary.json.  Exit 0 all runs "
                                   "done, 2 bad campaign / --out / --workers / --scheduler, or the campaign "
                                   "stopped by its environment (disk full, read-only --out, another "
                                   "campaign on --out, the cluster lost: the parts are kept and --resume "
                                   "continues), 130 interrupted.")
    p.add_argument("campaign", help="campaign YAML file (see diagrams/campaign_*.yaml)")
    p.add_argument("--out", help="output folder (required, except with --dry-run)")
    p.add_argument("--workers", type=int, default=None, metavar="N",
                   help="worker processes of the local cluster (default: the CPU count; at most twice "
                        "the cores and one per GiB of memory)")
    p.add_argument("--scheduler", metavar="ADDRESS", help="an existing dask scheduler, e.g. tcp://host:8786")
    p.add_argument("--resume", action="store_true", help="continue the campaign already in --out")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument("--dry-run", action="store_true",
                   help="check the campaign file (every key path, every parameter's extremes) and "
                        "print the plan; run nothing, write nothing")
    p.add_argument("--repeats", type=int, default=None, metavar="N",
                   help="runs per grid cell instead of the file's repeats (with paired: true, the "
                        "file's first N starts of every cell)")
    p.add_argument("--only", action="append", metavar="LABEL",
                   help="run only the grid cells with this label (or value) among theirs, e.g. one "
                        "method of a protocol; repeatable (the runs keep their indices and draws)")
    p.add_argument("--no-plots", action="store_true",
                   help="skip domain.png, convergence_time.png and sensitivity.png")
    p.add_argument("--worst", type=int, default=None, metavar="K",
                   help="after the campaign, re-run its K worst runs (failed first, then by final error) "
                        "through the full diagram into worst/, each with its report.html, linked from the "
                        "campaign's report.html (default 3; 0 with --no-plots; 0: none)")
    p.set_defaults(func=cmd)


def _resume_line(out_dir: str) -> str:
    parts = len(glob.glob(os.path.join(_parts_dir(out_dir), "*.parquet")))
    return (f"{parts} finished batch(es) kept in {out_dir}/parts: the same command with --resume "
            "continues")


def _close(client, cluster) -> None:
    """Close the client and the local cluster; a cluster already gone is not an error."""
    for thing in (client, cluster):
        if thing is not None:
            with contextlib.suppress(Exception):
                thing.close()


def cmd(args) -> int:
    bound = max_workers()
    if args.workers is not None and not 1 <= args.workers <= bound:
        print(f"drake-vs: --workers must be in [1, {bound}] on this machine (twice its cores, one per "
              f"{WORKER_MEMORY >> 30} GiB of its memory), got {args.workers}", file=sys.stderr)
        return EXIT_BAD_INPUT
    if args.workers is not None and args.scheduler is not None:
        print("drake-vs: --workers is for the local cluster; --scheduler uses the cluster's own workers",
              file=sys.stderr)
        return EXIT_BAD_INPUT
    worst = getattr(args, "worst", 0)
    worst = (0 if args.no_plots else WORST_DEFAULT) if worst is None else worst
    if not 0 <= worst <= WORST_MAX:
        print(f"drake-vs: --worst must be in [0, {WORST_MAX}] (runs re-run one after the other), got {worst}",
              file=sys.stderr)
        return EXIT_BAD_INPUT
    missing = [m for m in ("distributed", "pandas", "pyarrow") if importlib.util.find_spec(m) is None]
    dry_run = getattr(args, "dry_run", False)      # checks the file: the extra is for running it
    if args.out is None and not dry_run:
        print("drake-vs: campaign: --out DIR is required to run a campaign (a --dry-run needs none)",
              file=sys.stderr)
        return EXIT_BAD_INPUT
    if missing and not dry_run:
        print(f"drake-vs: campaign needs the 'campaign' extra ({', '.join(missing)} missing): "
              "pip install 'drake-vs[campaign]'", file=sys.stderr)
        return EXIT_BAD_INPUT
    try:
        if args.scheduler is not None and not missing:
            check_scheduler(args.scheduler)
        c = load_campaign(args.campaign, repeats=getattr(args, "repeats", None), only=tuple(getattr(args, "only", None) or ()))
        p = plan(c)
        cells = (f"{c.n_cells} cells x {c.repeats}" if not c.only else
                 f"{len(c.cells)} of {c.n_cells} cells x {c.repeats}: --only {', '.join(c.only)}")
        line = (f"campaign       {c.name}: {c.n_selected} runs ({cells}), batches of "
                f"{p.batch}, {p.label}")
        if dry_run:
            print(line)
            print("dry run        the campaign file and every parameter's extremes were checked; nothing run")
            if missing:
                print(f"to run it      pip install 'drake-vs[campaign]' ({', '.join(missing)} missing)")
            return EXIT_OK
        check_out(c, args.out, args.resume)          # nothing written before the cluster answers
        client, cluster = connect(args.workers, args.scheduler)
    except (ScenarioError, CampaignError) as ex:
        print(f"drake-vs: bad input: {cut(str(ex), 2000)}", file=sys.stderr)
        return EXIT_BAD_INPUT
    bar = Progress(quiet=args.quiet)
    start = time.perf_counter()

    def progress(done, total, failed, first=[None]):
        if first[0] is None:
            first[0] = done                  # runs already in --out (resume) are not timed
        wall = time.perf_counter() - start
        rate = (done - first[0]) / wall if wall > 0 else 0.0
        eta = f"{(total - done) / rate:.0f} s" if rate > 0 else "n/a"
        bar.show(f"runs {done} / {total}  not converged {failed}  wall {wall:.0f} s  ETA {eta}",
                 final=done == total)
    quiet_client = logging.getLogger("distributed.client")     # its reconnect tracebacks: we say it
    level, quiet_client.level = quiet_client.level, logging.CRITICAL
    try:
        print(line)
        print(f"dashboard      {client.dashboard_link}")
        summary = run_campaign(c, args.out, client=client, campaign_dir=os.path.dirname(
            os.path.abspath(args.campaign)), source=args.campaign, resume=args.resume,
            progress=progress if bar.enabled else None, plots=not args.no_plots, plan_=p, worst=worst)
    except KeyboardInterrupt:
        bar.close()
        print(f"drake-vs: interrupted; {_resume_line(args.out)}", file=sys.stderr)
        return 130
    except CampaignError as ex:
        bar.close()
        print(f"drake-vs: {ex}" + (f"; {_resume_line(args.out)}" if ex.resumable else ""), file=sys.stderr)
        return EXIT_ENVIRONMENT
    finally:
        bar.close()
        _close(client, cluster)
        quiet_client.setLevel(level)
    o = summary["overall"]
    rate = "n/a" if o["success_rate"] is None else f"{100 * o['success_rate']:.1f} %"
    crit = summary["criterion"]
    rule = "status converged" if not crit else " and ".join(f"{m} <= {b:g}" for m, b in crit.items())
    print(f"succeeded      {o['succeeded']} of {o['ran']} run ({rate}, 95 % CI "
          f"{100 * o['ci95'][0]:.1f}..{100 * o['ci95'][1]:.1f} %; {rule}); {o['refused']} refused "
          f"(bad_parameters, not run); statuses {summary['statuses']}")
    if summary.get("worst"):
        print(f"worst runs     {len(summary['worst'])} re-run into {args.out}/{WORST_DIR}/ (runs "
              + ", ".join(str(e["run"]) for e in summary["worst"]) + ")")
    print(f"results in     {args.out}/ (report.html, results.parquet, summary.json, table.md, "
          + "".join(f"{f}, " for f in summary.get("plots", [])) + "parts/)")
    return EXIT_OK


__all__ = ["run_one", "run_batch", "batches", "run_campaign", "check_out", "plan", "Plan", "campaign_hash",
           "read_rows", "prepare_out", "locked", "connect", "check_scheduler", "max_workers", "add_parser",
           "cmd", "CampaignError"]
