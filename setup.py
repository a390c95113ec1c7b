"""Build hook: the wheel carries the git commit it was built from (drake_vs/_build_info.json).

Everything else about the package is in pyproject.toml; this file only adds ``build_py``'s
step that writes ``{"commit": ..., "dirty": ...}`` into the built package, read back by
``drake_vs.app.output.provenance`` when the package runs from an installed copy (no checkout)."""
import json
import os
import subprocess

from setuptools import setup
from setuptools.command.build_py import build_py

#: the file written into the built package (never into the source tree)
BUILD_INFO = "_build_info.json"


def git_identity(root: str) -> dict:
    """``{"commit": 12-hex, "dirty": bool}`` of the git work tree at ``root`` (dirty: uncommitted
    changes to tracked files), or ``{"commit": None, "dirty": None}`` outside one / without git."""
    def git(*args):
        return subprocess.run(["git", "-C", root, *args], capture_output=True, text=True, timeout=30)
    try:
        head = git("rev-parse", "--short=12", "HEAD")
        if head.returncode != 0 or not os.path.exists(os.path.join(root, ".git")):
            return {"commit": None, "dirty": None}
        status = git("status", "--porcelain", "--untracked-files=no")
        return {"commit": head.stdout.strip(), "dirty": bool(status.stdout.strip())}
    except (OSError, subprocess.SubprocessError):
        return {"commit": None, "dirty": None}


class BuildPyWithCommit(build_py):
    """build_py, then the commit and dirty flag of the source tree into drake_vs/_build_info.json."""

    def run(self):
        super().run()
        if getattr(self, "editable_mode", False):
            return          # an editable install reads the live checkout (provenance.py)
        info = git_identity(os.path.dirname(os.path.abspath(__file__)))
        target = os.path.join(self.build_lib, "drake_vs", BUILD_INFO)
        with open(target, "w", encoding="utf-8") as f:
            json.dump(info, f)
            f.write("\n")


setup(cmdclass={"build_py": BuildPyWithCommit})
