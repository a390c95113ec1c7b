"""Direct (photometric) visual servoing benchmarks: the law iteration, subspace laws, the diagram.

    .venv/bin/python benchmarks/bench_photometric.py [--iterations N] [--runs R] [--write]
                                                     [--no-wait] [--no-blas1]

Scenario diagrams/photometric_plane.yaml: 320x240, fx = fy = 870, (cx, cy) = (160, 120),
border 10 px (a 300x220 region: 66,000 pixels), constant depth Z = 1 m.  The images of
(a) and (b) are rendered by ``TexturedScene`` (the panel model of the scenario, as in
``photometric_setup.make_diagram``) at the scenario's start pose (the current image) and
its goal pose (the desired one).

(a) one photometric law iteration, ``PhotometricTask.compute(image=I, depth_image=Z)``
    with ``ServoLaw(interaction="current", inverse=LevenbergMarquardt(0.01),
    gain=ConstantGain(30))``: the 7-tap gradient, L_I (66000 x 6), H = L^T L and the LM
    solve, every iteration; and the same with interaction "desired" (the reference law: L
    and its H from the desired image).  Breakdown: each piece timed alone with the
    functions of drake_vs/core/features/luminance.py and numpy, in the order the task and
    the law run them.
(b) one subspace law iteration (interaction "desired", LM 0.01), PCA and DCT with k = 32
    and 64: the PCA basis is ``PcaBasis.fit`` of 100 regions rendered at the training views
    of diagrams/subspace_plane.yaml (``photometric_setup.training_views``, views = 100).
(c) the free-flying photometric diagram (``app.builders.make_diagram``, cache in
    /tmp/bench_cache): iterations per second of ``simulate`` over a whole run (logged
    steps / wall time of the ``simulate`` call; the build is timed apart), ``--runs`` runs
    (default 3); and ``TexturedScene.render`` alone (colour + depth + grey conversion,
    320x240) per frame, at poses along the start-goal path.

Every per-iteration figure: median (10th-90th percentile) of ``--iterations`` (default
200) individually timed calls after 3 warm-up calls.  The machine is shared (2 cores):
before measuring, the script waits (up to 15 min, polling every 20 s) until the 1-min load
average is below 1.3 (``--no-wait``: do not wait); before each part it also waits (at most
5 min) while other processes keep more than 0.3 cores busy (/proc/stat, sampled over 3 s
while this process sleeps).  It records the load average at the start and the end, the
cores other processes kept busy during each part, and the minor page faults per call.
Unless ``--no-blas1``, (a) is measured once more in a subprocess with numpy's OpenBLAS
limited to one thread (OPENBLAS_NUM_THREADS=1), for comparison.  ``--write`` replaces
(or appends) this script's section of benchmarks/RESULTS.md.
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import math
import os
import resource
import shlex
import statistics
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

import _report  # benchmarks/_report.py, next to this script

ROOT = Path(__file__).resolve().parents[1]
SCENARIO = ROOT / "diagrams" / "photometric_plane.yaml"
SUBSPACE_SCENARIO = ROOT / "diagrams" / "subspace_plane.yaml"
RESULTS = ROOT / "benchmarks" / "RESULTS.md"
CACHE_DIR = "/tmp/bench_cache"
BEGIN, END = "<!-- bench_photometric:begin -->", "<!-- bench_photometric:end -->"

# name: (target, "max" = at most / "min" = at least, unit)
TARGETS = {
    "law_ms": (5.0, "max", "ms/iteration"),          # the reference C++ toolbox: ~25 ms
    "subspace_ms": (2.0, "max", "ms/iteration"),
    "diagram_its": (20.0, "min", "iterations/s"),
}
QUIET_LOAD, MAX_WAIT_S, POLL_S = 1.3, 15 * 60, 20.0
SETTLE_CORES, SETTLE_SAMPLE_S, SETTLE_MAX_S = 0.3, 3.0, 5 * 60
TRAINING_VIEWS = 100
MU, GAIN = 0.01, 30.0


# --- measuring ----------------------------------------------------------------------------

def stats(times_s) -> dict:
    """median, 10th and 90th percentile (ms) of per-call times (s)."""
    t = sorted(x * 1e3 for x in times_s)
    q = lambda p: t[min(len(t) - 1, int(round(p * (len(t) - 1))))]  # noqa: E731
    return {"med": statistics.median(t), "p10": q(0.1), "p90": q(0.9), "n": len(t)}


def per_call(fn, n: int, warmup: int = 3) -> dict:
    """Each of ``n`` calls of ``fn`` timed alone (perf_counter), after ``warmup`` calls;
    also the process's minor page faults per call (``faults``)."""
    for _ in range(warmup):
        fn()
    clock = time.perf_counter
    out = []
    f0 = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
    for _ in range(n):
        t0 = clock()
        fn()
        out.append(clock() - t0)
    faults = (resource.getrusage(resource.RUSAGE_SELF).ru_minflt - f0) / n
    return dict(stats(out), faults=faults)


def wait_quiet(enabled: bool) -> dict:
    """Poll the 1-min load average every POLL_S s until it is below QUIET_LOAD (at most
    MAX_WAIT_S).  Returns the first reading, the seconds waited and whether it got quiet."""
    first = os.getloadavg()[0]
    t0 = time.monotonic()
    load = first
    while enabled and load >= QUIET_LOAD and time.monotonic() - t0 < MAX_WAIT_S:
        print(f"load average {load:.2f} >= {QUIET_LOAD}: waiting ({time.monotonic() - t0:.0f} s so far)",
              file=sys.stderr, flush=True)
        time.sleep(POLL_S)
        load = os.getloadavg()[0]
    return {"first": first, "waited_s": time.monotonic() - t0, "quiet": load < QUIET_LOAD,
            "enabled": enabled}


def settle(part: str, enabled: bool, log: list) -> None:
    """Before each part: sleep SETTLE_SAMPLE_S s and measure the cores other processes keep
    busy meanwhile (this process is asleep: all of it is theirs); while that is above
    SETTLE_CORES, poll again every POLL_S s, at most SETTLE_MAX_S.  Appends (part, seconds
    waited, the last sample) to ``log``."""
    t0 = time.monotonic()
    while True:
        with _report.OtherLoad() as others:
            time.sleep(SETTLE_SAMPLE_S)
        busy = others.cores
        if not enabled or not busy > SETTLE_CORES or time.monotonic() - t0 >= SETTLE_MAX_S:
            break
        print(f"{part}: other processes keep {busy:.2f} cores busy: waiting "
              f"({time.monotonic() - t0:.0f} s so far)", file=sys.stderr, flush=True)
        time.sleep(POLL_S)
    log.append((part, time.monotonic() - t0 - SETTLE_SAMPLE_S, busy))


# --- the scene and its images -------------------------------------------------------------

def load(path: Path = SCENARIO):
    from drake_vs.app.scenario import load_scenario
    return load_scenario(str(path))


@dataclasses.dataclass
class Scene:
    sc: object
    camera: object
    scene: object        # TexturedScene
    I: np.ndarray        # grey at the start pose
    Z: np.ndarray        # depth at the start pose (m)
    I_star: np.ndarray   # grey at the goal pose
    Z_star: np.ndarray


def make_scene() -> Scene:
    from drake_vs.app import builders, photometric_setup as ps
    from drake_vs.diagrams.photometric import TexturedScene
    sc = load()
    cam = builders.make_camera(sc)
    scene = TexturedScene(cam, ps.panel_files(sc, CACHE_DIR), sc.target.X_WO.transform())
    I, Z = scene.render(builders.initial_X_WC(sc))
    I_star, Z_star = scene.render(builders.desired_X_WC(sc))
    return Scene(sc, cam, scene, I, Z, I_star, Z_star)


def make_law(interaction: str):
    from drake_vs.core.gain import ConstantGain
    from drake_vs.core.linalg import LevenbergMarquardt
    from drake_vs.core.task import ServoLaw
    return ServoLaw(interaction=interaction, inverse=LevenbergMarquardt(MU), gain=ConstantGain(GAIN))


def make_task(s: Scene, interaction: str, basis=None):
    from drake_vs.core.features.luminance import Luminance
    from drake_vs.core.photometric import PhotometricTask
    feature = Luminance(s.camera, s.sc.servo.scheme.border)
    return PhotometricTask(feature, s.I_star, make_law(interaction), depth=1.0, basis=basis)


# --- (a) ----------------------------------------------------------------------------------

def bench_law(s: Scene, n: int) -> dict:
    out = {}
    for mode in ("current", "desired"):
        task = make_task(s, mode)
        assert task.feature.size == 66000 and task.feature.shape == (220, 300)
        I, Z = s.I, s.Z
        with _report.OtherLoad() as others:
            whole = per_call(lambda: task.compute(image=I, depth_image=Z), n)
            terms = task.terms(image=I, depth_image=Z)
            tm = per_call(lambda: task.terms(image=I, depth_image=Z), n)
            st = per_call(lambda: task.law._step(*terms, 0.0, 0.0, None, None), n)
        out[mode] = {"whole": whole, "terms": tm, "step": st, "others": others.cores}
    return out


def law_breakdown(s: Scene, n: int) -> list[tuple[str, dict]]:
    """Each piece of (a), interaction "current", timed alone on the start image, in the
    order the task and the law run them (the law's Levenberg-Marquardt path:
    core/task.py ServoLaw._normal_e1)."""
    from drake_vs.core.features.luminance import image_gradient
    task = make_task(s, "current")
    f = task.feature
    I, Z = s.I, s.Z
    region_star = f.value(s.I_star)
    region = f.value(I)
    d = region - region_star
    Ix, Iy = f.gradient(I)
    L = f.interaction_from_gradient(Ix, Iy, 1.0)
    H = L.T @ L
    g = L.T @ d

    def lm_solve(H=H, g=g):
        w, V = np.linalg.eigh(H)                      # sigma(L) for the condition number
        np.sqrt(np.maximum(w[::-1], 0.0)).tolist()
        A = H + MU * np.diag(np.diag(H))
        wa, Va = np.linalg.eigh(A)
        keep = wa > 1e-12 * max(float(wa[-1]), 0.0)
        fa = np.zeros_like(wa)
        np.divide(1.0, wa, out=fa, where=keep)
        return Va @ (fa * (Va.T @ g))

    A = H + MU * np.diag(np.diag(H))
    pieces = [
        ("whole `PhotometricTask.compute(image=I, depth_image=Z)` (current)",
         lambda: task.compute(image=I, depth_image=Z)),
        ("**gradient** `image_gradient(I)`: two `cv2.sepFilter2D`, 7 taps, float32 320x240",
         lambda: image_gradient(I)),
        ("**gradient** `Luminance.gradient(I)`: the above + crop to float64, floor, x f (the task's call)",
         lambda: f.gradient(I)),
        ("**L_I** `Luminance.interaction_from_gradient(Ix, Iy, 1.0)` (66000 x 6, six column writes)",
         lambda: f.interaction_from_gradient(Ix, Iy, 1.0)),
        ("**H** `L.T @ L` (6 x 6)", lambda: L.T @ L),
        ("**solve**: `L.T @ e` (6)", lambda: L.T @ d),
        ("**solve**: LM on the 6 x 6: `eigh(H)` (sigma), A = H + mu diag H, `eigh(A)`, Va diag(1/wa) Va^T g",
         lm_solve),
        ("rest of `terms`: `Luminance.value(I)` (crop to float64)", lambda: f.value(I)),
        ("rest of `terms`: e = s - s*", lambda: region - region_star),
        ("rest of `terms`: image_error_rms, `d @ d` (photometric.py)", lambda: math.sqrt(float(d @ d) / d.size)),
        ("rest of `terms`: panel_coverage, `np.isfinite(crop(Z)).mean()`",
         lambda: float(np.isfinite(f.crop(Z)).mean())),
        ("for comparison: `np.linalg.solve(A, g)` (6 x 6)", lambda: np.linalg.solve(A, g)),
        ("for comparison: `float(np.einsum('i,i->', d, d))` (no BLAS)",
         lambda: float(np.einsum("i,i->", d, d))),
        ("for comparison: `float((d * d).sum())`", lambda: float((d * d).sum())),
    ]
    return [(name, per_call(fn, n)) for name, fn in pieces]


# --- (b) ----------------------------------------------------------------------------------

def training_regions(s: Scene):
    """(regions (N, 66000), seconds to render them, N) at the training views of
    diagrams/subspace_plane.yaml with views = TRAINING_VIEWS."""
    from drake_vs.app import builders, photometric_setup as ps
    from drake_vs.core.features.luminance import Luminance
    sub_sc = load(SUBSPACE_SCENARIO)
    pca = dataclasses.replace(sub_sc.servo.scheme.subspace, views=TRAINING_VIEWS)
    feature = Luminance(s.camera, s.sc.servo.scheme.border)
    t0 = time.perf_counter()
    try:                              # training_views(sc, pca, X_goal) since a31b195
        views = ps.training_views(sub_sc, pca, builders.desired_X_WC(sub_sc))
    except TypeError:
        views = ps.training_views(sub_sc, pca)
    regions = np.array([feature.value(s.scene.render(X)[0]) for X in views])
    return regions, time.perf_counter() - t0, pca


def bench_subspace(s: Scene, n: int) -> dict:
    from drake_vs.core.features.subspace import DctBasis, PcaBasis
    regions, render_s, pca = training_regions(s)
    shape = (220, 300)
    out = {"views": len(regions), "render_s": render_s, "pca": dataclasses.asdict(pca), "cases": []}
    for kind in ("pca", "dct"):
        for k in (32, 64):
            t0 = time.perf_counter()
            basis = PcaBasis.fit(regions, k, shape) if kind == "pca" else DctBasis(k, shape)
            build = time.perf_counter() - t0
            task = make_task(s, "desired", basis)
            I, Z = s.I, s.Z
            region = task.feature.value(I)
            with _report.OtherLoad() as others:
                whole = per_call(lambda: task.compute(image=I, depth_image=Z), n)
                terms = task.terms(image=I, depth_image=Z)
                tm = per_call(lambda: task.terms(image=I, depth_image=Z), n)
                proj = per_call(lambda: basis.value(region), n)
                st = per_call(lambda: task.law._step(*terms, 0.0, 0.0, None, None), n)
            out["cases"].append({"kind": kind, "k": k, "build_s": build, "whole": whole, "terms": tm,
                                 "project": proj, "step": st, "others": others.cores})
    return out


# --- (c) ----------------------------------------------------------------------------------

def path_poses(sc, count: int = 10):
    """``count`` poses from the start to the goal (translation linear, rotation slerp)."""
    from pydrake.math import RigidTransform, RotationMatrix
    from drake_vs.app import builders
    A, B = builders.initial_X_WC(sc), builders.desired_X_WC(sc)
    qa, qb = A.rotation().ToQuaternion(), B.rotation().ToQuaternion()
    out = []
    for i in range(count):
        a = i / (count - 1)
        out.append(RigidTransform(RotationMatrix(qa.slerp(a, qb)),
                                  (1 - a) * A.translation() + a * B.translation()))
    return out


def bench_render(s: Scene, n: int) -> dict:
    poses = path_poses(s.sc)
    it = iter(range(10 ** 9))
    render = s.scene.render
    with _report.OtherLoad() as others:
        r = per_call(lambda: render(poses[next(it) % len(poses)]), n)
    return dict(r, others=others.cores)


def run_diagram(sc) -> dict:
    from drake_vs.app.builders import make_diagram, make_stop_rule
    from drake_vs.diagrams.simulation import simulate
    t0 = time.perf_counter()
    system = make_diagram(sc, cache_dir=CACHE_DIR)
    t1 = time.perf_counter()
    with _report.OtherLoad() as others:
        c1 = time.process_time()
        t2 = time.perf_counter()
        sim = simulate(system, make_stop_rule(sc))
        t3 = time.perf_counter()
        c2 = time.process_time()
    steps = len(sim.records["t"])
    names = system.controller.diagnostic_names()
    diag = sim.records["diagnostics"]
    rms = float(diag[-1, names.index("image_error_rms")]) if "image_error_rms" in names else math.nan
    return {"build_s": t1 - t0, "sim_s": t3 - t2, "cpu_s": c2 - c1, "steps": steps, "its": steps / (t3 - t2),
            "status": getattr(sim.status, "value", str(sim.status)), "final_rms": rms,
            "others": others.cores}


def bench_diagram(runs: int) -> dict:
    sc = load()
    rs = [run_diagram(sc) for _ in range(runs)]
    return {"runs": rs, "its": statistics.median(r["its"] for r in rs),
            "sim_s": statistics.median(r["sim_s"] for r in rs)}


# --- the one-thread comparison --------------------------------------------------------------

def law_blas1(n: int) -> dict | None:
    """(a) again in a subprocess with OPENBLAS_NUM_THREADS=1 (None if it fails)."""
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1")
    cmd = [sys.executable, str(Path(__file__).resolve()), "--law-json", "--iterations", str(n)]
    try:
        p = subprocess.run(cmd, env=env, capture_output=True, text=True, check=True, timeout=600)
        return json.loads(p.stdout.strip().splitlines()[-1])
    except (OSError, subprocess.SubprocessError, ValueError, IndexError) as ex:
        print(f"the one-thread comparison failed: {ex}", file=sys.stderr)
        return None


# --- report -------------------------------------------------------------------------------

def machine_info() -> dict:
    import cv2
    versions = _report.versions(("drake", "numpy", "opencv-python", "opencv-python-headless"))
    commit = _report.sh(["git", "-C", str(ROOT), "rev-parse", "--short", "HEAD"])
    dirty = _report.sh(["git", "-C", str(ROOT), "status", "--porcelain", "--", "drake_vs", "diagrams", "models"])
    blas = {k: os.environ[k] for k in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")
            if k in os.environ}
    return {"cpu": _report.cpu_model(), "nproc": _report.sh(["nproc"]), "python": sys.version.split()[0],
            "versions": versions, "date": _report.sh(["date", "-u"]),
            "threads": f"OpenCV {cv2.getNumThreads()} threads; numpy's OpenBLAS: "
                       + (", ".join(f"{k}={v}" for k, v in blas.items()) if blas else "its default (no *_NUM_THREADS set)"),
            "code": commit + (" + uncommitted changes in drake_vs/, diagrams/ or models/"
                              if dirty not in ("", "?") else "")}


def verdict(name: str, value: float) -> str:
    target, kind, _ = TARGETS[name]
    ok = value <= target if kind == "max" else value >= target
    return "met" if ok else "**missed**"


def _ms(r: dict, digits: int = 2) -> str:
    return f"{r['med']:.{digits}f} ({r['p10']:.{digits}f}-{r['p90']:.{digits}f})"


def section(res: dict, info: dict, command: str) -> str:
    t = TARGETS
    law, sub, dia, ren = res["law"], res["subspace"], res["diagram"], res["render"]
    w = res["wait"]
    versions = ", ".join(f"{k} {v}" for k, v in info["versions"].items())
    if not w["enabled"]:
        waited = "not waited for (--no-wait)"
    elif w["quiet"]:
        waited = f"waited {w['waited_s']:.0f} s for it to drop below {QUIET_LOAD} (it was {w['first']:.2f})"
    else:
        waited = (f"**the machine never got quiet**: still >= {QUIET_LOAD} after {w['waited_s'] / 60:.0f} min "
                  f"of waiting (it was {w['first']:.2f}); measured anyway")
    lines = [BEGIN, "## bench_photometric.py", "",
             f"- date: {info['date']}",
             f"- machine: {info['cpu']}, nproc {info['nproc']}; **1-min load average {res['load'][0]:.2f} at "
             f"the start of the measurement, {res['load'][1]:.2f} at the end** (the load average counts this "
             f"process: VTK's software renderer keeps both cores busy in (c)); {waited}",
             f"- python {info['python']}, {versions}; {info['threads']}",
             f"- command: `{command}` ({res['elapsed']:.0f} s in all, the wait included); code: {info['code']}",
             "- scenario `diagrams/photometric_plane.yaml`: 320x240, fx = fy = 870, (cx, cy) = (160, 120), "
             "border 10 px (300x220 region, 66,000 rows of L_I), Z = 1 m; images of (a) and (b) rendered by "
             "`TexturedScene` (the scenario's panel model, VTK) at the start pose (current) and the goal "
             "(desired)",
             f"- per-iteration figures: median (10th-90th percentile) of {law['current']['whole']['n']} "
             "individually timed calls, ms; \"other cores\": cores other processes kept busy during that "
             "part (/proc/stat, of 2); \"faults\": the process's minor page faults per call",
             f"- before each part the script slept {SETTLE_SAMPLE_S:g} s and, while other processes kept more "
             f"than {SETTLE_CORES} cores busy meanwhile, waited (polling every {POLL_S:g} s, at most "
             f"{SETTLE_MAX_S / 60:g} min): " + "; ".join(f"{p} waited {w_:.0f} s, then {c:.2f} cores"
                                                      for p, w_, c in res["settle"]), "",
             "| benchmark | measured | target | |", "|---|---|---|---|"]
    rows = []
    for mode, label in (("current", "L_I at the current image: gradient, L_I, H, solve every iteration"),
                        ("desired", "L_I and H at the desired image (the reference law)")):
        r = law[mode]
        rows.append((f"(a) `PhotometricTask.compute`, interaction \"{mode}\", LM 0.01 ({label})",
                     f"**{_ms(r['whole'])} ms** (terms {r['terms']['med']:.2f} + law step "
                     f"{r['step']['med']:.2f}; {r['whole']['faults']:.0f} faults; other cores {r['others']:.2f})",
                     f"<= {t['law_ms'][0]:g} ms", verdict("law_ms", r["whole"]["med"])))
    b1 = res.get("blas1")
    if b1 is not None:
        for mode in ("current", "desired"):
            r = b1[mode]
            rows.append((f"(a) for comparison: the same, \"{mode}\", numpy's OpenBLAS on 1 thread "
                         "(OPENBLAS_NUM_THREADS=1, subprocess)",
                         f"{_ms(r['whole'])} ms (terms {r['terms']['med']:.2f} + law step {r['step']['med']:.2f}; "
                         f"{r['whole']['faults']:.0f} faults; other cores {r['others']:.2f})", "", ""))
    for c in sub["cases"]:
        rows.append((f"(b) {c['kind'].upper()} k = {c['k']}, interaction \"desired\", LM 0.01",
                     f"**{_ms(c['whole'])} ms** (terms {c['terms']['med']:.2f}, of which the projection "
                     f"`basis.value` {c['project']['med']:.2f}; law step {c['step']['med']:.2f}; "
                     f"other cores {c['others']:.2f})",
                     f"<= {t['subspace_ms'][0]:g} ms", verdict("subspace_ms", c["whole"]["med"])))
    runs = ", ".join(f"{r['its']:.1f}" for r in dia["runs"])
    r0 = dia["runs"][0]
    rows += [
        (f"(c) free-flying photometric diagram, `simulate` of a whole run ({r0['steps']} logged steps, "
         "build excluded)",
         f"**{dia['its']:.1f} iterations/s** ({1e3 / dia['its']:.1f} ms/iteration; runs: {runs}; "
         f"{dia['sim_s']:.1f} s per run)",
         f">= {t['diagram_its'][0]:g} it/s", verdict("diagram_its", dia["its"])),
        ("(c) ... the runs: status, final image error (RMS grey levels), other cores, CPU / wall",
         "; ".join(f"{r['status']}, {r['final_rms']:.3f}, {r['others']:.2f}, {r['cpu_s'] / r['sim_s']:.2f}"
                   for r in dia["runs"]), "", ""),
        ("(c) ... diagram build (`make_diagram`: panel model cached, desired image rendered)",
         ", ".join(f"{r['build_s']:.2f} s" for r in dia["runs"]), "", ""),
        ("(c) `TexturedScene.render` alone, 320x240 colour + depth + grey, per frame (10 poses start -> goal)",
         f"{_ms(ren)} ms (other cores {ren['others']:.2f})", "", ""),
    ]
    lines += [f"| {a} | {b} | {c} | {d} |" for a, b, c, d in rows]

    # where an iteration of the diagram goes
    per_it = 1e3 / dia["its"]
    law_d = law["desired"]["whole"]["med"]
    lines += ["", f"Per iteration of (c), {per_it:.1f} ms: render {ren['med']:.1f} ms (back to back, above) + "
              f"the desired-L law {law_d:.2f} ms ((a)) = {ren['med'] + law_d:.1f} ms; the rest, "
              f"{per_it - ren['med'] - law_d:.1f} ms, is everything else a step of the diagram does (not "
              "broken down here: the in-loop render's cost beyond the back-to-back figure, the image "
              "copies into Drake's image types, `GreyImage`, the camera's SE(3) integration, the logger, "
              "the simulator's events).", ""]

    lines += ["### Where (a) goes: each piece alone (interaction \"current\", start image)", "",
              "| piece | median ms | 10th-90th percentile | faults |", "|---|---|---|---|"]
    for name, r in res["breakdown"]:
        lines.append(f"| {name} | {r['med']:.3f} | {r['p10']:.3f}-{r['p90']:.3f} | {r['faults']:.0f} |")
    bd = dict(res["breakdown"])
    keys = [k for k, _ in res["breakdown"]]
    grad = bd[keys[2]]["med"]
    li, h = bd[keys[3]]["med"], bd[keys[4]]["med"]
    solve = bd[keys[5]]["med"] + bd[keys[6]]["med"]
    rest = sum(bd[k]["med"] for k in keys[7:11])
    total = grad + li + h + solve + rest
    lines += ["", f"- sum of the pieces: gradient {grad:.2f} + L_I {li:.2f} + H {h:.2f} + solve {solve:.2f} "
              f"+ rest of terms {rest:.2f} = {total:.2f} ms, against {bd[keys[0]]['med']:.2f} ms for the whole "
              "call.", ""]
    # the verdicts in words: what dominates each missed target
    pieces = {"gradient": grad, "L_I": li, "H = L^T L": h, "the solve (L^T e + LM on 6 x 6)": solve,
              "the rest of terms": rest}
    top = max(pieces, key=pieces.get)
    words = []
    for mode in ("current", "desired"):
        r = law[mode]
        ok = verdict("law_ms", r["whole"]["med"]) == "met"
        words.append(f"(a) \"{mode}\": {r['whole']['med']:.2f} ms against <= {t['law_ms'][0]:g} ms, "
                     + ("met." if ok else "**missed**.") + (
                         "" if ok or mode != "current" else
                         f" Of the pieces alone, {top} is the largest ({pieces[top]:.2f} of {total:.2f} ms); "
                         f"the whole call takes {bd[keys[0]]['med'] / max(total, 1e-9):.1f}x the sum of its "
                         f"pieces and page-faults {bd[keys[0]]['faults']:.0f} times per call "
                         f"(the pieces alone: {sum(bd[k]['faults'] for k in keys[1:11]):.0f}).") + (
                         "" if ok or mode != "desired" else
                         f" terms {r['terms']['med']:.2f} ms, law step {r['step']['med']:.2f} ms (the step "
                         f"recomputes H = L*^T L* ({h:.2f} ms alone) and L*^T e every iteration)."))
    for c in sub["cases"]:
        if verdict("subspace_ms", c["whole"]["med"]) != "met":
            words.append(f"(b) {c['kind'].upper()} k = {c['k']}: {c['whole']['med']:.2f} ms, **missed**; "
                         f"the projection `basis.value` alone {c['project']['med']:.2f} ms, terms "
                         f"{c['terms']['med']:.2f}, law step {c['step']['med']:.2f}.")
    words.append(f"(c) {dia['its']:.1f} iterations/s against >= {t['diagram_its'][0]:g}: "
                 + ("met" if verdict("diagram_its", dia["its"]) == "met" else "**missed**")
                 + f"; the render is {100 * ren['med'] / per_it:.0f}% of an iteration, the law "
                 f"{100 * law_d / per_it:.0f}%.")
    lines += [f"- {w_}" for w_ in words] + [""]
    fits = ", ".join(f"{c['build_s']:.2f} s (k = {c['k']})" for c in sub["cases"] if c["kind"] == "pca")
    lines += [f"PCA: `PcaBasis.fit` of {sub['views']} regions rendered at the training views of "
              f"`diagrams/subspace_plane.yaml` (+/- {sub['pca']['position_noise']} m, +/- {sub['pca']['roll_deg']} "
              f"deg of roll, seed {sub['pca']['seed']}, views = {sub['views']}; rendering them took "
              f"{sub['render_s']:.1f} s; the fit {fits}).", ""]
    lines += [END]
    return "\n".join(lines) + "\n"


def write_section(text: str, path: Path = RESULTS) -> None:
    _report.write_section(text, BEGIN, END, path)


def summary_line(res: dict) -> str:
    law, sub, dia = res["law"], res["subspace"], res["diagram"]
    subs = " ".join(f"{c['kind']}{c['k']} {c['whole']['med']:.2f}" for c in sub["cases"])
    return (f"(a) current {law['current']['whole']['med']:.2f} ms, desired {law['desired']['whole']['med']:.2f} ms; "
            f"(b) {subs} ms; (c) {dia['its']:.1f} it/s, render {res['render']['med']:.1f} ms; "
            f"load {res['load'][0]:.2f} -> {res['load'][1]:.2f}")


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--iterations", type=int, default=200, help="timed calls per figure (default 200)")
    p.add_argument("--runs", type=int, default=3, help="whole diagram runs for (c) (default 3)")
    p.add_argument("--write", action="store_true", help=f"write the results into {RESULTS.relative_to(ROOT)}")
    p.add_argument("--no-wait", action="store_true", help="do not wait for a quiet machine")
    p.add_argument("--no-blas1", action="store_true", help="skip the one-BLAS-thread comparison of (a)")
    p.add_argument("--law-json", action="store_true", help=argparse.SUPPRESS)   # (a) only, as JSON
    args = p.parse_args(argv)
    if args.law_json:
        s = make_scene()
        print(json.dumps(bench_law(s, args.iterations)))
        return 0
    exe = Path(sys.executable)
    exe = exe.relative_to(ROOT) if exe.is_relative_to(ROOT) else exe
    command = " ".join(shlex.quote(str(a)) for a in [exe, *sys.argv])
    start = time.perf_counter()
    s = make_scene()                 # VTK start-up and the panel model, before the wait
    wait = wait_quiet(not args.no_wait)
    load_start = os.getloadavg()[0]
    res = {"wait": wait, "settle": []}
    on = not args.no_wait
    settle("(a)", on, res["settle"])
    res["law"] = bench_law(s, args.iterations)
    settle("(a) breakdown", on, res["settle"])
    res["breakdown"] = law_breakdown(s, args.iterations)
    settle("(b)", on, res["settle"])
    res["subspace"] = bench_subspace(s, args.iterations)
    settle("(c) render", on, res["settle"])
    res["render"] = bench_render(s, args.iterations)
    settle("(c) diagram", on, res["settle"])
    res["diagram"] = bench_diagram(args.runs)
    if not args.no_blas1:
        settle("(a) one BLAS thread", on, res["settle"])
    res["blas1"] = None if args.no_blas1 else law_blas1(args.iterations)
    res["load"] = (load_start, os.getloadavg()[0])
    res["elapsed"] = time.perf_counter() - start
    text = section(res, machine_info(), command)
    print(text)
    print(summary_line(res))
    if args.write:
        write_section(text)
        print(f"wrote {RESULTS}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
