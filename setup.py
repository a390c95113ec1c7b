"""Build hook: the wheel carries the git commit it was built from (drake_vs/_build_info.json).

Everything else about the package is in pyproject.toml; this file only adds ``build_py``'s
step that writes ``{"commit": ..., "dirty": ...}`` into the built package, read back by
``drake_vs.app.output.provenance`` when the package runs from an installed copy (no checkout)."""
import importlib.util
import json
import os

from setuptools import setup
from setuptools.command.build_py import build_py

HERE = os.path.dirname(os.path.abspath(__file__))
#: the file written into the built package (never into the source tree)
BUILD_INFO = "_build_info.json"


def _git_identity():
    """drake_vs/app/output/git_identity.py's function, loaded by path: importing the package
    would need its dependencies, which a build environment lacks."""
    path = os.path.join(HERE, "drake_vs", "app", "output", "git_identity.py")
    spec = importlib.util.spec_from_file_location("drake_vs_build_git_identity", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.git_identity


class BuildPyWithCommit(build_py):
    """build_py, then the commit and dirty flag of the source tree into drake_vs/_build_info.json."""

    def run(self):
        super().run()
        if getattr(self, "editable_mode", False):
            return          # an editable install reads the live checkout (provenance.py)
        info = _git_identity()(HERE, timeout=30) or {"commit": None, "dirty": None}
        target = os.path.join(self.build_lib, "drake_vs", BUILD_INFO)
        with open(target, "w", encoding="utf-8") as f:
            json.dump(info, f)
            f.write("\n")


setup(cmdclass={"build_py": BuildPyWithCommit})
