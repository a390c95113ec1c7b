"""Learned features (issue 15, begun): ``drake-vs train`` on ``diagrams/photometric_plane.yaml``
(300 views, 40 epochs at most: render and training time), the embedding's inference time
per frame on the 220 x 300 region (f, and df/dI by jacrev; float32 and float64), and the run
from the near start of the README.

    .venv/bin/python benchmarks/bench_learned.py [--write]

``--write`` replaces the "Learned features (issue 15)" section of benchmarks/RESULTS.md.
"""
from __future__ import annotations

import argparse
import datetime
import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "benchmarks"))
from _report import OtherLoad, cpu_model, sh, versions, write_section  # noqa: E402

BEGIN, END = "<!-- bench_learned:begin -->", "<!-- bench_learned:end -->"
PLANE = str(ROOT / "diagrams" / "photometric_plane.yaml")
NEAR = ["initial={translation: [0.02, -0.01, 1.03], theta_u_deg: [2.0, -1.0, 3.0]}",
        "stop={max_steps: 300, image_error_threshold: 0.5, stop_at_threshold: false}"]


def _time(fn, n):
    fn()
    t = time.perf_counter()
    for _ in range(n):
        fn()
    return (time.perf_counter() - t) / n * 1e3


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--write", action="store_true")
    a = ap.parse_args()
    from drake_vs.app import cli
    from drake_vs.perception.learned_embedding import LearnedEmbedding
    from drake_vs.perception.learned_model import load
    lines = []
    with tempfile.TemporaryDirectory() as tmp, OtherLoad() as load_:
        model = Path(tmp) / "model"
        t0 = time.perf_counter()
        assert cli.main(["train", PLANE, "--out", str(model), "--views", "300", "--epochs", "40", "--quiet"]) == 0
        wall = time.perf_counter() - t0
        meta = json.loads((model / "model.json").read_text())
        sec, tr = meta["seconds"], meta["training"]
        lines.append(f"- `drake-vs train diagrams/photometric_plane.yaml --views 300 --epochs 40`: {wall:.1f} s in all, "
                     f"render {sec['render']:.1f} s, training {sec['train']:.1f} s ({tr['epochs_run']} epochs, kept "
                     f"{tr['best_epoch']}, validation loss {tr['validation_loss'][tr['best_epoch']]:.3g} in label-scaled "
                     "MSE: 1 is the mean's)")
        network, spec, _ = load(str(model))
        region = np.random.default_rng(0).uniform(0, 255, spec.shape)
        for dtype in ("float32", "float64"):
            f = LearnedEmbedding(network[:-2], spec, dtype=dtype)
            lines.append(f"- {dtype}: f {_time(lambda: f.value(region), 20):.1f} ms, df/dI "
                         f"{_time(lambda: f.jacobian(region), 5):.1f} ms per frame ({spec.shape[0]} x {spec.shape[1]} "
                         f"region, k = {spec.k})")
        out = Path(tmp) / "run"
        args = ["run", PLANE, "--out", str(out), "--no-plots", "--quiet",
                "--set", f"servo.scheme.subspace=!Learned {{model: {model}}}"]
        for s in NEAR:
            args += ["--set", s]
        t0 = time.perf_counter()
        cli.main(args)
        wall = time.perf_counter() - t0
        s = json.loads((out / "summary.json").read_text())
        lines.append(f"- run from the near start (`{NEAR[0]}`), L at the desired image, LM: {s['status']}, "
                     f"{1e3 * s['final_position_error']:.3f} mm, {s['final_rotation_error_deg']:.3f} deg from the goal, "
                     f"{s['steps']} steps in {wall:.1f} s")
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
