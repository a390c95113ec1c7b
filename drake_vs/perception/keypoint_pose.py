"""The pose of the desired camera in the current one from keypoints matched between the
current grey image and the desired one, whose depth is known (no training)::

    desired image I*, depth Z*  -> keypoints u*_i, descriptors, 3D points P_i = Z*(u*_i) K^-1 [u*_i, 1]
    current image I             -> keypoints u_j, descriptors
    matches (Lowe's ratio test) -> inliers (RANSAC: a homography of the plane, or PnP)
                                -> cv2.solvePnP (SQPnP, then Levenberg-Marquardt) on the inliers
                                = X_C_Cd (p_C = X_C_Cd p_Cd)

The detector is OpenCV's: ``sift`` (Lowe 2004), ``akaze`` or ``orb``.  Frames: Cd the desired
camera (the 3D points are in it), C the current one; metres.  The images are those the task
reads (a region of the camera image: give its intrinsics, :meth:`KeypointPose.for_region`).
docs/protocols/coarse_to_fine.md: the method and its measurements.
"""
from __future__ import annotations

import math
import time

import cv2
import numpy as np
from pydrake.math import RigidTransform, RotationMatrix

from drake_vs.core.camera import CameraIntrinsics

DETECTORS = ("sift", "akaze", "orb")
RANSAC_MODELS = ("homography", "pnp")
#: the fewest inliers a pose is computed from (fewer: :class:`PoseNotFound`)
MIN_INLIERS = 4


class PoseNotFound(ValueError):
    """Too few keypoints, matches or inliers in this image: no pose (``details`` holds the
    counts, logged by the servo system, which then commands zero for the step)."""

    def __init__(self, message: str, details: dict):
        super().__init__(message)
        self.details = details


#: SIFT's contrastThreshold by default (OpenCV's is 0.04): 0.01 finds 2-3 times the keypoints
#: on the photographs' far views (docs/protocols/coarse_to_fine.md)
SIFT_CONTRAST = 0.01


def _detector(name: str, max_features: int, contrast: float | None):
    if name != "sift" and contrast is not None:
        raise ValueError(f"contrast: SIFT's contrastThreshold, not for {name} (give null)")
    if contrast is not None and not (math.isfinite(contrast) and contrast > 0):
        raise ValueError(f"contrast must be positive, got {contrast}")
    if name == "sift":
        contrast = SIFT_CONTRAST if contrast is None else float(contrast)
        return cv2.SIFT_create(nfeatures=max_features, contrastThreshold=contrast), cv2.NORM_L2
    if name == "akaze":
        return cv2.AKAZE_create(), cv2.NORM_HAMMING
    if name == "orb":
        return cv2.ORB_create(nfeatures=max_features or 2000), cv2.NORM_HAMMING
    raise ValueError(f"detector must be one of {DETECTORS}, got {name!r}")


def _grey8(image) -> np.ndarray:
    return np.clip(np.rint(np.asarray(image, dtype=np.float32)), 0, 255).astype(np.uint8)


class KeypointPose:
    """X_C_Cd from a current grey image (H, W) and the desired one given at construction
    (``desired_image`` (H, W) grey levels, ``desired_depth`` (H, W) m, inf where nothing is
    seen), both seen by ``camera`` (the intrinsics of these images, px).

    ``detector``: sift, akaze or orb; ``max_features``: the detector's cap (0: none; orb 2000);
    ``contrast``: SIFT's contrastThreshold (None: :data:`SIFT_CONTRAST`; sift only);
    ``ratio``: Lowe's ratio test; ``ransac``: ``homography`` (the scene is a plane: the
    inliers of cv2.findHomography) or ``pnp`` (cv2.solvePnPRansac: any scene); ``ransac_px``
    the RANSAC threshold (px); ``min_inliers``: fewer inliers raise :class:`PoseNotFound`.
    ValueError at construction when the desired image has fewer than ``min_inliers``
    keypoints with a depth."""

    def __init__(self, camera: CameraIntrinsics, desired_image, desired_depth, *, detector: str = "sift",
                 max_features: int = 0, contrast: float | None = None, ratio: float = 0.8,
                 ransac: str = "homography", ransac_px: float = 2.0, min_inliers: int = 8):
        if ransac not in RANSAC_MODELS:
            raise ValueError(f"ransac must be one of {RANSAC_MODELS}, got {ransac!r}")
        if not 0 < ratio < 1:
            raise ValueError(f"the ratio test's ratio must be in (0, 1), got {ratio}")
        if not (math.isfinite(ransac_px) and ransac_px > 0):
            raise ValueError(f"ransac_px must be a positive number of pixels, got {ransac_px}")
        if int(min_inliers) < MIN_INLIERS:
            raise ValueError(f"min_inliers must be at least {MIN_INLIERS}, got {min_inliers}")
        self.camera, self.detector_name = camera, detector
        self.ratio, self.ransac, self.ransac_px, self.min_inliers = ratio, ransac, ransac_px, int(min_inliers)
        self._detector, norm = _detector(detector, int(max_features), contrast)
        self._matcher = cv2.BFMatcher(norm)
        self.K = np.array([[camera.fx, 0.0, camera.cx], [0.0, camera.fy, camera.cy], [0.0, 0.0, 1.0]])
        I = np.asarray(desired_image, dtype=np.float32)
        Z = np.asarray(desired_depth, dtype=np.float64)
        if I.shape != Z.shape or I.shape != (camera.height, camera.width):
            raise ValueError(f"the desired image {I.shape} and depth {Z.shape} must be the camera's "
                             f"{(camera.height, camera.width)}")
        keypoints, descriptors = self._detector.detectAndCompute(_grey8(I), None)
        uv = np.array([k.pt for k in keypoints], dtype=np.float64).reshape(-1, 2)
        # the depth at each keypoint: bilinear between the 4 pixels about it (inf if any sees nothing)
        z = _bilinear(Z, uv)
        keep = np.isfinite(z) & (z > 0)
        if descriptors is None or int(keep.sum()) < self.min_inliers:
            raise ValueError(f"the desired image has {int(keep.sum())} {detector} keypoints with a depth; "
                             f"at least min_inliers = {self.min_inliers} are needed (a texture with more "
                             "detail, or a lower min_inliers)")
        self.desired_uv = uv[keep]
        self._descriptors = descriptors[keep]
        ray = np.column_stack([(self.desired_uv[:, 0] - camera.cx) / camera.fx,
                               (self.desired_uv[:, 1] - camera.cy) / camera.fy, np.ones(len(self.desired_uv))])
        self.points_Cd = ray * z[keep, None]
        #: counts of the last :meth:`estimate` (keypoints, matches, inliers)
        self.last = {"keypoints": 0, "matches": 0, "inliers": 0}

    @classmethod
    def for_region(cls, camera: CameraIntrinsics, border: int, desired_image, desired_depth, **options):
        """The estimator of the region (the image less ``border`` px per side: the photometric
        task's) of images seen by ``camera``."""
        b = int(border)
        region = CameraIntrinsics(camera.width - 2 * b, camera.height - 2 * b, camera.fx, camera.fy,
                                  camera.cx - b, camera.cy - b)
        crop = (slice(b, camera.height - b), slice(b, camera.width - b))
        return cls(region, np.asarray(desired_image)[crop], np.asarray(desired_depth)[crop], **options)

    @property
    def desired_keypoints(self) -> int:
        return len(self.desired_uv)

    def estimate(self, image) -> tuple[RigidTransform, float]:
        """(X_C_Cd, the time it took in s); :class:`PoseNotFound` with fewer than
        ``min_inliers`` inliers (``last`` holds the counts either way)."""
        t0 = time.perf_counter()
        keypoints, descriptors = self._detector.detectAndCompute(_grey8(image), None)
        counts = self.last = {"keypoints": len(keypoints), "matches": 0, "inliers": 0}
        if descriptors is None or len(keypoints) < 2:
            raise PoseNotFound(f"{len(keypoints)} keypoints in the image", dict(counts))
        pairs = self._matcher.knnMatch(descriptors, self._descriptors, k=2)
        good = [p[0] for p in pairs if len(p) == 2 and p[0].distance < self.ratio * p[1].distance]
        counts["matches"] = len(good)
        if len(good) < self.min_inliers:
            raise PoseNotFound(f"{len(good)} keypoint matches (< min_inliers = {self.min_inliers})", dict(counts))
        obj = self.points_Cd[[m.trainIdx for m in good]]
        img = np.array([keypoints[m.queryIdx].pt for m in good], dtype=np.float64)
        inliers = self._inliers(obj, img, self.desired_uv[[m.trainIdx for m in good]])
        counts["inliers"] = len(inliers)
        if len(inliers) < self.min_inliers:
            raise PoseNotFound(f"{len(inliers)} RANSAC inliers (< min_inliers = {self.min_inliers})", dict(counts))
        obj, img = obj[inliers], img[inliers]
        ok, rvec, tvec = cv2.solvePnP(obj, img, self.K, None, flags=cv2.SOLVEPNP_SQPNP)
        if not ok:
            raise PoseNotFound("cv2.solvePnP found no pose", dict(counts))
        rvec, tvec = cv2.solvePnPRefineLM(obj, img, self.K, None, rvec, tvec)
        if not (np.all(np.isfinite(rvec)) and np.all(np.isfinite(tvec))):
            raise PoseNotFound("cv2.solvePnP gave a non-finite pose", dict(counts))
        X_C_Cd = RigidTransform(RotationMatrix(cv2.Rodrigues(rvec)[0]), tvec.ravel())
        return X_C_Cd, time.perf_counter() - t0

    def _inliers(self, obj, img, desired_uv) -> np.ndarray:
        if self.ransac == "homography":
            H, mask = cv2.findHomography(desired_uv, img, cv2.RANSAC, self.ransac_px)
        else:
            ok, _, _, idx = cv2.solvePnPRansac(obj, img, self.K, None, reprojectionError=self.ransac_px,
                                               iterationsCount=1000, flags=cv2.SOLVEPNP_SQPNP)
            H, mask = (None, None) if not ok or idx is None else (True, np.isin(np.arange(len(obj)), idx))
        if H is None or mask is None:
            return np.zeros(0, dtype=int)
        return np.flatnonzero(np.asarray(mask).ravel())


def _bilinear(Z: np.ndarray, uv: np.ndarray) -> np.ndarray:
    """Z (H, W) at the points uv (n, 2) (px, OpenCV convention), bilinear; inf off the image."""
    h, w = Z.shape
    u0 = np.floor(uv[:, 0]).astype(int)
    v0 = np.floor(uv[:, 1]).astype(int)
    inside = (u0 >= 0) & (v0 >= 0) & (u0 + 1 < w) & (v0 + 1 < h)
    out = np.full(len(uv), np.inf)
    u0, v0, a, b = u0[inside], v0[inside], uv[inside, 0] - u0[inside], uv[inside, 1] - v0[inside]
    with np.errstate(invalid="ignore"):
        out[inside] = ((1 - a) * (1 - b) * Z[v0, u0] + a * (1 - b) * Z[v0, u0 + 1]
                       + (1 - a) * b * Z[v0 + 1, u0] + a * b * Z[v0 + 1, u0 + 1])
    out[~np.isfinite(out)] = np.inf
    return out


__all__ = ["KeypointPose", "PoseNotFound", "DETECTORS", "RANSAC_MODELS", "SIFT_CONTRAST"]
