"""Pose of a known object from its image points: ``cv2.solvePnP`` with the solver chosen for
the object (IPPE_SQUARE for a tag's 4 corners, IPPE for coplanar points, EPnP + LM otherwise),
checked against SQPnP + LM and ITERATIVE by the reprojection error (OpenCV's IPPE fails near
fronto-parallel views, see :func:`pose_from_points`)."""
from __future__ import annotations

import cv2
import numpy as np
from pydrake.math import RigidTransform, RotationMatrix

from drake_vs.core.camera import CameraIntrinsics
from drake_vs.core.homography import is_coplanar

PNP_METHODS = ("auto", "ippe_square", "ippe", "epnp", "iterative", "sqpnp")
_PNP_FLAGS = {"ippe_square": cv2.SOLVEPNP_IPPE_SQUARE, "ippe": cv2.SOLVEPNP_IPPE,
              "epnp": cv2.SOLVEPNP_EPNP, "iterative": cv2.SOLVEPNP_ITERATIVE,
              "sqpnp": cv2.SOLVEPNP_SQPNP}
#: px RMS: a check solver's pose replaces the chosen solver's only when it reprojects the
#: points better by more than this: a tie-break above rounding (an exact pose reprojects
#: within ~3e-7 px) and far below pixel noise; at 1e-3 px IPPE's 1e-4 rad tilt errors near
#: fronto-parallel views (which move the corners < 1e-3 px) would be kept
RMS_TIE_PX = 1e-6


def is_tag_square(object_points, rtol: float = 1e-9) -> bool:
    """True for the 4 corners of a square in z = 0 in the order SOLVEPNP_IPPE_SQUARE wants:
    (-s/2, s/2), (s/2, s/2), (s/2, -s/2), (-s/2, -s/2) (= :func:`drake_vs.perception.tag.tag_corners_O`)."""
    P = np.asarray(object_points, dtype=float)
    if P.shape != (4, 3):
        return False
    h = abs(P[1, 0])
    if h == 0.0:
        return False
    ref = np.array([[-h, h, 0.0], [h, h, 0.0], [h, -h, 0.0], [-h, -h, 0.0]])
    return bool(np.allclose(P, ref, rtol=0.0, atol=rtol * h))



def pose_from_points(camera: CameraIntrinsics, image_points_px, object_points,
                     method: str = "auto", dist_coeffs=None, refine: bool = True) -> RigidTransform:
    """Pose X_CO (cMo) of an object from its points' pixels, by ``cv2.solvePnP``.

    ``image_points_px`` (n, 2) in pixels, OpenCV convention (see drake_vs.core.camera);
    ``object_points`` (n, 3) in the object frame O, same order.  ``method``:

    * ``"auto"``: ``"ippe_square"`` for the 4 corners of a tag (tag frame x right,
      y up, z out; corners top-left, top-right, bottom-right, bottom-left, i.e.
      :func:`drake_vs.perception.tag.tag_corners_O`); ``"ippe"`` for other coplanar points (EPnP +
      LM was seen to stop in a wrong local minimum on 6 coplanar points); otherwise
      EPnP followed by the Levenberg-Marquardt refinement of SOLVEPNP_ITERATIVE
      (``refine``);
    * ``"ippe_square"``, ``"ippe"`` (planar), ``"epnp"``, ``"iterative"``, ``"sqpnp"``:
      that solver (EPnP and SQPnP refined with LM when ``refine``).

    The chosen solver's pose is checked: SQPnP (+ LM when ``refine``) and ITERATIVE also
    solve, and the pose that reprojects the points best (RMS, px) is returned, the chosen
    solver's (then SQPnP's) unless another is better by more than :data:`RMS_TIE_PX`.  The
    check is for OpenCV's IPPE (seen with 4.14): it converts its rotation matrix to a rotation
    vector with its own formula, ``acos((trace - 1) / 2)`` and ``(R - R^T) / (2 sin w)``, which
    breaks down as the rotation angle w nears pi -- exactly the fronto-parallel views of a
    tag (tag z toward the camera: R_CO is a half-turn about an axis in the image plane), the
    goal of most servo tasks.  At w = pi the correct branch's vector is NaN or wrong and
    IPPE returns the other branch of the planar ambiguity (a pose tilted twice the
    line-of-sight angle, px off); at pi - 1e-5 rad the rotation is off by up to 0.3 deg.
    SQPnP and ITERATIVE go through ``cv2.Rodrigues``, which is exact there.

    Needs n >= 4 (IPPE_SQUARE: exactly the 4 square corners).  Raises ValueError on bad
    input and RuntimeError if OpenCV finds no pose.
    """
    if method not in PNP_METHODS:
        raise ValueError(f"PnP method must be one of {PNP_METHODS}, got {method!r}")
    uv = np.ascontiguousarray(np.asarray(image_points_px, dtype=np.float64))
    P = np.ascontiguousarray(np.asarray(object_points, dtype=np.float64))
    if uv.ndim != 2 or uv.shape[1] != 2 or P.ndim != 2 or P.shape[1] != 3 or uv.shape[0] != P.shape[0]:
        raise ValueError(f"need (n, 2) pixels and (n, 3) object points, got {uv.shape} and {P.shape}")
    n = uv.shape[0]
    if n < 4:
        raise ValueError(f"pose from points needs at least 4 points, got {n}")
    if not (np.all(np.isfinite(uv)) and np.all(np.isfinite(P))):
        raise ValueError("image or object points have non-finite entries")
    if method == "auto":
        method = "ippe_square" if is_tag_square(P) else ("ippe" if is_coplanar(P) else "epnp")
    if method == "ippe_square" and not is_tag_square(P):
        raise ValueError("SOLVEPNP_IPPE_SQUARE needs the 4 tag corners (-s/2, s/2, 0), (s/2, s/2, 0), "
                         "(s/2, -s/2, 0), (-s/2, -s/2, 0) in this order")
    K = camera.K
    dist = np.zeros(5) if dist_coeffs is None else np.asarray(dist_coeffs, dtype=np.float64)
    # every solver's finite pose with its reprojection RMS, the chosen solver first (OpenCV's
    # IPPE is wrong or NaN near fronto-parallel views: see the docstring)
    found = []
    for m in dict.fromkeys([method, "sqpnp", "iterative"]):
        try:
            ok, rvec, tvec = cv2.solvePnP(P, uv, K, dist, flags=_PNP_FLAGS[m])
        except cv2.error:
            continue
        if not ok or not (np.all(np.isfinite(rvec)) and np.all(np.isfinite(tvec))):
            continue
        if refine and m in ("epnp", "sqpnp"):
            rvec, tvec = cv2.solvePnPRefineLM(P, uv, K, dist, rvec, tvec)
        proj, _ = cv2.projectPoints(P, rvec, tvec, K, dist)
        rms = float(np.sqrt(np.mean(np.sum((proj.reshape(-1, 2) - uv) ** 2, axis=1))))
        if np.isfinite(rms):
            found.append((rms, rvec, tvec))
    if not found:
        raise RuntimeError(f"cv2.solvePnP ({method}, then sqpnp, iterative) found no pose")
    best_rms = min(f[0] for f in found)
    _, rvec, tvec = next(f for f in found if f[0] <= best_rms + RMS_TIE_PX)
    R, _ = cv2.Rodrigues(rvec)
    return RigidTransform(RotationMatrix(R), np.asarray(tvec, dtype=float).reshape(3))


__all__ = ["PNP_METHODS", "RMS_TIE_PX", "is_tag_square", "pose_from_points"]
