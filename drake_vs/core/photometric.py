"""Direct (photometric) visual servoing as a task of the one law: the luminance region, or
its projection on a PCA / DCT subspace, against the desired image.

``PhotometricTask.terms(image=I)`` gives (s, s*, L, L*) of a grey image I (H, W), float
grey levels: s = I(region) and L = L_I (:mod:`drake_vs.core.features.luminance`), or with a
``basis`` s = U^T (I(region) - mean) and L = U^T L_I (:mod:`drake_vs.core.features.subspace`).
The law (:class:`~drake_vs.core.task.ServoLaw`) does the rest: Gauss-Newton with L at the
desired image, the current one or their mean (the pseudo-inverse), or Levenberg-Marquardt
(``inverse = LevenbergMarquardt(mu)``: v = -lambda (H + mu diag H)^-1 L^T e).

Depth: a constant Z (m, every pixel; the reference example's choice) or, with
``depth = None``, the depth image given with each image (``depth_image``, m, (H, W); inf where nothing is seen) and with the
desired one.  ``details`` of each step: ``image_error_rms`` (grey levels, the RMS of I - I*
over the region, whatever the subspace) and, given the depth image, ``panel_coverage``
(the share of the region's pixels with a depth return: 0 when the scene left the view).
"""
from __future__ import annotations

import math

import numpy as np

from drake_vs.core.features.luminance import Luminance
from drake_vs.core.task import ServoLaw, Task, TaskTerms



class PhotometricTask(Task):
    """The photometric task of ``feature`` toward ``desired_image`` (grey, (H, W)); see the
    module docstring.  ``depth``: constant Z (m), or None for per-pixel depth images
    (``desired_depth`` then, and ``depth_image`` at every step)."""

    inputs = ("image", "depth_image")
    extra_diagnostics = ("image_error_rms", "panel_coverage")

    def __init__(self, feature: Luminance, desired_image: np.ndarray, law: ServoLaw, *,
                 depth: float | None = 1.0, desired_depth: np.ndarray | None = None, basis=None):
        self.feature, self.law, self.basis = feature, law, basis
        if depth is None:
            if desired_depth is None:
                raise ValueError("per-pixel depth needs the desired depth image")
        elif not (math.isfinite(depth) and depth > 0):
            raise ValueError(f"the photometric depth must be a positive number of metres, got {depth}")
        self.depth = depth
        if basis is not None and tuple(basis.shape) != feature.shape:
            raise ValueError(f"the basis is for a {basis.shape} region, the feature's is {feature.shape}")
        self._region_star = feature.value(desired_image)
        L_I_star = feature.interaction_matrix(desired_image, depth if depth is not None else desired_depth)
        if not np.any(L_I_star):
            raise ValueError("the desired image has no texture: its interaction matrix is zero")
        self.s_star = self._reduce(self._region_star)
        self.L_star = basis.project(L_I_star) if basis is not None else L_I_star
        # read-only: fixed for the run (the law keeps its H = L*^T L* between steps)
        for a in (self.s_star, self.L_star, self._region_star):
            a.setflags(write=False)
        self.size = self.s_star.size

    def _reduce(self, region: np.ndarray) -> np.ndarray:
        return region if self.basis is None else self.basis.value(region)

    def terms(self, *, image=None, depth_image=None, **_) -> TaskTerms:
        if image is None:
            raise ValueError("the photometric task needs the camera's grey image")
        region = self.feature.value(image)
        d = region - self._region_star
        details = {"image_error_rms": math.sqrt(float(d @ d) / d.size)}
        if depth_image is not None:         # the share of the region with a depth return
            details["panel_coverage"] = float(np.isfinite(self.feature.crop(depth_image)).mean())
        L = None
        if self.law.needs_current:
            Z = self.depth if self.depth is not None else depth_image
            if Z is None:
                raise ValueError("per-pixel depth needs the depth image")
            L = self.feature.interaction_matrix(image, Z)
            if self.basis is not None:
                L = self.basis.project(L)
        return TaskTerms(self._reduce(region), self.s_star, L,
                         self.L_star if self.law.needs_desired else None, details=details)


__all__ = ["PhotometricTask"]
