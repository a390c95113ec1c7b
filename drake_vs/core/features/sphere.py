"""The image of a sphere: an ellipse, s = (xg, yg, n20, n11, n02) (normalised coordinates).

A sphere of centre c (camera frame, from the target frame through X_CO) and radius R (m),
wholly in front of the camera, is seen as its limb, a circle on the plane P . c = |c|^2 - R^2;
its image is that circle's ellipse (the same s as
:class:`~drake_vs.core.features.ellipse.ImageEllipse`).  L is the ellipse's for the limb frozen
at the current pose, i.e. Chaumette's (2004) region rows on the plane
(A, B, C) = c / (|c|^2 - R^2).  The five rows have rank 3 (the image is invariant to rotations
about the centre): a 6-DOF task adds theta u or marks on the sphere.

Measured on images (``measure: image``): a black ball standing over target.plate on the camera's
side, rendered in the scenes, measured as a dark region; with ``measure: pose`` it is evaluated
at the pose estimate and nothing is rendered.

Theory: docs/theory/points_lines_ellipses.md
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np
from pydrake.math import RigidTransform

from drake_vs.core.features.base import Feature
from drake_vs.core.features.config import FEATURES, FeatureConfig, PrintedShape, bounded, vector3
from drake_vs.core.features.ellipse import ImageEllipse, circle_image_conic, ellipse_from_conic

_IDENTITY = RigidTransform()


def sphere_limb(c_C, R: float) -> tuple[np.ndarray, np.ndarray, float]:
    """(centre (3,), unit normal (3,), radius) of the limb (occluding contour) of the sphere
    of centre ``c_C`` (camera frame) and radius ``R``, seen from the camera centre; raises
    unless the sphere is wholly in front of the camera (c_z > R)."""
    c = np.asarray(c_C, dtype=float).reshape(3)
    if not c[2] > R:
        raise ValueError("the sphere is not entirely in front of the camera")
    c2 = float(c @ c)
    k = 1.0 - R * R / c2
    return c * k, c / math.sqrt(c2), R * math.sqrt(k)


def sphere_plane(c_C, R: float) -> tuple[float, float, float]:
    """(A, B, C) = c / (|c|^2 - R^2): the limb's plane, 1/Z = A x + B y + C."""
    c = np.asarray(c_C, dtype=float).reshape(3)
    A, B, C = c / (float(c @ c) - R * R)
    return float(A), float(B), float(C)


class ImageSphere(Feature):
    """The image of a sphere of radius ``radius`` (m) centred at ``center_O`` (target frame
    O): s = (xg, yg, n20, n11, n02) (module docstring)."""

    name = "sphere"
    size = 5
    row_names = ("xg", "yg", "n20", "n11", "n02")

    def __init__(self, center_O, radius: float):
        self.center_O = np.asarray(center_O, dtype=float).reshape(3)
        if not np.all(np.isfinite(self.center_O)):
            raise ValueError("the sphere needs a finite centre")
        if not (radius > 0 and math.isfinite(radius)):
            raise ValueError(f"the sphere's radius must be positive, got {radius}")
        self.radius = float(radius)

    def center_C(self, X_CO: RigidTransform) -> np.ndarray:
        return X_CO.multiply(self.center_O)

    def limb(self, X_CO: RigidTransform) -> ImageEllipse:
        """The limb at X_CO as a circle given in the camera frame (seen at the identity)."""
        centre, normal, r = sphere_limb(self.center_C(X_CO), self.radius)
        return ImageEllipse(centre, normal, r)

    def ellipse(self, X_CO: RigidTransform) -> tuple[np.ndarray, np.ndarray]:
        """(centre (2,), S (2, 2)) of the image ellipse, normalised coordinates."""
        centre, normal, r = sphere_limb(self.center_C(X_CO), self.radius)
        return ellipse_from_conic(circle_image_conic(centre, normal, r))

    def plane(self, X_CO: RigidTransform) -> tuple[float, float, float]:
        """(A, B, C) of the limb's plane at X_CO."""
        return sphere_plane(self.center_C(X_CO), self.radius)

    def measure(self, X_CO):
        p0, S = self.ellipse(X_CO)
        return np.array([p0[0], p0[1], S[0, 0] / 4.0, S[0, 1] / 4.0, S[1, 1] / 4.0])

    def interaction_matrix(self, s, X_CO):
        # the limb frozen at X_CO: a fixed circle on the plane c / (|c|^2 - R^2) (docstring)
        return self.limb(X_CO).interaction_matrix(s, _IDENTITY)


# --- the scenario block (servo.scheme: !Features {features: [...]}) ----------------------------


@FEATURES.register
@dataclasses.dataclass
class Sphere(FeatureConfig):
    """The image of a sphere of the target: centre ``center`` (m, in O) and ``radius`` (m);
    5 rows (xg, yg, n20, n11, n02) of rank 3 (add ``!ThetaU`` or two marks' ``!Points``
    for 6 DOF).  Evaluated at the pose estimate (``measure: pose``), or measured on the
    images (``measure: image``) as a black ball over target.plate, on the camera's side
    (|z| of its centre at least its radius)."""
    printed = True
    center: list[float] = bounded(None, -100.0, 100.0, factory=lambda: [0.0, 0.0, 0.0])
    radius: float = bounded(0.1, 0.0, 100.0, low_open=True)

    def build(self, ctx):
        return [ImageSphere(self.center, self.radius)]

    def check(self, key, ctx):
        vector3(self.center, f"{key}.center")

    def printed_shape(self, key):
        c, r = self.center, float(self.radius)
        if not abs(c[2]) >= r:
            raise ValueError(f"{key}.center: measured on the image the sphere is a ball standing over "
                             f"target.plate, on the camera's side: |z| of its centre ({c[2]:g} m) must be at "
                             f"least its radius ({r:g} m)")
        return PrintedShape(center=(float(c[0]), float(c[1])), radius=r, height=float(c[2]))


__all__ = ["ImageSphere", "sphere_limb", "sphere_plane", "Sphere"]
