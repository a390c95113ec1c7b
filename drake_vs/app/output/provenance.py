"""Where a result came from: versions, the git commit of a checkout, the command line,
seeds and timing — what ``summary.json``'s ``provenance`` block holds."""
from __future__ import annotations

import datetime
import functools
import json
import os
import platform
from importlib import metadata

import cv2
import numpy

import drake_vs
from drake_vs.app.output.git_identity import git_identity


#: written into the built package by setup.py's build_py (an installed wheel: no checkout)
BUILD_INFO = "_build_info.json"


def version() -> str:
    """drake-vs's version and the git commit it comes from: ``0.2.0 (git abc123456789)``,
    ``-dirty`` with uncommitted changes, ``(git commit unknown)`` when neither a checkout nor
    the build says."""
    commit = git_commit()
    return f"{drake_vs.__version__} (git {'commit unknown' if commit is None else commit})"


def git_commit() -> str | None:
    """The commit (``abc123456789``, ``-dirty`` with uncommitted changes to tracked files) of
    :func:`source_identity`, None when unknown."""
    ident = source_identity()
    if ident["commit"] is None:
        return None
    return ident["commit"] + ("-dirty" if ident["dirty"] else "")


@functools.lru_cache(maxsize=1)
def source_identity() -> dict:
    """``{"commit", "dirty", "source"}``: from the live checkout the package is imported from
    (an editable install; source ``"checkout"``), else from the file the build wrote
    (``"build"``: the checkout a wheel was built from), else commit and dirty None, source
    ``"unknown"``."""
    here = os.path.dirname(os.path.abspath(drake_vs.__file__))
    live = git_identity(os.path.dirname(here))
    if live is not None:
        return {**live, "source": "checkout"}
    try:
        with open(os.path.join(here, BUILD_INFO), encoding="utf-8") as f:
            built = json.load(f)
        if isinstance(built.get("commit"), str) and isinstance(built.get("dirty"), bool):
            return {"commit": built["commit"], "dirty": built["dirty"], "source": "build"}
    except (OSError, ValueError, AttributeError):
        pass
    return {"commit": None, "dirty": None, "source": "unknown"}


def versions() -> dict:
    """Versions of drake-vs and of what it runs on; ``git_commit`` (12 hex digits, or
    ``"unknown"``), ``git_dirty`` (bool, None when unknown) and ``git_source`` (``checkout``,
    ``build`` or ``unknown``: :func:`source_identity`)."""
    ident = source_identity()
    return {"drake_vs": drake_vs.__version__, "drake": _distribution_version("drake"),
            "numpy": numpy.__version__, "opencv": cv2.__version__,
            "python": platform.python_version(), "platform": platform.platform(),
            "git_commit": ident["commit"] or "unknown", "git_dirty": ident["dirty"],
            "git_source": ident["source"]}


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


__all__ = ["version", "git_commit", "source_identity", "versions", "seeds", "record"]
