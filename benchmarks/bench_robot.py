"""Eye-in-hand robot diagram benchmarks: real-time factor and cost per component.

    .venv/bin/python benchmarks/bench_robot.py [--repeat N] [--write] [--profile]

On diagrams/eye_in_hand_ibvs.yaml (640x480 RGB-D camera at 30 Hz on the flange,
AprilTag detection, IBVS, 1 kHz arm and joint loop; meshcat off):

(1) real-time factor (RTF = simulated s / wall s) of ``simulate`` on the diagram
    of ``MakeEyeInHandDiagram`` (the shipped 300-step, ~10 s run; the build is
    timed separately and excluded), ``--repeat`` runs (default 5) in one process
    after a warm-up render (the process-cold VTK start-up is reported apart);
(2) the RTF of "everything but the camera rendering", two ways:
    A. the same scenario with the camera at 1 Hz (10 frames rendered, detected
       and servoed instead of 300; the command timeout and lost timeout are
       stretched to the 1 s period, which the safety layer requires);
    B. the 30 Hz runs of (1), with the rendering subtracted: wall time minus
       (frames x steady-state colour + depth render cost + the extra cost of the
       first render of a new diagram), all measured in this process;
(3) the cost of each component, measured directly (median over many calls):
    colour and depth render (full frames through the QueryObject of a built diagram, the arm
    positions nudged before each call so the cache is invalid); tag detection
    (``detect_tag_corners`` on a render) and ``sample_depth``; the servo law
    (``PointIbvs.compute`` of the servo's task); the 1 kHz Python chain
    (CommandTimeout twist, HandEyeTransform, JointVelocityResolver, each an
    output-port Eval after the time and arm state were changed, in a clone of
    the context a run of (1) ended with; JointVelocityIntegrator's update via
    ``EvalUniquePeriodicDiscreteUpdate``); the plant step (MultibodyPlant +
    SceneGraph of arm, table and tag, with the InverseDynamicsController
    tracking a fixed desired state, 1 s simulated at 1 kHz).
    Budget per simulated second: 30 x (render + detection + servo)
    + 1000 x (Python chain + plant step), against the measured wall time.
    Beyond the budget, measured the same way: render and detection with 20 ms
    of other CPU work before each call (as between two frames of a run: they
    cost more than back to back), and the plant step with the VTK renderer
    registered in its SceneGraph, as in the diagram (SceneGraph then moves the
    render engine's geometry at every pose update, i.e. every plant step).

The machine is shared: the CPU time other processes took during the runs and
the render measurements (from /proc/stat) is reported with the figures, as the
software renderer (llvmpipe, two threads) slows down markedly when a core is taken.

Target (from the issue): RTF >= 1 at 640x480 on two cores.  ``--write``
replaces (or appends) this script's section of benchmarks/RESULTS.md.
``--profile`` also prints a cProfile table of a 2 s (simulated) run.
"""
from __future__ import annotations

import argparse
import cProfile

import io
import math
import os
import pstats
import shlex
import statistics
import sys
import time
import timeit
from pathlib import Path

import numpy as np

import _report  # benchmarks/_report.py, next to this script

ROOT = Path(__file__).resolve().parents[1]
SCENARIO = ROOT / "diagrams" / "eye_in_hand_ibvs.yaml"
RESULTS = ROOT / "benchmarks" / "RESULTS.md"
BEGIN, END = "<!-- bench_robot:begin -->", "<!-- bench_robot:end -->"

TARGET_RTF = 1.0                 # real-time factor, at least
LOW_FPS = 1.0                    # camera rate of approach A
#: Render and detection are also timed with this much other CPU work before each call,
#: as in a run, where ~30 ms of the 1 kHz loop separate two frames: caches and the
#: renderer's threads are then cold, and a call costs more than back to back.
GAP_MS = 20.0


# --- helpers ------------------------------------------------------------------------------

def load():
    from drake_vs.app.scenario import load_scenario
    sc = load_scenario(str(SCENARIO))
    sc.platform.meshcat = False
    return sc


def low_rate(sc, fps: float = LOW_FPS):
    """``sc`` with the camera (and so the servo) at ``fps``, same simulated duration."""
    duration = sc.stop.max_steps / sc.platform.sensor.fps
    sc.platform.sensor.fps = fps
    sc.stop.max_steps = int(round(duration * fps))
    # CommandTimeout holds a command 1.5 frame periods and needs hold < timeout
    sc.platform.command_timeout = max(sc.platform.command_timeout, 2.0 / fps)
    sc.platform.lost_timeout = max(sc.platform.lost_timeout, 2.0 / fps)
    return sc


def stats(samples) -> dict:
    """median, 10th and 90th percentile, min, max of ``samples``."""
    a = np.asarray(samples, dtype=float)
    return {"med": float(np.median(a)), "p10": float(np.percentile(a, 10)),
            "p90": float(np.percentile(a, 90)), "min": float(a.min()), "max": float(a.max()), "n": a.size}


def num_frames(t_end: float, sensor) -> int:
    """Capture times offset + k / fps in [0, t_end] (one colour and one depth render each)."""
    return int(math.floor((t_end - sensor.capture_offset) * sensor.fps + 1e-6)) + 1


def busy(ms: float) -> None:
    """Keep the CPU busy with interpreter work for ``ms`` milliseconds."""
    end = time.perf_counter() + ms * 1e-3
    x = 0
    while time.perf_counter() < end:
        x += sum(range(200))


def _nudged(q, i: int) -> np.ndarray:
    """q moved by a distinct sub-microradian amount: invalidates caches, keeps the view."""
    return q + 1e-7 * ((i % 97) + 1)


# --- (1), (2A): whole-diagram runs --------------------------------------------------------

def run_once(sc) -> dict:
    from drake_vs.app.builders import make_diagram, make_stop_rule
    from drake_vs.diagrams.simulation import simulate
    t0 = time.perf_counter()
    system = make_diagram(sc)
    t1 = time.perf_counter()
    c1 = time.process_time()
    with _report.OtherLoad() as others:
        sim = simulate(system, make_stop_rule(sc))
    t2 = time.perf_counter()
    c2 = time.process_time()
    t_sim = sim.simulator.get_context().get_time()
    integrator = sim.simulator.get_integrator()
    return {"build": t1 - t0, "wall": t2 - t1, "cpu": c2 - c1, "sim": t_sim, "rtf": t_sim / (t2 - t1),
            "others": others.cores,
            "frames": num_frames(t_sim, sc.platform.sensor), "detections": system.detector.num_detections_run,
            "status": sim.status.value, "steps": int(sim.stop.steps), "command_timeout": sc.platform.command_timeout,
            "integrator_steps": integrator.get_num_steps_taken(),
            "system": system, "simulator": sim.simulator}


def bench_runs(sc, repeat: int) -> dict:
    runs = []
    for _ in range(repeat):
        if runs:                          # keep only the last run's diagram (and render engine)
            runs[-1].pop("system")
            runs[-1].pop("simulator")
        runs.append(run_once(sc))
    rtf = [r["rtf"] for r in runs]
    return {"runs": runs, "rtf": statistics.median(rtf), "rtf_range": (min(rtf), max(rtf)),
            "wall_per_s": statistics.median(r["wall"] / r["sim"] for r in runs),
            "build_ms": statistics.median(r["build"] for r in runs) * 1e3,
            "cpu_over_wall": min(r["cpu"] / r["wall"] for r in runs),
            "others": [r["others"] for r in runs]}


# --- (3) components -----------------------------------------------------------------------

class _FullFrameRenders:
    """The full 640x480 colour / depth renders of the diagram's camera, with an
    RgbdSensor-like port interface (``...output_port().Eval(ctx)``): the frame capture
    renders through SceneGraph's QueryObject, so these time what one full frame costs."""

    class _Port:
        def __init__(self, owner, kind):
            self._owner, self._kind = owner, kind

        def Eval(self, _ctx):
            return self._owner.render(self._kind)

    def __init__(self, system, context):
        from drake_vs.systems.frame_capture import RoiRenderer
        self._sg = system.diagram.GetSubsystemByName("scene_graph")
        self._context = context
        r = system.diagram.GetSubsystemByName("frame_capture")._renderer
        self._r = RoiRenderer(r.camera, r.parent_id, r.X_PC, r.renderer, roi_margin=None)
        self._cams = self._r._cameras(0, 0, r.camera.width, r.camera.height)

    def render(self, kind):
        query = self._sg.get_query_output_port().Eval(self._sg.GetMyContextFromRoot(self._context))
        X_WC = query.GetPoseInWorld(self._r.parent_id) @ self._r.X_PC
        world = query.inspector().world_frame_id()
        if kind == "color":
            return query.RenderColorImage(self._cams[0], world, X_WC)
        return query.RenderDepthImage(self._cams[1], world, X_WC)

    def color_image_output_port(self):
        return self._Port(self, "color")

    def depth_image_32F_output_port(self):
        return self._Port(self, "depth")


def _render_context(sc):
    from drake_vs.app.builders import make_diagram
    system = make_diagram(sc)
    context = system.diagram.CreateDefaultContext()
    return system, context, _FullFrameRenders(system, context), None


def bench_cold_render(sc) -> dict:
    """First colour + depth render of the process (VTK / OpenGL start-up); run first."""
    _, _, rgbd, rctx = _render_context(sc)
    t0 = time.perf_counter()
    rgbd.color_image_output_port().Eval(rctx)
    t1 = time.perf_counter()
    rgbd.depth_image_32F_output_port().Eval(rctx)
    t2 = time.perf_counter()
    return {"process_first_color_ms": (t1 - t0) * 1e3, "process_first_depth_ms": (t2 - t1) * 1e3}


def bench_render(sc, n: int = 50, n_gap: int = 25) -> dict:
    """Colour and depth render cost: back to back, and after GAP_MS of other CPU work each."""
    system, context, rgbd, rctx = _render_context(sc)
    plant, arm = system.plant, system.arm
    pctx = plant.GetMyMutableContextFromRoot(context)
    q0 = plant.GetPositions(pctx, arm).copy()
    color_port, depth_port = rgbd.color_image_output_port(), rgbd.depth_image_32F_output_port()
    t0 = time.perf_counter()
    color_port.Eval(rctx)
    t1 = time.perf_counter()
    depth_port.Eval(rctx)
    t2 = time.perf_counter()
    first = ((t1 - t0) * 1e3, (t2 - t1) * 1e3)

    def loop(port, count=n, gap_ms=0.0):
        out = []
        for i in range(count):
            plant.SetPositions(pctx, arm, _nudged(q0, i))
            if gap_ms:
                busy(gap_ms)
            a = time.perf_counter()
            port.Eval(rctx)
            out.append((time.perf_counter() - a) * 1e3)
        return out

    color, depth = stats(loop(color_port)), stats(loop(depth_port))
    color_gap = stats(loop(color_port, n_gap, GAP_MS))
    depth_gap = stats(loop(depth_port, n_gap, GAP_MS))
    plant.SetPositions(pctx, arm, q0)
    image = color_port.Eval(rctx).data.copy()
    depth_image = depth_port.Eval(rctx).data.copy()
    return {"color": color, "depth": depth, "color_gap": color_gap, "depth_gap": depth_gap,
            "first_color_ms": first[0], "first_depth_ms": first[1],
            "image": image, "depth_image": depth_image, "system": system}


def per_call_ms(fn, number: int, repeat: int = 7) -> dict:
    t = [x / number * 1e3 for x in timeit.repeat(fn, number=number, repeat=repeat)]
    return stats(t)


def bench_detection(render: dict, tag_id: int, n_gap: int = 25) -> dict:
    from drake_vs.perception.detection import detect_tag_corners, sample_depth
    image, depth = render["image"], render["depth_image"]
    det = detect_tag_corners(image, tag_id)
    if not det.found or not det.valid.all():
        raise RuntimeError("the tag is not detected in the render at the initial joint positions")
    detect = per_call_ms(lambda: detect_tag_corners(image, tag_id), 15)
    Z = sample_depth(depth, det.corners)
    if not np.isfinite(Z).all():
        raise RuntimeError(f"sample_depth gave {Z} at the detected corners")
    sampling = per_call_ms(lambda: sample_depth(depth, det.corners), 200)
    gap = []
    for _ in range(n_gap):
        busy(GAP_MS)
        a = time.perf_counter()
        found = detect_tag_corners(image, tag_id)
        sample_depth(depth, found.corners)
        gap.append((time.perf_counter() - a) * 1e3)
    return {"detect": detect, "sample_depth": sampling, "detect_gap": stats(gap),
            "corners": det.corners, "Z": Z}


def bench_servo(system, detection: dict) -> dict:
    task = system.controller.tasks[0]
    xy = task.camera.normalize(detection["corners"])
    Z = detection["Z"]
    out = task.compute(xy, Z)
    if not np.all(np.isfinite(out.twist)) or not out.twist.any():
        raise RuntimeError(f"PointIbvs.compute gave twist {out.twist}")
    return {"compute": per_call_ms(lambda: task.compute(xy, Z), 2000)}


def bench_chain(run: dict, n: int = 3000) -> dict:
    """The 1 kHz Python systems, each timed as an output Eval after invalidating its inputs.

    Works in a clone of the context a whole-diagram run ended with, so the safety
    layer holds a real (fresh, non-zero) servo command; each call moves the time
    by 1-20 ms (within the command's hold) and nudges the arm state, as a plant
    step does, then evaluates the chain from its upstream end.
    """
    system, simulator = run["system"], run["simulator"]
    diagram = system.diagram
    context = simulator.get_context().Clone()
    get = diagram.GetSubsystemByName
    safety, hand_eye = get("command_timeout"), get("hand_eye")
    resolver, integrator = get("joint_velocity_resolver"), get("joint_velocity_integrator")
    sctx, hctx = safety.GetMyContextFromRoot(context), hand_eye.GetMyContextFromRoot(context)
    rctx, ictx = resolver.GetMyContextFromRoot(context), integrator.GetMyContextFromRoot(context)
    plant, arm = system.plant, system.arm
    pctx = plant.GetMyMutableContextFromRoot(context)
    q0 = plant.GetPositions(pctx, arm).copy()
    t_end = context.get_time()
    twist_port, he_port = safety.GetOutputPort("twist"), hand_eye.get_output_port()
    qdot_port = resolver.get_output_port()
    names = ("invalidate", "command_timeout", "hand_eye", "resolver", "integrator")
    samples = {k: [] for k in names}
    clock = time.perf_counter
    for i in range(n):
        a = clock()
        context.SetTime(t_end + 1e-3 * (i % 20 + 1))
        plant.SetPositions(pctx, arm, _nudged(q0, i))
        b = clock()
        twist_port.Eval(sctx)
        c = clock()
        he_port.Eval(hctx)
        d = clock()
        qdot_port.Eval(rctx)
        e = clock()
        integrator.EvalUniquePeriodicDiscreteUpdate(ictx)
        f = clock()
        for k, v in zip(names, (b - a, c - b, d - c, e - d, f - e)):
            samples[k].append(v * 1e6)
    if not np.any(qdot_port.Eval(rctx)):
        raise RuntimeError("the resolver's output is zero: the chain took its early exit")
    out = {k: stats(v) for k, v in samples.items()}
    q = q0.copy()
    jac = []
    for i in range(n):
        qi = _nudged(q, i)
        a = clock()
        resolver.jacobian(qi)
        jac.append((clock() - a) * 1e6)
    out["jacobian"] = stats(jac)
    out["total_us"] = sum(out[k]["med"] for k in names[1:])
    return out


def build_plant_only(sc, renderer: bool = False):
    """MultibodyPlant + SceneGraph (arm, table, tag) + InverseDynamicsController -> goal.q.

    The station of the diagram (``MakeStation``) without its camera.  ``renderer``:
    also register a RenderEngineVtk with the SceneGraph, as the whole diagram does
    for its camera (nothing renders, but every pose update -- the plant's contact
    query at each step -- then moves the render engine's geometry too)."""
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import ConstantVectorSource

    from drake_vs.app import builders as setup
    from drake_vs.diagrams.station import RENDERER, MakeStation
    builder = DiagramBuilder()
    q0 = np.asarray(sc.initial.q, dtype=float)
    station = MakeStation(builder, setup.robot_config(sc), q0,
                          camera=None, tag=sc.target.tag, X_WO=setup.make_pose(sc.target.X_WO))
    if renderer:
        from pydrake.geometry import MakeRenderEngineVtk, RenderEngineVtkParams
        station.scene_graph.AddRenderer(RENDERER, MakeRenderEngineVtk(RenderEngineVtkParams()))
    n = station.control_plant.num_positions()
    q_d = np.asarray(getattr(sc.goal, "q", q0), dtype=float)
    desired = builder.AddSystem(ConstantVectorSource(np.concatenate([q_d, np.zeros(n)])))
    builder.Connect(desired.get_output_port(), station.GetInputPort("desired_state"))
    return builder.Build(), station.plant, station.arm, q0


def bench_plant(sc, repeat: int = 3, duration: float = 1.0, renderer: bool = False) -> dict:
    from pydrake.systems.analysis import Simulator
    diagram, plant, arm, q0 = build_plant_only(sc, renderer)
    steps = int(round(duration / sc.platform.plant_period))
    walls = []
    for _ in range(repeat):
        simulator = Simulator(diagram)
        simulator.Initialize()
        t0 = time.perf_counter()
        simulator.AdvanceTo(duration)
        walls.append(time.perf_counter() - t0)
    q = plant.GetPositions(plant.GetMyContextFromRoot(simulator.get_context()), arm)
    if not np.abs(q - q0).max() > 1e-3:
        raise RuntimeError("the arm did not move in the plant-step benchmark")
    return {"step": stats([w / steps * 1e3 for w in walls]), "steps": steps,
            "integrator_steps": simulator.get_integrator().get_num_steps_taken()}


# --- derived figures ----------------------------------------------------------------------

def render_time(frames: int, comp: dict, in_loop: bool = False) -> float:
    """Seconds of rendering in a run with ``frames`` frames, from the component costs."""
    r = comp["render"]
    steady = (r["color_gap"]["med"] + r["depth_gap"]["med"] if in_loop
              else r["color"]["med"] + r["depth"]["med"])
    first = r["first_color_ms"] + r["first_depth_ms"]
    return (first + (frames - 1) * steady) * 1e-3 if frames else 0.0


def camera_time(frames: int, comp: dict) -> float:
    """Seconds of rendering + detection + servo law in a run with ``frames`` frames."""
    per = comp["detect"]["med"] + comp["sample_depth"]["med"] + comp["servo"]["med"]
    return render_time(frames, comp) + frames * per * 1e-3


def derived(full: dict, low: dict, comp: dict) -> dict:
    out = {}
    for key, in_loop in (("rtf_minus_render", False), ("rtf_minus_render_loop", True)):
        v = [r["sim"] / (r["wall"] - render_time(r["frames"], comp, in_loop)) for r in full["runs"]]
        out[key] = statistics.median(v)
        out[key + "_range"] = (min(v), max(v))
    # what is left per 1 ms step once the camera work (render, detect, servo) is taken out
    for key, res in (("rest_us_30", full), ("rest_us_low", low)):
        v = [(r["wall"] - camera_time(r["frames"], comp)) / (r["sim"] * 1e3) * 1e6 for r in res["runs"]]
        out[key] = statistics.median(v)
    fps = load().platform.sensor.fps
    c, rd = comp, comp["render"]
    rows = [
        ("render, colour", rd["color"]["med"], fps),
        ("render, depth", rd["depth"]["med"], fps),
        ("detection (`detect_tag_corners`)", c["detect"]["med"], fps),
        ("depth sampling (`sample_depth`)", c["sample_depth"]["med"], fps),
        ("servo law (`PointIbvs.compute`)", c["servo"]["med"], fps),
        ("1 kHz Python chain", c["chain"]["total_us"] * 1e-3, 1000.0),
        ("plant step (plant + SceneGraph + ID controller)", c["plant"]["step"]["med"], 1000.0),
    ]
    out["budget_rows"] = [(name, ms, rate, ms * rate) for name, ms, rate in rows]
    out["budget_ms"] = sum(r[3] for r in out["budget_rows"])
    sim_s = statistics.median(r["sim"] for r in full["runs"])
    extra = [
        (f"render in a loop (after {GAP_MS:g} ms of other work) instead of back to back",
         fps * (rd["color_gap"]["med"] + rd["depth_gap"]["med"] - rd["color"]["med"] - rd["depth"]["med"])),
        (f"detection + depth sampling in a loop (after {GAP_MS:g} ms of other work)",
         fps * (c["detect_gap"]["med"] - c["detect"]["med"] - c["sample_depth"]["med"])),
        ("plant step with the VTK renderer registered in the SceneGraph (its poses are updated at "
         "every contact query) instead of without", 1000.0 * (c["plant_renderer"]["step"]["med"]
                                                              - c["plant"]["step"]["med"])),
        ("first render of the run's diagram (once), per simulated s",
         (rd["first_color_ms"] + rd["first_depth_ms"] - rd["color"]["med"] - rd["depth"]["med"]) / sim_s),
    ]
    out["extra_rows"] = extra
    out["extended_ms"] = out["budget_ms"] + sum(v for _, v in extra)
    out["measured_ms"] = full["wall_per_s"] * 1e3
    return out


# --- profile ------------------------------------------------------------------------------

def print_profile(limit: int = 25) -> None:
    sc = load()
    sc.stop.max_steps = 60
    pr = cProfile.Profile()
    pr.enable()
    run_once(sc)
    pr.disable()
    out = io.StringIO()
    pstats.Stats(pr, stream=out).sort_stats("tottime").print_stats(limit)
    print("=== cProfile: build + simulate, 60 servo steps (2 s simulated) ===")
    print(out.getvalue())


# --- report -------------------------------------------------------------------------------

def machine_info() -> dict:
    model = _report.cpu_model()
    versions = _report.versions(("drake", "numpy", "opencv-python", "opencv-python-headless",
                                 "opencv-contrib-python", "opencv-contrib-python-headless"))
    commit = _report.sh(["git", "-C", str(ROOT), "rev-parse", "--short", "HEAD"])
    dirty = _report.sh(["git", "-C", str(ROOT), "status", "--porcelain", "--", "drake_vs", "diagrams", "models"])
    return {"cpu": model, "nproc": _report.sh(["nproc"]), "python": sys.version.split()[0],
            "versions": versions, "date": _report.sh(["date", "-u"]),
            "code": commit + (" + uncommitted changes in drake_vs/, diagrams/ or models/"
                              if dirty not in ("", "?") else "")}


def _ms(s: dict, digits: int = 2) -> str:
    return f"{s['med']:.{digits}f} ({s['p10']:.{digits}f}-{s['p90']:.{digits}f})"


def section(res: dict, info: dict, command: str) -> str:
    full, low, comp, der = res["full"], res["low"], res["comp"], res["derived"]
    sc = load()
    cam = sc.camera
    r0 = full["runs"][0]
    frames = r0["frames"]
    ok = full["rtf"] >= TARGET_RTF
    versions = ", ".join(f"{k} {v}" for k, v in info["versions"].items())
    rng = lambda r: f"{r[0]:.2f}-{r[1]:.2f}"  # noqa: E731
    lines = [BEGIN, "## bench_robot.py", "",
             f"- date: {info['date']}",
             f"- machine: {info['cpu']}, nproc {info['nproc']}; 1-min load average {res['load'][0]:.2f} "
             f"at the start, {res['load'][1]:.2f} at the end",
             f"- python {info['python']}, {versions}",
             f"- command: `{command}` ({res['elapsed']:.0f} s in all); code: {info['code']}",
             f"- scenario `diagrams/eye_in_hand_ibvs.yaml`: {cam.width}x{cam.height} RGB-D at "
             f"{sc.platform.sensor.fps:g} Hz, plant and joint loop at {1 / sc.platform.plant_period:g} Hz, meshcat off; "
             f"{r0['steps']} servo steps, {r0['sim']:.3f} s simulated, {frames} frames, status `{r0['status']}`; "
             f"{len(res['systems'])} systems: {', '.join(res['systems'])}",
             f"- whole-diagram figures: median (min-max) of {len(full['runs'])} build + simulate runs in "
             "one process, after a warm-up render; per-call figures: median (10th-90th percentile) in ms",
             "", "### Real-time factor (simulated s / wall s)", "",
             "| figure | measured | target | |", "|---|---|---|---|",
             f"| **RTF, whole diagram**, {cam.width}x{cam.height} at {sc.platform.sensor.fps:g} Hz (build excluded) | "
             f"**{full['rtf']:.2f}** ({rng(full['rtf_range'])}); {full['wall_per_s']:.2f} s wall per "
             f"simulated s | >= {TARGET_RTF:g} | {'met' if ok else '**missed**'} |",
             f"| A. RTF, camera at {LOW_FPS:g} Hz: {low['runs'][0]['frames']} frames rendered, detected and "
             f"servoed instead of {frames}, the rest unchanged (command timeout stretched to "
             f"{low['runs'][0]['command_timeout']:g} s, as the 1 s hold requires; measured) | {low['rtf']:.2f} "
             f"({rng(low['rtf_range'])}) | | |",
             f"| B. RTF of the runs above minus rendering: wall - ({frames - 1} x colour + depth render + the "
             f"diagram's first render), render costs measured in this process; detection and servo kept | "
             f"{der['rtf_minus_render']:.2f} ({rng(der['rtf_minus_render_range'])}) with the back-to-back "
             f"render cost; {der['rtf_minus_render_loop']:.2f} ({rng(der['rtf_minus_render_loop_range'])}) "
             "with the in-loop one | | |",
             f"| diagram build (`MakeEyeInHandDiagram`), not in the RTF | {full['build_ms']:.0f} ms | | |",
             f"| first render of the process (VTK start-up), not in the RTF | colour "
             f"{comp['cold']['process_first_color_ms']:.0f} ms, depth "
             f"{comp['cold']['process_first_depth_ms']:.0f} ms | | |",
             f"| process CPU time / wall time of the runs (min): the renderer (llvmpipe) uses both cores | "
             f"{full['cpu_over_wall']:.2f} | | |",
             f"| cores kept busy by other processes (and hypervisor steal) during the {sc.platform.sensor.fps:g} Hz runs "
             f"(`/proc/stat`), "
             f"per run | {', '.join(f'{x:.2f}' for x in full['others'])}; "
             f"during the render measurements below: {comp['others_render']:.2f} | 0 | |",
             "",
             f"- verdict: RTF {full['rtf']:.2f} against a target of >= {TARGET_RTF:g}: "
             + ("**met**." if ok else f"**not met**; the whole diagram needs {full['wall_per_s']:.2f} s of wall "
                f"time per simulated second, {(1 - 1 / full['wall_per_s']):.0%} of it would have to go."),
             "- the renderer is Mesa's llvmpipe (software OpenGL) and renders on two threads, so render "
             "costs, and with them the RTF, change a lot when other processes keep a core busy (row above); "
             "compare invocations by that row.",
             "", "### Cost per component", "",
             "| component | ms per call | calls per simulated s | ms per simulated s |", "|---|---|---|---|"]
    rd, ch, pl, plr = comp["render"], comp["chain"], comp["plant"], comp["plant_renderer"]
    per_s = {name: (rate, total) for name, _, rate, total in der["budget_rows"]}

    def row(name, text, key):
        rate, total = per_s[key]
        return f"| {name} | {text} | {rate:g} | {total:.1f} |"

    def us(s):
        return f"{s['med'] * 1e-3:.4f} ({s['p10'] * 1e-3:.4f}-{s['p90'] * 1e-3:.4f})"

    lines += [
        row(f"render, colour {cam.width}x{cam.height} (full frame, `QueryObject.RenderColorImage`), back to back",
            _ms(rd["color"]), "render, colour"),
        row("render, depth (full frame, `QueryObject.RenderDepthImage`), back to back", _ms(rd["depth"]), "render, depth"),
        f"| render after {GAP_MS:g} ms of other CPU work (as in a run): colour / depth | "
        f"{_ms(rd['color_gap'])} / {_ms(rd['depth_gap'])} | | |",
        f"| first render of a new diagram (once per run): colour / depth | {rd['first_color_ms']:.0f} / "
        f"{rd['first_depth_ms']:.0f} | | |",
        row("detection, `detect_tag_corners` (aruco + edge refinement)", _ms(comp["detect"]),
            "detection (`detect_tag_corners`)"),
        row("`sample_depth` at the 4 corners", _ms(comp["sample_depth"], 3), "depth sampling (`sample_depth`)"),
        f"| detection + `sample_depth` after {GAP_MS:g} ms of other CPU work | {_ms(comp['detect_gap'])} | | |",
        row("servo, `PointIbvs.compute` (4 points)", _ms(comp["servo"], 4), "servo law (`PointIbvs.compute`)"),
        f"| 1 kHz: `CommandTimeout` twist | {us(ch['command_timeout'])} | | |",
        f"| 1 kHz: `HandEyeTransform` | {us(ch['hand_eye'])} | | |",
        f"| 1 kHz: `JointVelocityResolver` (DLS; Jacobian, state input) | {us(ch['resolver'])} | | |",
        f"| ... of which `JointVelocityResolver.jacobian` alone | {us(ch['jacobian'])} | | |",
        f"| 1 kHz: `JointVelocityIntegrator` update | {us(ch['integrator'])} | | |",
        row("**1 kHz Python chain**, sum of the four", f"{ch['total_us'] * 1e-3:.4f}", "1 kHz Python chain"),
        row(f"**plant step**: plant + SceneGraph + InverseDynamicsController, 1 s at 1 kHz "
            f"({pl['integrator_steps']} RK3 steps of the PID's continuous state)",
            _ms(pl["step"], 4), "plant step (plant + SceneGraph + ID controller)"),
        f"| plant step as above, with the VTK renderer registered in the SceneGraph (as in the diagram) | "
        f"{_ms(plr['step'], 4)} | | |",
    ]
    budget, measured, extended = der["budget_ms"], der["measured_ms"], der["extended_ms"]
    lines += ["", "### Budget per simulated second", "",
              "| | ms per simulated s | share of measured |", "|---|---|---|"]
    for name, _, rate, total in der["budget_rows"]:
        lines.append(f"| {rate:g} x {name} | {total:.0f} | {total / measured:.0%} |")
    lines += [
        f"| **budget**: 30 x (render + detection + servo) + 1000 x (chain + plant step) | **{budget:.0f}** | "
        f"**{budget / measured:.0%}** |"]
    for name, v in der["extra_rows"]:
        lines.append(f"| + {name} | {v:.0f} | {v / measured:.0%} |")
    lines += [
        f"| **extended budget** | **{extended:.0f}** | **{extended / measured:.0%}** |",
        f"| **measured**: wall time of the whole diagram per simulated s (median) | **{measured:.0f}** | 100% |",
        f"| not accounted for (measured - extended budget) | {measured - extended:.0f} | "
        f"{(measured - extended) / measured:.0%} |",
        "",
        f"- in situ, everything but the camera work (wall - frames x back-to-back (render + detection + "
        f"servo)), per 1 ms step: {der['rest_us_30']:.0f} µs in the {sc.platform.sensor.fps:g} Hz runs and "
        f"{der['rest_us_low']:.0f} µs in the {LOW_FPS:g} Hz runs (A), against "
        f"{ch['total_us'] + pl['step']['med'] * 1e3:.0f} µs budgeted for chain + plant step "
        f"({ch['total_us'] + plr['step']['med'] * 1e3:.0f} µs with the renderer's pose updates).  The rest "
        "is not timed piece by piece here; it is the simulator's per-step work on the "
        f"{len(res['systems'])}-system diagram (event dispatch, cache invalidation, `simulate`'s monitor "
        "callback, any 1 kHz system besides the chain) and, at 30 Hz, the camera work's in-loop slowdown "
        "beyond the rows above and the bookkeeping systems (frame-capture copies, feature adapter, logger, "
        "ground truth).",
        "", END]
    return "\n".join(lines) + "\n"


def write_section(text: str, path: Path = RESULTS) -> None:
    _report.write_section(text, BEGIN, END, path)


def summary_line(res: dict) -> str:
    full, low, der = res["full"], res["low"], res["derived"]
    runs = ", ".join(f"{r['rtf']:.3f} ({r['others']:.2f} other cores)" for r in full["runs"])
    runs += f"; colour render {res['comp']['render']['color']['med']:.1f} ms ({res['comp']['others_render']:.2f})"
    return (f"RTF {full['rtf']:.3f} [{runs}]  A(1 Hz) {low['rtf']:.3f}  B(-render) {der['rtf_minus_render']:.3f} "
            f"/ {der['rtf_minus_render_loop']:.3f}  budget {der['budget_ms']:.0f}, extended {der['extended_ms']:.0f}, "
            f"measured {der['measured_ms']:.0f} ms per sim s")


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--repeat", type=int, default=5, help="whole-diagram runs per configuration (default 5)")
    p.add_argument("--write", action="store_true", help=f"write the results into {RESULTS.relative_to(ROOT)}")
    p.add_argument("--profile", action="store_true", help="print a cProfile table of a 2 s run")
    args = p.parse_args(argv)
    exe = Path(sys.executable)
    exe = exe.relative_to(ROOT) if exe.is_relative_to(ROOT) else exe
    command = " ".join(shlex.quote(str(a)) for a in [exe, *sys.argv])
    start = time.perf_counter()
    load_start = os.getloadavg()[0]

    comp = {"cold": bench_cold_render(load())}           # warm-up: VTK start-up of the process
    sc = load()
    full = bench_runs(sc, args.repeat)
    low = bench_runs(low_rate(load()), args.repeat)
    with _report.OtherLoad() as others:
        render = bench_render(sc)
    comp["render"] = render
    comp["others_render"] = others.cores
    det = bench_detection(render, sc.target.tag.id)
    comp["detect"], comp["sample_depth"], comp["detect_gap"] = det["detect"], det["sample_depth"], det["detect_gap"]
    comp["servo"] = bench_servo(render["system"], det)["compute"]
    comp["chain"] = bench_chain(full["runs"][-1])
    comp["plant"] = bench_plant(sc)
    comp["plant_renderer"] = bench_plant(sc, renderer=True)
    res = {"full": full, "low": low, "comp": comp, "derived": derived(full, low, comp),
           "load": (load_start, os.getloadavg()[0]), "elapsed": time.perf_counter() - start,
           "systems": [x.get_name() for x in full["runs"][-1]["system"].diagram.GetSystems()]}
    text = section(res, machine_info(), command)
    print(text)
    print(summary_line(res))
    if args.profile:
        print_profile()
    if args.write:
        write_section(text)
        print(f"wrote {RESULTS}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
