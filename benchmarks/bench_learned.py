"""Learned features (issue 15): ``drake-vs train`` of both kinds with their defaults on the
shipped learned scenarios (render and training time), the inference time per frame (the
embedding's f and df/dI by jacrev in float32 and float64, the pose regressor), the two
scenarios' runs, and the robot: both kinds trained on ``diagrams/photometric_robot.yaml``
(views within +/- 2 cm) and run in the eye-in-hand diagram.

    .venv/bin/python benchmarks/bench_learned.py [--write]
    .venv/bin/python benchmarks/bench_learned.py --threads 1,2 [--write]

``--write`` replaces the "Learned features (issue 15)" section of benchmarks/RESULTS.md.
The convergence domain and the robustness runs are campaigns (docs/learned.md).

``--threads 1,2`` (issue 22, a few minutes, no data set rendered): the same work at each
torch thread count, the counts interleaved round by round so that a change of the machine's
load falls on all of them -- the network per frame alone (the embedding's f and df/dI, the
pose regressor; 220 x 300 region, float64 as in the loop), training (1000 random regions,
3 epochs, both kinds' networks) and ``drake-vs run`` of the two learned plane scenarios for
100 steps with untrained networks of the shipped shapes (the time per frame does not depend
on the weights; a 0.001 gain keeps the camera near its start), its summary's ``inference``
figures -- each on the machine as it is and with one more process spinning on a core (the
load a busy machine, or a campaign's other worker, puts on it); ``uptime`` before and after.
``--write`` replaces the "Learned features: CPU threads (issue 22)" section.
"""
from __future__ import annotations

import argparse
import contextlib
import datetime
import io
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "benchmarks"))
from _report import OtherLoad, cpu_model, sh, versions, write_section  # noqa: E402

BEGIN, END = "<!-- bench_learned:begin -->", "<!-- bench_learned:end -->"
THREADS_BEGIN, THREADS_END = "<!-- bench_learned_threads:begin -->", "<!-- bench_learned_threads:end -->"
ROBOT_POSE = ("servo={scheme: !LearnedPose {model: MODEL, border: 10}, interaction: current, "
              "gain: !ConstantGain {value: 1.0}, inverse: !PseudoInverse {}}")


def _time(fn, n):
    fn()
    t = time.perf_counter()
    for _ in range(n):
        fn()
    return (time.perf_counter() - t) / n * 1e3


def _train(cli, scenario, kind, model, extra=()):
    t0 = time.perf_counter()
    assert cli.main(["train", scenario, "--kind", kind, "--out", str(model), "--quiet", *extra]) == 0
    wall = time.perf_counter() - t0
    meta = json.loads((Path(model) / "model.json").read_text())
    sec, tr = meta["seconds"], meta["training"]
    return (f"`drake-vs train {os.path.relpath(scenario, ROOT)} --kind {kind} {' '.join(extra)}`".replace("  ", " ")
            + f": {wall:.1f} s in all ({meta['dataset']['views']} views "
            f"{'read from the cache' if meta['dataset']['from_cache'] else 'rendered'} in {sec['render']:.1f} s, "
            f"training {sec['train']:.1f} s: {tr['epochs_run']} epochs, kept {tr['best_epoch']}, validation loss "
            f"{tr['validation_loss'][tr['best_epoch']]:.3g} in label-scaled MSE, 1 is the mean's)")


def _run(cli, scenario, out, sets=()):
    args = ["run", scenario, "--out", str(out), "--no-plots", "--quiet"]
    for s in sets:
        args += ["--set", s]
    t0 = time.perf_counter()
    cli.main(args)
    wall = time.perf_counter() - t0
    s = json.loads((Path(out) / "summary.json").read_text())
    header = (Path(out) / "log.csv").read_text().splitlines()[0].split(",")
    rows = np.genfromtxt(Path(out) / "log.csv", delimiter=",", skip_header=1, ndmin=2)
    ms = rows[:, header.index("inference_ms")]
    ms = ms[np.isfinite(ms)]
    return (f"{s['status']}, {1e3 * s['final_position_error']:.2f} mm, {s['final_rotation_error_deg']:.3f} deg from the "
            f"goal, image error {s['final_image_error_rms']:.2f} grey levels RMS, {s['steps']} steps in {wall:.1f} s; "
            f"network {np.median(ms):.1f} ms per frame (median; max {ms.max():.1f})")


def _held_out(scenario, model, translation=0.05):
    """Per component (tx, ty, tz, rx, ry, rz): the correlation of the pose regressor's output
    with the truth on 200 views it was not trained on (no augmentation, another seed)."""
    from drake_vs.app.learned_dataset import Sampling, make_dataset
    from drake_vs.app.scenario import load_scenario
    from drake_vs.perception.learned_model import load
    from drake_vs.perception.learned_pose import LearnedPose
    sc = load_scenario(scenario, overrides=[f"servo.scheme=!LearnedPose {{model: {model}, border: 10}}"])
    data = make_dataset(sc, Sampling(views=200, translation=translation, light=0, light_offset=0, noise=0,
                                     occluder_rate=0, seed=99), str(Path(model).parent / "held_out"))
    network, spec, meta = load(str(model))
    est = LearnedPose(network, spec, data.desired, meta["training"]["label_scale"])
    P = np.array([est.label(r) for r in data.regions])
    corr = [np.corrcoef(P[:, i], data.labels[:, i])[0, 1] for i in range(6)]
    at_goal = est.label(data.desired)
    return ("held-out correlation with the truth (200 clean views): "
            + ", ".join(f"{n} {c:.2f}" for n, c in zip(("tx", "ty", "tz", "rx", "ry", "rz"), corr))
            + f"; its output at the goal image: {1e3 * np.linalg.norm(at_goal[:3]):.1f} mm, "
            f"{np.degrees(np.linalg.norm(at_goal[3:])):.2f} deg")


def _light_sensitivity(scenario, model):
    """How far a 30 % brighter light (grey levels clipped at 255) moves the embedding at the
    goal, against its spread over the training views."""
    from drake_vs.app import photometric_setup
    from drake_vs.app.learned_dataset import Sampling, make_dataset
    from drake_vs.app.scenario import load_scenario
    from drake_vs.perception.learned_embedding import LearnedEmbedding
    from drake_vs.perception.learned_model import load
    sc = load_scenario(scenario)
    data = make_dataset(sc, Sampling(views=1000), photometric_setup.cache_dir_for(str(model)))   # its training set (cached)
    network, spec, _ = load(str(model))
    f = LearnedEmbedding(network[:-2], spec)
    I = data.desired.astype(float)
    s = f.value(I)
    moved = np.linalg.norm(f.value(np.minimum(1.3 * I, 255.0)) - s)
    spread = np.median([np.linalg.norm(f.value(r) - s) for r in data.regions[:200]])
    return (f"light x1.3 at the goal: {100 * (1.3 * I > 255).mean():.1f} % of the region saturates; f moves by "
            f"{moved:.3g} (unclipped: {np.linalg.norm(f.value(1.3 * I) - s):.1g}); the median distance of the "
            f"training views' f from f(I*) is {spread:.3g}")


def _per_frame(fn, n):
    """ms of each of ``n`` calls (after one untimed)."""
    fn()
    out = []
    for _ in range(n):
        t = time.perf_counter()
        fn()
        out.append((time.perf_counter() - t) * 1e3)
    return out


def _ms(values):
    return f"median {np.median(values):.1f}, p95 {np.percentile(values, 95):.1f}"


def _fake_models(tmp, scenario):
    """Untrained embedding and pose-regressor folders of the shipped shapes for ``scenario``."""
    from drake_vs.app import builders, photometric_setup
    from drake_vs.app.scenario import load_scenario
    from drake_vs.perception import learned_model
    from drake_vs.perception.learned_embedding import EncoderSpec, build_network
    sc = load_scenario(scenario)
    camera = photometric_setup.learned_camera(sc)
    scene = photometric_setup.learned_scene(sc, builders.desired_X_WC(sc))   # the fingerprint train writes
    embedding = EncoderSpec((220, 300), k=16, pool=4, per_image=True)
    pose = EncoderSpec((220, 300), k=64, pool=4, arch="relu", per_image=True)
    learned_model.save(str(tmp / "embedding"), build_network(embedding, 0, outputs=14), embedding, kind="embedding",
                       camera=camera, record={"scenario": "bench"}, outputs=14, scene=scene)
    learned_model.save(str(tmp / "pose"), build_network(pose, 0, in_channels=2, outputs=6), pose,
                       kind="pose_regressor", camera=camera,
                       record={"scenario": "bench", "training": {"label_scale": [0.03] * 3 + [0.05] * 3}},
                       scene=scene)
    return embedding, pose


def _loop(cli, tmp, scenario, scheme, n, threads):
    """(wall s, the summary's inference block) of ``n`` steps of ``scenario`` with ``scheme``."""
    out = tmp / f"run_{len(list(tmp.iterdir()))}"
    args = ["run", str(ROOT / "diagrams" / scenario), "--out", str(out), "--no-plots", "--quiet",
            "--set", scheme.format(threads=threads), "--set", "servo.gain=!ConstantGain {value: 0.001}",
            "--set", "stop={max_steps: %d, image_error_threshold: 0.01}" % n]
    t0 = time.perf_counter()
    with contextlib.redirect_stdout(io.StringIO()):
        cli.main(args)
    wall = time.perf_counter() - t0
    return wall, json.loads((out / "summary.json").read_text())["inference"]


@contextlib.contextmanager
def _contender(busy: bool):
    """Within (``busy``): one more process spinning on a core (another job, or the simulator
    of another run), stopped at the end."""
    if not busy:
        yield
        return
    proc = subprocess.Popen([sys.executable, "-c", "while True: pass"])
    try:
        time.sleep(0.5)
        yield
    finally:
        proc.kill()
        proc.wait()


def threads_main(counts, write: bool) -> int:
    """The ``--threads`` benchmark (module docstring)."""
    import torch
    from drake_vs.app import cli
    from drake_vs.perception.learned_embedding import LearnedEmbedding, build_network
    from drake_vs.perception.learned_pose import LearnedPose
    from drake_vs.perception.learned_training import TrainingConfig, train
    up0 = sh(["uptime"])
    columns = [(busy, n) for busy in (False, True) for n in counts]
    infer = {(k, c): [] for k in ("f", "f+df/dI", "pose") for c in columns}
    training = {(k, c): [] for k in ("embedding", "pose") for c in columns}
    loops = {(k, c): [] for k in ("embedding", "pose") for c in columns}
    schemes = {"embedding": ("learned_feature_plane.yaml",
                             "servo.scheme.subspace=!Learned {{model: MODEL/embedding, threads: {threads}}}"),
               "pose": ("learned_pose_plane.yaml",
                        "servo.scheme=!LearnedPose {{model: MODEL/pose, border: 10, threads: {threads}}}")}
    with tempfile.TemporaryDirectory() as tmp, OtherLoad() as load_:
        tmp = Path(tmp)
        espec, pspec = _fake_models(tmp, str(ROOT / "diagrams" / "photometric_plane.yaml"))    # the same camera
        rng = np.random.default_rng(0)
        region = rng.uniform(0, 255, espec.shape)
        regions = rng.uniform(0, 255, (1000, *espec.shape)).astype(np.float32)
        labels = {"embedding": rng.normal(size=(1000, 14)), "pose": rng.normal(size=(1000, 6))}
        runs = tmp / "runs"
        runs.mkdir()
        for _ in range(2):                      # rounds: every column in each
            for busy, n in columns:
                c = busy, n
                with _contender(busy):
                    f = LearnedEmbedding(build_network(espec, 0), espec, threads=n)
                    p = LearnedPose(build_network(pspec, 0, in_channels=2, outputs=6), pspec, region, [0.03] * 6,
                                    threads=n)
                    infer["f", c] += _per_frame(lambda: f.value(region), 30)
                    infer["f+df/dI", c] += _per_frame(lambda: (f.value(region), f.jacobian(region)), 20)
                    infer["pose", c] += _per_frame(lambda: p.estimate(region), 30)
                    assert torch.get_num_threads() == n
                    for kind, spec, ref in (("embedding", espec, None), ("pose", pspec, region)):
                        t0 = time.perf_counter()
                        train(regions, labels[kind], spec, TrainingConfig(epochs=3, threads=n), reference=ref)
                        training[kind, c].append(time.perf_counter() - t0)
                    for kind in ("embedding", "pose"):
                        scenario, scheme = schemes[kind]
                        loops[kind, c].append(_loop(cli, runs, scenario, scheme.replace("MODEL", str(tmp)), 100, n))
    up1 = sh(["uptime"])

    def name(busy, n):
        return f"{n} thread{'s' if n > 1 else ''}" + (", 1 core busy" if busy else "")
    lines = [f"- `uptime` before: `{up0}`", f"- `uptime` after: `{up1}`", "",
             "| work | " + " | ".join(name(*c) for c in columns) + " |", "|---|" + "---|" * len(columns)]
    for k, what in (("f", "embedding f per frame (ms)"), ("f+df/dI", "embedding f and df/dI per frame (ms)"),
                    ("pose", "pose regressor per frame (ms)")):
        lines.append(f"| {what} | " + " | ".join(_ms(infer[k, c]) for c in columns) + " |")
    for k in ("embedding", "pose"):
        lines.append(f"| training, {k} network, 1000 regions, 3 epochs (s, each round) | "
                     + " | ".join(", ".join(f"{t:.1f}" for t in training[k, c]) for c in columns) + " |")
    for k, what in (("embedding", "`!Learned`"), ("pose", "`!LearnedPose`")):
        lines.append(f"| `drake-vs run` 100 steps, {what}: wall (s), summary inference median / p95 (ms), each round | "
                     + " | ".join("; ".join(f"{w:.1f} s, {i['median_ms']:.1f} / {i['p95_ms']:.1f}"
                                            for w, i in loops[k, c]) for c in columns) + " |")
    now = datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
    text = "\n".join([THREADS_BEGIN, "## Learned features: CPU threads (issue 22)", "",
                      f"- date: {now}, code {sh(['git', 'rev-parse', '--short', 'HEAD'])} + working tree; machine: "
                      f"{cpu_model()}, {os.cpu_count()} cores, other load {load_.cores:.1f} cores over the run "
                      "(the contender excluded)",
                      "- " + ", ".join(f"{k} {v}" for k, v in versions(["numpy", "drake", "torch"]).items()),
                      f"- command: `.venv/bin/python benchmarks/bench_learned.py --threads {','.join(map(str, counts))} "
                      "--write`; \"1 core busy\": one more process spinning (`while True: pass`) while that column "
                      "runs; the columns interleaved, two rounds", *lines, THREADS_END])
    print(text)
    if write:
        write_section(text, THREADS_BEGIN, THREADS_END, ROOT / "benchmarks" / "RESULTS.md")
    return 0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--write", action="store_true")
    ap.add_argument("--threads", metavar="N,M", help="the thread-count benchmark at these counts (issue 22)")
    a = ap.parse_args()
    if a.threads:
        return threads_main([int(n) for n in a.threads.split(",")], a.write)
    from drake_vs.app import cli
    from drake_vs.perception.learned_embedding import LearnedEmbedding
    from drake_vs.perception.learned_model import load
    from drake_vs.perception.learned_pose import LearnedPose
    lines = []
    with tempfile.TemporaryDirectory() as tmp, OtherLoad() as load_:
        tmp = Path(tmp)
        os.symlink(ROOT / "diagrams", tmp / "diagrams")
        cwd = os.getcwd()
        os.chdir(tmp)                   # the scenarios name runs/... models
        try:
            for name, kind in (("learned_feature_plane", "embedding"), ("learned_pose_plane", "pose")):
                model = tmp / "runs" / f"{name.replace('_plane', '')}_model"
                scenario = str(ROOT / "diagrams" / f"{name}.yaml")
                lines.append("- " + _train(cli, scenario, kind, model))
                lines.append(f"  - `drake-vs run diagrams/{name}.yaml`: " + _run(cli, scenario, tmp / name))
                if kind == "pose":
                    lines.append("  - " + _held_out(scenario, model))
            plane = str(ROOT / "diagrams" / "learned_feature_plane.yaml")
            lines.append("- the embedding supervised by the pose alone: " + _train(
                cli, plane, "embedding", tmp / "runs" / "pose_target_model", ("--target", "pose")))
            pose = str(ROOT / "diagrams" / "learned_pose_plane.yaml")
            lines.append("- " + _train(cli, pose, "pose", tmp / "runs" / "pose_4000_model", ("--views", "4000")))
            lines.append("  - `drake-vs run diagrams/learned_pose_plane.yaml` with it: " + _run(
                cli, pose, tmp / "pose_4000", [f"servo.scheme.model={tmp / 'runs' / 'pose_4000_model'}"]))
            lines.append("- " + _light_sensitivity(plane, tmp / "runs" / "learned_feature_model"))
            network, spec, _ = load(str(tmp / "runs" / "learned_feature_model"))
            region = np.random.default_rng(0).uniform(0, 255, spec.shape)
            for dtype in ("float32", "float64"):
                f = LearnedEmbedding(network[:-2], spec, dtype=dtype)
                lines.append(f"- embedding, {dtype}: f {_time(lambda: f.value(region), 20):.1f} ms, df/dI "
                             f"{_time(lambda: f.jacobian(region), 5):.1f} ms per frame ({spec.shape[0]} x {spec.shape[1]} "
                             f"region, k = {spec.k})")
            network, spec, meta = load(str(tmp / "runs" / "learned_pose_model"))
            for dtype in ("float32", "float64"):
                p = LearnedPose(network, spec, region, meta["training"]["label_scale"], dtype=dtype)
                lines.append(f"- pose regressor, {dtype}: {_time(lambda: p.estimate(region), 20):.1f} ms per frame")
            robot = str(ROOT / "diagrams" / "photometric_robot.yaml")
            for kind, sets in (("embedding", ["servo.scheme.subspace=!Learned {model: MODEL}"]), ("pose", [ROBOT_POSE])):
                model = tmp / "runs" / f"robot_{kind}_model"
                lines.append("- robot: " + _train(cli, robot, kind, model, ("--translation", "0.02")))
                if kind == "pose":
                    lines.append("  - " + _held_out(robot, model, translation=0.02))
                sets = [s.replace("MODEL", str(model)) for s in sets]
                lines.append("  - `drake-vs run diagrams/photometric_robot.yaml` with it: "
                             + _run(cli, robot, tmp / f"robot_{kind}", sets))
        finally:
            os.chdir(cwd)
    now = datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
    text = "\n".join([BEGIN, "## Learned features (issue 15)", "",
                      f"- date: {now}, code {sh(['git', 'rev-parse', '--short', 'HEAD'])} + working tree; machine: "
                      f"{cpu_model()}, other load {load_.cores:.1f} cores",
                      "- " + ", ".join(f"{k} {v}" for k, v in versions(["numpy", "drake", "torch"]).items()),
                      "- command: `.venv/bin/python benchmarks/bench_learned.py --write`", "", *lines, END])
    print(text)
    if a.write:
        write_section(text, BEGIN, END, ROOT / "benchmarks" / "RESULTS.md")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
