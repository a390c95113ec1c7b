"""Image point feature s = (x, y), normalised coordinates, at depth Z (m).

    ds/dt = L(x, y, Z) v,   v = (vx, vy, vz, wx, wy, wz) the camera twist in the camera frame

    L = [ -1/Z   0    x/Z   x*y     -(1+x^2)   y ]
        [  0   -1/Z   y/Z   1+y^2   -x*y      -x ]

In pixels (u = fx x + cx, v = fy y + cy) the rows are scaled by fx and fy.
n points stack into s = (x1, y1, x2, y2, ...) and a (2n, 6) matrix.

Theory: docs/theory/conventions.md
"""
from __future__ import annotations

import numpy as np


_SMALL_N = 32  # below this many points a pure-Python build beats numpy's per-call overhead
_FLOAT = np.dtype(float)


def point_interaction_matrix(xy, Z, fx: float = 1.0, fy: float = 1.0) -> np.ndarray:
    """Stacked interaction matrix (2n, 6) of n points, rows scaled by (fx, fy).

    ``xy``: (n, 2) normalised coordinates; ``Z``: (n,) depths in m (or a scalar).
    With the default fx = fy = 1 this is the matrix of normalised coordinates.
    Works batched too: ``xy`` (..., n, 2), ``Z`` (..., n) -> (..., 2n, 6).
    """
    if type(xy) is not np.ndarray or xy.dtype is not _FLOAT:
        xy = np.asarray(xy, dtype=float)
    if xy.ndim == 2 and xy.shape[0] <= _SMALL_N:
        n = xy.shape[0]
        Zs = Z.tolist() if type(Z) is np.ndarray and Z.ndim == 1 else None
        if Zs is None or len(Zs) != n:
            Zs = np.broadcast_to(np.asarray(Z, dtype=float), (n,)).tolist()
        rows = []
        ext = rows.extend
        if fx == 1.0 and fy == 1.0:
            for (x, y), z in zip(xy.tolist(), Zs):
                iz = 1.0 / z
                xy_ = x * y
                ext((-iz, 0.0, x * iz, xy_, -(1.0 + x * x), y,
                     0.0, -iz, y * iz, 1.0 + y * y, -xy_, -x))
        else:
            for (x, y), z in zip(xy.tolist(), Zs):
                iz = 1.0 / z
                xy_ = x * y
                ext((-fx * iz, 0.0, fx * x * iz, fx * xy_, -fx * (1.0 + x * x), fx * y,
                     0.0, -fy * iz, fy * y * iz, fy * (1.0 + y * y), -fy * xy_, -fy * x))
        return np.fromiter(rows, float, 12 * n).reshape(2 * n, 6)
    x = xy[..., 0]
    y = xy[..., 1]
    inv_z = 1.0 / np.broadcast_to(np.asarray(Z, dtype=float), x.shape)
    L = np.empty(x.shape + (2, 6))
    xy_ = x * y
    L[..., 0, 0] = -inv_z
    L[..., 0, 1] = 0.0
    L[..., 0, 2] = x * inv_z
    L[..., 0, 3] = xy_
    L[..., 0, 4] = -(1.0 + x * x)
    L[..., 0, 5] = y
    L[..., 1, 0] = 0.0
    L[..., 1, 1] = -inv_z
    L[..., 1, 2] = y * inv_z
    L[..., 1, 3] = 1.0 + y * y
    L[..., 1, 4] = -xy_
    L[..., 1, 5] = -x
    if fx != 1.0:
        L[..., 0, :] *= fx
    if fy != 1.0:
        L[..., 1, :] *= fy
    return L.reshape(x.shape[:-1] + (2 * x.shape[-1], 6))


def point_interaction_matrix_pixels(xy, Z, fx: float, fy: float) -> np.ndarray:
    """Interaction matrix (2n, 6) of n points in pixel units: d(u, v)/dt = L v."""
    return point_interaction_matrix(xy, Z, fx, fy)

