"""Where a result came from: versions, the git commit of a checkout, the command line,
seeds and timing — what ``summary.json``'s ``provenance`` block holds."""
from __future__ import annotations

import datetime
import functools
import os
import platform
import subprocess
from importlib import metadata

import cv2
import numpy

import drake_vs


def version() -> str:
    """drake-vs's version, with the git commit when it runs from a checkout."""
    commit = git_commit()
    return drake_vs.__version__ if commit is None else f"{drake_vs.__version__} (git {commit})"


@functools.lru_cache(maxsize=1)
def git_commit() -> str | None:
    """The checkout's commit (``abc1234``, ``-dirty`` with uncommitted changes to tracked
    files) when the package is imported from a git work tree, else None."""
    here = os.path.dirname(os.path.abspath(drake_vs.__file__))
    root = os.path.dirname(here)
    if not os.path.exists(os.path.join(root, ".git")):
        return None                      # an installed wheel, or a copy without history
    try:
        run = lambda *a: subprocess.run(["git", "-C", root, *a], capture_output=True,  # noqa: E731
                                        text=True, timeout=10)
        head = run("rev-parse", "--short=12", "HEAD")
        if head.returncode != 0:
            return None
        dirty = run("status", "--porcelain", "--untracked-files=no").stdout.strip()
        return head.stdout.strip() + ("-dirty" if dirty else "")
    except (OSError, subprocess.SubprocessError):
        return None


def versions() -> dict[str, str]:
    """Versions of drake-vs and of what it runs on."""
    out = {"drake_vs": drake_vs.__version__, "drake": _distribution_version("drake"),
           "numpy": numpy.__version__, "opencv": cv2.__version__,
           "python": platform.python_version(), "platform": platform.platform()}
    commit = git_commit()
    if commit is not None:
        out["git_commit"] = commit
    return out


def _distribution_version(name: str) -> str:
    try:
        return metadata.version(name)
    except metadata.PackageNotFoundError:
        return "unknown"


def seeds(tree, path: str = "") -> dict[str, int]:
    """Every ``*seed`` key of a scenario tree (dicts / lists / dataclass-likes) by its path."""
    found: dict[str, int] = {}
    items = (tree.items() if isinstance(tree, dict)
             else vars(tree).items() if hasattr(tree, "__dataclass_fields__") else ())
    for key, value in items:
        where = f"{path}.{key}" if path else key
        if key.endswith("seed") and isinstance(value, int) and not isinstance(value, bool):
            found[where] = value
        elif isinstance(value, dict) or hasattr(value, "__dataclass_fields__"):
            found.update(seeds(value, where))
    return found


def record(scenario, command: list[str] | None, started: datetime.datetime, wall_time: float,
           simulated_time: float) -> dict:
    """The ``provenance`` block of a run's summary: versions, the command line (None when
    called from Python), the scenario's seeds, the start time (UTC, ISO 8601), the wall
    time (s) of the build and simulation and the real-time factor (simulated / wall)."""
    return {"versions": versions(),
            "command": None if command is None else ["drake-vs", *command],
            "seeds": seeds(scenario),
            "started_utc": started.astimezone(datetime.timezone.utc).isoformat(timespec="seconds"),
            "wall_time_s": wall_time,
            "simulated_time_s": simulated_time,
            "real_time_factor": simulated_time / wall_time if wall_time > 0 else None}


__all__ = ["version", "git_commit", "versions", "seeds", "record"]
