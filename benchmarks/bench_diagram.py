"""Free-flying diagram benchmark: simulated servo steps per wall second, and where they go.

    .venv/bin/python benchmarks/bench_diagram.py [--repeat N] [--scenario PATH] [--write] [--profile]

On diagrams/ibvs_four_points.yaml (4-point IBVS, T = 0.04 s, 300 steps, stop_at_threshold
off so that all 300 steps run), built once through ``drake_vs.app.builders.make_diagram``:

(1) steps/s of ``drake_vs.diagrams.simulation.simulate`` (a new Simulator per run, as
    ``drake-vs run`` does; the build is excluded): ``--repeat`` runs (default 15) after one
    warm-up, median and best, with the process CPU time per step;
(2) the same run without the stop check (a Simulator on the same diagram, no monitor and
    no per-row callback, advanced to the 300th row's time): the stop check's cost is (1)
    minus (2);
(3) the cost of each system's handler, called directly (median of many calls) on the
    context a run ended with, upstream values already cached: the projector's projection
    cache and its four outputs, the camera's X_WC output and its integration, the servo
    controller's law cache (of which the task's ``compute`` alone), its diagnostics output
    and its update, the logger's record;
(4) the framework floor: the same number of Python LeafSystems, events, ports and port
    evaluations per step with trivial bodies (a discrete update reading a 6-vector input,
    cached vector outputs, a publish evaluating six ports), simulated the same way.

Only the public diagram API and the handlers' names are used, so the script runs
unchanged on an older checkout (for the "before" figures).  The machine may be shared:
the CPU time other processes took during (1) (from /proc/stat) is reported with it.
``--write`` replaces (or appends) this script's section of benchmarks/RESULTS.md.
"""
from __future__ import annotations

import argparse
import cProfile
import io
import json
import os
import pstats
import statistics
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(HERE))

import numpy as np                                                  # noqa: E402
from pydrake.common.value import AbstractValue                       # noqa: E402
from pydrake.systems.analysis import Simulator                       # noqa: E402
from pydrake.systems.framework import BasicVector, DiagramBuilder, LeafSystem  # noqa: E402

import _report                                                       # noqa: E402
from drake_vs.app.builders import make_diagram, make_stop_rule       # noqa: E402
from drake_vs.app.scenario import load_scenario                      # noqa: E402
from drake_vs.core import se3                                        # noqa: E402
from drake_vs.diagrams.simulation import simulate                    # noqa: E402

RESULTS = HERE / "RESULTS.md"
BEGIN, END = "<!-- bench_diagram:begin -->", "<!-- bench_diagram:end -->"
SCENARIO = "diagrams/ibvs_four_points.yaml"


def _busy_other() -> tuple[float, float]:
    """(total jiffies, jiffies of all CPUs not idle) from /proc/stat."""
    with open("/proc/stat") as f:
        fields = [float(x) for x in f.readline().split()[1:]]
    idle = fields[3] + fields[4]
    return sum(fields), sum(fields) - idle


def time_simulate(system, sc, repeat: int):
    """Wall and CPU seconds of ``simulate`` per run, and the rows of the last run."""
    simulate(system, make_stop_rule(sc))                 # warm-up
    wall, cpu = [], []
    for _ in range(repeat):
        stop = make_stop_rule(sc)
        c0, t0 = time.process_time(), time.perf_counter()
        sim = simulate(system, stop)
        wall.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
    return wall, cpu, sim


def time_no_stop(system, steps: int, repeat: int) -> list[float]:
    t_end = system.servo_offset + (steps - 1) * system.period
    out = []
    for _ in range(repeat + 1):
        simulator = Simulator(system.diagram)
        simulator.set_target_realtime_rate(0.0)
        t0 = time.perf_counter()
        simulator.Initialize()
        simulator.AdvanceTo(t_end)
        out.append(time.perf_counter() - t0)
    return out[1:]


def _median_call(fn, n: int = 2000) -> float:
    """Median seconds of one ``fn()`` over batches of calls."""
    fn()
    batches = []
    per = max(1, n // 20)
    for _ in range(20):
        t0 = time.perf_counter()
        for _ in range(per):
            fn()
        batches.append((time.perf_counter() - t0) / per)
    return statistics.median(batches)


def handler_costs(system, sim) -> dict[str, float]:
    """Seconds per call of each system's handler on the context ``sim`` ended with."""
    root = sim.simulator.get_mutable_context()
    cam, proj, ctrl, log = system.camera, system.projector, system.controller, system.logger
    c_cam, c_proj = cam.GetMyContextFromRoot(root), proj.GetMyContextFromRoot(root)
    c_ctrl, c_log = ctrl.GetMyContextFromRoot(root), log.GetMyContextFromRoot(root)
    value = AbstractValue.Make(object())
    n = proj.num_points
    out = {}
    out["projector: projection cache"] = _median_call(lambda: proj._CalcProjection(c_proj, value))
    v2n, vn = BasicVector(2 * n), BasicVector(n)
    out["projector: features+depths+visible outputs"] = _median_call(
        lambda: (proj._CalcFeatures(c_proj, v2n), proj._CalcDepths(c_proj, vn), proj._CalcVisible(c_proj, vn)))
    X = AbstractValue.Make(cam.get_pose(c_cam))
    out["camera: X_WC output"] = _median_call(lambda: cam._CalcX_WC(c_cam, X))
    xd_cam = cam.AllocateDiscreteVariables()
    out["camera: integration (update)"] = _median_call(lambda: cam._Integrate(c_cam, xd_cam))
    twist = cam.GetInputPort("twist").Eval(c_cam)
    X_WC = cam.get_pose(c_cam)
    out["  of which se3_exp (core)"] = _median_call(lambda: se3.se3_exp(twist, system.period))
    out["  of which pose_to_vector (core)"] = _median_call(lambda: se3.pose_to_vector(X_WC))
    out["servo: law cache (_CalcServo)"] = _median_call(lambda: ctrl._CalcServo(c_ctrl, value))
    task = ctrl.tasks[0]
    xy = proj.GetOutputPort("features").Eval(c_proj).reshape(-1, 2)
    Z = proj.GetOutputPort("depths").Eval(c_proj)
    out["  of which task.compute (core)"] = _median_call(lambda: task.compute(xy, Z, None, t=1.0, t0=0.0))
    diag = BasicVector(ctrl.GetOutputPort("diagnostics").size())
    six = BasicVector(6)
    out["servo: twist + diagnostics outputs"] = _median_call(
        lambda: (ctrl._CalcTwist(c_ctrl, six), ctrl._CalcDiagnostics(c_ctrl, diag)))
    xd_ctrl = ctrl.AllocateDiscreteVariables()
    out["servo: update"] = _median_call(lambda: ctrl._Update(c_ctrl, xd_ctrl))
    out["logger: record (6 port Evals)"] = _median_call(lambda: log._Record(c_log), n=600)
    return out


# --- the framework floor ---------------------------------------------------------
class _Camera(LeafSystem):
    def __init__(self, T):
        super().__init__()
        self._x = self.DeclareDiscreteState(7)
        self._u = self.DeclareVectorInputPort("twist", 6)
        self.DeclareVectorOutputPort("X", 7, lambda c, o: o.SetFromVector(c.get_discrete_state(self._x).value()),
                                     {self.xd_ticket()})
        self.DeclareStateOutputPort("pose", self._x)
        self.DeclarePeriodicDiscreteUpdateEvent(T, 0.0, self._update)

    def _update(self, c, d):
        self._u.Eval(c)


class _Relay(LeafSystem):
    def __init__(self, in_sizes, sizes):
        super().__init__()
        self._in = [self.DeclareVectorInputPort(f"u{i}", s) for i, s in enumerate(in_sizes)]
        for i, s in enumerate(sizes):
            self.DeclareVectorOutputPort(f"y{i}", s, self._calc(s), {self.all_input_ports_ticket()})

    def _calc(self, s):
        def calc(c, o):
            for p in self._in:
                p.Eval(c)
            o.SetFromVector(np.zeros(s))
        return calc


class _Servo(_Relay):
    def __init__(self, T, n, ndiag):
        super().__init__([2 * n, n, n], [6, ndiag])
        self.DeclareDiscreteState(8)
        self.DeclarePeriodicDiscreteUpdateEvent(T, 0.0, lambda c, d: None)


class _Logger(LeafSystem):
    def __init__(self, T, sizes):
        super().__init__()
        self._in = [self.DeclareVectorInputPort(f"u{i}", s) for i, s in enumerate(sizes)]
        self.DeclarePeriodicPublishEvent(T, 0.0, self._publish)

    def _publish(self, c):
        for p in self._in:
            p.Eval(c)


def floor_steps_per_s(T, n, ndiag, steps, repeat) -> float:
    b = DiagramBuilder()
    cam = b.AddSystem(_Camera(T))
    proj = b.AddSystem(_Relay([7], [2 * n, n, n]))
    servo = b.AddSystem(_Servo(T, n, ndiag))
    log = b.AddSystem(_Logger(T, [7, 6, 2 * n, n, n, ndiag]))
    b.Connect(cam.get_output_port(0), proj.get_input_port(0))
    for i in range(3):
        b.Connect(proj.get_output_port(i), servo.get_input_port(i))
    b.Connect(servo.get_output_port(0), cam.get_input_port(0))
    for i, port in enumerate([cam.get_output_port(1), servo.get_output_port(0), proj.get_output_port(0),
                              proj.get_output_port(1), proj.get_output_port(2), servo.get_output_port(1)]):
        b.Connect(port, log.get_input_port(i))
    d = b.Build()
    ts = []
    for _ in range(repeat + 1):
        s = Simulator(d)
        t0 = time.perf_counter()
        s.Initialize()
        s.AdvanceTo((steps - 1) * T)
        ts.append(time.perf_counter() - t0)
    return steps / statistics.median(ts[1:])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=15)
    ap.add_argument("--scenario", default=SCENARIO)
    ap.add_argument("--write", action="store_true", help="write the section of benchmarks/RESULTS.md")
    ap.add_argument("--profile", action="store_true", help="print a cProfile table of one run")
    ap.add_argument("--json", help="also write the figures (us per step) to this JSON file")
    ap.add_argument("--before", help="a --json file of an earlier checkout: shown as a 'before' column")
    args = ap.parse_args(argv)
    os.chdir(ROOT)
    if args.repeat < 7:
        ap.error("--repeat must be at least 7")
    sc = load_scenario(args.scenario)
    t0 = time.perf_counter()
    system = make_diagram(sc)
    build_s = time.perf_counter() - t0
    j0 = _busy_other()
    wall, cpu, sim = time_simulate(system, sc, args.repeat)
    j1 = _busy_other()
    steps = len(sim.records["t"])
    if sim.stop.stop_at_threshold and sim.status.value == "converged" and steps < sim.stop.max_steps:
        print("note: the run stopped at its threshold before max_steps")
    busy = (j1[1] - j0[1]) / max(1.0, j1[0] - j0[0])        # fraction of all CPUs busy
    ncpu = os.cpu_count() or 1
    med, best = statistics.median(wall), min(wall)
    no_stop = time_no_stop(system, steps, args.repeat)
    costs = handler_costs(system, sim)
    floor = floor_steps_per_s(system.period, system.projector.num_points,
                              system.controller.GetOutputPort("diagnostics").size(), steps, args.repeat)
    us = lambda s: f"{s * 1e6:.1f}"                        # noqa: E731
    fig = {"simulate median": med / steps, "simulate best": best / steps,
           "simulate cpu": statistics.median(cpu) / steps,
           "no stop check": statistics.median(no_stop) / steps,
           "stop check": (med - statistics.median(no_stop)) / steps, "floor": 1 / floor,
           "busy": busy, "git": _report.sh(["git", "rev-parse", "--short", "HEAD"])}
    fig.update({"handler " + k: v for k, v in costs.items()})
    if args.json:
        Path(args.json).write_text(json.dumps(fig, indent=1), encoding="utf-8")
    before = json.loads(Path(args.before).read_text(encoding="utf-8")) if args.before else None
    def sps(x):
        return f"{1 / x:,.0f} steps/s ({us(x)} us/step)"

    def cells(key, fmt):
        now = fmt(fig[key])
        return f"| {fmt(before[key])} | {now} |" if before else f"| {now} |"

    head = "| measure | before | after |\n|---|---|---|" if before else "| measure | value |\n|---|---|"
    dirty = _report.sh(["git", "status", "--porcelain", "--untracked-files=no"]) not in ("", "?")
    lines = [BEGIN, "## Free-flying diagram steps per second", "",
             f"bench_diagram.py, 2026-12-15; {_report.cpu_model()}, {ncpu} CPUs; "
             f"drake {_report.versions(['drake']).get('drake', '?')}, numpy {np.__version__}, "
             f"Python {sys.version.split()[0]}; git {fig['git']}" + (" (+ uncommitted changes)" if dirty else "")
             + (f"; before: git {before['git']}" if before else ""), "",
             f"Command: `.venv/bin/python benchmarks/bench_diagram.py --repeat {args.repeat}"
             + (" --before BEFORE.json" if before else "") + (" --write" if args.write else "") + "`"
             + (" (BEFORE.json: `--json` of the same script run on the earlier checkout)" if before else ""), "",
             f"Scenario {args.scenario}: {steps} servo steps per run (the build, {build_s:.2f} s, excluded).", "",
             head,
             f"| `simulate`, median of {args.repeat} " + cells("simulate median", lambda x: f"**{sps(x)}**"),
             "| `simulate`, best run " + cells("simulate best", sps),
             "| `simulate`, process CPU time per step, median " + cells("simulate cpu", lambda x: f"{us(x)} us"),
             "| without the stop check (Simulator, no monitor or per-row callback) " + cells("no stop check", sps),
             "| stop check (difference of the medians) " + cells("stop check", lambda x: f"{us(x)} us/step"),
             "| framework floor: the same systems, events, ports and Evals with trivial bodies "
             + cells("floor", sps),
             f"| CPUs busy during the timed runs (all processes, /proc/stat; of {ncpu}) "
             + cells("busy", lambda x: f"{100 * x:.0f}%"),
             "", "Cost of each handler, called directly (median; upstream values cached; us per call):", "",
             "| handler | before | after |\n|---|---|---|" if before else "| handler | us per call |\n|---|---|"]
    for k in costs:
        b = before.get("handler " + k) if before else None
        lines.append(f"| {k} | " + (f"{us(b)} | " if before else "") + f"{us(costs[k])} |")
    total = sum(v for k, v in costs.items() if not k.startswith("  "))
    tb = sum(v for k, v in before.items() if k.startswith("handler ") and not k.startswith("handler  ")) if before else 0
    lines += ["| sum (one call each per step) | " + (f"{us(tb)} | " if before else "") + f"{us(total)} |", "", END]
    text = "\n".join(lines) + "\n"
    print(text)
    if args.profile:
        pr = cProfile.Profile()
        pr.enable()
        simulate(system, make_stop_rule(sc))
        pr.disable()
        buf = io.StringIO()
        pstats.Stats(pr, stream=buf).sort_stats("tottime").print_stats(25)
        print(buf.getvalue())
    if args.write:
        _report.write_section(text, BEGIN, END, RESULTS)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
