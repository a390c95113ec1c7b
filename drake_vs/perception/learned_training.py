"""Seeded, deterministic training of the learned features (PyTorch, CPU).

:func:`train` fits a network of :func:`~drake_vs.perception.learned_embedding.build_network`
(an encoder to k numbers and a linear head to the 6 pose numbers) to regress each image's
relative pose label (t in m, theta u in rad: the desired camera in the current one), by
Adam on the mean squared error of the labels scaled to unit standard deviation, with a
validation split (the last ``validation`` share of a seeded permutation) and early
stopping: the weights of the epoch with the lowest validation loss are kept, training
stops ``patience`` epochs after it.  Same seed, same data, same thread count: the same
weights (``torch.use_deterministic_algorithms``; a private generator for the
initialisation and the batches).
"""
from __future__ import annotations

import copy
import dataclasses

import numpy as np

from drake_vs.perception.learned_embedding import EncoderSpec, build_network, require_torch


@dataclasses.dataclass(frozen=True)
class TrainingConfig:
    """Epochs (most), minibatch size, Adam's learning rate, the validation share, early
    stopping's patience (epochs), the seed and the CPU threads."""
    epochs: int = 60
    batch: int = 32
    learning_rate: float = 3e-3
    validation: float = 0.2
    patience: int = 10
    seed: int = 0
    threads: int = 2

    def __post_init__(self):
        checks = [(1 <= self.epochs <= 10_000, "epochs in [1, 10000]"), (1 <= self.batch <= 4096, "batch in [1, 4096]"),
                  (0 < self.learning_rate <= 1.0, "learning_rate in (0, 1]"),
                  (0 < self.validation < 1, "validation in (0, 1)"), (1 <= self.patience <= 10_000, "patience in [1, 10000]"),
                  (0 <= self.seed < 2**63, "seed in [0, 2^63)"), (1 <= self.threads <= 256, "threads in [1, 256]")]
        for ok, what in checks:
            if not ok:
                raise ValueError(f"training: {what}")


@dataclasses.dataclass
class TrainingResult:
    """The trained network (encoder and head), the label scale (6 std devs), the loss per
    epoch (train, validation), the epoch kept and the number of training / validation images."""
    network: object
    label_scale: np.ndarray
    train_loss: list
    validation_loss: list
    best_epoch: int
    n_train: int
    n_validation: int


def train(images: np.ndarray, labels: np.ndarray, spec: EncoderSpec, config: TrainingConfig = TrainingConfig(),
          *, in_channels: int = 1) -> TrainingResult:
    """Train on ``images`` (n, C, H, W) or (n, H, W) grey levels and ``labels`` (n, 6)."""
    torch = require_torch()
    images = np.asarray(images, dtype=np.float64)
    if images.ndim == 3:
        images = images[:, None]
    labels = np.asarray(labels, dtype=np.float64)
    n = len(images)
    if images.shape[1:] != (in_channels, *spec.shape) or labels.shape != (n, 6):
        raise ValueError(f"images must be (n, {in_channels}, {spec.shape[0]}, {spec.shape[1]}) and labels (n, 6), "
                         f"got {images.shape} and {labels.shape}")
    if not (np.all(np.isfinite(images)) and np.all(np.isfinite(labels))):
        raise ValueError("images and labels must be finite")
    n_val = max(1, int(round(config.validation * n)))
    if n - n_val < 2:
        raise ValueError(f"{n} images leave fewer than 2 for training after the validation split")
    torch.use_deterministic_algorithms(True)
    torch.set_num_threads(config.threads)
    g = torch.Generator().manual_seed(int(config.seed))
    order = torch.randperm(n, generator=g).numpy()
    tr, va = order[:n - n_val], order[n - n_val:]
    scale = labels[tr].std(axis=0)
    scale = np.where(scale > 0, scale, 1.0)
    x = torch.from_numpy((images - spec.mean) / spec.std)
    y = torch.from_numpy(labels / scale)
    net = build_network(spec, config.seed, in_channels=in_channels, outputs=6)
    opt = torch.optim.Adam(net.parameters(), lr=config.learning_rate)
    loss_fn = torch.nn.MSELoss()
    train_loss, val_loss = [], []
    best, best_state, best_epoch = np.inf, None, -1
    for epoch in range(config.epochs):
        net.train()
        perm = tr[torch.randperm(len(tr), generator=g).numpy()]
        total = 0.0
        for start in range(0, len(perm), config.batch):
            idx = perm[start:start + config.batch]
            opt.zero_grad()
            loss = loss_fn(net(x[idx]), y[idx])
            loss.backward()
            opt.step()
            total += float(loss.detach()) * len(idx)
        train_loss.append(total / len(tr))
        net.eval()
        with torch.no_grad():
            v = float(loss_fn(net(x[va]), y[va]))
        val_loss.append(v)
        if v < best:
            best, best_state, best_epoch = v, copy.deepcopy(net.state_dict()), epoch
        elif epoch - best_epoch >= config.patience:
            break
    net.load_state_dict(best_state)
    net.eval()
    return TrainingResult(net, scale, train_loss, val_loss, best_epoch, len(tr), len(va))


def predict(result: TrainingResult, images: np.ndarray, spec: EncoderSpec) -> np.ndarray:
    """The labels the trained network gives ``images`` (n, 6), in the labels' units."""
    torch = require_torch()
    images = np.asarray(images, dtype=np.float64)
    if images.ndim == 3:
        images = images[:, None]
    with torch.no_grad():
        out = result.network(torch.from_numpy((images - spec.mean) / spec.std)).numpy()
    return out * result.label_scale


def encoder_of(result: TrainingResult):
    """The trained encoder to the k-vector f (the network without its pose head)."""
    return result.network[:-2]


__all__ = ["TrainingConfig", "TrainingResult", "train", "predict", "encoder_of"]
