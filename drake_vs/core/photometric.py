"""Direct (photometric) visual servoing as a task of the one law: the luminance region, or
its projection on a PCA / DCT subspace, against the desired image.

``PhotometricTask.terms(image=I)`` gives (s, s*, L, L*) of a grey image I (H, W), float
grey levels: s = I(region) and L = L_I (:mod:`drake_vs.core.features.luminance`), or with a
``basis`` s = U^T (I(region) - mean) and L = U^T L_I (:mod:`drake_vs.core.features.subspace`),
or a nonlinear embedding s = f(I(region)), L = (df/dI) L_I (a basis with ``jacobian``, e.g.
:class:`drake_vs.perception.learned_embedding.LearnedEmbedding`).
The law (:class:`~drake_vs.core.task.ServoLaw`) does the rest: Gauss-Newton with L at the
desired image, the current one or their mean (the pseudo-inverse), or Levenberg-Marquardt
(``inverse = LevenbergMarquardt(mu)``: v = -lambda (H + mu diag H)^-1 L^T e).

Depth: a constant Z (m, every pixel; the reference example's choice) or, with
``depth = None``, the depth image given with each image (``depth_image``, m, (H, W); inf where nothing is seen) and with the
desired one.  ``details`` of each step: ``image_error_rms`` (grey levels, the RMS of I - I*
over the region, whatever the subspace) and, given the depth image, ``panel_coverage``
(the share of the region's pixels with a depth return: 0 when the scene left the view);
with a learned embedding, ``inference_ms`` (the network's wall time: s = f(I) and, with L
at the current image, L_f = (df/dI) L_I; ms).

Theory: docs/theory/photometric.md
"""
from __future__ import annotations

import math
import time

import numpy as np

from drake_vs.core.features.luminance import Luminance
from drake_vs.core.task import ServoLaw, Task, TaskTerms



#: below this share of the region seeing the panel (depth returns) a step gives no command
MIN_COVERAGE = 0.5
#: an image whose region varies less than this (grey-level std) gives no command (dark, blank)
MIN_SPREAD = 2.0


class InvalidMeasurement(ValueError):
    """The image cannot drive the law this step (the servo system commands zero and marks
    the step invalid); ``details`` holds what was measured (logged all the same)."""

    def __init__(self, message: str, details: dict):
        super().__init__(message)
        self.details = details


class PhotometricTask(Task):
    """The photometric task of ``feature`` toward ``desired_image`` (grey, (H, W)); see the
    module docstring.  ``depth``: constant Z (m), or None for per-pixel depth images
    (``desired_depth`` then, and ``depth_image`` at every step)."""

    inputs = ("image",)
    #: read when given (the servo system passes a connected depth image): panel_coverage
    optional_inputs = ("depth_image",)
    extra_diagnostics = ("image_error_rms", "panel_coverage")

    def __init__(self, feature: Luminance, desired_image: np.ndarray, law: ServoLaw, *,
                 depth: float | None = 1.0, desired_depth: np.ndarray | None = None, basis=None):
        self.feature, self.law, self.basis = feature, law, basis
        if depth is None:
            if desired_depth is None:
                raise ValueError("per-pixel depth needs the desired depth image")
            self.inputs = ("image", "depth_image")
        elif not (math.isfinite(depth) and depth > 0):
            raise ValueError(f"the photometric depth must be a positive number of metres, got {depth}")
        self.depth = depth
        # a learned embedding's step is timed: f(I) and L_f = (df/dI) L_I (the network's share)
        self._timed = basis is not None and hasattr(basis, "jacobian")
        if self._timed:
            self.extra_diagnostics = (*PhotometricTask.extra_diagnostics, "inference_ms")
        if basis is not None and tuple(basis.shape) != feature.shape:
            raise ValueError(f"the basis is for a {basis.shape} region, the feature's is {feature.shape}")
        self._region_star = feature.value(desired_image)
        L_I_star = feature.interaction_matrix(desired_image, depth if depth is not None else desired_depth)
        if not np.any(L_I_star):
            raise ValueError("the desired image has no texture: its interaction matrix is zero")
        self.s_star = self._reduce(self._region_star)
        self.L_star = np.array(self._project(L_I_star, self._region_star), order="C")
        # fixed for the run: read-only, and H* = L*^T L* with its eigen-decomposition computed
        # once here and handed to the law with L* (TaskTerms.gram)
        self.gram_star = self.law.gram(self.L_star)
        for a in (self.s_star, self.L_star, self._region_star):
            a.setflags(write=False)
        self.size = self.s_star.size

    def _reduce(self, region: np.ndarray) -> np.ndarray:
        return region if self.basis is None else self.basis.value(region)

    def _project(self, L_I: np.ndarray, region: np.ndarray) -> np.ndarray:
        """The feature's interaction matrix from L_I: itself, U^T L_I (a linear subspace), or
        (ds/dI)(region) L_I (a nonlinear embedding: a basis with a ``jacobian``)."""
        if self.basis is None:
            return L_I
        if hasattr(self.basis, "jacobian"):
            return self.basis.project(L_I, region)
        return self.basis.project(L_I)

    def terms(self, *, image=None, depth_image=None, **_) -> TaskTerms:
        region, details = measure_region(self.feature, self._region_star, image, depth_image)
        t0 = time.perf_counter()
        s = self._reduce(region)
        seconds = time.perf_counter() - t0
        L = None
        if self.law.needs_current:
            Z = self.depth if self.depth is not None else depth_image
            if Z is None:
                raise ValueError("per-pixel depth needs the depth image")
            L_I = self.feature.interaction_matrix(image, Z)
            t0 = time.perf_counter()
            L = self._project(L_I, region)
            seconds += time.perf_counter() - t0
        if self._timed:
            details["inference_ms"] = 1e3 * seconds
        return TaskTerms(s, self.s_star, L, self.L_star if self.law.needs_desired else None, details=details,
                         gram=self.gram_star if self.law.needs_desired else None)


def measure_region(feature: Luminance, region_star: np.ndarray, image, depth_image) -> tuple[np.ndarray, dict]:
    """The grey region of ``image`` and the step's details (``image_error_rms`` against
    ``region_star``, ``panel_coverage`` when a depth image is given), or
    :class:`InvalidMeasurement` when the panel covers less than :data:`MIN_COVERAGE` of the
    region or the region is flat (std below :data:`MIN_SPREAD`)."""
    if image is None:
        raise ValueError("the task needs the camera's grey image")
    region = feature.value(image)
    d = region - region_star
    details = {"image_error_rms": math.sqrt(float(d @ d) / d.size)}
    if depth_image is not None:         # the share of the region with a depth return
        details["panel_coverage"] = coverage = float(np.isfinite(feature.crop(depth_image)).mean())
        if coverage < MIN_COVERAGE:
            raise InvalidMeasurement(f"the panel covers {100 * coverage:.0f} % of the region "
                                     f"(< {100 * MIN_COVERAGE:.0f} %)", details)
    spread = float(region.std())
    if spread < MIN_SPREAD:
        raise InvalidMeasurement(f"the image is flat (grey-level std {spread:.2f})", details)
    return region, details


__all__ = ["PhotometricTask", "InvalidMeasurement", "measure_region"]
