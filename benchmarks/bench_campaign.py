"""Campaign throughput (issue 14): the fast path and the robot diagrams on dask.

* fast path: ``diagrams/ibvs_four_points.yaml``, 100 000 runs of 300 steps (no early stop:
  ``stop_at_threshold: false``), the start's rotation about the optical axis, its lateral
  offset and the gain drawn per run; ``drake-vs campaign --workers 2`` end to end (cluster
  start, batches of 10 000, Parquet parts, summary, no plots);
* robot: ``diagrams/eye_in_hand_ibvs.yaml`` (full diagrams, rendering, 1 kHz arm), 8 runs
  (corner noise 0 / 0.5 / 1 / 1.5 px x 2 repeats), with ``--workers 1`` and ``--workers 2``:
  runs per second and their ratio (the renderer's threads count: each worker renders).

    .venv/bin/python benchmarks/bench_campaign.py [--fast-runs N] [--robot-runs-per-value K] [--write]

``--write`` replaces the "Campaigns (issue 14)" section of benchmarks/RESULTS.md.
"""
from __future__ import annotations

import argparse
import datetime
import os
import sys
import tempfile
import time
import types
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "benchmarks"))
from _report import OtherLoad, cpu_model, sh, versions, write_section  # noqa: E402

BEGIN, END = "<!-- bench_campaign:begin -->", "<!-- bench_campaign:end -->"
D = ROOT / "diagrams"

FAST = """
name: bench_fast
scenario: {scenario}
set: ["stop={{max_steps: 300, error_threshold: null, pixel_error_threshold: 1.0, stop_at_threshold: false}}"]
master_seed: 1
repeats: {runs}
parameters:
  initial.theta_u_deg[2]: !Uniform {{low: 0.0, high: 90.0}}
  initial.translation[0]: !Uniform {{low: -0.1, high: 0.1}}
  servo.gain.value: !Uniform {{low: 0.5, high: 1.5}}
metrics: [status, steps, final_pixel_error_norm]
"""

ROBOT = """
name: bench_robot
scenario: {scenario}
master_seed: 1
repeats: {repeats}
parameters:
  platform.sensor.corner_noise: !Grid {{values: [0.0, 0.5, 1.0, 1.5]}}
seed_keys: [platform.sensor.noise_seed]
metrics: [status, steps, final_true_pixel_error_norm, wall_time_s]
"""


def _campaign(text: str, workers: int, tmp: Path, name: str):
    from drake_vs.app.campaign import command as campaign
    path = tmp / f"{name}.yaml"
    path.write_text(text)
    out = tmp / f"{name}-{workers}"
    args = types.SimpleNamespace(campaign=str(path), out=str(out), workers=workers, scheduler=None,
                                 resume=False, quiet=True, no_plots=True, dry_run=False)
    t0 = time.perf_counter()
    code = campaign.cmd(args)
    wall = time.perf_counter() - t0
    if code != 0:
        raise SystemExit(f"campaign {name} exited {code}")
    return wall, campaign.read_rows(str(out))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--fast-runs", type=int, default=100_000)
    ap.add_argument("--robot-runs-per-value", type=int, default=2)
    ap.add_argument("--write", action="store_true")
    a = ap.parse_args()
    lines = []
    with tempfile.TemporaryDirectory() as tmp, OtherLoad() as load:
        tmp = Path(tmp)
        wall, df = _campaign(FAST.format(scenario=D / "ibvs_four_points.yaml", runs=a.fast_runs), 2, tmp, "fast")
        steps = int(df["steps"].sum())
        statuses = df["status"].value_counts().to_dict()
        lines.append(f"| fast path, {a.fast_runs} runs, 2 workers | {wall:.1f} | {a.fast_runs / wall:,.0f} runs/s | "
                     f"{steps:,} run-steps, {1e6 * wall / steps:.2f} us per run-step end to end | {statuses} |")
        robot = ROBOT.format(scenario=D / "eye_in_hand_ibvs.yaml", repeats=a.robot_runs_per_value)
        rates = {}
        for workers in (1, 2):
            wall, df = _campaign(robot, workers, tmp, "robot")
            rates[workers] = len(df) / wall
            lines.append(f"| robot, {len(df)} runs, {workers} worker{'s' if workers > 1 else ''} | {wall:.1f} | "
                         f"{rates[workers]:.3f} runs/s | mean run wall {df['wall_time_s'].mean():.1f} s | "
                         f"{df['status'].value_counts().to_dict()} |")
    ratio = rates[2] / rates[1]
    now = datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
    text = "\n".join([
        BEGIN, "## Campaigns (issue 14)", "",
        f"- date: {now}, code {sh(['git', 'rev-parse', '--short', 'HEAD'])} + working tree; machine: "
        f"{cpu_model()}, {os.cpu_count()} cores, other load {load.cores:.1f} cores",
        "- " + ", ".join(f"{k} {v}" for k, v in versions(["numpy", "drake", "dask", "distributed", "pandas",
                                                          "pyarrow"]).items()),
        "- command: `.venv/bin/python benchmarks/bench_campaign.py --write`; wall: the whole "
        "`drake-vs campaign` call (cluster start and stop, parts, summary; no plots)", "",
        "| campaign | wall (s) | throughput | | statuses |", "|---|---|---|---|---|", *lines, "",
        f"Robot throughput, 2 workers / 1 worker: **{ratio:.2f}x**.", "",
        "Before `drake_vs.app.campaign.command._tune_malloc` (b6ed3fe), the same fast-path campaign took "
        "45.5 s: dask starts its workers with `MALLOC_TRIM_THRESHOLD_=65536`, which pins glibc's "
        "mmap threshold at 128 KiB, and a 10 000-run batch then took 6-7 s in a worker against 2.1 s "
        "in a plain process (the robot runs: 14.1 s each against 11.2 s).", END])
    print(text)
    if a.write:
        write_section(text, BEGIN, END, ROOT / "benchmarks" / "RESULTS.md")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
