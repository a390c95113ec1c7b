"""Seeded noise for simulated sensors: one generator per (seed, instant), so a measurement
drawn at one instant is the same whichever system, context or evaluation order asks."""
from __future__ import annotations

import numpy as np


def instant_rng(seed: int, t: float) -> np.random.Generator:
    """The generator of ``seed`` at time ``t`` (s, rounded to the microsecond; t < 0 as 0)."""
    return np.random.default_rng([int(seed), max(int(round(float(t) * 1e6)), 0)])


__all__ = ["instant_rng"]
