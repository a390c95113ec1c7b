"""3D (pose) features and the 2.5D feature set, with their interaction matrices.

Convention (as everywhere in drake_vs): ds/dt = L v with v = (vx, vy, vz, wx, wy, wz) the
camera twist expressed in the *current* camera frame C (m/s, rad/s); the target is fixed.
Frames: C current camera, Cd desired camera, O object.  ``R_CdC`` = cdRc, ``p_CdC`` = cd t c
(origin of C in Cd), ``p_CCd`` = c t cd, ``p_CO`` = c t o.  theta u (rad) has theta in [0, pi].

* :func:`theta_u_jacobian` -- Lw of theta u of cdRc (I + (theta/2)[u]x + a [u]x^2, the inverse
  right Jacobian: not the left one some texts quote) or of cRcd; smooth at theta = 0 (series),
  invertible at theta = pi;
* :func:`cd_t_c_interaction_matrix`, :func:`point_3d_interaction_matrix` and its aliases --
  the translation features' rows;
* :func:`hybrid25d_interaction_matrix` -- 2.5D (Malis, Chaumette & Boudet 1999):
  s = (x, y, log(Z/Z*), theta u of cdRc) of a reference point, L = [[Lv, Lvw], [0, Lw]].

Theory: docs/theory/pose_schemes.md
"""
from __future__ import annotations

import math

import numpy as np

from drake_vs.core.se3 import skew, theta_u

#: Below this angle (rad) a/theta^2 uses its series: the closed form cancels (relative
#: error ~1e-16/a, 5e-13 here) and the series' first omitted term is ~1e-17 relative.
_SMALL_ANGLE = 5e-2

THETA_U_CONVENTIONS = ("cdRc", "cRcd")


def _a_over_theta2(theta: float) -> float:
    """a / theta^2 with a = 1 - sinc(theta)/sinc^2(theta/2) = 1 - (theta/2) cot(theta/2)."""
    if theta < _SMALL_ANGLE:
        t2 = theta * theta
        return 1.0 / 12.0 + t2 * (1.0 / 720.0 + t2 * (1.0 / 30240.0 + t2 / 1209600.0))
    half = 0.5 * theta
    return (1.0 - half * math.cos(half) / math.sin(half)) / (theta * theta)


def sinc_ratio_a(theta: float) -> float:
    """a(theta) = 1 - sinc(theta) / sinc^2(theta/2) (unnormalised sinc), smooth at 0."""
    return _a_over_theta2(float(theta)) * float(theta) ** 2


def theta_u_jacobian(theta_u_vec, convention: str = "cdRc") -> np.ndarray:
    """Lw (3x3): d(theta u)/dt = Lw w for the rotation named by ``convention``.

    ``theta_u_vec`` is the theta u of that very rotation (cdRc or cRcd).
    """
    w = np.asarray(theta_u_vec, dtype=float).reshape(3)
    if convention not in THETA_U_CONVENTIONS:
        raise ValueError(f"theta-u convention must be one of {THETA_U_CONVENTIONS}, got {convention!r}")
    theta = float(np.linalg.norm(w))
    if theta > math.pi + 1e-9:
        raise ValueError(f"theta u must have theta in [0, pi], got theta = {theta}")
    W = skew(w)
    c = _a_over_theta2(theta)
    if convention == "cdRc":
        return np.eye(3) + 0.5 * W + c * (W @ W)
    return -(np.eye(3) - 0.5 * W + c * (W @ W))


def theta_u_interaction_matrix(theta_u_vec, convention: str = "cdRc") -> np.ndarray:
    """L (3x6) = [0, Lw] of the theta u feature of cdRc or cRcd."""
    L = np.zeros((3, 6))
    L[:, 3:] = theta_u_jacobian(theta_u_vec, convention)
    return L


def theta_u_feature(R_CdC, convention: str = "cdRc") -> np.ndarray:
    """theta u (3,) of cdRc (``convention="cdRc"``) or of cRcd = cdRc^T, given cdRc."""
    if convention not in THETA_U_CONVENTIONS:
        raise ValueError(f"theta-u convention must be one of {THETA_U_CONVENTIONS}, got {convention!r}")
    tu = theta_u(R_CdC)
    return tu if convention == "cdRc" else -tu


def cd_t_c_interaction_matrix(R_CdC) -> np.ndarray:
    """L (3x6) = [cdRc, 0] of s = cd t c (the current camera origin in the desired frame)."""
    R = R_CdC.matrix() if hasattr(R_CdC, "matrix") else np.asarray(R_CdC, dtype=float)
    L = np.zeros((3, 6))
    L[:, :3] = R
    return L


def point_3d_interaction_matrix(p_C) -> np.ndarray:
    """L (3x6) = [-I, [p]x] of the coordinates p (in C) of a point fixed in the world."""
    p = np.asarray(p_C, dtype=float).reshape(3)
    L = np.empty((3, 6))
    L[:, :3] = -np.eye(3)
    L[:, 3:] = skew(p)
    return L


def c_t_cd_interaction_matrix(p_CCd) -> np.ndarray:
    """L (3x6) = [-I, [c t cd]x] of s = c t cd (the desired camera origin seen from C)."""
    return point_3d_interaction_matrix(p_CCd)


def c_t_o_interaction_matrix(p_CO) -> np.ndarray:
    """L (3x6) = [-I, [c t o]x] of s = c t o (the object origin seen from C)."""
    return point_3d_interaction_matrix(p_CO)


# --- 2.5D ------------------------------------------------------------------
def hybrid25d_translation_blocks(x: float, y: float, Z: float) -> tuple[np.ndarray, np.ndarray]:
    """(Lv, Lvw), the two 3x3 blocks of the (x, y, log Z) rows of the 2.5D matrix."""
    if not Z > 0:
        raise ValueError(f"2.5D needs a positive depth of the reference point, got Z = {Z}")
    iz = 1.0 / Z
    Lv = np.array([[-iz, 0.0, x * iz], [0.0, -iz, y * iz], [0.0, 0.0, -iz]])
    Lvw = np.array([[x * y, -(1.0 + x * x), y], [1.0 + y * y, -x * y, -x], [-y, x, 0.0]])
    return Lv, Lvw


def hybrid25d_features(x: float, y: float, rho: float, theta_u_vec) -> np.ndarray:
    """s (6,) = (x, y, log rho, theta u), rho = Z/Z* of the reference point, theta u of cdRc."""
    if not rho > 0:
        raise ValueError(f"depth ratio Z/Z* must be positive, got {rho}")
    return np.concatenate([[x, y, math.log(rho)], np.asarray(theta_u_vec, dtype=float).reshape(3)])


def hybrid25d_interaction_matrix(x: float, y: float, Z: float, theta_u_vec) -> np.ndarray:
    """L (6x6) = [[Lv, Lvw], [0, Lw]] of s = (x, y, log(Z/Z*), theta u of cdRc)."""
    Lv, Lvw = hybrid25d_translation_blocks(x, y, Z)
    L = np.zeros((6, 6))
    L[:3, :3] = Lv
    L[:3, 3:] = Lvw
    L[3:, 3:] = theta_u_jacobian(theta_u_vec, "cdRc")
    return L


__all__ = ["THETA_U_CONVENTIONS", "sinc_ratio_a", "theta_u_jacobian", "theta_u_interaction_matrix",
           "theta_u_feature", "cd_t_c_interaction_matrix", "point_3d_interaction_matrix",
           "c_t_cd_interaction_matrix", "c_t_o_interaction_matrix",
           "hybrid25d_translation_blocks", "hybrid25d_features", "hybrid25d_interaction_matrix"]
