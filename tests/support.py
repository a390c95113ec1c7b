"""Paths shared by the tests (import as ``from support import ...``: tests/ is on the path)."""
import os

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def scenario_path(name: str) -> str:
    return os.path.join(ROOT, "diagrams", name)


def smooth_camera():
    """The 160 x 120 camera of the smooth-panel fixture (tests/diagrams/conftest.py)."""
    from drake_vs.core.camera import CameraIntrinsics
    return CameraIntrinsics(160, 120, 435.0, 435.0, 79.5, 59.5)
