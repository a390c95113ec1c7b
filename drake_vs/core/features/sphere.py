"""The image of a sphere: an ellipse, s = (xg, yg, n20, n11, n02) (normalised coordinates).

What the camera sees.  A sphere of centre c (camera frame, from the target frame through
X_CO) and radius R, wholly in front of the camera (c_z > R, hence |c| > R), is seen as
its limb, the occluding contour: the circle where the rays from the camera centre touch
the sphere.  A ray touching the sphere at P is perpendicular to the radius there,
(P - c) . P = 0, so |P|^2 = |c|^2 - R^2 and the touching points lie on the plane
P . c = |c|^2 - R^2, perpendicular to c.  The limb is therefore the circle of

    normal  c / |c|,   centre  c (1 - R^2 / |c|^2),   radius  R sqrt(1 - R^2 / |c|^2),

and its image, the sphere's image, is the ellipse of that circle:
:func:`~drake_vs.core.features.ellipse.circle_image_conic` and
:func:`~drake_vs.core.features.ellipse.ellipse_from_conic` (the same s as
:class:`~drake_vs.core.features.ellipse.ImageEllipse`: centroid and n_ij = mu_ij / a of the
image region).  Equivalently the cone of rays q = (x, y, 1) touching the sphere is
(q . c)^2 = (|c|^2 - R^2) |q|^2 (the tests check the two conics agree).  A sphere on the
optical axis at depth Z: its image is a circle of half-angle asin(R / Z), i.e. of
normalised radius rho = tan(asin(R / Z)) = R / sqrt(Z^2 - R^2), and a disc of radius rho
has n20 = n02 = rho^2 / 4, n11 = 0, xg = yg = 0.

Interaction matrix.  Unlike the fixed 3-D circle of ``!Ellipse``, the limb is not a set
of fixed points: it slides on the sphere as the camera moves.  To first order the slide
does not move the image contour: a limb point moves within the sphere's tangent plane
there, which contains the viewing ray and so projects onto the contour's tangent line;
only the contour's normal motion changes the region's moments.  The region's moments
thus move as those of the limb held fixed, a planar region on the limb's plane
1/Z = A x + B y + C with

    (A, B, C) = c / (|c|^2 - R^2)

(the plane P . c = |c|^2 - R^2 divided through), and Chaumette's (2004) region rows
apply with that plane (Chaumette 2004, "Image moments: a general and useful set of
features for visual servoing", IEEE T-RO 20(4), whose sphere case uses these A, B, C; the
classical sphere features of Espiau, Chaumette & Rives 1992, "A new approach to visual
servoing in robotics", IEEE T-RA 8(3), follow from the same limb).  L is computed as the
L of :class:`~drake_vs.core.features.ellipse.ImageEllipse` for the limb circle frozen at
the current pose.  Checked by central finite differences of the projected ellipse under
camera twists (``tests/core/features/test_sphere.py``, R = 0.1 m at 0.4 - 1.2 m, 8 random
poses: largest error 8.3e-11 against entries up to 2.4); taking instead the plane of the
sphere's "equator" facing the camera (a fixed disc of radius R at c, (A, B, C) = c / |c|^2)
gives errors of 5.8e-3 to 1.2e-1 at the same poses (of order R^2 / |c|^2 relative), which
the test catches.  The tests also show the slide's first-order nullity directly: finite
differences of the sphere equal those of its limb frozen in the target frame.

Rank.  s depends on c alone (the ellipse gives the cone's axis, hence c / |c|, and its
opening, hence R / |c|), so the five rows have rank 3 (measured: the 4th singular value
is below 1e-16 of the 1st; FeatureTask reports rank 3): the image is invariant to every camera
rotation about the sphere's centre (three directions, of which the turn about the line
through the centre is one).  A 6-DOF task needs a feature of the camera's orientation
about the centre: theta u (``!ThetaU``), or the images of two marks on the sphere not in
line with its centre (``!Points``: one mark gives rank 5, the turn about the line through
the centre and the mark left free; two give 6).

Measured on images (``measure: image``): the sphere is a black ball standing over
target.plate on the camera's side (|z| of its centre at least its radius, so the whole
ball is in front of the plate), rendered in the robot's and the free-flying camera's scenes; its image is the dark
region measured as a printed disc's is (the region's moments, the same s), with the ball's
tessellation as the renderer's.  With ``measure: pose`` it is evaluated at the pose estimate
and nothing of it is rendered.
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
