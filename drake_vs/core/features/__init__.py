"""Visual features: a value and its interaction matrix L (ds/dt = L v, v the camera twist)."""
from drake_vs.core.features.point import point_interaction_matrix, point_interaction_matrix_pixels

__all__ = ["point_interaction_matrix", "point_interaction_matrix_pixels"]
