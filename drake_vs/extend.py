"""What a plugin uses to add a method to drake-vs from its own package (docs: "Extending").

A feature is a :class:`Feature` (its value and interaction matrix, math only) and a
:class:`FeatureConfig` dataclass (its scenario block: keys, defaults, ranges with
:func:`bounded`, and the builder), registered in :data:`FEATURES`; the distribution
declares the module in the ``drake_vs.features`` entry-point group.  Check the interaction
matrix with :func:`finite_difference_interaction_matrix`, as drake-vs checks its own.
"""
from drake_vs.core.features.base import Feature, finite_difference_interaction_matrix, wrap_angle
from drake_vs.core.features.config import FeatureConfig, FeatureContext, PrintedShape
from drake_vs.core.registry import (DEPTHS, FEATURES, GAINS, INVERSES, SCHEMES, ExtensionPoint, PluginError,
                                    Range, bounded)

__all__ = ["Feature", "FeatureConfig", "FeatureContext", "PrintedShape", "finite_difference_interaction_matrix",
           "wrap_angle", "FEATURES", "SCHEMES", "GAINS", "INVERSES", "DEPTHS", "ExtensionPoint", "PluginError",
           "Range", "bounded"]
