"""Paths shared by the tests (import as ``from support import ...``: tests/ is on the path)."""
import os

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def scenario_path(name: str) -> str:
    return os.path.join(ROOT, "diagrams", name)
