"""Two views of a planar target: the Euclidean homography between desired and current
normalised points (``cv2.findHomography`` refined in float64) and its decomposition
(``cv2.decomposeHomographyMat``) into the rotation cRcd, t/d* and the plane normal n*.
Used by 2.5D visual servoing (:mod:`drake_vs.core.schemes`)."""
from __future__ import annotations

import math

import cv2
import numpy as np


def check_points(xy, name: str) -> np.ndarray:
    xy = np.asarray(xy, dtype=float)
    if xy.ndim != 2 or xy.shape[1] != 2:
        raise ValueError(f"{name} must have shape (n, 2), got {xy.shape}")
    if not np.all(np.isfinite(xy)):
        raise ValueError(f"{name} has non-finite entries (a point behind the camera or lost?)")
    return xy



def is_coplanar(points, rtol: float = 1e-9) -> bool:
    """True when the (n, 3) points lie on one plane (to ``rtol`` of their spread)."""
    P = np.asarray(points, dtype=float)
    S = np.linalg.svd(P - P.mean(axis=0), compute_uv=False)
    return bool(S[0] > 0 and S[-1] <= rtol * S[0])



def _refine_homography(H, src, dst, iterations: int = 5) -> np.ndarray:
    """Gauss-Newton on the transfer error sum |pi(H src) - dst|^2 in float64 (H[2,2] fixed).

    ``cv2.findHomography`` of OpenCV 5 works in float32 (4e-7 relative error on exact
    points); a few float64 steps recover machine precision on exact data and the
    least-squares transfer-error optimum on noisy data.
    """
    H = H / H[2, 2]
    h = H.reshape(-1)[:8].copy()
    n = src.shape[0]
    X = np.column_stack([src, np.ones(n)])
    for _ in range(iterations):
        Hm = np.append(h, 1.0).reshape(3, 3)
        q = X @ Hm.T
        w = q[:, 2]
        u = q[:, 0] / w
        v = q[:, 1] / w
        r = np.concatenate([u - dst[:, 0], v - dst[:, 1]])
        J = np.zeros((2 * n, 8))
        J[:n, 0:3] = X / w[:, None]
        J[:n, 6:8] = -(u / w)[:, None] * X[:, :2]
        J[n:, 3:6] = X / w[:, None]
        J[n:, 6:8] = -(v / w)[:, None] * X[:, :2]
        step, *_ = np.linalg.lstsq(J, -r, rcond=None)
        h += step
        if np.abs(step).max() < 1e-15:
            break
    return np.append(h, 1.0).reshape(3, 3)


def euclidean_homography(desired_xy, current_xy, refine: bool = True) -> np.ndarray:
    """The Euclidean homography H = cRcd + (c t cd / d*) n*^T mapping desired to current
    normalised points (p ~ H p*), by ``cv2.findHomography`` (+ float64 refinement),
    scaled so its middle singular value is 1 and signed so that (H p*)_3 = Z/Z* > 0."""
    src = check_points(desired_xy, "desired points")
    dst = check_points(current_xy, "current points")
    if src.shape != dst.shape:
        raise ValueError(f"desired {src.shape} and current {dst.shape} points differ in shape")
    if src.shape[0] < 4:
        raise ValueError(f"a homography needs at least 4 points, got {src.shape[0]}")
    H, _ = cv2.findHomography(src, dst, 0)
    if H is None:
        raise RuntimeError("cv2.findHomography failed (degenerate points?)")
    if refine:
        H = _refine_homography(H, src, dst)
    H = H / np.linalg.svd(H, compute_uv=False)[1]
    depth_ratio = np.column_stack([src, np.ones(len(src))]) @ H[2]
    if np.all(depth_ratio < 0):
        H = -H
    elif not np.all(depth_ratio > 0):
        raise ValueError("homography puts some points behind the camera (inconsistent correspondences)")
    return H


def decompose_homography(H, desired_xy, current_xy, desired_normal=(0.0, 0.0, 1.0)):
    """Select one (R_CCd, t_CCd/d*, n*) of ``cv2.decomposeHomographyMat(H, I)``.

    OpenCV returns up to 4 solutions of H = R + t n^T (R = cRcd, t = c t cd / d*, n = n*
    the plane normal in Cd with n*^T X* = d* > 0).  The rule:

    1. visibility (Malis & Vargas 2007; OpenCV's ``filterHomographyDecompByVisibleRefpoints``
       in spirit): keep the solutions for which every point is in front of both
       cameras, n*^T p*_k > 0 (desired view) and (R n*)^T p_k > 0 (current view); this
       removes the "opposite" pair (R, -t, -n) and usually one more;
    2. of those left (all four if none are), the one whose n* is closest to
       ``desired_normal``, the expected normal of the target plane in the desired
       camera frame (default (0, 0, 1): a roughly fronto-parallel desired view).

    Near-pure rotations: when max|H^T H - I| < 1e-3 (|t|/d* below ~5e-4), OpenCV returns
    the single "solution" R = H (not a rotation), t = n = 0.  Then R is fitted instead
    (Kabsch) to R w = H w for the two directions w orthogonal to ``desired_normal``
    (exact when the prior is the true normal, else wrong by ~|t/d*| times its angle
    error, i.e. < 1e-3 of it), t = (H - R) n, n = the prior.

    Returns (R_CCd (3, 3), t (3,), n (3,), details dict).
    """
    src = np.column_stack([check_points(desired_xy, "desired points"), np.ones(len(desired_xy))])
    dst = np.column_stack([check_points(current_xy, "current points"), np.ones(len(current_xy))])
    prior = np.asarray(desired_normal, dtype=float).reshape(3)
    prior = prior / np.linalg.norm(prior)
    H = np.asarray(H, dtype=np.float64)
    _, Rs, ts, ns = cv2.decomposeHomographyMat(H, np.eye(3))
    sols = [(np.asarray(R), np.asarray(t).reshape(3), np.asarray(n).reshape(3))
            for R, t, n in zip(Rs, ts, ns)]
    svd_fallback = not all(np.all(np.isfinite(R)) and np.all(np.isfinite(t)) and np.all(np.isfinite(n))
                           for R, t, n in sols)
    if svd_fallback:
        sols = _decompose_svd(H)
    if len(sols) == 1 and not np.any(sols[0][2]):
        R = _rotation_fixing_plane(H, prior)
        return R, (H - R) @ prior, prior, dict(num_solutions=1, num_visible=0, normal_prior_angle=0.0,
                                               near_pure_rotation=True)
    visible = [k for k, (R, t, n) in enumerate(sols)
               if np.all(src @ n > 0) and np.all(dst @ (R @ n) > 0)]
    candidates = visible if visible else list(range(len(sols)))
    best = max(candidates, key=lambda k: float(sols[k][2] @ prior))
    R, t, n = sols[best]
    return R, t, n, dict(num_solutions=len(sols), num_visible=len(visible),
                         normal_prior_angle=float(math.acos(min(1.0, max(-1.0, float(n @ prior))))),
                         near_pure_rotation=False, svd_fallback=svd_fallback)


def _decompose_svd(H) -> list:
    """The four (R, t, n) of H = R + t n^T by the SVD method of Ma, Soatto, Kosecka & Sastry
    (An Invitation to 3-D Vision, 2004, sec. 5.3.3).  Used only where OpenCV 4.x's
    ``decomposeHomographyMat`` returns NaN (measured with 4.14: when t is nearly parallel
    to n -- a fronto-parallel view rotated about the optical axis and approached along its
    normal, 1e-7 m of lateral offset -- and in some generic views, e.g. 30 deg about the
    axis, 0.1 m sideways, 0.2 rad of tilt; tests/core/test_homography.py); this method is
    well defined there (where t is parallel to n its two solution pairs coincide)."""
    H = np.asarray(H, dtype=float)
    H = H / np.linalg.svd(H, compute_uv=False)[1]         # the middle singular value is 1
    lam, V = np.linalg.eigh(H.T @ H)                      # ascending
    lam, V = lam[::-1], V[:, ::-1]
    if np.linalg.det(V) < 0:
        V = -V
    v1, v2, v3 = V.T
    l1, l3 = lam[0], lam[2]
    d = math.sqrt(max(l1 - l3, 1e-300))
    a, b = math.sqrt(max(1.0 - l3, 0.0)), math.sqrt(max(l1 - 1.0, 0.0))
    out = []
    for u in ((a * v1 + b * v3) / d, (a * v1 - b * v3) / d):
        U = np.column_stack([v2, u, np.cross(v2, u)])
        W = np.column_stack([H @ v2, H @ u, np.cross(H @ v2, H @ u)])
        R = W @ U.T
        n = np.cross(v2, u)
        t = (H - R) @ n
        out += [(R, t, n), (R, -t, -n)]
    return out


def _rotation_fixing_plane(H, n) -> np.ndarray:
    """The rotation R with R w = H w for w orthogonal to n (Kabsch on two directions)."""
    a = np.cross(n, [1.0, 0.0, 0.0] if abs(n[0]) < 0.9 else [0.0, 1.0, 0.0])
    a /= np.linalg.norm(a)
    b = np.cross(n, a)
    M = np.outer(H @ a, a) + np.outer(H @ b, b)
    U, _, Vt = np.linalg.svd(M)
    D = np.diag([1.0, 1.0, np.linalg.det(U @ Vt)])
    return U @ D @ Vt


__all__ = ["is_coplanar", "euclidean_homography", "decompose_homography"]
