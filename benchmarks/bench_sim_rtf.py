"""The robot diagram's simulation alone, in one process: real-time factor by wall and by CPU time.

    .venv/bin/python benchmarks/bench_sim_rtf.py [--runs N] [--set KEY=VALUE ...]

Builds diagrams/eye_in_hand_ibvs.yaml's diagram (390 servo steps, 13 s simulated, meshcat
off, ``stop_at_threshold`` false) ``--runs`` times (default 2) and times ``simulate`` alone
(no logs written, no plots): RTF = simulated s / wall s, and simulated s / process CPU s
(steadier on a shared machine: the software renderer's second thread counts in both).
To compare two checkouts, run it from outside the repository with ``PYTHONPATH`` naming the
other checkout (``python -m`` and a script in the repository put the repository first on
sys.path).  ``--set``: scenario overrides, e.g. a 320x240 camera.
"""
from __future__ import annotations

import argparse
import time
from pathlib import Path

SCENARIO = Path(__file__).resolve().parents[1] / "diagrams" / "eye_in_hand_ibvs.yaml"


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--runs", type=int, default=2)
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    args = p.parse_args(argv)
    import drake_vs
    from drake_vs.app.builders import make_diagram, make_stop_rule
    from drake_vs.app.scenario import load_scenario
    from drake_vs.diagrams.simulation import simulate
    sc = load_scenario(str(SCENARIO), ["stop.stop_at_threshold=false", "stop.max_steps=390",
                                       "platform.meshcat=false", *args.set])
    figures = []
    for _ in range(args.runs):
        system = make_diagram(sc)
        t, c = time.perf_counter(), time.process_time()
        sim = simulate(system, make_stop_rule(sc))
        wall, cpu = time.perf_counter() - t, time.process_time() - c
        simulated = sim.simulator.get_context().get_time()
        figures.append((simulated / wall, simulated / cpu))
    print(f"{Path(drake_vs.__file__).parents[1]}: RTF by wall "
          + ", ".join(f"{w:.3f}" for w, _ in figures) + "; by CPU " + ", ".join(f"{c:.3f}" for _, c in figures))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
