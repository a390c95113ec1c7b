"""PnP of a tag seen fronto-parallel (tag z toward the camera): R_CO is a half-turn about an
axis in the image plane, rotation angle pi, where OpenCV's IPPE (4.14) returns a NaN or
wrong rotation vector for the right branch and so the other branch of the planar ambiguity
(``drake_vs.perception.pnp.pose_from_points`` checks it against SQPnP and ITERATIVE).

Regression for the eye-in-hand moments run (diagrams/eye_in_hand_moments.yaml) whose PnP
pose at the fronto-parallel goal flipped by 25 deg for one frame: the pentagon predicted from
it fell 32 px from the measured one, beyond the region gate, and the servo's features were
NaN.  The truth here is the exact pinhole projection of the tag's corners."""
import math

import cv2
import numpy as np
import pytest

from drake_vs.core.camera import CameraIntrinsics
from drake_vs.perception.pnp import pose_from_points
from drake_vs.perception.tag import tag_corners_O

CAM = CameraIntrinsics(width=640, height=480, fx=600.0, fy=600.0, cx=319.5, cy=239.5)
TAG = tag_corners_O(0.08)


def _rot_err(Ra, Rb) -> float:
    return float(np.linalg.norm(Ra.T @ Rb - np.eye(3)) / math.sqrt(2))


def _half_turn(phi: float, eps: float) -> np.ndarray:
    """The rotation by pi - eps about the image-plane axis at angle phi from x."""
    a = np.array([math.cos(phi), math.sin(phi), 0.0]) * (math.pi - eps)
    K = np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])
    w = np.linalg.norm(a)
    return np.eye(3) + math.sin(w) / w * K + (1.0 - math.cos(w)) / w ** 2 * K @ K


def _pixels(R, t):
    pc = TAG @ R.T + np.asarray(t, dtype=float)
    return np.column_stack([CAM.fx * pc[:, 0] / pc[:, 2] + CAM.cx, CAM.fy * pc[:, 1] / pc[:, 2] + CAM.cy])


# (the run's goal view: the tag 12.7 deg off the optical axis at 0.40 m, turned 60 deg)
POSITIONS = [(0.0, 0.0, 0.4), (-0.045, -0.078, 0.4), (0.03, 0.05, 0.5)]


@pytest.mark.parametrize("eps", [0.0, 1e-7, 1e-5, 1e-4])
@pytest.mark.parametrize("t", POSITIONS)
def test_pose_of_a_fronto_parallel_tag(t, eps):
    bad = []
    for phi_deg in np.arange(0.0, 360.0, 7.5):
        R = _half_turn(math.radians(phi_deg), eps)
        X = pose_from_points(CAM, _pixels(R, t), TAG)
        e_r = _rot_err(X.rotation().matrix(), R)
        e_t = float(np.linalg.norm(X.translation() - np.asarray(t)))
        if not (e_r < 1e-6 and e_t < 1e-7):
            bad.append((phi_deg, math.degrees(e_r), e_t))
    assert not bad, f"{len(bad)} of 48 views off (phi deg, rotation error deg, translation error m): {bad[:4]}"


def test_the_runs_frame():
    """The corners of the frame at t = 8.47 s of the run (rounded to 1e-8 px): IPPE_SQUARE
    alone returns the flipped pose (1.8 px RMS); the pose is the one SQPnP finds."""
    uv = np.array([[273.93074867, 40.62360705], [333.94251096, 144.55969349],
                   [230.01039951, 204.57246751], [169.99231324, 100.63440254]])
    X = pose_from_points(CAM, uv, TAG)
    proj, _ = cv2.projectPoints(TAG, cv2.Rodrigues(X.rotation().matrix())[0], X.translation(), CAM.K, np.zeros(5))
    assert float(np.sqrt(np.mean(np.sum((proj.reshape(-1, 2) - uv) ** 2, axis=1)))) < 0.01
    # fronto-parallel: the tag's normal along the optical axis (the flip is 25 deg off it)
    n = X.rotation().matrix()[:, 2]
    assert math.degrees(math.acos(min(1.0, -n[2]))) < 0.1
