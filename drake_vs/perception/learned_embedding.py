"""A learned image embedding f(I) and its Jacobian df/dI (PyTorch, CPU; the ``learned`` extra).

The encoder maps a grey region I (H x W grey levels, the photometric feature's region:
:class:`~drake_vs.core.features.luminance.Luminance`) to k numbers:

    I -> (I - mean) / std -> average-pool by ``pool`` -> [standardise per image]
      -> conv 5x5/2 (8) -> tanh
      -> conv 5x5/2 (16) -> tanh -> conv 3x3/2 (16) -> tanh -> linear (k) = f(I)

(``arch="tanh"``; ``per_image=True`` standardises each channel of each image, so
f(a I + b) = f(I) for a > 0 but for saturated pixels), or for the pose regressor
(``arch="relu"``, wider; its Jacobian is never taken) conv 5x5/2 (32) -> relu -> three conv
3x3/2 (64) -> relu -> linear (k) -> tanh -> linear (6).  For training only, a linear head
f -> relative pose (t, theta u) of the desired camera (:mod:`drake_vs.perception.learned_training`).
:meth:`LearnedEmbedding.value` and :meth:`LearnedEmbedding.jacobian` (k backward passes) are what
:class:`~drake_vs.core.photometric.PhotometricTask` uses as a nonlinear ``basis``: s = f(I),
L = (df/dI)(I) L_I(I).  Weights are initialised from ``seed`` with a private
``torch.Generator``; deterministic CPU kernels give the same weights for the same seed and data.

Theory: docs/theory/photometric.md
"""
from __future__ import annotations

import copy
import dataclasses

import numpy as np

from drake_vs.perception import learned_threads


def require_torch():
    """The ``torch`` module, or an ImportError naming the extra to install."""
    try:
        import torch
    except ImportError:
        raise ImportError("the learned features need PyTorch: pip install 'drake-vs[learned]' "
                          "(torch==2.13.0; docs/learned.md)") from None
    return torch


@dataclasses.dataclass(frozen=True)
class EncoderSpec:
    """The encoder's shape: the input region (H, W) px, the average-pooling factor, the
    embedding size k, the normalisation of the grey levels (mean, std) and the layers
    (``arch``: "tanh" or "relu"; ``per_image``: standardised per image; module docstring)."""
    shape: tuple
    k: int = 16
    pool: int = 4
    mean: float = 128.0
    std: float = 64.0
    arch: str = "tanh"
    per_image: bool = False

    def __post_init__(self):
        h, w = self.shape
        if not (isinstance(self.k, int) and 6 <= self.k <= 256):
            raise ValueError(f"the embedding size k must be a whole number in [6, 256], got {self.k}")
        if not (isinstance(self.pool, int) and 1 <= self.pool <= 16):
            raise ValueError(f"pool must be a whole number in [1, 16], got {self.pool}")
        if h // self.pool < 24 or w // self.pool < 24:
            raise ValueError(f"a {h} x {w} region pooled by {self.pool} is under 24 px a side: too small "
                             "for the encoder's three strided convolutions")
        if self.arch not in ("tanh", "relu"):
            raise ValueError(f"arch must be 'tanh' or 'relu', got {self.arch!r}")
        if not (np.isfinite(self.std) and self.std > 0 and np.isfinite(self.mean)):
            raise ValueError(f"the normalisation needs a finite mean and a positive std, got {self.mean}, {self.std}")


def _standardize_module(nn):
    class Standardize(nn.Module):
        """Each channel of each image less its mean, over its standard deviation (+1e-6)."""

        def forward(self, x):
            m = x.mean(dim=(2, 3), keepdim=True)
            return (x - m) / (x.std(dim=(2, 3), keepdim=True) + 1e-6)
    return Standardize()


def build_network(spec: EncoderSpec, seed: int, in_channels: int = 1, outputs: int | None = None):
    """The torch module of ``spec`` with weights drawn from ``seed``: an encoder to k outputs
    (``outputs``: a linear head after it, e.g. 6 for a pose), ``in_channels`` images stacked
    (2: the current and the desired image, the pose regressor)."""
    torch = require_torch()
    nn = torch.nn
    h, w = spec.shape[0] // spec.pool, spec.shape[1] // spec.pool

    def out(n, k, s, pad=0):
        return (n + 2 * pad - k) // s + 1
    pool = nn.AvgPool2d(spec.pool) if spec.pool > 1 else nn.Identity()
    if spec.per_image:
        pool = nn.Sequential(pool, _standardize_module(nn))
    if spec.arch == "tanh":
        hh, ww = out(out(out(h, 5, 2), 5, 2), 3, 2), out(out(out(w, 5, 2), 5, 2), 3, 2)
        layers = [pool, nn.Conv2d(in_channels, 8, 5, stride=2), nn.Tanh(),
                  nn.Conv2d(8, 16, 5, stride=2), nn.Tanh(),
                  nn.Conv2d(16, 16, 3, stride=2), nn.Tanh(),
                  nn.Flatten(), nn.Linear(16 * hh * ww, spec.k)]
    else:
        hh, ww = out(h, 5, 2, 2), out(w, 5, 2, 2)
        for _ in range(3):
            hh, ww = out(hh, 3, 2, 1), out(ww, 3, 2, 1)
        layers = [pool, nn.Conv2d(in_channels, 32, 5, stride=2, padding=2), nn.ReLU(),
                  nn.Conv2d(32, 64, 3, stride=2, padding=1), nn.ReLU(),
                  nn.Conv2d(64, 64, 3, stride=2, padding=1), nn.ReLU(),
                  nn.Conv2d(64, 64, 3, stride=2, padding=1), nn.ReLU(),
                  nn.Flatten(), nn.Linear(64 * hh * ww, spec.k)]
    if outputs is not None:
        layers += [nn.Tanh(), nn.Linear(spec.k, outputs)]
    net = nn.Sequential(*layers)
    g = torch.Generator().manual_seed(int(seed))
    with torch.no_grad():
        for m in net.modules():
            if isinstance(m, (nn.Conv2d, nn.Linear)):
                fan_in = m.weight[0].numel()
                bound = 1.0 / np.sqrt(fan_in)
                m.weight.copy_((torch.rand(m.weight.shape, generator=g, dtype=torch.float64) * 2 - 1) * bound)
                m.bias.copy_((torch.rand(m.bias.shape, generator=g, dtype=torch.float64) * 2 - 1) * bound)
    return net.double()


class LearnedEmbedding:
    """f(I) of a trained encoder and its Jacobian, on numpy regions (float, grey levels).
    ``network``: the encoder to k outputs (the training head removed), ``spec`` its shape;
    ``dtype``: the arithmetic of inference, float64 (default) or float32 (timings:
    benchmarks/bench_learned.py); ``threads``: torch's intra-op threads while it runs
    (process-wide, set before each inference and left so: :mod:`~drake_vs.perception.learned_threads`;
    None: torch's count as it is)."""

    def __init__(self, network, spec: EncoderSpec, dtype: str = "float64", threads: int | None = None):
        self.torch = require_torch()
        if dtype not in ("float32", "float64"):
            raise ValueError(f"dtype must be float32 or float64, got {dtype!r}")
        self.threads = learned_threads.checked(threads)
        self.dtype = getattr(self.torch, dtype)
        self.network = copy.deepcopy(network).eval().to(self.dtype)     # the caller's stays as it was
        for p in self.network.parameters():
            p.requires_grad_(False)
        self.spec = spec
        self.shape = tuple(spec.shape)
        self.k = spec.k
        from torch.func import jacrev, jvp, vmap
        self._jacobian = jacrev(lambda x: self.network(x)[0])
        # the directional derivatives of f along a batch of input directions (forward mode)
        self._directional = lambda x, tangents: vmap(
            lambda t: jvp(lambda y: self.network(y)[0], (x,), (t,))[1])(tangents)

    def _input(self, region: np.ndarray):
        region = np.asarray(region, dtype=np.float64).reshape(self.shape)
        x = (region - self.spec.mean) / self.spec.std
        return self.torch.from_numpy(np.ascontiguousarray(x)).to(self.dtype)[None, None]

    def value(self, region: np.ndarray) -> np.ndarray:
        """f(I): the k-vector of the region (any shape of H x W values)."""
        learned_threads.use(self.torch, self.threads)
        with self.torch.no_grad():
            return self.network(self._input(region))[0].double().numpy().copy()

    def jacobian(self, region: np.ndarray) -> np.ndarray:
        """df/dI at the region: (k, H W), per grey level, in the region's row-major order
        (reverse-mode automatic differentiation, vectorised over the k outputs)."""
        learned_threads.use(self.torch, self.threads)
        J = self._jacobian(self._input(region)).reshape(self.k, -1)
        return J.double().numpy() / self.spec.std

    def project(self, L: np.ndarray, region: np.ndarray) -> np.ndarray:
        """L_f = (df/dI)(region) L (L: the luminance interaction matrix, (H W, 6)), by
        forward-mode differentiation along L's 6 columns (vectorised): 6 directional
        derivatives instead of the k rows of :meth:`jacobian` (the same to round-off,
        3-4 times faster for k = 16)."""
        learned_threads.use(self.torch, self.threads)
        L = np.asarray(L, dtype=np.float64)
        m = L.shape[1]
        directions = np.ascontiguousarray((L / self.spec.std).T).reshape(m, 1, 1, *self.shape)
        out = self._directional(self._input(region), self.torch.from_numpy(directions).to(self.dtype))
        return out.double().numpy().T.copy()


__all__ = ["EncoderSpec", "LearnedEmbedding", "build_network", "require_torch"]
