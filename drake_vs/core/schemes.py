"""Servo schemes as tasks of the one law: PBVS, 2.5D and partitioned IBVS (point IBVS is
:class:`drake_vs.core.ibvs.PointIbvs`).

Every scheme is a :class:`drake_vs.core.task.Task`: it turns its inputs into
(s, s*, L, L*) (:meth:`terms`) and its ``law`` (:class:`drake_vs.core.task.ServoLaw`)
computes the twist, so a controller can hold any of them (and switch)::

    out = scheme.compute(xy=..., Z=..., X_CO=..., t=...)   # each input optional
    scheme.inputs                                            # which of xy / Z / X_CO it needs

``xy`` (n, 2) are the current normalised image points (in the order of the desired ones),
``Z`` (n,) the depths (m) the point rows use, ``X_CO`` the estimated pose of the object in the
camera (cMo, a Drake ``RigidTransform``).  A missing input raises a ValueError that names it.
The result is a :class:`drake_vs.core.task.ServoOutput`; the twist is the camera twist
(vx, vy, vz, wx, wy, wz) in the current camera frame, m/s and rad/s.

* :class:`Pbvs` -- (cd t c, theta u) (``form="cdtc"``) or (c t o, theta u) (``"cto"``);
* :class:`Hybrid25D` -- Malis, Chaumette & Boudet 1999, from the homography or a pose;
* :class:`PartitionedIbvs` -- Corke & Hutchinson 2001: vz and wz from ln sigma and a segment
  angle with their own gains (a :class:`drake_vs.core.task.Decoupling`).

Theory: docs/theory/pose_schemes.md
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np
from pydrake.math import RigidTransform

from drake_vs.core.features import moments
from drake_vs.core.features.point import point_interaction_matrix
from drake_vs.core.features.pose import (hybrid25d_features, hybrid25d_interaction_matrix,
                                         theta_u_feature, theta_u_jacobian)
from drake_vs.core.homography import (check_points, decompose_homography, euclidean_homography,
                                      is_coplanar)
from drake_vs.core.se3 import skew
from drake_vs.core.task import Decoupling, ServoLaw, ServoOutput, Task, TaskTerms

#: Kept for callers of the earlier interface: a scheme's output is a ServoOutput with details.
SchemeOutput = ServoOutput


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


_points = check_points


# =============================================================================
# PBVS
# =============================================================================
PBVS_FORMS = ("cdtc", "cto")


@dataclasses.dataclass
class Pbvs(Task):
    """Position-based VS from a pose estimate X_CO and the desired pose X_CdO (cdMo)."""

    desired_pose: RigidTransform                 # X_CdO = cdMo
    form: str = "cdtc"
    law: ServoLaw = dataclasses.field(default_factory=ServoLaw)

    inputs = ("X_CO",)

    def __post_init__(self):
        if self.form not in PBVS_FORMS:
            raise ValueError(f"PBVS form must be one of {PBVS_FORMS}, got {self.form!r}")
        if self.desired_pose is None:
            raise ValueError("PBVS needs the desired pose X_CdO (cdMo)")
        self.desired_pose = _as_transform(self.desired_pose, "desired_pose")
        self.s_star = (np.zeros(6) if self.form == "cdtc"
                       else np.concatenate([self.desired_pose.translation(), np.zeros(3)]))
        self.L_star = self._matrix(np.eye(3), self.desired_pose.translation(), np.zeros(3))

    def _matrix(self, R_CdC: np.ndarray, p_CO: np.ndarray, tu: np.ndarray) -> np.ndarray:
        L = np.zeros((6, 6))
        if self.form == "cdtc":
            L[:3, :3] = R_CdC
        else:
            L[:3, :3] = -np.eye(3)
            L[:3, 3:] = skew(p_CO)
        L[3:, 3:] = theta_u_jacobian(tu, "cdRc")
        return L

    def _measure(self, X_CO: RigidTransform):
        """(X_CdC, theta u of cdRc, s) at the pose estimate X_CO."""
        X_CdC = self.desired_pose @ X_CO.inverse()
        tu = theta_u_feature(X_CdC.rotation(), "cdRc")
        t = X_CdC.translation() if self.form == "cdtc" else X_CO.translation()
        return X_CdC, tu, np.concatenate([t, tu])

    def features(self, X_CO: RigidTransform) -> tuple[np.ndarray, np.ndarray]:
        """(s, s*) of the chosen form."""
        return self._measure(X_CO)[2], self.s_star

    def interaction_matrix(self, X_CO: RigidTransform) -> np.ndarray:
        X_CdC, tu, _ = self._measure(X_CO)
        return self._matrix(X_CdC.rotation().matrix(), X_CO.translation(), tu)

    def terms(self, *, xy=None, Z=None, X_CO=None) -> TaskTerms:
        X_CO = _as_transform(_require("X_CO", X_CO, "Pbvs", "the pose estimate cMo"), "X_CO")
        X_CdC, tu, s = self._measure(X_CO)
        L = (self._matrix(X_CdC.rotation().matrix(), X_CO.translation(), tu)
             if self.law.needs_current else None)
        return TaskTerms(s, self.s_star, L, self.L_star,
                         details=dict(X_CdC=X_CdC, theta=float(np.linalg.norm(tu))))


DEPTH_RATIO_SOURCES = ("homography", "pose")


@dataclasses.dataclass
class Hybrid25D(Task):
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

    law: ServoLaw = dataclasses.field(default_factory=ServoLaw)
    depth_ratio_source: str = "homography"
    Zstar_estimate: float | None = None
    desired_xy: np.ndarray | None = None          # (n, 2) desired normalised points
    desired_pose: RigidTransform | None = None    # X_CdO
    object_points: np.ndarray | None = None       # (n, 3) in O
    reference: int | str = 0
    desired_normal: np.ndarray | None = None      # n* prior in Cd (homography source)
    refine_homography: bool = True

    def __post_init__(self):
        if self.depth_ratio_source not in DEPTH_RATIO_SOURCES:
            raise ValueError(f"depth_ratio_source must be one of {DEPTH_RATIO_SOURCES}, "
                             f"got {self.depth_ratio_source!r}")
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
        x_s, y_s, _ = self._ref_star
        self.s_star = np.array([x_s, y_s, 0.0, 0.0, 0.0, 0.0])
        self.L_star = hybrid25d_interaction_matrix(x_s, y_s, self.Zstar_used, np.zeros(3))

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

    def terms(self, *, xy=None, Z=None, X_CO=None) -> TaskTerms:
        x, y, rho, tu, details = self.measure(xy=xy, X_CO=X_CO)
        Zhat = rho * self.Zstar_used
        details.update(rho=rho, Z_used=Zhat, reference_xy=(x, y), theta=float(np.linalg.norm(tu)))
        L = hybrid25d_interaction_matrix(x, y, Zhat, tu) if self.law.needs_current else None
        return TaskTerms(hybrid25d_features(x, y, rho, tu), self.s_star, L, self.L_star,
                         details=details)


# =============================================================================
# Partitioned IBVS
# =============================================================================
@dataclasses.dataclass
class PartitionedIbvs(Task):
    """Corke & Hutchinson 2001 partitioned IBVS on n >= 3 points (normalised coordinates).

    s = (x_1, y_1, ..., x_n, y_n, ln sigma, theta_ij): the points, sigma = sqrt(area) and
    the angle of a segment (s_theta = theta* + wrap(theta - theta*), so e is wrapped).
    vz and wz come from their own features, wz = gain_wz wrap(theta - theta*),
    vz = gain_z ln(sigma*/sigma) (a :class:`Decoupling` with ratios gain / lambda(0), so
    an adaptive law gain scales them too); (vx, vy, wx, wy) = -L_xy^+ (lambda e + L_z
    (vz, wz)) from the point rows.  ``gain_z`` / ``gain_wz`` None: the law's gain.
    ``segment=None``: the longest segment of the desired view (the paper's advice).
    The points must be listed in polygon order (for the area).

    The law's ``interaction`` chooses the L_xy that is inverted: current (the paper's,
    L_xy(s, Z)), desired (L_xy(s*, Z*), needs ``desired_depth``) or mean; the removed
    flow L_z (vz, wz) is always the current one.  With current and per-point depths, a
    pure rotation of 150-180 deg about the optical axis is an unstable path:
    round-off grows into an orbiting excursion of the camera (tilt up to ~50 deg,
    lateral ~0.5 m at Z* = 0.75 m, no retreat); desired (or equal depths) keeps it a
    pure rotation (tests/core/test_schemes.py).
    """

    desired_xy: np.ndarray
    law: ServoLaw = dataclasses.field(default_factory=ServoLaw)
    gain_z: float | None = None
    gain_wz: float | None = None
    segment: tuple[int, int] | None = None
    desired_depth: np.ndarray | float | None = None

    inputs = ("xy", "Z")

    def __post_init__(self):
        self.desired_xy = _points(self.desired_xy, "desired_xy")
        n = self.desired_xy.shape[0]
        if n < 3:
            raise ValueError(f"partitioned IBVS needs at least 3 points, got {n}")
        lam0 = self.law.gain(0.0)
        for name in ("gain_z", "gain_wz"):
            g = getattr(self, name)
            if g is not None and not (g > 0 and math.isfinite(g)):
                raise ValueError(f"{name} must be positive and finite, got {g}")
        rz, rwz = ((lam0 if g is None else g) / lam0 for g in (self.gain_z, self.gain_wz))
        self.decoupling = Decoupling(rows=(2 * n, 2 * n + 1), columns=moments.Z_COLUMNS, ratios=(rz, -rwz))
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
        self.s_star = np.concatenate([self.desired_xy.reshape(-1),
                                      [math.log(self.sigma_star), self.theta_star]])
        self.L_star = None
        if self.law.needs_desired:
            if self.desired_depth is None:
                raise ValueError(f"the '{self.law.interaction.value}' interaction matrix needs "
                                 "desired_depth (Z*)")
            Zs = np.broadcast_to(np.asarray(self.desired_depth, dtype=float), (n,))
            if not np.all(Zs > 0):
                raise ValueError("desired depths must be positive")
            self.L_star = self.interaction_matrix(self.desired_xy, Zs)

    def interaction_matrix(self, xy, Z) -> np.ndarray:
        """L (2n + 2, 6): the point rows, then d ln(sigma)/dt and d theta/dt."""
        i, j = self.segment
        return np.vstack([point_interaction_matrix(xy, Z),
                          moments.sqrt_area_interaction_row(xy, Z) / moments.sqrt_area(xy),
                          moments.segment_angle_interaction_row(xy, Z, i, j)])

    def terms(self, *, xy=None, Z=None, X_CO=None) -> TaskTerms:
        xy = _points(_require("xy", xy, "PartitionedIbvs", "the current normalised image points"), "xy")
        if xy.shape != self.desired_xy.shape:
            raise ValueError(f"partitioned IBVS needs the {self.desired_xy.shape[0]} points of the "
                             f"desired view, got {xy.shape[0]}")
        Z = _require("Z", Z, "PartitionedIbvs", "the depths of the points")
        Z = np.broadcast_to(np.asarray(Z, dtype=float), xy.shape[:1])
        if not np.all(Z > 0):
            raise ValueError("point depths must be positive")
        if moments.polygon_area(xy) == 0.0:
            raise ValueError("the current points span no area")
        e_theta = moments.wrap_angle(moments.segment_angle(xy, *self.segment) - self.theta_star)
        log_sigma = math.log(moments.sqrt_area(xy))
        s = np.concatenate([xy.reshape(-1), [log_sigma, self.theta_star + e_theta]])
        return TaskTerms(s, self.s_star, self.interaction_matrix(xy, Z), self.L_star, self.decoupling,
                         dict(theta_error=e_theta, log_sigma_ratio=math.log(self.sigma_star) - log_sigma,
                              segment=self.segment))

    def compute(self, xy=None, Z=None, X_CO=None, **kw) -> ServoOutput:
        out = super().compute(xy, Z, X_CO, **kw)
        out.details.update(vz=out.twist[2], wz=out.twist[5])
        return out


__all__ = ["PBVS_FORMS", "Pbvs", "DEPTH_RATIO_SOURCES", "Hybrid25D", "PartitionedIbvs"]
