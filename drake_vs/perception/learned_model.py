"""A trained learned-feature model on disk: ``model.pt`` (the network's weights) and
``model.json`` (what it is: the encoder spec, the network kind, the camera and feature
region it was trained for, the scene's fingerprint, the training record).

:func:`load` refuses a model for another camera or region (``expect``: the intrinsics and
border of the scenario that wants it) with a message naming both, so a model is never
silently used with images it was not trained on.
"""
from __future__ import annotations

import json
import os

from drake_vs.perception.learned_embedding import EncoderSpec, build_network, require_torch

MODEL_FILES = ("model.pt", "model.json")
KINDS = ("embedding", "pose_regressor")
#: the fields of ``model.json``'s ``camera`` that must match the scenario's
CAMERA_FIELDS = ("width", "height", "fx", "fy", "cx", "cy", "border")


class ModelError(ValueError):
    """A model folder that cannot be used (missing, damaged, or for another camera)."""


def save(out_dir: str, network, spec: EncoderSpec, *, kind: str, camera: dict, record: dict,
         outputs: int = 6) -> list[str]:
    """Write the model into ``out_dir`` (created); returns the file names.  ``outputs``: the
    size of the training head (6 pose numbers, or 8 corner offsets)."""
    torch = require_torch()
    if kind not in KINDS:
        raise ValueError(f"kind must be one of {KINDS}, got {kind!r}")
    missing = [f for f in CAMERA_FIELDS if f not in camera]
    if missing:
        raise ValueError(f"camera needs {missing}")
    os.makedirs(out_dir, exist_ok=True)
    torch.save(network.state_dict(), os.path.join(out_dir, "model.pt"))
    meta = {"kind": kind, "spec": {"shape": list(spec.shape), "k": spec.k, "pool": spec.pool,
                                   "mean": spec.mean, "std": spec.std, "arch": spec.arch,
                                   "per_image": spec.per_image, "outputs": outputs},
            "camera": {f: camera[f] for f in CAMERA_FIELDS}, **record}
    with open(os.path.join(out_dir, "model.json"), "w", encoding="utf-8") as f:
        json.dump(meta, f, indent=2, allow_nan=False)
        f.write("\n")
    return list(MODEL_FILES)


def read_metadata(model_dir: str, *, expect: dict | None = None) -> tuple[EncoderSpec, dict]:
    """(EncoderSpec, the model.json record) without loading the weights (no PyTorch);
    ``expect``: the camera fields (:data:`CAMERA_FIELDS`) the model must have been trained for."""
    try:
        with open(os.path.join(model_dir, "model.json"), encoding="utf-8") as f:
            meta = json.load(f)
        s = meta["spec"]
        spec = EncoderSpec(tuple(s["shape"]), k=int(s["k"]), pool=int(s["pool"]), mean=float(s["mean"]),
                           std=float(s["std"]), arch=str(s.get("arch", "tanh")),
                           per_image=bool(s.get("per_image", False)))
        if meta["kind"] not in KINDS:
            raise ValueError(f"kind {meta['kind']!r}")
    except (OSError, ValueError, KeyError, TypeError) as ex:
        raise ModelError(f"{model_dir}: not a learned-feature model folder ({type(ex).__name__}: {ex}); "
                         "train one with drake-vs train") from None
    if expect is not None:
        trained = meta.get("camera", {})
        diff = [f"{k} {trained.get(k)!r} (this scenario: {expect[k]!r})" for k in CAMERA_FIELDS
                if k in expect and trained.get(k) != expect[k]]
        if diff:
            raise ModelError(f"{model_dir}: the model was trained for another camera: " + ", ".join(diff)
                             + "; train one for this scenario with drake-vs train")
    return spec, meta


def load(model_dir: str, *, expect: dict | None = None):
    """(network in eval mode, EncoderSpec, the model.json record); ``expect``: as
    :func:`read_metadata`."""
    torch = require_torch()
    spec, meta = read_metadata(model_dir, expect=expect)
    kind = meta["kind"]
    network = build_network(spec, 0, in_channels=2 if kind == "pose_regressor" else 1,
                            outputs=int(meta["spec"].get("outputs", 6)))
    try:
        state = torch.load(os.path.join(model_dir, "model.pt"), weights_only=True)
        network.load_state_dict(state)
    except (OSError, RuntimeError, KeyError) as ex:
        raise ModelError(f"{model_dir}/model.pt: cannot load the weights ({type(ex).__name__}: {ex})") from None
    return network.eval(), spec, meta


__all__ = ["save", "load", "read_metadata", "ModelError", "MODEL_FILES", "KINDS", "CAMERA_FIELDS"]
