"""Every OpenCV name the package calls exists in the installed OpenCV.

The requirement is ``opencv-python-headless>=4.8,<5`` (pyproject.toml): the 5.x wheels lack
``cv2.calibrateHandEye`` and ``cv2.calibrateRobotWorldHandEye``.  Rather than keep a list by
hand, the test reads every ``cv2.<name>`` / ``cv2.aruco.<name>`` attribute chain in
``drake_vs/`` and resolves it against the imported module, so a missing function fails here
before it fails in a run."""
from __future__ import annotations

import pathlib
import re

import cv2
import pytest

PACKAGE = pathlib.Path(__file__).resolve().parents[1] / "drake_vs"
_CHAIN = re.compile(r"\bcv2((?:\.[A-Za-z_][A-Za-z0-9_]*)+)")


def _chains() -> dict[str, list[str]]:
    found: dict[str, list[str]] = {}
    for path in sorted(PACKAGE.rglob("*.py")):
        for m in _CHAIN.finditer(path.read_text()):
            found.setdefault(m.group(1)[1:], []).append(str(path.relative_to(PACKAGE.parent)))
    return found


def _resolve(chain: str):
    obj = cv2
    for part in chain.split("."):
        obj = getattr(obj, part)
    return obj


def test_the_package_uses_opencv():
    names = _chains()
    assert "solvePnP" in names and "aruco.ArucoDetector" in names, sorted(names)


@pytest.mark.parametrize("chain", sorted(_chains()))
def test_opencv_name_exists(chain):
    # a chain may end in a method of a returned object (e.g. cv2.aruco.Dictionary.get): resolve
    # as far as module attributes go, and require at least the first two parts to resolve
    try:
        _resolve(chain)
    except AttributeError:
        parts = chain.split(".")
        head = ".".join(parts[:2] if parts[0] == "aruco" else parts[:1])
        _resolve(head)           # raises: the function is missing from this OpenCV
        pytest.fail(f"cv2.{chain} ({', '.join(sorted(set(_chains()[chain])))}) is not in OpenCV {cv2.__version__}")


def test_hand_eye_functions_present():
    """The 4.x line has them (the reason for the <5 pin)."""
    for name in ("calibrateHandEye", "calibrateRobotWorldHandEye", "calibrateCameraExtended"):
        assert hasattr(cv2, name), f"cv2.{name} missing in OpenCV {cv2.__version__}"
    assert hasattr(cv2.aruco, "CharucoDetector")
