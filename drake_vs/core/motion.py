"""The target's own motion: a translation p(t) = p(0) + velocity t + amplitude sin(2 pi f t)."""
from __future__ import annotations

import dataclasses
import math

import numpy as np


@dataclasses.dataclass(frozen=True)
class TargetTrajectory:
    """Translation of the target in the world: velocity (m/s), amplitude (m), frequency (Hz)."""
    velocity: tuple[float, float, float] = (0.0, 0.0, 0.0)
    amplitude: tuple[float, float, float] = (0.0, 0.0, 0.0)
    frequency_hz: float = 0.0

    @staticmethod
    def of(config) -> "TargetTrajectory | None":
        """From any object with ``velocity``, ``amplitude`` and ``frequency_hz`` (a scenario's
        motion block), or None."""
        if config is None or isinstance(config, TargetTrajectory):
            return config
        return TargetTrajectory(tuple(config.velocity), tuple(config.amplitude), float(config.frequency_hz))

    def offset(self, t: float) -> np.ndarray:
        """p(t) - p(0) (3,), m."""
        w = 2 * math.pi * self.frequency_hz
        return np.asarray(self.velocity) * t + np.asarray(self.amplitude) * math.sin(w * t)

    def rate(self, t: float) -> np.ndarray:
        """dp/dt (3,), m/s."""
        w = 2 * math.pi * self.frequency_hz
        return np.asarray(self.velocity) + np.asarray(self.amplitude) * (w * math.cos(w * t))
