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
(one per finished batch, written atomically as it arrives: an interrupted campaign resumes
with ``--resume``), ``results.parquet`` (all rows, by run index), ``summary.json``
(success rate with a 95 % Clopper-Pearson interval per grid cell) and the plots of
:mod:`drake_vs.app.campaign.plots` (``domain.png``, ``convergence_time.png``,
``sensitivity.png``; ``--no-plots``: none).

A run that fails (its sampled values refused by the scenario, or an internal error) is a
row with ``status`` ``bad_parameters`` or ``error`` and its ``message``; it never stops the
campaign.  ``wall_time_s`` is the only column that differs between repetitions of a
campaign.
"""
from __future__ import annotations

import ctypes
import dataclasses
import glob
import hashlib
import importlib.util
import json
import math
import os
import sys
import time

import numpy as np

from drake_vs.app import builders
from drake_vs.app.campaign.fast import eligible, run_batch_fast
from drake_vs.app.campaign.schema import (DIAGRAM_BATCH, FAST_BATCH, ROBOT_BATCH, Campaign, load_campaign,
                                          parse_campaign)
from drake_vs.app.campaign.summary import summarize
from drake_vs.app.errors import ScenarioError
from drake_vs.app.progress import Progress
from drake_vs.app.scenario import parse_scenario
from drake_vs.perception import learned_threads

EXIT_OK, EXIT_BAD_INPUT = 0, 2
#: torch threads of a learned network on a worker (one per worker: a worker per core)
WORKER_THREADS = 1
#: s: how long to wait for ``--scheduler`` before refusing it
CONNECT_TIMEOUT = 10.0


class CampaignError(RuntimeError):
    """A campaign that cannot start (its --out, its scheduler)."""


# --- one run, on a worker ---------------------------------------------------------------------

def _row_metrics(summary: dict, log: dict, camera, metrics: tuple) -> dict:
    row = {}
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
        elif m.startswith("peak_"):
            row[m] = float(summary.get("limits", {}).get(m, math.nan))
        elif m == "wall_time_s":
            continue                                    # set by the caller
        else:
            v = summary.get(m)
            row[m] = math.nan if v is None and m not in ("status", "message") else v
    return row


def run_one(scenario_text: str, source: str, overrides: list[str], metrics: tuple) -> dict:
    """One run: parse the scenario with ``overrides``, simulate, and return its metrics."""
    from drake_vs.app import runner
    t0 = time.perf_counter()
    try:
        sc = parse_scenario(scenario_text, source=source, overrides=overrides)
    except ScenarioError as ex:
        row = {m: math.nan for m in metrics}
        row.update(status="bad_parameters", message=str(ex))
    else:
        try:
            result = runner.run(scenario=sc, out_dir=None, make_plots=False)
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
              indices: list[int]) -> list[dict]:
    """The rows of runs ``indices`` (executed on a worker; plain data in and out: the
    campaign's and the base scenario's texts as the client read them).  A learned network
    runs on one torch thread here, whatever its scenario's ``threads`` key says
    (:func:`drake_vs.perception.learned_threads.at_most`): a cluster has a worker per core."""
    _tune_malloc()
    c = parse_campaign(campaign_text, base_dir, source=source, try_values=False, scenario_text=scenario_text)
    p = plan(c)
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
    that run's ``bad_parameters``), ``why`` (None: the fast path, else why not) and
    ``batch`` (runs per task: the campaign's ``batch_size``, else by the path)."""
    base: object
    why: str | None
    batch: int

    @property
    def fast(self) -> bool:
        return self.why is None


def plan(c: Campaign) -> Plan:
    """The :class:`Plan` of ``c`` (:func:`drake_vs.app.campaign.fast.eligible`)."""
    sc = parse_scenario(c.scenario_text, source=c.scenario_path, overrides=list(c.fixed), check_start=False)
    why = (eligible(sc, list(c.parameters), c.metrics if c.metrics_explicit else ()) if c.fast_path
           else "fast_path: false")
    batch = c.batch_size or (FAST_BATCH if why is None else ROBOT_BATCH if sc.is_robot else DIAGRAM_BATCH)
    return Plan(sc, why, batch)


# --- the client --------------------------------------------------------------------------------

def batches(c: Campaign, done: set[int], size: int) -> list[list[int]]:
    """Consecutive run indices in batches of ``size``, skipping the ``done`` ones
    (batch k holds runs [k size, (k + 1) size))."""
    out = []
    for start in range(0, c.n_runs, size):
        todo = [i for i in range(start, min(start + size, c.n_runs)) if i not in done]
        if todo:
            out.append(todo)
    return out


def _parts_dir(out_dir: str) -> str:
    return os.path.join(out_dir, "parts")


def read_rows(out_dir: str):
    """All rows written so far (a pandas DataFrame, by run index; empty without parts)."""
    import pandas as pd
    files = sorted(glob.glob(os.path.join(_parts_dir(out_dir), "*.parquet")))
    if not files:
        return pd.DataFrame()
    df = pd.concat([pd.read_parquet(f) for f in files], ignore_index=True)
    return df.drop_duplicates("run").sort_values("run").reset_index(drop=True)


def _write_part(out_dir: str, rows: list[dict]) -> str:
    import pandas as pd
    first = min(r["run"] for r in rows)
    path = os.path.join(_parts_dir(out_dir), f"runs-{first:09d}-{len(rows)}.parquet")
    tmp = path + ".tmp"
    pd.DataFrame(rows).to_parquet(tmp, index=False)
    os.replace(tmp, path)                   # atomic: a part is whole or absent
    return path


def check_out(c: Campaign, out_dir: str, resume: bool) -> None:
    """Refuse ``out_dir`` unless it is new, or (``resume``) holds this campaign: the same
    campaign file and the same base scenario text.  Writes nothing."""
    saved = os.path.join(out_dir, "campaign.yaml")
    saved_scenario = os.path.join(out_dir, "scenario.yaml")
    has_parts = bool(glob.glob(os.path.join(_parts_dir(out_dir), "*.parquet")))
    if os.path.exists(out_dir) and not os.path.isdir(out_dir):
        raise CampaignError(f"--out {out_dir}: not a folder")
    if not (os.path.exists(saved) or has_parts):
        return
    if not resume:
        raise CampaignError(f"--out {out_dir}: holds a campaign's results; --resume continues it "
                            "(or choose another folder)")
    for path, text, what in ((saved, c.text, "campaign file"), (saved_scenario, c.scenario_text, "base scenario")):
        try:
            with open(path, encoding="utf-8") as f:
                same = f.read() == text
        except OSError:
            raise CampaignError(f"--resume: {path} is missing: {out_dir} is not a campaign folder "
                                "this version wrote; choose another --out") from None
        if not same:
            raise CampaignError(f"--resume: the {what} differs from {path}; a resumed campaign must "
                                "be the same (or choose another --out)")


def prepare_out(c: Campaign, out_dir: str, resume: bool) -> set[int]:
    """:func:`check_out`, then create ``out_dir`` with the campaign file and the base
    scenario as run (``campaign.yaml``, ``scenario.yaml``); the runs already done."""
    check_out(c, out_dir, resume)
    os.makedirs(_parts_dir(out_dir), exist_ok=True)
    for name, text in (("campaign.yaml", c.text), ("scenario.yaml", c.scenario_text)):
        with open(os.path.join(out_dir, name), "w", encoding="utf-8") as f:
            f.write(text)
    done = read_rows(out_dir)
    return set() if done.empty else set(int(i) for i in done["run"])


def connect(workers: int | None, scheduler: str | None):
    """A dask Client: on ``scheduler`` (refused with a message if it does not answer
    within :data:`CONNECT_TIMEOUT`) or on a new LocalCluster of ``workers`` processes."""
    from distributed import Client, LocalCluster
    if scheduler:
        try:
            return Client(scheduler, timeout=CONNECT_TIMEOUT), None
        except (OSError, TimeoutError, ValueError) as ex:
            raise CampaignError(f"--scheduler {scheduler}: cannot connect ({type(ex).__name__}: {ex})") from None
    n = workers or os.cpu_count() or 1
    cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address=":0")
    return Client(cluster), cluster


def run_campaign(c: Campaign, out_dir: str, *, client, campaign_dir: str, source: str,
                 resume: bool = False, progress=None, plots: bool = True, plan_: Plan | None = None) -> dict:
    """Run the runs not yet in ``out_dir`` on ``client`` (``resume``: ``out_dir`` may hold
    this campaign's earlier rows); write parts as they arrive, then ``results.parquet``,
    ``summary.json`` and (``plots``) the figures of :mod:`drake_vs.app.campaign.plots`;
    return the summary (``plan_``: the campaign's :func:`plan`, if the caller has it)."""
    from distributed import as_completed
    p = plan_ or plan(c)
    done = prepare_out(c, out_dir, resume)
    todo = batches(c, done, p.batch)
    tag = hashlib.sha256((c.text + "\0" + c.scenario_text).encode()).hexdigest()[:12]
    # keys unique to this campaign: another campaign on a shared scheduler never gets these rows
    futures = [client.submit(run_batch, c.text, c.scenario_text, campaign_dir, source, b, pure=False,
                             key=f"drake-vs-{tag}-batch-{b[0]}")
               for b in todo]
    finished, failed = len(done), 0
    if progress is not None:
        progress(finished, c.n_runs, failed)
    for fut in as_completed(futures):
        rows = fut.result()
        _write_part(out_dir, rows)
        finished += len(rows)
        failed += sum(r.get("status") not in ("converged",) for r in rows)
        if progress is not None:
            progress(finished, c.n_runs, failed)
    df = read_rows(out_dir)
    df.to_parquet(os.path.join(out_dir, "results.parquet"), index=False)
    summary = summarize(c, df)
    if plots and len(df):
        from drake_vs.app.campaign.plots import write_plots
        summary["plots"] = [os.path.basename(f) for f in write_plots(c, df, out_dir, p.base.servo_period)]
    with open(os.path.join(out_dir, "summary.json"), "w", encoding="utf-8") as f:
        json.dump(summary, f, indent=2, allow_nan=False, default=_json_default)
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
                                   "done, 2 bad campaign / --out / scheduler.")
    p.add_argument("campaign", help="campaign YAML file (see diagrams/campaign_*.yaml)")
    p.add_argument("--out", required=True, help="output folder")
    p.add_argument("--workers", type=int, default=None, metavar="N",
                   help="worker processes of the local cluster (default: the CPU count)")
    p.add_argument("--scheduler", metavar="ADDRESS", help="an existing dask scheduler, e.g. tcp://host:8786")
    p.add_argument("--resume", action="store_true", help="continue the campaign already in --out")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument("--dry-run", action="store_true",
                   help="check the campaign file (every key path, every parameter's extremes) and "
                        "print the plan; run nothing, write nothing")
    p.add_argument("--no-plots", action="store_true",
                   help="skip domain.png, convergence_time.png and sensitivity.png")
    p.set_defaults(func=cmd)


def cmd(args) -> int:
    if args.workers is not None and not 1 <= args.workers <= 256:
        print(f"drake-vs: --workers must be in [1, 256], got {args.workers}", file=sys.stderr)
        return EXIT_BAD_INPUT
    if args.workers is not None and args.scheduler:
        print("drake-vs: --workers is for the local cluster; --scheduler uses the cluster's own workers",
              file=sys.stderr)
        return EXIT_BAD_INPUT
    missing = [m for m in ("distributed", "pandas", "pyarrow") if importlib.util.find_spec(m) is None]
    if missing:
        print(f"drake-vs: campaign needs the 'campaign' extra ({', '.join(missing)} missing): "
              "pip install 'drake-vs[campaign]'", file=sys.stderr)
        return EXIT_BAD_INPUT
    try:
        c = load_campaign(args.campaign)
        p = plan(c)
        line = (f"campaign       {c.name}: {c.n_runs} runs ({c.n_cells} cells x {c.repeats}), batches of "
                f"{p.batch}, " + ("the fast path (batched stepper)" if p.fast else f"full diagrams ({p.why})"))
        if getattr(args, "dry_run", False):
            print(line)
            print("dry run        the campaign file and every parameter's extremes were checked; nothing run")
            return EXIT_OK
        check_out(c, args.out, args.resume)          # nothing written before the cluster answers
        client, cluster = connect(args.workers, args.scheduler)
    except (ScenarioError, CampaignError) as ex:
        print(f"drake-vs: bad input: {ex}", file=sys.stderr)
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
    try:
        print(line)
        print(f"dashboard      {client.dashboard_link}")
        summary = run_campaign(c, args.out, client=client, campaign_dir=os.path.dirname(
            os.path.abspath(args.campaign)), source=args.campaign, resume=args.resume,
            progress=progress if bar.enabled else None, plots=not args.no_plots, plan_=p)
    except KeyboardInterrupt:
        bar.close()
        parts = len(glob.glob(os.path.join(_parts_dir(args.out), "*.parquet")))
        print(f"drake-vs: interrupted; {parts} finished batch(es) kept in {args.out}/parts: "
              "the same command with --resume continues", file=sys.stderr)
        return 130
    finally:
        bar.close()
        client.close()
        if cluster is not None:
            cluster.close()
    o = summary["overall"]
    print(f"converged      {o['converged']} of {o['runs']} ({100 * o['success_rate']:.1f} %, 95 % CI "
          f"{100 * o['ci95'][0]:.1f}..{100 * o['ci95'][1]:.1f} %); statuses {summary['statuses']}")
    print(f"results in     {args.out}/ (results.parquet, summary.json, "
          + "".join(f"{f}, " for f in summary.get("plots", [])) + "parts/)")
    return EXIT_OK


__all__ = ["run_one", "run_batch", "batches", "run_campaign", "check_out", "plan", "Plan",
           "read_rows", "prepare_out", "connect", "add_parser", "cmd", "CampaignError"]
