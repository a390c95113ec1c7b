"""Learned features (issue 15): ``drake-vs train`` of both kinds with their defaults on the
shipped learned scenarios (render and training time), the inference time per frame (the
embedding's f and df/dI by jacrev in float32 and float64, the pose regressor), the two
scenarios' runs, and the robot: both kinds trained on ``diagrams/photometric_robot.yaml``
(views within +/- 2 cm) and run in the eye-in-hand diagram.

    .venv/bin/python benchmarks/bench_learned.py [--write]

``--write`` replaces the "Learned features (issue 15)" section of benchmarks/RESULTS.md.
The convergence domain and the robustness runs are campaigns (README, "Learned features").
"""
from __future__ import annotations

import argparse
import datetime
import json
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "benchmarks"))
from _report import OtherLoad, cpu_model, sh, versions, write_section  # noqa: E402

BEGIN, END = "<!-- bench_learned:begin -->", "<!-- bench_learned:end -->"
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


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--write", action="store_true")
    a = ap.parse_args()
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
