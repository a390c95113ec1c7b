"""The installed package holds every subpackage: pyproject's explicit ``packages`` list names
each folder of drake_vs with an ``__init__.py`` (a missing one imports from a checkout, where
the tests run, and fails only from a plain ``pip install .``: drake_vs.app.replay did)."""
import pathlib
import tomllib

ROOT = pathlib.Path(__file__).resolve().parents[1]


def test_every_subpackage_is_installed():
    listed = set(tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["tool"]["setuptools"]["packages"])
    found = {".".join(p.parent.relative_to(ROOT).parts) for p in (ROOT / "drake_vs").rglob("__init__.py")}
    assert found - listed == set(), f"not in pyproject's packages: {sorted(found - listed)}"
    assert listed - found - {"drake_vs.models"} == set()
