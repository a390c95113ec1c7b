"""Shared by the benchmark scripts: shell helpers, machine info, and RESULTS.md sections."""
from __future__ import annotations

import importlib.metadata
import subprocess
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
