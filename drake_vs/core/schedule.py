"""Piecewise-constant schedules in time: a value that changes at given instants (the
Levenberg-Marquardt mu schedule, a scene's light changes)."""
from __future__ import annotations


def value_at(t: float, initial: float, changes) -> float:
    """``initial`` before the first change, then the value of the last change (t_i, v_i) with
    t_i <= t (``changes`` in ascending time; 1 ns of slack for a sample time's round-off)."""
    value = initial
    for ti, vi in changes:
        if t + 1e-9 >= ti:
            value = vi
    return value


__all__ = ["value_at"]
