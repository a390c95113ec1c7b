"""Servo schemes beyond point IBVS: PBVS, 2.5D, partitioned IBVS, and pose from points.

Every scheme has the same interface, so a controller can hold any of them (and
switch between them):

    out = scheme.compute(xy=..., Z=..., X_CO=..., t=...)   # keyword-only, each optional
    scheme.inputs                                            # which of xy / Z / X_CO it needs

``xy`` (n, 2) are the current normalised image points (in the order of the desired
ones), ``Z`` (n,) the depths the point rows use, ``X_CO`` the estimated pose of the
object in the camera (cMo, a Drake ``RigidTransform``).  A missing input raises a
ValueError that names it.  The result is a :class:`SchemeOutput`, a
:class:`drake_vs.core.task.ServoOutput` (twist, error, e1, gain, condition number,
saturation scale) with a ``details`` dict.  The twist is the camera twist
(vx, vy, vz, wx, wy, wz) in the current camera frame; frames and formulas are in
:mod:`drake_vs.core.features.pose` and :mod:`drake_vs.core.features.moments`.

Schemes
-------
* :class:`Pbvs` -- 3D features from a pose estimate.  ``form="cdtc"``:
  s = (cd t c, theta u of cdRc), s* = 0, v = -lambda cdRc^T cd t c, w = -lambda theta u
  (the camera centre moves on a straight line).  ``form="cto"``:
  s = (c t o, theta u), s* = (cd t o, 0), v = -lambda ((cd t o - c t o) + [c t o]x theta u),
  w = -lambda theta u (the object origin moves on a straight line in the image).
* :class:`Hybrid25D` -- Malis, Chaumette & Boudet 1999: s = (x, y, log(Z/Z*), theta u)
  of a reference point, rotation and depth ratio from the homography of the planar
  target (or from a pose estimate), w = -lambda theta u, v = -Lv^-1 (lambda e_v + Lvw w).
* :class:`PartitionedIbvs` -- Corke & Hutchinson 2001: wz from a segment angle, vz
  from sqrt(area), the other four by IBVS on the points with the (vz, wz) flow removed.

Gains are 1/s: a float (constant) or a :mod:`drake_vs.core.gain` gain, evaluated on
||e1||_inf as :class:`drake_vs.core.task.ServoLaw` does.  e1 = L^-1 e (so twist = -lambda e1
before saturation) for PBVS and 2.5D.
"""
from __future__ import annotations

import dataclasses
import math

import cv2
import numpy as np
from pydrake.math import RigidTransform, RotationMatrix

from drake_vs.core import linalg
from drake_vs.core.camera import CameraIntrinsics
from drake_vs.core.features import moments
from drake_vs.core.features.point import point_interaction_matrix
from drake_vs.core.features.pose import (hybrid25d_e1, hybrid25d_features, hybrid25d_interaction_matrix,
                                    theta_u_feature, theta_u_jacobian)
from drake_vs.core.gain import AdaptiveGain, ConstantGain, Gain
from drake_vs.core.linalg import Inverse, PseudoInverse
from drake_vs.core.se3 import skew
from drake_vs.core.task import Saturation, ServoOutput


@dataclasses.dataclass
class SchemeOutput(ServoOutput):
    """A :class:`ServoOutput` plus scheme-specific intermediate values."""

    details: dict = dataclasses.field(default_factory=dict)


def _as_gain(g) -> Gain:
    if isinstance(g, (ConstantGain, AdaptiveGain)):
        return g
    return ConstantGain(float(g))


def _require(name: str, value, scheme: str, what: str):
    if value is None:
        raise ValueError(f"{scheme}.compute needs {name} ({what}); got None")
    return value


def _as_transform(X, name: str) -> RigidTransform:
    if isinstance(X, RigidTransform):
        return X
    try:
        return RigidTransform(np.asarray(X, dtype=float))
    except Exception as exc:  # noqa: BLE001 - re-raised with the input's name
        raise ValueError(f"{name} must be a RigidTransform or a 4x4 matrix") from exc


def _finish(twist, e, e1, lam, L, saturation, details, ncols=6) -> SchemeOutput:
    _, S, _ = linalg.svd(L)
    scale = 1.0
    if saturation is not None:
        scale = saturation.scale(twist)
        twist = twist / scale
    return SchemeOutput(twist=twist, error=e, e1=e1, gain=lam,
                        condition_number=linalg.condition_number(S, ncols),
                        saturation_scale=scale, details=details)


def _points(xy, name: str) -> np.ndarray:
    xy = np.asarray(xy, dtype=float)
    if xy.ndim != 2 or xy.shape[1] != 2:
        raise ValueError(f"{name} must have shape (n, 2), got {xy.shape}")
    if not np.all(np.isfinite(xy)):
        raise ValueError(f"{name} has non-finite entries (a point behind the camera or lost?)")
    return xy


# =============================================================================
# Pose from points
# =============================================================================
PNP_METHODS = ("auto", "ippe_square", "ippe", "epnp", "iterative", "sqpnp")
_PNP_FLAGS = {"ippe_square": cv2.SOLVEPNP_IPPE_SQUARE, "ippe": cv2.SOLVEPNP_IPPE,
              "epnp": cv2.SOLVEPNP_EPNP, "iterative": cv2.SOLVEPNP_ITERATIVE,
              "sqpnp": cv2.SOLVEPNP_SQPNP}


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


def is_coplanar(points, rtol: float = 1e-9) -> bool:
    """True when the (n, 3) points lie on one plane (to ``rtol`` of their spread)."""
    P = np.asarray(points, dtype=float)
    S = np.linalg.svd(P - P.mean(axis=0), compute_uv=False)
    return bool(S[0] > 0 and S[-1] <= rtol * S[0])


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
    # OpenCV's IPPE returns NaN on some exact fronto-parallel views (seen with 4 coplanar
    # points rotated 80 deg about the optical axis): fall back to SQPnP, then ITERATIVE,
    # and keep the first finite pose that reprojects within 1e-3 px RMS of the best.
    best = None
    for m in dict.fromkeys([method, "sqpnp", "iterative"]):
        if m == "ippe_square" and not is_tag_square(P):
            continue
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
        if best is None or rms < best[0]:
            best = (rms, rvec, tvec)
        if m == method:
            break                     # the chosen method succeeded: use it
    if best is None:
        raise RuntimeError(f"cv2.solvePnP ({method}, then sqpnp, iterative) found no pose")
    _, rvec, tvec = best
    R, _ = cv2.Rodrigues(rvec)
    return RigidTransform(RotationMatrix(R), np.asarray(tvec, dtype=float).reshape(3))


# =============================================================================
# PBVS
# =============================================================================
PBVS_FORMS = ("cdtc", "cto")


@dataclasses.dataclass
class Pbvs:
    """Position-based VS from a pose estimate X_CO and the desired pose X_CdO (cdMo)."""

    desired_pose: RigidTransform                 # X_CdO = cdMo
    form: str = "cdtc"
    gain: float | Gain = 0.5
    saturation: Saturation | None = None

    inputs = ("X_CO",)

    def __post_init__(self):
        if self.form not in PBVS_FORMS:
            raise ValueError(f"PBVS form must be one of {PBVS_FORMS}, got {self.form!r}")
        if self.desired_pose is None:
            raise ValueError("PBVS needs the desired pose X_CdO (cdMo)")
        self.desired_pose = _as_transform(self.desired_pose, "desired_pose")
        self.gain = _as_gain(self.gain)

    def features(self, X_CO: RigidTransform) -> tuple[np.ndarray, np.ndarray]:
        """(s, s*) of the chosen form."""
        X_CdC = self.desired_pose @ X_CO.inverse()
        tu = theta_u_feature(X_CdC.rotation(), "cdRc")
        if self.form == "cdtc":
            return np.concatenate([X_CdC.translation(), tu]), np.zeros(6)
        return (np.concatenate([X_CO.translation(), tu]),
                np.concatenate([self.desired_pose.translation(), np.zeros(3)]))

    def interaction_matrix(self, X_CO: RigidTransform) -> np.ndarray:
        X_CdC = self.desired_pose @ X_CO.inverse()
        tu = theta_u_feature(X_CdC.rotation(), "cdRc")
        L = np.zeros((6, 6))
        if self.form == "cdtc":
            L[:3, :3] = X_CdC.rotation().matrix()
        else:
            L[:3, :3] = -np.eye(3)
            L[:3, 3:] = skew(X_CO.translation())
        L[3:, 3:] = theta_u_jacobian(tu, "cdRc")
        return L

    def compute(self, *, X_CO=None, xy=None, Z=None, t: float = 0.0) -> SchemeOutput:
        X_CO = _as_transform(_require("X_CO", X_CO, "Pbvs", "the pose estimate cMo"), "X_CO")
        X_CdC = self.desired_pose @ X_CO.inverse()
        R = X_CdC.rotation().matrix()
        tu = theta_u_feature(X_CdC.rotation(), "cdRc")
        s, s_star = self.features(X_CO)
        e = s - s_star
        if self.form == "cdtc":
            e1 = np.concatenate([R.T @ e[:3], tu])          # L^-1 e, L = [[cdRc, 0], [0, Lw]]
        else:                                               # L = [[-I, [c t o]x], [0, Lw]]
            e1 = np.concatenate([-e[:3] + skew(X_CO.translation()) @ tu, tu])
        lam = self.gain(float(np.abs(e1).max()))
        twist = -lam * e1
        return _finish(twist, e, e1, lam, self.interaction_matrix(X_CO), self.saturation,
                       dict(X_CdC=X_CdC, theta=float(np.linalg.norm(tu))))


# =============================================================================
# Homography (for 2.5D)
# =============================================================================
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
    src = _points(desired_xy, "desired points")
    dst = _points(current_xy, "current points")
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
    src = np.column_stack([_points(desired_xy, "desired points"), np.ones(len(desired_xy))])
    dst = np.column_stack([_points(current_xy, "current points"), np.ones(len(current_xy))])
    prior = np.asarray(desired_normal, dtype=float).reshape(3)
    prior = prior / np.linalg.norm(prior)
    H = np.asarray(H, dtype=np.float64)
    _, Rs, ts, ns = cv2.decomposeHomographyMat(H, np.eye(3))
    sols = [(np.asarray(R), np.asarray(t).reshape(3), np.asarray(n).reshape(3))
            for R, t, n in zip(Rs, ts, ns)]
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
                         near_pure_rotation=False)


def _rotation_fixing_plane(H, n) -> np.ndarray:
    """The rotation R with R w = H w for w orthogonal to n (Kabsch on two directions)."""
    a = np.cross(n, [1.0, 0.0, 0.0] if abs(n[0]) < 0.9 else [0.0, 1.0, 0.0])
    a /= np.linalg.norm(a)
    b = np.cross(n, a)
    M = np.outer(H @ a, a) + np.outer(H @ b, b)
    U, _, Vt = np.linalg.svd(M)
    D = np.diag([1.0, 1.0, np.linalg.det(U @ Vt)])
    return U @ D @ Vt


# =============================================================================
# 2.5D
# =============================================================================
DEPTH_RATIO_SOURCES = ("homography", "pose")


@dataclasses.dataclass
class Hybrid25D:
    """2.5D visual servoing (Malis, Chaumette & Boudet 1999).

    ``depth_ratio_source="homography"``: from the current and desired normalised
    points of a planar target (>= 4, ``desired_xy``), H = euclidean_homography, the
    rotation from its decomposition (:func:`decompose_homography`) and
    rho = Z/Z* = (H p*_ref)_3.  ``"pose"``: from a pose estimate X_CO and the
    desired pose X_CdO with the model ``object_points``.

    ``reference``: index k of the feature point used as reference, or ``"centroid"``:
    with a homography, the point of the target plane seen at the centroid of the
    desired image points (its current image is transferred by H); with poses, the
    3D centroid of ``object_points``.

    Z in Lv is rho * Zstar_estimate.  ``Zstar_estimate`` (m) may be omitted when the
    desired pose and the object points are given (then the true Z* of the reference
    point is used).  A wrong Z*^ scales the translational gain by Z*^/Z* only.
    """

    gain: float | Gain = 0.5
    depth_ratio_source: str = "homography"
    Zstar_estimate: float | None = None
    desired_xy: np.ndarray | None = None          # (n, 2) desired normalised points
    desired_pose: RigidTransform | None = None    # X_CdO
    object_points: np.ndarray | None = None       # (n, 3) in O
    reference: int | str = 0
    desired_normal: np.ndarray | None = None      # n* prior in Cd (homography source)
    refine_homography: bool = True
    saturation: Saturation | None = None

    def __post_init__(self):
        if self.depth_ratio_source not in DEPTH_RATIO_SOURCES:
            raise ValueError(f"depth_ratio_source must be one of {DEPTH_RATIO_SOURCES}, "
                             f"got {self.depth_ratio_source!r}")
        self.gain = _as_gain(self.gain)
        if self.desired_pose is not None:
            self.desired_pose = _as_transform(self.desired_pose, "desired_pose")
        if self.object_points is not None:
            self.object_points = np.asarray(self.object_points, dtype=float)
            if self.object_points.ndim != 2 or self.object_points.shape[1] != 3:
                raise ValueError(f"object_points must have shape (n, 3), got {self.object_points.shape}")
        if self.desired_xy is None and self.desired_pose is not None and self.object_points is not None:
            p = self.object_points @ self.desired_pose.rotation().matrix().T + self.desired_pose.translation()
            if not np.all(p[:, 2] > 0):
                raise ValueError("object points are not all in front of the desired camera")
            self.desired_xy = p[:, :2] / p[:, 2:3]
        if self.desired_xy is not None:
            self.desired_xy = _points(self.desired_xy, "desired_xy")
        if self.Zstar_estimate is not None and not self.Zstar_estimate > 0:
            raise ValueError(f"Zstar_estimate must be positive, got {self.Zstar_estimate}")
        has_model = self.desired_pose is not None and self.object_points is not None
        if self.depth_ratio_source == "homography":
            if self.desired_xy is None:
                raise ValueError("2.5D from a homography needs the desired image points desired_xy "
                                 "(or desired_pose and object_points)")
            n = self.desired_xy.shape[0]
            if n < 4:
                raise ValueError(f"2.5D from a homography needs at least 4 points, got {n}")
            if self.Zstar_estimate is None and not has_model:
                raise ValueError("2.5D from a homography needs Zstar_estimate (or desired_pose and "
                                 "object_points to compute Z*)")
            if self.object_points is not None and not is_coplanar(self.object_points):
                raise ValueError("2.5D from a homography needs a planar target: the object points "
                                 "are not coplanar")
        else:
            if not has_model:
                raise ValueError("2.5D from a pose needs desired_pose (X_CdO) and object_points")
        npts = self.desired_xy.shape[0] if self.desired_xy is not None else self.object_points.shape[0]
        if isinstance(self.reference, str):
            if self.reference != "centroid":
                raise ValueError(f"reference must be a point index or 'centroid', got {self.reference!r}")
        elif not (int(self.reference) == self.reference and 0 <= self.reference < npts):
            raise ValueError(f"reference index {self.reference} out of range for {npts} points")
        if self.desired_normal is None:
            self.desired_normal = self._model_normal() if has_model else np.array([0.0, 0.0, 1.0])
        self.desired_normal = np.asarray(self.desired_normal, dtype=float).reshape(3)
        self._ref_star = self._desired_reference()

    @property
    def inputs(self) -> tuple[str, ...]:
        return ("xy",) if self.depth_ratio_source == "homography" else ("X_CO",)

    # --- desired-side geometry ------------------------------------------------
    def _model_normal(self) -> np.ndarray:
        """Normal n* (in Cd, n*.X = d* > 0) of the plane of the object points."""
        p = self.object_points @ self.desired_pose.rotation().matrix().T + self.desired_pose.translation()
        c = p.mean(axis=0)
        _, S, Vt = np.linalg.svd(p - c)
        n = Vt[-1]
        return n if n @ c > 0 else -n

    def _reference_O(self) -> np.ndarray:
        if self.reference == "centroid":
            return self.object_points.mean(axis=0)
        return self.object_points[int(self.reference)]

    def _desired_reference(self):
        """(x*, y*, Z* or None) of the reference point in the desired view."""
        if self.depth_ratio_source == "pose":
            p = self.desired_pose @ self._reference_O()
            return p[0] / p[2], p[1] / p[2], float(p[2])
        if self.reference == "centroid":
            x_s, y_s = self.desired_xy.mean(axis=0)
        else:
            x_s, y_s = self.desired_xy[int(self.reference)]
        Zs = None
        if self.desired_pose is not None and self.object_points is not None:
            n = self._model_normal()
            c = (self.object_points @ self.desired_pose.rotation().matrix().T
                 + self.desired_pose.translation()).mean(axis=0)
            Zs = float(n @ c) / float(n @ np.array([x_s, y_s, 1.0]))   # ray meets the plane
        return float(x_s), float(y_s), Zs

    @property
    def Zstar_used(self) -> float:
        return self.Zstar_estimate if self.Zstar_estimate is not None else self._ref_star[2]

    # --- measurement -----------------------------------------------------------
    def measure(self, *, xy=None, X_CO=None):
        """(x, y, rho, theta u of cdRc, details) of the reference point in the current view."""
        if self.depth_ratio_source == "pose":
            X_CO = _as_transform(_require("X_CO", X_CO, "Hybrid25D", "the pose estimate cMo, "
                                          "depth_ratio_source='pose'"), "X_CO")
            p = X_CO @ self._reference_O()
            if not p[2] > 0:
                raise ValueError("the reference point is behind the camera")
            rho = float(p[2]) / self._ref_star[2]
            X_CdC = self.desired_pose @ X_CO.inverse()
            return (p[0] / p[2], p[1] / p[2], rho, theta_u_feature(X_CdC.rotation(), "cdRc"),
                    dict(X_CdC=X_CdC))
        xy = _points(_require("xy", xy, "Hybrid25D", "the current normalised image points"), "xy")
        if xy.shape != self.desired_xy.shape:
            raise ValueError(f"2.5D needs the {self.desired_xy.shape[0]} points of the desired view, "
                             f"got {xy.shape[0]}")
        H = euclidean_homography(self.desired_xy, xy, self.refine_homography)
        R_CCd, t, n, info = decompose_homography(H, self.desired_xy, xy, self.desired_normal)
        x_s, y_s, _ = self._ref_star
        q = H @ np.array([x_s, y_s, 1.0])
        rho = float(q[2])
        if self.reference == "centroid":
            x, y = q[0] / q[2], q[1] / q[2]
        else:
            x, y = xy[int(self.reference)]
        tu = theta_u_feature(R_CCd.T, "cdRc")
        return float(x), float(y), rho, tu, dict(H=H, R_CCd=R_CCd, t_over_dstar=t, normal=n, **info)

    def compute(self, *, xy=None, Z=None, X_CO=None, t: float = 0.0) -> SchemeOutput:
        x, y, rho, tu, details = self.measure(xy=xy, X_CO=X_CO)
        x_s, y_s, _ = self._ref_star
        s = hybrid25d_features(x, y, rho, tu)
        s_star = np.array([x_s, y_s, 0.0, 0.0, 0.0, 0.0])
        e = s - s_star
        Zhat = rho * self.Zstar_used
        e1 = hybrid25d_e1(e, x, y, Zhat)
        lam = self.gain(float(np.abs(e1).max()))
        twist = -lam * e1
        details.update(rho=rho, Z_used=Zhat, reference_xy=(x, y), theta=float(np.linalg.norm(tu)))
        return _finish(twist, e, e1, lam, hybrid25d_interaction_matrix(x, y, Zhat, tu),
                       self.saturation, details)


# =============================================================================
# Partitioned IBVS
# =============================================================================
@dataclasses.dataclass
class PartitionedIbvs:
    """Corke & Hutchinson 2001 partitioned IBVS on n >= 3 points (normalised coordinates).

    wz = gain_wz wrap(theta_ij - theta*_ij), vz = gain_z ln(sigma*/sigma),
    (vx, vy, wx, wy) = -L_xy^+ (gain_xy e + L_z (vz, wz)); see
    :mod:`drake_vs.core.features.moments` for the features and the sign of wz.
    ``segment=None``: the longest segment of the desired view (the paper's advice).
    The points must be listed in polygon order (for the area).

    ``interaction``: the L_xy in the pseudo-inverse, ``"current"`` (the paper's,
    L_xy(s, Z)) or ``"desired"`` (L_xy(s*, Z*), needs ``desired_depth``); the removed
    flow L_z (vz, wz) is always the current one.  With "current" and per-point
    depths, a pure rotation of 150-180 deg about the optical axis is an unstable
    path: round-off grows into an orbiting excursion of the camera (tilt up to
    ~50 deg, lateral ~0.5 m at Z* = 0.75 m, no retreat); "desired" (or equal
    depths) keeps it a pure rotation (tests/test_schemes.py).  From starts that are
    also tilted (<= 30 deg) neither is uniformly better (1 loss of the points in 12
    for each, not the same start).
    """

    desired_xy: np.ndarray
    gain_xy: float = 0.5
    gain_z: float = 0.5
    gain_wz: float = 0.5
    segment: tuple[int, int] | None = None
    inverse: Inverse = PseudoInverse()
    saturation: Saturation | None = None
    interaction: str = "current"
    desired_depth: np.ndarray | float | None = None

    inputs = ("xy", "Z")

    def __post_init__(self):
        self.desired_xy = _points(self.desired_xy, "desired_xy")
        n = self.desired_xy.shape[0]
        if n < 3:
            raise ValueError(f"partitioned IBVS needs at least 3 points, got {n}")
        for name in ("gain_xy", "gain_z", "gain_wz"):
            g = getattr(self, name)
            if not (g > 0 and math.isfinite(g)):
                raise ValueError(f"{name} must be positive and finite, got {g}")
        if self.segment is None:
            self.segment = moments.longest_segment(self.desired_xy)
        i, j = (int(k) for k in self.segment)
        if not (0 <= i < n and 0 <= j < n and i != j):
            raise ValueError(f"segment {self.segment} must be two different point indices in [0, {n})")
        self.segment = (i, j)
        if moments.polygon_area(self.desired_xy) == 0.0:
            raise ValueError("the desired points span no area (sigma* = 0)")
        self.sigma_star = moments.sqrt_area(self.desired_xy)
        self.theta_star = moments.segment_angle(self.desired_xy, i, j)
        if self.interaction not in ("current", "desired"):
            raise ValueError(f"interaction must be 'current' or 'desired', got {self.interaction!r}")
        self._L_xy_star = None
        if self.interaction == "desired":
            if self.desired_depth is None:
                raise ValueError("the 'desired' interaction matrix needs desired_depth (Z*)")
            Zs = np.broadcast_to(np.asarray(self.desired_depth, dtype=float), (n,))
            if not np.all(Zs > 0):
                raise ValueError("desired depths must be positive")
            self._L_xy_star = point_interaction_matrix(self.desired_xy, Zs)[:, list(moments.XY_COLUMNS)]

    def compute(self, *, xy=None, Z=None, X_CO=None, t: float = 0.0) -> SchemeOutput:
        xy = _points(_require("xy", xy, "PartitionedIbvs", "the current normalised image points"), "xy")
        if xy.shape != self.desired_xy.shape:
            raise ValueError(f"partitioned IBVS needs the {self.desired_xy.shape[0]} points of the "
                             f"desired view, got {xy.shape[0]}")
        Z = _require("Z", Z, "PartitionedIbvs", "the depths of the points")
        Z = np.broadcast_to(np.asarray(Z, dtype=float), xy.shape[:1])
        if not np.all(Z > 0):
            raise ValueError("point depths must be positive")
        twist, info = moments.partitioned_control(xy, Z, self.desired_xy, self.segment, self.gain_xy,
                                                  self.gain_z, self.gain_wz, self.inverse,
                                                  self._L_xy_star)
        e1 = -twist / self.gain_xy
        scale = 1.0
        if self.saturation is not None:
            scale = self.saturation.scale(twist)
            twist = twist / scale
        return SchemeOutput(twist=twist, error=info["error"], e1=e1, gain=self.gain_xy,
                            condition_number=info["condition_number"], saturation_scale=scale,
                            details=dict(theta_error=info["theta_error"],
                                         log_sigma_ratio=info["log_sigma_ratio"],
                                         vz=twist[2], wz=twist[5], segment=self.segment))


__all__ = ["SchemeOutput", "PNP_METHODS", "is_tag_square", "is_coplanar", "pose_from_points",
           "PBVS_FORMS", "Pbvs",
           "euclidean_homography", "decompose_homography", "DEPTH_RATIO_SOURCES", "Hybrid25D",
           "PartitionedIbvs"]
