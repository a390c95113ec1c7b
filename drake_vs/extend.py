"""What a plugin uses to add a method to drake-vs from its own package (docs: "Extending").

A feature is a :class:`Feature` (its value and interaction matrix, math only) and a
:class:`FeatureConfig` dataclass (its scenario block: keys, defaults, ranges with
:func:`bounded`, and the builder), registered in :data:`FEATURES`; the distribution
declares the module in the ``drake_vs.features`` entry-point group.  Check the interaction
matrix with :func:`finite_difference_interaction_matrix`, as drake-vs checks its own.

A feature measured on the robot's images (``measure: image``) registers its measurement
with :func:`register_measurement` (a measurement reads the frame's analyses, e.g. the dark
regions, and the pose estimate's prediction); without one it is evaluated at the pose
estimate.  A scheme (``servo.scheme``) is a :class:`SchemeConfig` registered in :data:`SCHEMES`
(group ``drake_vs.schemes``) whose ``make_task(ctx)`` returns the task the one law runs.
A gain (``servo.gain``) is a frozen dataclass registered in :data:`GAINS`, called with
x = ||L+ e||_inf and returning lambda (1/s); group ``drake_vs.gains``.  An inverse
(``servo.inverse``) is an :class:`InverseConfig` registered in :data:`INVERSES` (group
``drake_vs.inverses``); a depth source (``servo.depth``) a :class:`DepthConfig` registered
in :data:`DEPTHS` (group ``drake_vs.depths``).  A scheme refuses what it cannot do in a
scenario in its ``check(key, ctx)`` (:class:`SchemeCheck`).
"""
from drake_vs.core.features.base import Feature, finite_difference_interaction_matrix, wrap_angle
from drake_vs.core.features.config import FeatureConfig, FeatureContext, PrintedShape
from drake_vs.core.linalg import InverseConfig
from drake_vs.core.registry import (DEPTHS, FEATURES, GAINS, INVERSES, SCHEMES, ConfigError, ExtensionPoint,
                                    PluginError, Range, bounded, check_fields)
from drake_vs.core.scheme_blocks import SchemeCheck, SchemeConfig, SchemeContext
from drake_vs.diagrams.servo import DepthConfig
from drake_vs.perception.feature_measurement import Frame, Gates, register_analysis, register_measurement

__all__ = ["Feature", "FeatureConfig", "FeatureContext", "PrintedShape", "finite_difference_interaction_matrix",
           "wrap_angle", "FEATURES", "GAINS", "ExtensionPoint", "PluginError", "Range", "bounded", "check_fields",
           "Frame", "Gates", "register_analysis", "register_measurement", "SCHEMES", "SchemeConfig",
           "SchemeContext", "SchemeCheck", "ConfigError", "INVERSES", "InverseConfig", "DEPTHS", "DepthConfig"]
