"""``drake-vs run --record`` / ``--rosbag``: the MCAP and ROS 2 bag writes' cost and the files'
size per simulated second.

    .venv/bin/python benchmarks/bench_record.py [--runs N]

For diagrams/ibvs_four_points.yaml (free-flying, 300 steps of 40 ms: 12 s simulated, no
image topic) and diagrams/eye_in_hand_ibvs.yaml (robot, 300 steps at 30 Hz: 10 s, every
640 x 480 frame kept): the whole run without and with ``--record`` (the robot's full-size
frame recorder runs inside the simulation) and ``write_mcap`` alone (after the run); then
with ``--rosbag`` (MCAP storage, and SQLite3) and ``write_rosbag`` alone; each the median of
``--runs`` (default 3) runs in this process; per simulated second, and the file's (the bag
folder's) size.  Prints a table with the machine's load (``os.getloadavg``) before and after.
"""
from __future__ import annotations

import argparse
import os
import statistics
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = ("ibvs_four_points.yaml", "eye_in_hand_ibvs.yaml")


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--runs", type=int, default=3)
    args = p.parse_args(argv)
    from drake_vs.app import runner
    from drake_vs.app.output import mcap_recording, rosbag_recording
    from drake_vs.app.scenario import load_scenario

    timed: list[float] = []

    def timing(write):
        def timed_write(*a, **k):
            t = time.perf_counter()
            try:
                return write(*a, **k)
            finally:
                timed.append(time.perf_counter() - t)
        return timed_write

    mcap_recording.write_mcap = timing(mcap_recording.write_mcap)
    rosbag_recording.write_rosbag = timing(rosbag_recording.write_rosbag)
    bag_rows = []
    load0 = os.getloadavg()
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for name in SCENARIOS:
            scenario = load_scenario(str(ROOT / "diagrams" / name), ["platform.meshcat=false"] if "eye" in name else [])
            runner.run(scenario=scenario)                       # warm-up: imports, model loading
            plain, recorded, writes = [], [], []
            for i in range(args.runs):
                t = time.perf_counter()
                result = runner.run(scenario=scenario)
                plain.append(time.perf_counter() - t)
                path = os.path.join(tmp, f"{i}.mcap")
                timed.clear()
                t = time.perf_counter()
                result = runner.run(scenario=scenario, record=path)
                recorded.append(time.perf_counter() - t)
                writes.append(timed[0])
                size = os.path.getsize(path)
            for storage in ("mcap", "sqlite3"):
                bag_runs, bag_writes = [], []
                for i in range(args.runs):
                    bag = os.path.join(tmp, f"{name}-{storage}-{i}")
                    timed.clear()
                    t = time.perf_counter()
                    bag_result = runner.run(scenario=scenario, rosbag=bag, rosbag_storage=storage)
                    bag_runs.append(time.perf_counter() - t)
                    bag_writes.append(timed[0])
                    bag_size = sum(f.stat().st_size for f in Path(bag).iterdir())
                bag_rows.append((name.removesuffix(".yaml"), storage, sum(bag_result.rosbag.messages.values()),
                                 bag_size, statistics.median(bag_runs), statistics.median(bag_writes)))
            sim_s = len(result.log["t"]) * scenario.servo_period
            plain_s, rec_s, write_s = (statistics.median(x) for x in (plain, recorded, writes))
            counts = result.recording.messages
            rows.append((name.removesuffix(".yaml"), sim_s, counts.get("/camera/image", 0),
                         sum(counts.values()), size, plain_s, rec_s, write_s))
    load1 = os.getloadavg()
    print(f"load average before {load0[0]:.2f} {load0[1]:.2f} {load0[2]:.2f}, "
          f"after {load1[0]:.2f} {load1[1]:.2f} {load1[2]:.2f} ({os.cpu_count()} CPUs); median of {args.runs} runs")
    print("| scenario | simulated s | images | messages | file MB | MB / sim s | run s (no record) | "
          "run s (--record) | write_mcap s | write s / sim s | run overhead s / sim s |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for name, sim_s, images, messages, size, plain_s, rec_s, write_s in rows:
        print(f"| {name} | {sim_s:.2f} | {images} | {messages} | {size / 1e6:.3f} | {size / 1e6 / sim_s:.3f} | "
              f"{plain_s:.2f} | {rec_s:.2f} | {write_s:.3f} | {write_s / sim_s:.4f} | {(rec_s - plain_s) / sim_s:.4f} |")
    print()
    print("| scenario | --rosbag storage | messages | bag MB | MB / sim s | run s (--rosbag) | write_rosbag s | "
          "write s / sim s | run overhead s / sim s |")
    print("|---|---|---|---|---|---|---|---|---|")
    plain_of = {row[0]: (row[1], row[5]) for row in rows}
    for name, storage, messages, size, run_s, write_s in bag_rows:
        sim_s, plain_s = plain_of[name]
        print(f"| {name} | {storage} | {messages} | {size / 1e6:.3f} | {size / 1e6 / sim_s:.3f} | {run_s:.2f} | "
              f"{write_s:.3f} | {write_s / sim_s:.4f} | {(run_s - plain_s) / sim_s:.4f} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
