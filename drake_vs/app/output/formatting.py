"""How a figure is written for a reader: the one rule of the console, ``report.html``, the
plots' labels and the video's captions (``summary.json`` and ``log.csv`` keep every digit).

- a measured figure (an error in px, grey levels or task units, a time, a length, an
  angle, a ratio, a condition number) and a figure of the summary: :data:`MEASURED_DIGITS`
  significant digits (:func:`measured`);
- a setting as the user wrote it (a threshold, a gain): shortest exact form (:func:`setting`);
- a clock running through a video: :data:`CLOCK_DECIMALS` decimals of a second (:func:`clock`);
- a point of the target: numbered from 1 (:func:`point_label`), in every plot and video;
- a missing figure (None, NaN, infinite): :data:`MISSING` (the HTML report writes "—").
"""
from __future__ import annotations

import math
import numbers

#: significant digits of a measured figure
MEASURED_DIGITS = 3
#: decimals of a running clock (s): fixed, so a caption does not change width frame to frame
CLOCK_DECIMALS = 2
#: a figure that is not there
MISSING = "n/a"


def measured(value, missing: str = MISSING) -> str:
    """``value`` to :data:`MEASURED_DIGITS` significant digits (integers as they are,
    booleans as yes / no); ``missing`` for None and non-finite numbers."""
    if value is None:
        return missing
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, numbers.Integral):
        return str(int(value))
    v = float(value)
    if not math.isfinite(v):
        return missing
    return "0" if v == 0.0 else f"{v:.{MEASURED_DIGITS}g}"


def setting(value) -> str:
    """A value the user set (a threshold, a gain), in its shortest form (up to 6 digits)."""
    return f"{float(value):g}"


def clock(t: float) -> str:
    """A running time (s) with :data:`CLOCK_DECIMALS` decimals."""
    return f"{float(t):.{CLOCK_DECIMALS}f}"


def point_label(index: int) -> str:
    """The user-facing number of the target's point ``index`` (0-based in code and log.csv
    columns ``u0, v0, ...``): 1-based."""
    return str(int(index) + 1)


__all__ = ["MEASURED_DIGITS", "CLOCK_DECIMALS", "MISSING", "measured", "setting", "clock", "point_label"]
