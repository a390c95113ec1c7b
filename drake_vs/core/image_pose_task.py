"""PBVS on a pose measured from the grey image by an estimator (a learned pose regressor,
:class:`drake_vs.perception.learned_pose.LearnedPose`), as a task of the one law.

Each step: the region of the grey image (:func:`drake_vs.core.photometric.measure_region`:
the same checks and ``image_error_rms`` / ``panel_coverage`` as the photometric task), the
estimator's X_C_Cd (the desired camera in the current one) and the time it took, then the
existing :class:`~drake_vs.core.schemes.Pbvs` task on X_CO = X_C_Cd (the "object" is the
desired camera frame, so X_CdO = I): cdtc gives s = (cd t c, theta u of cdRc), s* = 0.
``details``: ``image_error_rms``, ``panel_coverage`` (with a depth image), ``inference_ms``
(the estimator's time, ms) and PBVS's ``theta`` (rad).
"""
from __future__ import annotations

import numpy as np
from pydrake.math import RigidTransform

from drake_vs.core.features.luminance import Luminance
from drake_vs.core.photometric import measure_region
from drake_vs.core.schemes import Pbvs
from drake_vs.core.task import ServoLaw, Task, TaskTerms


class ImagePoseTask(Task):
    """PBVS (``form`` cdtc or cto) on ``estimator.estimate(region) -> (X_C_Cd, seconds)``."""

    inputs = ("image",)
    optional_inputs = ("depth_image",)
    extra_diagnostics = ("image_error_rms", "panel_coverage", "inference_ms")

    def __init__(self, feature: Luminance, desired_image: np.ndarray, estimator, law: ServoLaw, *,
                 form: str = "cdtc"):
        self.feature, self.estimator, self.law = feature, estimator, law
        self.pbvs = Pbvs(desired_pose=RigidTransform(), form=form, law=law)
        self._region_star = feature.value(desired_image)
        self._region_star.setflags(write=False)
        self.s_star, self.L_star = self.pbvs.s_star, self.pbvs.L_star
        self.size = 6

    def terms(self, *, image=None, depth_image=None, **_) -> TaskTerms:
        region, details = measure_region(self.feature, self._region_star, image, depth_image)
        X_C_Cd, seconds = self.estimator.estimate(region.reshape(self.feature.shape))
        details["inference_ms"] = 1e3 * seconds
        terms = self.pbvs.terms(X_CO=X_C_Cd)
        return terms._replace(details={**details, "theta": terms.details["theta"]})


__all__ = ["ImagePoseTask"]
