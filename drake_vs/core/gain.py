"""Servo gains: constant, and ViSP's adaptive gain lambda(x) = a exp(-b x) + c.

The adaptive gain is parametrised as ViSP's ``vpAdaptiveGain`` by the gain at
zero lambda(0), the gain at infinity lambda(inf) and the slope at zero
|lambda'(0)|, so a = lambda(0) - lambda(inf), b = slope / a, c = lambda(inf).
The servo law evaluates it on x = ||L+ e||_inf, as ViSP does.  Units: 1/s.
"""
from __future__ import annotations

import dataclasses
import math


@dataclasses.dataclass(frozen=True)
class ConstantGain:
    value: float = 0.5

    def __post_init__(self):
        if not (self.value > 0 and math.isfinite(self.value)):
            raise ValueError(f"gain must be positive and finite, got {self.value}")

    def __call__(self, x: float) -> float:
        return self.value


@dataclasses.dataclass(frozen=True)
class AdaptiveGain:
    gain_at_zero: float
    gain_at_infinity: float
    slope_at_zero: float

    def __post_init__(self):
        if not self.gain_at_infinity > 0:
            raise ValueError(f"gain_at_infinity must be positive, got {self.gain_at_infinity}")
        if not self.gain_at_zero > self.gain_at_infinity:
            raise ValueError("gain_at_zero must exceed gain_at_infinity "
                             f"({self.gain_at_zero} <= {self.gain_at_infinity})")
        if not self.slope_at_zero > 0:
            raise ValueError(f"slope_at_zero must be positive, got {self.slope_at_zero}")
        object.__setattr__(self, "_abc", (self.a, self.b, self.c))   # for __call__

    @property
    def a(self) -> float:
        return self.gain_at_zero - self.gain_at_infinity

    @property
    def b(self) -> float:
        return self.slope_at_zero / self.a

    @property
    def c(self) -> float:
        return self.gain_at_infinity

    def __call__(self, x: float) -> float:
        a, b, c = self._abc
        return a * math.exp(-b * x) + c


Gain = ConstantGain | AdaptiveGain
