"""Outlier rejection before the law: which image points agree with one pose of the target
(``cv2.solvePnPRansac``), and the points where that pose puts the others."""
from __future__ import annotations

import cv2
import numpy as np

from drake_vs.core.homography import is_coplanar


def ransac_inliers(xy, object_points, threshold: float, iterations: int = 100):
    """(inlier mask (n,), xy_model (n, 2)) of normalised image points ``xy`` (n, 2) against
    the target model ``object_points`` (n, 3, m, in O): RANSAC over poses from minimal sets
    (``cv2.solvePnPRansac``, EPnP on each sample; the pose then solved again on all the
    inliers, IPPE for a planar target), ``threshold`` the
    reprojection error (normalised units) under which a point is an inlier; ``xy_model`` the
    points reprojected from the inliers' pose.  Non-finite points are outliers.  With fewer
    than 5 finite points (no redundancy to out-vote one) or no consensus, every finite point
    is an inlier and ``xy_model`` is ``xy``."""
    xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
    P = np.asarray(object_points, dtype=np.float64).reshape(-1, 3)
    if xy.shape[0] != P.shape[0]:
        raise ValueError(f"{xy.shape[0]} image points for {P.shape[0]} object points")
    if not (np.isfinite(threshold) and threshold > 0):
        raise ValueError(f"the inlier threshold must be positive, got {threshold}")
    seen = np.all(np.isfinite(xy), axis=1)
    if seen.sum() < 5:
        return seen, xy.copy()
    idx = np.flatnonzero(seen)
    ok, rvec, tvec, inl = cv2.solvePnPRansac(
        np.ascontiguousarray(P[idx]), np.ascontiguousarray(xy[idx]), np.eye(3), None,
        iterationsCount=int(iterations), reprojectionError=float(threshold), confidence=0.999,
        flags=cv2.SOLVEPNP_EPNP)
    if not ok or inl is None or len(inl) < 4:
        return seen, xy.copy()
    mask = np.zeros(len(xy), dtype=bool)
    mask[idx[inl.ravel()]] = True
    # the pose from all inliers (RANSAC's own refinement of an EPnP sample can stay poor on
    # a planar target): IPPE for coplanar points, else the iterative solver from RANSAC's pose
    Pi, xi = np.ascontiguousarray(P[mask]), np.ascontiguousarray(xy[mask])
    if is_coplanar(Pi):
        ok, rvec, tvec = cv2.solvePnP(Pi, xi, np.eye(3), None, flags=cv2.SOLVEPNP_IPPE)
    else:
        ok, rvec, tvec = cv2.solvePnP(Pi, xi, np.eye(3), None, rvec, tvec, useExtrinsicGuess=True,
                                      flags=cv2.SOLVEPNP_ITERATIVE)
    if not ok:
        return seen, xy.copy()
    proj, _ = cv2.projectPoints(P, rvec, tvec, np.eye(3), None)
    return mask, proj.reshape(-1, 2)


__all__ = ["ransac_inliers"]
