"""Image augmentations a real camera needs (grey images, float grey levels 0..255): light
intensity and direction changes, sensor noise and an occluding box, drawn from a numpy
``Generator`` (one draw per call, so a seeded generator gives a reproducible data set)."""
from __future__ import annotations

import numpy as np


def augment(image: np.ndarray, rng: np.random.Generator, *, light: float = 0.3, light_offset: float = 10.0,
            noise: float = 2.0, occluder_rate: float = 0.3, occluder_area: float = 0.2) -> np.ndarray:
    """``image`` (H, W) with: its grey levels scaled by a factor in 1 +/- ``light`` and a
    horizontal ramp of slope up to ``light`` across the image (a light from one side), offset
    by up to +/- ``light_offset``; Gaussian noise of std ``noise``; with probability
    ``occluder_rate`` an axis-aligned box of uniform grey (0..255) covering a share of the
    image in (0, ``occluder_area``], at a random place; clipped to 0..255."""
    I = np.asarray(image, dtype=np.float64)
    if I.ndim != 2:
        raise ValueError(f"augment takes a grey (H, W) image, got shape {I.shape}")
    h, w = I.shape
    gain = 1.0 + rng.uniform(-light, light)
    ramp = 1.0 + rng.uniform(-light, light) * (np.arange(w) / max(w - 1, 1) - 0.5)
    out = I * gain * ramp[None, :] + rng.uniform(-light_offset, light_offset)
    if noise > 0:
        out = out + rng.normal(0.0, noise, I.shape)
    if rng.uniform() < occluder_rate and occluder_area > 0:
        area = rng.uniform(0.0, occluder_area) * h * w
        aspect = np.exp(rng.uniform(np.log(0.5), np.log(2.0)))
        bh = int(np.clip(round(np.sqrt(area / aspect)), 1, h))
        bw = int(np.clip(round(area / bh), 1, w))
        r, c = int(rng.integers(0, h - bh + 1)), int(rng.integers(0, w - bw + 1))
        out[r:r + bh, c:c + bw] = rng.uniform(0.0, 255.0)
    return np.clip(out, 0.0, 255.0)


__all__ = ["augment"]
