"""Test scenes shared by the scheme, homography and PnP tests: a 60 deg camera, ViSP's
tutorial square (side 0.2 m) and its poses, projection and random poses; and the
photometric tests' analytic images of a textured plane."""
import math

import numpy as np
from pydrake.math import RigidTransform, RotationMatrix

from drake_vs.core import se3
from drake_vs.core.camera import CameraIntrinsics, project_points

CAM = CameraIntrinsics.from_fov(640, 480, math.radians(60))
#: ViSP's tutorial square (side 0.2 m) in the object frame, and its poses.
SQUARE_O = np.array([[-0.1, -0.1, 0.0], [0.1, -0.1, 0.0], [0.1, 0.1, 0.0], [-0.1, 0.1, 0.0]])
X_CdO_VISP = se3.pose([0.0, 0.0, 0.75])
X_CO_VISP = se3.pose([0.15, -0.1, 1.0], np.radians([10.0, -10.0, 50.0]))


def in_camera(X_CO, P_O):
    return P_O @ X_CO.rotation().matrix().T + X_CO.translation()


def project(X_CO, P_O=SQUARE_O):
    return project_points(CAM, in_camera(X_CO, P_O))


def step(X_CO, twist, T):
    return se3.se3_exp(twist, T).inverse() @ X_CO


def rot_err(Ra, Rb) -> float:
    """Rotation distance (rad), accurate near 0 (unlike acos of the trace)."""
    Ra = Ra.matrix() if hasattr(Ra, "matrix") else Ra
    Rb = Rb.matrix() if hasattr(Rb, "matrix") else Rb
    return float(np.linalg.norm(Ra.T @ Rb - np.eye(3)) / math.sqrt(2))


def facing_pose(rng, dmin=0.3, dmax=0.8, tilt_deg=50.0, offcentre=0.1) -> RigidTransform:
    """A tag pose seen from the front (tag +z toward the camera), up to ``tilt_deg`` off."""
    tu = rng.normal(size=3)
    tu *= math.radians(rng.uniform(0, tilt_deg)) / np.linalg.norm(tu)
    R = RotationMatrix.MakeXRotation(math.pi) @ se3.rotation_from_theta_u(tu)
    z = rng.uniform(dmin, dmax)
    return RigidTransform(R, [rng.uniform(-offcentre, offcentre) * z,
                              rng.uniform(-offcentre, offcentre) * z, z])


def looking_pose(rng, tilt_deg, dmin, dmax) -> RigidTransform:
    """X_CO of an object frame whose z axis points away from the camera (ViSP style)."""
    tu = rng.normal(size=3)
    tu *= math.radians(rng.uniform(0, tilt_deg)) / np.linalg.norm(tu)
    z = rng.uniform(dmin, dmax)
    return se3.pose([rng.uniform(-0.1, 0.1) * z, rng.uniform(-0.1, 0.1) * z, z], tu)


def inset(P: np.ndarray, d: float) -> np.ndarray:
    """A convex polygon (n, 2) with every edge moved inward by d."""
    c = P.mean(axis=0)
    lines = []
    for a, b in zip(P, np.roll(P, -1, axis=0)):
        t = (b - a) / np.linalg.norm(b - a)
        n = np.array([-t[1], t[0]])
        n = n if n @ (c - a) > 0 else -n
        lines.append((n, n @ a + d))
    return np.array([np.linalg.solve([lines[k - 1][0], lines[k][0]], [lines[k - 1][1], lines[k][1]])
                     for k in range(len(P))])


def smooth_texture(X, Y):
    """A smooth intensity on the plane z_O = 0 (grey levels; wavelengths 15-25 cm)."""
    return (128 + 50 * np.sin(2 * np.pi * X / 0.25 + 0.3) * np.cos(2 * np.pi * Y / 0.2)
            + 30 * np.cos(2 * np.pi * (X + 0.5 * Y) / 0.17))


def plane_image(camera, X_CO, texture=smooth_texture, du=0.0, dv=0.0):
    """(I, Z): the analytic image (H, W) of the plane z_O = 0 painted with ``texture``(X, Y)
    seen from X_CO, sampled at the pixel centres shifted by (du, dv) px, and its depths (m)."""
    u, v = np.meshgrid(np.arange(camera.width, dtype=float) + du, np.arange(camera.height, dtype=float) + dv)
    d_C = np.stack([(u - camera.cx) / camera.fx, (v - camera.cy) / camera.fy, np.ones_like(u)], axis=-1)
    X_OC = X_CO.inverse()
    R, p = X_OC.rotation().matrix(), X_OC.translation()
    d_O = d_C @ R.T
    Z = -p[2] / d_O[..., 2]                 # the ray p + Z d hits z_O = 0 (d_C has z = 1)
    P = p + Z[..., None] * d_O
    return texture(P[..., 0], P[..., 1]), Z
