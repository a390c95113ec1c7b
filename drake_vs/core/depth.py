"""Depth Z (m) of each point feature, as the interaction matrix uses it.

Policies (one applies to every point):

* ``true``: the measured / true depth of each point (depth sensor, simulator);
* ``constant``: a fixed depth, the desired depth Z* of each point or one user value;
* ``estimated``: on-line least squares of 1/Z from the feature motion under the commanded twist
  over the last ``window`` intervals, propagated to the current sample; without enough
  translation across the rays (below ``min_excitation``) the previous estimate is kept.

Theory: docs/theory/uncalibrated_depth.md
"""
from __future__ import annotations

import dataclasses

import numpy as np


#: Where the depth of each point comes from (see the module doc).
DEPTH_MODES = ("true", "constant", "estimated")


@dataclasses.dataclass(frozen=True)
class DepthPolicy:
    mode: str = "true"
    value: float | None = None          # constant depth (m); None: Z* of each point
    window: int = 3                     # estimated: number of sample intervals
    initial: float | None = None        # estimated: depth before the first estimate; None: Z*
    min_excitation: float = 1e-10       # estimated: see module doc (normalised units^2)

    def __post_init__(self):
        if self.mode not in DEPTH_MODES:
            raise ValueError(f"depth mode must be one of {DEPTH_MODES}, got {self.mode!r}")
        if self.value is not None and not self.value > 0:
            raise ValueError(f"constant depth must be positive, got {self.value}")
        if self.initial is not None and not self.initial > 0:
            raise ValueError(f"initial depth must be positive, got {self.initial}")
        if self.window < 1:
            raise ValueError(f"depth window must be >= 1, got {self.window}")

    @property
    def needs_desired_depth(self) -> bool:
        return ((self.mode == "constant" and self.value is None)
                or (self.mode == "estimated" and self.initial is None))


def estimate_depth(xy_history: np.ndarray, twists: np.ndarray, dt: float,
                   previous: np.ndarray, min_excitation: float = 1e-10) -> np.ndarray:
    """Depth estimate (n,) at the newest sample.

    ``xy_history``: (W+1, n, 2) normalised coordinates, oldest first, newest last;
    ``twists``: (W, 6) twist applied over each interval; ``dt``: sample period (s);
    ``previous``: (n,) estimate kept where the motion does not excite the depth.
    """
    xy_history = np.asarray(xy_history, dtype=float)
    twists = np.asarray(twists, dtype=float)
    mid = 0.5 * (xy_history[1:] + xy_history[:-1])              # (W, n, 2)
    sdot = (xy_history[1:] - xy_history[:-1]) / dt               # (W, n, 2)
    x, y = mid[..., 0], mid[..., 1]
    v = twists[:, None, :3]
    w = twists[:, None, 3:]
    # rotational part of the point interaction matrix times w
    rot_x = x * y * w[..., 0] - (1 + x * x) * w[..., 1] + y * w[..., 2]
    rot_y = (1 + y * y) * w[..., 0] - x * y * w[..., 1] - x * w[..., 2]
    a = np.stack([-v[..., 0] + x * v[..., 2], -v[..., 1] + y * v[..., 2]], axis=-1)   # L_v1 v
    b = sdot - np.stack([rot_x, rot_y], axis=-1)
    aa = np.sum(a * a, axis=(0, 2))
    ab = np.sum(a * b, axis=(0, 2))
    excited = aa * dt * dt > min_excitation
    inv_z = np.where(excited, ab / np.where(excited, aa, 1.0), np.nan)
    ok = excited & (inv_z > 0)
    Z_mid = np.where(ok, 1.0 / np.where(ok, inv_z, 1.0), previous)
    # propagate from the middle of the window to the newest sample
    lag = 0.5 * xy_history.shape[0] * dt - 0.5 * dt
    xn, yn = xy_history[-1, :, 0], xy_history[-1, :, 1]
    vn, wn = twists[-1, :3], twists[-1, 3:]
    Z_dot = -vn[2] - Z_mid * (yn * wn[0] - xn * wn[1])
    Z_new = np.where(ok, Z_mid + lag * Z_dot, previous)
    return np.where(Z_new > 0, Z_new, previous)
