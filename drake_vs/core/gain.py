"""Servo gains: constant, and ViSP's adaptive gain lambda(x) = a exp(-b x) + c.

The adaptive gain is parametrised as ViSP's ``vpAdaptiveGain`` by the gain at
zero lambda(0), the gain at infinity lambda(inf) and the slope at zero
|lambda'(0)|, so a = lambda(0) - lambda(inf), b = slope / a, c = lambda(inf).
The servo law evaluates it on x = ||L+ e||_inf, as ViSP does.  Units: 1/s.

These classes are the scenario's ``servo.gain`` blocks as they are (registered in
:data:`drake_vs.core.registry.GAINS`: a gain is a frozen dataclass called with x); their
ranges are declared with the fields.

Theory: docs/theory/conventions.md (the law)
"""
from __future__ import annotations

import dataclasses
import math

from drake_vs.core.registry import GAINS, bounded, check_fields


@GAINS.register
@dataclasses.dataclass(frozen=True)
class ConstantGain:
    """lambda (1/s)."""
    value: float = bounded(0.5, 0.0, 1e4, low_open=True)

    def __post_init__(self):
        check_fields(self)

    def __call__(self, x: float) -> float:
        return self.value


@GAINS.register
@dataclasses.dataclass(frozen=True)
class AdaptiveGain:
    """lambda(x) = a exp(-b x) + c on x = ||L^+ e||_inf, given by its value at zero and at
    infinity and its slope at zero (ViSP's vpAdaptiveGain), 1/s."""
    gain_at_zero: float = bounded(4.0, 0.0, 1e4, low_open=True)
    gain_at_infinity: float = bounded(0.4, 0.0, 1e4, low_open=True)
    slope_at_zero: float = bounded(30.0, 0.0, 1e6, low_open=True)

    def __post_init__(self):
        check_fields(self)
        if not self.gain_at_zero > self.gain_at_infinity:
            raise ValueError("gain_at_zero must exceed gain_at_infinity "
                             f"({self.gain_at_zero} <= {self.gain_at_infinity})")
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
