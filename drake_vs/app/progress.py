"""A one-line progress report for long runs, compares and sweeps, on a terminal only.

``Progress`` rewrites a single line of ``stderr`` (carriage return, at most 5 times a
second): simulated time / total, wall time, real-time factor and ETA for a simulation;
the count for a sweep.  It writes nothing when the stream is not a terminal (a pipe, a
file, CI) or when ``quiet``, so logs and captured output stay clean.
"""
from __future__ import annotations

import sys
import time


class Progress:
    """The progress line (``enabled``: default, whether ``stream`` is a terminal)."""

    def __init__(self, stream=None, *, quiet: bool = False, enabled: bool | None = None,
                 min_interval: float = 0.2):
        self._stream = sys.stderr if stream is None else stream
        if enabled is None:
            isatty = getattr(self._stream, "isatty", None)
            enabled = bool(isatty and isatty())
        self.enabled = enabled and not quiet
        self._min_interval = float(min_interval)
        self._last = -float("inf")
        self._width = 0

    def simulation(self, label: str):
        """A callback ``(simulated_time, total_time)`` for :func:`drake_vs.app.runner.run`
        that reports one simulation (its wall clock starts at the first call)."""
        start = [None]

        def report(sim_time: float, total: float) -> None:
            now = time.perf_counter()
            if start[0] is None:
                start[0] = (now, sim_time)
            wall, t0 = now - start[0][0], start[0][1]
            rate = (sim_time - t0) / wall if wall > 0 else 0.0
            eta = (total - sim_time) / rate if rate > 0 else None
            self.show(f"{label}  t {sim_time:.2f} / {total:.2f} s  wall {wall:.1f} s  "
                      f"RTF {rate:.2f}" + ("" if eta is None else f"  ETA {eta:.0f} s"),
                      final=sim_time >= total)
        return report

    def show(self, text: str, final: bool = False) -> None:
        """Rewrite the line with ``text`` (throttled unless ``final``)."""
        if not self.enabled:
            return
        now = time.perf_counter()
        if not final and now - self._last < self._min_interval:
            return
        self._last = now
        pad = max(0, self._width - len(text))
        self._stream.write("\r" + text + " " * pad)
        self._stream.flush()
        self._width = len(text)

    def close(self) -> None:
        """Clear the line (the command's own output follows)."""
        if self.enabled and self._width:
            self._stream.write("\r" + " " * self._width + "\r")
            self._stream.flush()
            self._width = 0


__all__ = ["Progress"]
