"""Shared by the benchmark scripts: shell helpers, machine info, and RESULTS.md sections."""
from __future__ import annotations

import importlib.metadata
import math
import os
import subprocess
import time
from pathlib import Path


def sh(cmd: list[str]) -> str:
    """A command's stdout, or "?" when it cannot run."""
    try:
        return subprocess.run(cmd, capture_output=True, text=True, check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "?"


def cpu_model() -> str:
    for line in sh(["lscpu"]).splitlines():
        if line.startswith("Model name:"):
            return line.split(":", 1)[1].strip()
    return "?"


def versions(dists) -> dict[str, str]:
    """Installed versions of the named distributions (missing ones left out)."""
    out = {}
    for dist in dists:
        try:
            out[dist] = importlib.metadata.version(dist)
        except importlib.metadata.PackageNotFoundError:
            pass
    return out


def write_section(text: str, begin: str, end: str, path: Path) -> None:
    """Replace the text between ``begin`` and ``end`` in ``path`` (or append it)."""
    old = path.read_text(encoding="utf-8") if path.exists() else "# Benchmark results\n\n"
    if begin in old and end in old:
        head, rest = old.split(begin, 1)
        tail = rest.split(end, 1)[1].lstrip("\n")
        new = head + text + ("\n" + tail if tail else "")
    else:
        new = old.rstrip("\n") + "\n\n" + text
    path.write_text(new, encoding="utf-8")


def system_busy_s() -> float:
    """CPU seconds all processes of the machine have been busy (``/proc/stat``), NaN if unknown."""
    try:
        with open("/proc/stat", encoding="ascii") as f:
            fields = [float(x) for x in f.readline().split()[1:]]
    except (OSError, ValueError):
        return math.nan
    idle = fields[3] + (fields[4] if len(fields) > 4 else 0.0)        # idle + iowait
    return (sum(fields[:8]) - idle) / os.sysconf("SC_CLK_TCK")     # user .. steal


def _own_cpu_s() -> float:
    """CPU seconds of this process and of its children that have ended (e.g. a campaign's
    worker processes once their cluster closed)."""
    import resource
    children = resource.getrusage(resource.RUSAGE_CHILDREN)
    return time.process_time() + children.ru_utime + children.ru_stime


class OtherLoad:
    """Cores kept busy by other processes (not this one nor its ended children) while the
    ``with`` block ran: ``.cores``."""

    def __enter__(self):
        self._busy, self._cpu, self._wall = system_busy_s(), _own_cpu_s(), time.perf_counter()
        return self

    def __exit__(self, *exc):
        wall = time.perf_counter() - self._wall
        mine = _own_cpu_s() - self._cpu
        self.cores = max(0.0, (system_busy_s() - self._busy) - mine) / wall
        return False
