"""Polar coordinates of image points as a drake-vs feature: ``!PolarPoint {point: [x, y, z]}``.

An image point x = (x, y) (normalised) in polar coordinates about the principal point,
rho = sqrt(x^2 + y^2), theta = atan2(y, x) (Iwatsuki & Okiyama, "A new formulation of
visual servoing based on cylindrical coordinate system", IEEE T-RO 21(2), 2005; ViSP's
vpFeaturePointPolar).  With c = cos theta, s = sin theta and the point's depth Z, from
rho' = c x' + s y' and theta' = (c y' - s x') / rho and the point's rows L_x, L_y:

    L_rho   = [ -c/Z,      -s/Z,      rho/Z,  (1 + rho^2) s,  -(1 + rho^2) c,   0 ]
    L_theta = [  s/(rho Z), -c/(rho Z), 0,     c/rho,          s/rho,           -1 ]

theta is undefined at rho = 0 (the principal point): the feature refuses a point seen
there.  The error of theta is wrapped to (-pi, pi].
"""
import dataclasses

import numpy as np

from drake_vs.extend import FEATURES, Feature, FeatureConfig, bounded, wrap_angle

#: below this rho (normalised) theta is numerically undefined
MIN_RHO = 1e-6


class PolarPointFeature(Feature):
    """The polar coordinates (rho, theta) of the image of the target point ``p_O`` (3,) m in O."""

    name = "polar_point"
    size = 2

    def __init__(self, p_O):
        self.p_O = np.asarray(p_O, dtype=float).reshape(3)
        if not np.all(np.isfinite(self.p_O)):
            raise ValueError(f"the point must be finite, got {self.p_O.tolist()}")

    def _in_camera(self, X_CO):
        p = X_CO.multiply(self.p_O)
        if not p[2] > 0:
            raise ValueError("the point is behind the camera")
        return p

    def measure(self, X_CO):
        p = self._in_camera(X_CO)
        x, y = p[0] / p[2], p[1] / p[2]
        rho = float(np.hypot(x, y))
        if rho < MIN_RHO:
            raise ValueError("the point is seen at the principal point, where theta is undefined")
        return np.array([rho, float(np.arctan2(y, x))])

    def interaction_matrix(self, s, X_CO):
        rho, theta = float(s[0]), float(s[1])
        Z = self._in_camera(X_CO)[2]
        c, si = np.cos(theta), np.sin(theta)
        r2 = 1.0 + rho * rho
        return np.array([[-c / Z, -si / Z, rho / Z, r2 * si, -r2 * c, 0.0],
                         [si / (rho * Z), -c / (rho * Z), 0.0, c / rho, si / rho, -1.0]])

    def error(self, s, s_star):
        e = np.asarray(s, dtype=float) - np.asarray(s_star, dtype=float)
        e[..., 1] = wrap_angle(e[..., 1])
        return e


@FEATURES.register
@dataclasses.dataclass
class PolarPoint(FeatureConfig):
    """The polar coordinates (rho, theta) of the image of ``point`` (m, in the target frame
    O): 2 rows."""
    point: list[float] = bounded(None, -100.0, 100.0, factory=lambda: [0.0, 0.0, 0.0])

    def build(self, ctx):
        return [PolarPointFeature(self.point)]

    def check(self, key, ctx):
        if len(self.point) != 3:
            raise ValueError(f"{key}.point: a 3-vector (m, in O)")


__all__ = ["PolarPointFeature", "PolarPoint"]
