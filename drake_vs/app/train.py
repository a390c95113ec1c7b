"""``drake-vs train SCENARIO --kind {embedding,pose} --out MODEL_DIR``: a learned model for a
photometric scenario.

Renders the data set (:mod:`drake_vs.app.learned_dataset`: views around the goal, the
augmentations, cached in ``.drake-vs-cache`` beside ``MODEL_DIR``), trains the network
(:mod:`drake_vs.perception.learned_training`: seeded, deterministic, early stopping on a
validation split) to regress each view's labels -- ``embedding``: the encoder of one grey
region with a head to the corner offsets and the relative pose (``--target``; the encoder
is the learned feature f(I)); ``pose``: the pose regressor on the stacked current and
desired regions, to the relative pose -- and writes into
``MODEL_DIR``: ``model.pt``, ``model.json`` (the kind, the camera and region it is for,
the sampling, the training record and timings) and ``training.png`` (the loss curves).
Use it with ``--set 'servo.scheme.subspace=!Learned {model: MODEL_DIR}'`` (embedding) or
``--set 'servo.scheme=!LearnedPose {model: MODEL_DIR}'`` (pose).

Exit codes: 0 written, 2 bad input (the scenario, a flag out of range), 3 PyTorch missing.
"""
from __future__ import annotations

import dataclasses
import importlib.util
import math
import os
import sys
import time

import numpy as np

from drake_vs.app import photometric_setup
from drake_vs.app.errors import ScenarioError
from drake_vs.app.learned_dataset import Sampling, make_dataset
from drake_vs.app.progress import Progress
from drake_vs.app.scenario import load_scenario
from drake_vs.perception import learned_model, learned_threads
from drake_vs.perception.learned_embedding import EncoderSpec
from drake_vs.perception.learned_training import TrainingConfig, train

EXIT_OK, EXIT_BAD_INPUT, EXIT_NO_TORCH = 0, 2, 3


def add_parser(sub) -> None:
    p = sub.add_parser("train", help="train a learned embedding or pose regressor for a photometric scenario "
                                     "(PyTorch)",
                       description="Render a data set around the scenario's goal, train the network "
                                   "(seeded), write model.pt, model.json and training.png.  Exit 0 written, "
                                   "2 bad input, 3 PyTorch missing (pip install 'drake-vs[learned]').")
    p.add_argument("scenario", help="a photometric scenario (servo.scheme: !Photometric or !LearnedPose), "
                                    "free-flying or robot")
    p.add_argument("--out", required=True, help="model folder (created)")
    p.add_argument("--kind", choices=("embedding", "pose"), default="embedding",
                   help="embedding: f(I) for servo.scheme.subspace !Learned; pose: the relative-pose "
                        "regressor for servo.scheme !LearnedPose (default embedding)")
    p.add_argument("--views", type=int, default=1000, metavar="N", help="rendered views (default 1000)")
    p.add_argument("--translation", type=float, default=0.05, metavar="M",
                   help="views within +/- M m of the goal per axis (default 0.05)")
    p.add_argument("--rotation", type=float, default=5.0, metavar="DEG",
                   help="views within +/- DEG of the goal per theta-u component (default 5)")
    p.add_argument("--target", choices=("corners", "pose", "both"), default="both",
                   help="what the embedding is trained to regress: the image motion of the region's four "
                        "corners, the relative pose, or both (default; the pose regressor always regresses "
                        "the pose)")
    p.add_argument("--look-at", action="store_true",
                   help="views look at the goal's fixation point from their offset position, --rotation "
                        "a jitter about that (default: rotations drawn independently)")
    p.add_argument("--occluders", choices=("scene", "image"), default="scene",
                   help="the occluder augmentation: plates rendered in the scene (default) or boxes drawn in "
                        "the image")
    p.add_argument("--k", type=int, default=None,
                   help="embedding size (default 16), or the pose regressor's hidden layer (default 64)")
    p.add_argument("--pool", type=int, default=4, help="average pooling of the region (default 4)")
    p.add_argument("--epochs", type=int, default=60, help="most epochs (default 60; early stopping)")
    p.add_argument("--seed", type=int, default=0, help="seed of the views, augmentations and weights")
    p.add_argument("--threads", type=int, default=learned_threads.TRAINING_THREADS, metavar="N",
                   help=f"PyTorch's CPU threads for training, in [1, {learned_threads.MAX_THREADS}] (default "
                        f"{learned_threads.TRAINING_THREADS}: it does not slow down when other work shares the cores; "
                        "more trains faster on idle cores; the weights depend on it in the last bits)")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="as for run")
    p.add_argument("--quiet", action="store_true", help="no progress line")
    p.set_defaults(func=cmd)


def cmd(args) -> int:
    if importlib.util.find_spec("torch") is None:
        print("drake-vs: train needs PyTorch: pip install 'drake-vs[learned]'", file=sys.stderr)
        return EXIT_NO_TORCH
    try:
        with photometric_setup.loading_for_training():      # its model is what this makes
            sc = load_scenario(args.scenario, overrides=args.set)
        sampling = Sampling(views=args.views, translation=args.translation, rotation_deg=args.rotation,
                            seed=args.seed, look_at=args.look_at, occluders=args.occluders)
        if not photometric_setup.is_photometric(sc):
            raise ScenarioError("servo.scheme: drake-vs train needs a photometric scenario (!Photometric)")
        c = sc.camera
        b = sc.servo.scheme.border
        pose = args.kind == "pose"
        spec = EncoderSpec((c.height - 2 * b, c.width - 2 * b), k=args.k or (64 if pose else 16), pool=args.pool,
                           arch="relu" if pose else "tanh", per_image=True)
        target = "pose" if pose else args.target
        if not 1 <= args.threads <= learned_threads.MAX_THREADS:
            raise ScenarioError(f"--threads must be in [1, {learned_threads.MAX_THREADS}], got {args.threads}")
        config = TrainingConfig(epochs=args.epochs, seed=args.seed, learning_rate=1e-3 if pose else 3e-3,
                                threads=args.threads)
        if os.path.exists(args.out) and not os.path.isdir(args.out):
            raise ScenarioError(f"--out {args.out}: not a folder")
    except (ScenarioError, ValueError) as ex:
        print(f"drake-vs: bad input: {ex}", file=sys.stderr)
        return EXIT_BAD_INPUT
    bar = Progress(quiet=args.quiet)
    t0 = time.perf_counter()
    cache = photometric_setup.cache_dir_for(args.out)
    try:
        data = make_dataset(sc, sampling, cache, progress=lambda i, n: bar.show(f"render {i} / {n} views",
                                                                                  final=i == n))
    except ScenarioError as ex:
        bar.close()
        print(f"drake-vs: bad input: {ex}", file=sys.stderr)
        return EXIT_BAD_INPUT
    t_render = time.perf_counter() - t0
    bar.close()
    t1 = time.perf_counter()
    labels = {"pose": data.labels, "corners": data.corners, "both": np.hstack([data.corners, data.labels])}[target]
    result = train(data.regions, labels, spec, config, reference=data.desired if pose else None)
    t_train = time.perf_counter() - t1
    record = {"scenario": sc.name, "dataset": {"path": data.path, "from_cache": data.from_cache,
                                               "views": int(len(data.labels)), **vars_of(sampling)},
              "training": {**vars_of(config), "best_epoch": result.best_epoch, "epochs_run": len(result.train_loss),
                           "train_loss": result.train_loss, "validation_loss": result.validation_loss,
                           "n_train": result.n_train, "n_validation": result.n_validation,
                           "label_scale": result.label_scale.tolist(), "target": target},
              "seconds": {"render": t_render, "train": t_train}}
    files = learned_model.save(args.out, result.network, spec, kind="pose_regressor" if pose else "embedding",
                               outputs=labels.shape[1],
                               camera=photometric_setup.learned_camera(sc), record=record)
    files.append(plot_training(os.path.join(args.out, "training.png"), result))
    best = result.validation_loss[result.best_epoch]
    print(f"data set       {len(data.labels)} views ({'cache' if data.from_cache else f'rendered in {t_render:.1f} s'}), "
          f"{data.path}")
    print(f"trained        {len(result.train_loss)} epochs in {t_train:.1f} s ({config.threads} thread"
          f"{'s' if config.threads > 1 else ''}), kept epoch {result.best_epoch} "
          f"(validation loss {best:.4g}, label-scaled MSE of the {target}; {result.n_train} train / {result.n_validation} validation)")
    print(f"model in       {args.out}/ ({', '.join(files)})")
    use = (f"servo.scheme=!LearnedPose {{model: {args.out}, border: {b}}}" if pose
           else f"servo.scheme.subspace=!Learned {{model: {args.out}}}")
    print(f"use it         drake-vs run {args.scenario} --set '{use}'")
    return EXIT_OK


def vars_of(obj) -> dict:
    return {k: v for k, v in dataclasses.asdict(obj).items() if not (isinstance(v, float) and not math.isfinite(v))}


def plot_training(path: str, result) -> str:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(6, 3.6))
    epochs = np.arange(len(result.train_loss))
    ax.semilogy(epochs, result.train_loss, label="train")
    ax.semilogy(epochs, result.validation_loss, label="validation")
    ax.axvline(result.best_epoch, color="k", lw=0.8, ls="--", label=f"kept (epoch {result.best_epoch})")
    ax.set_xlabel("epoch")
    ax.set_ylabel("MSE of the scaled labels")
    ax.legend()
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return os.path.basename(path)


__all__ = ["add_parser", "cmd", "plot_training"]
