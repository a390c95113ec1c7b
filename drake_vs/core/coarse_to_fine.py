"""Coarse-to-fine VS of a textured scene as one task: PBVS on a global pose estimate far from
the goal (the coarse stage), the photometric task near it (the fine stage).

Each step: the region of the grey image (:func:`drake_vs.core.photometric.measure_region`:
``image_error_rms``, the flat-image check; ``panel_coverage`` is logged, and checked against
:data:`~drake_vs.core.photometric.MIN_COVERAGE` in the fine stage only), then

* coarse stage: the estimator's X_C_Cd (``estimator.estimate(region) -> (X_C_Cd, s)``, e.g.
  :class:`drake_vs.perception.keypoint_pose.KeypointPose`; a ValueError from it, e.g. too few
  keypoint inliers: no command this step, its counts logged) and PBVS (cd t c, theta u) on it
  with ``coarse_law``; when the estimated distance to the goal is below ``switch_m`` and its
  angle below ``switch_rad``, the fine stage from this step on;
* fine stage: the photometric task and its law; the estimator runs again only when the image
  error has grown above :data:`RMS_GROWTH` times its value at the switch (the photometric law
  losing the image), and
  an estimate beyond ``back_factor`` times the switch thresholds goes back to the coarse stage
  (hysteresis).

The stage is the task's state (it starts coarse); a step decides it from that state and the
step's image alone, so evaluating a step twice gives the same command.  ``details``:
``stage`` (0 coarse, 1 fine), ``inliers`` (the estimator's ``last['inliers']`` when it ran,
else NaN), ``estimate_mm`` / ``estimate_deg`` (the estimated distance and angle to the goal,
NaN when not estimated), ``inference_ms`` (the estimator's time; 0 when it did not run).
The step's ``error`` is the fine task's s - s* in both stages (the run's error norm is one
measure from start to end).

Theory: docs/theory/photometric.md (coarse to fine)
"""
from __future__ import annotations

import copy
import math

import numpy as np
from pydrake.math import RigidTransform

from drake_vs.core.photometric import InvalidMeasurement, PhotometricTask, measure_region
from drake_vs.core.schemes import Pbvs
from drake_vs.core.task import ServoLaw, ServoOutput, Task

COARSE, FINE = 0, 1
#: in the fine stage the estimator runs again when the image error exceeds this times its value
#: at the switch (a margin over image noise, which moves the error about its floor)
RMS_GROWTH = 1.25


class CoarseToFineTask(Task):
    """``fine`` (a :class:`PhotometricTask`) near the goal, PBVS with ``coarse_law`` on
    ``estimator``'s X_C_Cd far from it; see the module docstring."""

    optional_inputs = ("depth_image",)
    extra_diagnostics = ("image_error_rms", "panel_coverage", "inference_ms", "stage", "inliers",
                         "estimate_mm", "estimate_deg")

    def __init__(self, fine: PhotometricTask, estimator, coarse_law: ServoLaw, *, switch_m: float = 0.01,
                 switch_rad: float = math.radians(1.0), back_factor: float = 3.0):
        if not (math.isfinite(switch_m) and switch_m > 0 and math.isfinite(switch_rad) and switch_rad > 0):
            raise ValueError(f"the switch thresholds must be positive, got {switch_m} m, {switch_rad} rad")
        if not (math.isfinite(back_factor) and back_factor > 1):
            raise ValueError(f"back_factor must exceed 1 (hysteresis), got {back_factor}")
        self.fine, self.estimator, self.coarse_law = fine, estimator, coarse_law
        self.law, self.feature = fine.law, fine.feature
        self.inputs, self.depth = fine.inputs, fine.depth
        self.switch_m, self.switch_rad, self.back_factor = float(switch_m), float(switch_rad), float(back_factor)
        self.pbvs = Pbvs(desired_pose=RigidTransform(), form="cdtc", law=coarse_law)
        self.s_star, self.size = fine.s_star, fine.size
        self.stage = COARSE
        self._rms_at_switch = math.inf

    def fresh(self) -> "CoarseToFineTask":
        """A copy in the coarse stage (the stage is a run's state: one task per run)."""
        task = copy.copy(self)
        task.stage, task._rms_at_switch = COARSE, math.inf
        return task

    def _estimate(self, region, details: dict):
        """X_C_Cd, or None when the estimator refuses the image (its counts in ``details``)."""
        try:
            X_C_Cd, seconds = self.estimator.estimate(region.reshape(self.feature.shape))
        except ValueError as ex:
            details["inliers"] = float((getattr(ex, "details", None) or {}).get("inliers", math.nan))
            return None
        details["inference_ms"] = 1e3 * seconds
        details["inliers"] = float(getattr(self.estimator, "last", {}).get("inliers", math.nan))
        distance = float(np.linalg.norm(X_C_Cd.translation()))
        angle = float(X_C_Cd.rotation().ToAngleAxis().angle())
        details["estimate_mm"], details["estimate_deg"] = 1e3 * distance, math.degrees(angle)
        return X_C_Cd, distance, angle

    def compute(self, xy=None, Z=None, X_CO=None, *, t: float = 0.0, t0: float = 0.0,
                e1_initial=None, de_dt=None, image=None, depth_image=None, **_) -> ServoOutput:
        # the coarse stage needs no share of the region on the panel (keypoints match in part of
        # it): the coverage is logged here and checked by the fine task's measurement only
        region, details = measure_region(self.feature, self.fine._region_star, image, None)
        if depth_image is not None:
            details["panel_coverage"] = float(np.isfinite(self.feature.crop(depth_image)).mean())
        details.update(inference_ms=0.0, inliers=math.nan, estimate_mm=math.nan, estimate_deg=math.nan)
        rms = details["image_error_rms"]
        estimate = None
        if self.stage == COARSE or rms > RMS_GROWTH * self._rms_at_switch:
            estimate = self._estimate(region, details)
        if estimate is not None:
            _, distance, angle = estimate
            if self.stage == COARSE and distance < self.switch_m and angle < self.switch_rad:
                self.stage, self._rms_at_switch = FINE, rms
            elif self.stage == FINE and (distance > self.back_factor * self.switch_m
                                         or angle > self.back_factor * self.switch_rad):
                self.stage, self._rms_at_switch = COARSE, math.inf
        details["stage"] = float(self.stage)
        if self.stage == FINE:
            try:
                out = self.fine.compute(t=t, t0=t0, e1_initial=e1_initial, image=image, depth_image=depth_image)
            except InvalidMeasurement as ex:
                raise InvalidMeasurement(str(ex), {**details, **ex.details}) from None
        elif estimate is None:
            raise InvalidMeasurement("the coarse stage has no pose estimate this step (too few keypoint "
                                     "inliers)", details)
        else:
            terms = self.pbvs.terms(X_CO=estimate[0])
            out = self.coarse_law._step(*terms, t, t0, e1_initial, de_dt)
            # the error the run is judged on is the fine task's in both stages (its norm is
            # the log's error_norm: one measure from start to end)
            out.error = self.fine._reduce(region) - self.s_star
        out.details = {**(out.details or {}), **details}
        return out


__all__ = ["CoarseToFineTask", "COARSE", "FINE", "RMS_GROWTH"]
