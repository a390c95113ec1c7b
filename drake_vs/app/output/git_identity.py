"""The git commit and dirty flag of a work tree (standard library only: ``setup.py`` loads
this file by path while it builds the package, and :mod:`drake_vs.app.output.provenance`
imports it)."""
import os
import subprocess


def git_identity(root: str, timeout: float = 10.0) -> dict | None:
    """``{"commit": 12 hex digits, "dirty": bool}`` of the git work tree at ``root`` (dirty:
    uncommitted changes to tracked files), or None outside one or without git."""
    if not os.path.exists(os.path.join(root, ".git")):
        return None                      # an installed wheel, or a copy without history
    try:
        run = lambda *a: subprocess.run(["git", "-C", root, *a], capture_output=True,  # noqa: E731
                                        text=True, timeout=timeout)
        head = run("rev-parse", "--short=12", "HEAD")
        if head.returncode != 0:
            return None
        dirty = run("status", "--porcelain", "--untracked-files=no").stdout.strip()
        return {"commit": head.stdout.strip(), "dirty": bool(dirty)}
    except (OSError, subprocess.SubprocessError):
        return None


__all__ = ["git_identity"]
