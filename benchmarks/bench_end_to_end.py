"""What users wait for: ``drake-vs run`` end to end, logs, summary, plots and report included.

    .venv/bin/python benchmarks/bench_end_to_end.py [--repeat N] [--cases a,b] [--json FILE]

Each case runs the CLI twice per repeat, at a short and a long run length
(``stop.max_steps``, with ``stop.stop_at_threshold=false`` so both lengths run in full), in
fresh processes; the difference of the two wall times over the difference of the two
simulated times cancels what does not scale with the run (start-up, imports, the diagram
build, writing the report):

* robot cases: the real-time factor RTF = (t_long - t_short) / (wall_long - wall_short);
* free-flying cases: steps per second = (N_long - N_short) / (wall_long - wall_short).

To time another checkout, set ``PYTHONPATH`` to it (the runs start in their own folders,
so the repository this script is in does not shadow it).  ``--no-plots`` runs without the PNG plots (the report is still written).  Repeats are interleaved (short, long, short, long, ...); the figure is the median over the
repeats, with their range.  The 1-minute load average is read before and after (the machine
is shared: compare runs by it).  Cases:

* ``robot_640``: diagrams/eye_in_hand_ibvs.yaml (640x480 RGB-D at 30 Hz, 1 kHz joint loop),
  90 and 390 servo steps (3 s and 13 s);
* ``robot_320``: the same at 320x240 (fx, fy, cx, cy halved);
* ``free_flying``: diagrams/ibvs_four_points.yaml, 1 000 and 11 000 steps.
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
CLI = [sys.executable, "-m", "drake_vs.app.entry"]

CASES = {
    "robot_640": ("eye_in_hand_ibvs.yaml", ["platform.meshcat=false"], (90, 390), "rtf"),
    "robot_320": ("eye_in_hand_ibvs.yaml", ["platform.meshcat=false", "camera.width=320", "camera.height=240",
                                            "camera.fx=400", "camera.fy=400", "camera.cx=159.5",
                                            "camera.cy=119.5"], (90, 390), "rtf"),
    "free_flying": ("ibvs_four_points.yaml", [], (1000, 11000), "steps_per_s"),
}


def load_average() -> float:
    return os.getloadavg()[0]


def run(scenario: str, overrides: list[str], steps: int, plots: bool = True) -> tuple[float, float, int]:
    """(wall s, simulated s, steps) of one ``drake-vs run``."""
    with tempfile.TemporaryDirectory() as out:
        args = CLI + ["run", str(ROOT / "diagrams" / scenario), "--out", out, "--quiet"] + ([] if plots else ["--no-plots"]) + [
                      "--set", "stop.stop_at_threshold=false", "--set", f"stop.max_steps={steps}"]
        for o in overrides:
            args += ["--set", o]
        t0 = time.perf_counter()
        # in the run folder: ``python -m`` puts the working folder first on sys.path, so a
        # run from the repository would import it whatever PYTHONPATH says (another checkout)
        done = subprocess.run(args, capture_output=True, text=True, cwd=out)
        wall = time.perf_counter() - t0
        if done.returncode not in (0, 1):
            raise SystemExit(f"{' '.join(args)} exited {done.returncode}:\n{done.stderr}")
        summary = json.loads(Path(out, "summary.json").read_text())
    steps = int(summary["steps"])         # (free-flying summaries give steps and the period)
    return wall, float(summary.get("simulated_time", steps * summary["period"])), steps


def bench(name: str, repeat: int, plots: bool = True) -> dict:
    scenario, overrides, (short, long), kind = CASES[name]
    figures, walls = [], []
    for _ in range(repeat):
        w0, t0, n0 = run(scenario, overrides, short, plots)
        w1, t1, n1 = run(scenario, overrides, long, plots)
        walls.append((w0, w1))
        figures.append((t1 - t0) / (w1 - w0) if kind == "rtf" else (n1 - n0) / (w1 - w0))
    return {"case": name, "kind": kind, "median": statistics.median(figures), "min": min(figures),
            "max": max(figures), "walls": walls, "lengths": (short, long)}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--repeat", type=int, default=3)
    p.add_argument("--cases", default=",".join(CASES))
    p.add_argument("--json", help="also write the figures to this file")
    p.add_argument("--no-plots", action="store_true", help="runs without the PNG plots (drake-vs run --no-plots)")
    args = p.parse_args(argv)
    results = {"load_before": load_average(), "cases": []}
    for name in args.cases.split(","):
        r = bench(name, args.repeat, plots=not args.no_plots)
        results["cases"].append(r)
        unit = "RTF" if r["kind"] == "rtf" else "steps/s"
        print(f"{name}: {unit} {r['median']:.4g} ({r['min']:.4g}-{r['max']:.4g}); walls "
              + ", ".join(f"{a:.2f}/{b:.2f} s" for a, b in r["walls"]), flush=True)
    results["load_after"] = load_average()
    print(f"1-min load average: {results['load_before']:.2f} before, {results['load_after']:.2f} after")
    if args.json:
        Path(args.json).write_text(json.dumps(results, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
