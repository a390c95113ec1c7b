"""Camera poses for calibrating a camera on a planar board: seeded, covering the image and a
tilt range.

Frames: the board frame O is :mod:`drake_vs.perception.texture`'s panel frame (origin at
the board's centre, x right, y down, z into the board; the printed face is seen from
z < 0).  The camera frame C is X right, Y down, Z forward.  A view is the camera pose in
the board frame, ``X_OC`` (R_OC, p_OC): a camera with R_OC = I at p_OC = (0, 0, -d) sees the
board upright, head-on, at distance d.

Each view is built from four draws (one per view; tilts and image positions stratified so
that N views spread evenly, the rest uniform):

* ``tilt``: the angle (deg) between the optical axis and the board's normal, stratified over
  ``tilt_range_deg`` (Latin hypercube); the tilt axis is an in-plane direction at a uniform
  azimuth; R_OC = Rot(axis, tilt) Rz(roll), roll uniform in +-``roll_deg``;
* ``target``: the pixel where the board's centre appears, one cell per view of a grid over
  the image (shuffled), uniform inside its cell -- boards near the border put corners in the
  image's corners, where the distortion is largest; a cell that gives no acceptable view in
  half of ``max_tries`` draws (a corner cell of a fine grid: the board's centre there leaves
  most of the board outside the image) is given up for a target anywhere in the image;
* ``fill``: the board's apparent width as a fraction of the image width, uniform in
  ``fill_range``; the distance along the ray through ``target`` follows from it;
* the view is kept when at least ``min_visible`` of the board's corners project into the image
  (``margin`` px inside) and no two of them are closer than ``min_spacing_px`` (a far or
  grazing board has squares too small to refine its corners), else redrawn (same stratum).

Only numpy and the camera model (:func:`drake_vs.core.camera.project_points`, with its lens).
"""
from __future__ import annotations

import dataclasses
import math

import cv2
import numpy as np

from drake_vs.core.camera import CameraIntrinsics, project_points


@dataclasses.dataclass(frozen=True)
class CalibrationView:
    """One camera pose: ``R_OC`` (3, 3), ``p_OC`` (3,) m, and how it was drawn: ``tilt_deg``,
    ``roll_deg``, ``azimuth_deg`` (of the tilt axis in the board plane), the board centre's
    ``target_px`` (u, v) and ``distance`` (m, camera to board centre)."""
    R_OC: np.ndarray
    p_OC: np.ndarray
    tilt_deg: float
    roll_deg: float
    azimuth_deg: float
    target_px: tuple
    distance: float

    @property
    def X_OC(self) -> np.ndarray:
        """4x4 homogeneous pose of the camera in the board frame."""
        X = np.eye(4)
        X[:3, :3], X[:3, 3] = self.R_OC, self.p_OC
        return X

    def points_C(self, p_O) -> np.ndarray:
        """Board points ``p_O`` (n, 3) expressed in the camera frame."""
        return (np.asarray(p_O, float) - self.p_OC) @ self.R_OC


def _axis_angle(axis, angle: float) -> np.ndarray:
    return cv2.Rodrigues(np.asarray(axis, float) * angle)[0]


def _rot_z(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _min_spacing(uv: np.ndarray) -> float:
    """Smallest distance (px) between two of the points ``uv`` (n, 2)."""
    if len(uv) < 2:
        return 0.0
    d = np.linalg.norm(uv[:, None, :] - uv[None, :, :], axis=-1)
    np.fill_diagonal(d, np.inf)
    return float(d.min())


def grid_shape(n: int, aspect: float) -> tuple[int, int]:
    """(columns, rows) of the smallest grid with at least ``n`` cells, cells near square for an
    image of width/height ``aspect``."""
    cols = max(1, int(round(math.sqrt(n * aspect))))
    rows = max(1, math.ceil(n / cols))
    return cols, rows


def make_views(camera: CameraIntrinsics, board_points_O, board_width: float, n: int = 25, seed: int = 0, *,
               tilt_range_deg=(5.0, 55.0), roll_deg: float = 30.0, fill_range=(0.55, 0.95),
               min_visible: float = 0.5, margin: float = 8.0, min_spacing_px: float = 20.0,
               max_tries: int = 200) -> list[CalibrationView]:
    """``n`` views of the board whose corners are ``board_points_O`` (k, 3) and whose width is
    ``board_width`` (m) by ``camera`` (see the module docstring).  ValueError when a stratum
    finds no acceptable view in ``max_tries`` draws."""
    if n < 1:
        raise ValueError(f"the number of views must be at least 1, got {n}")
    lo, hi = (float(t) for t in tilt_range_deg)
    if not 0 <= lo <= hi < 80:
        raise ValueError(f"the tilt range must lie in [0, 80) deg, got {tilt_range_deg}")
    pts = np.asarray(board_points_O, float).reshape(-1, 3)
    rng = np.random.default_rng(seed)
    tilts = lo + (hi - lo) * (rng.permutation(n) + rng.uniform(size=n)) / n
    cols, rows = grid_shape(n, camera.width / camera.height)
    cells = rng.permutation(cols * rows)[:n]
    pin = camera.pinhole()
    views = []
    for i in range(n):
        ci, ri = divmod(int(cells[i]), rows)
        for attempt in range(max_tries):
            if attempt < max_tries // 2:                       # inside the view's grid cell
                target = ((ci + rng.uniform()) / cols * camera.width - 0.5,
                          (ri + rng.uniform()) / rows * camera.height - 0.5)
            else:                                              # the cell cannot hold the board: anywhere
                target = (rng.uniform() * camera.width - 0.5, rng.uniform() * camera.height - 0.5)
            az, roll = rng.uniform(0.0, 2 * math.pi), math.radians(rng.uniform(-roll_deg, roll_deg))
            fill = rng.uniform(*fill_range)
            tilt = math.radians(tilts[i])
            R_OC = _axis_angle([math.cos(az), math.sin(az), 0.0], tilt) @ _rot_z(roll)
            xy = camera.normalize(np.array(target))
            ray_C = np.array([xy[0], xy[1], 1.0])
            ray_C /= np.linalg.norm(ray_C)
            distance = camera.fx * board_width / (fill * camera.width)
            p_OC = -distance * (R_OC @ ray_C)                  # the board centre on the ray
            view = CalibrationView(R_OC, p_OC, float(tilts[i]), math.degrees(roll), math.degrees(az),
                                   (float(target[0]), float(target[1])), float(distance))
            if p_OC[2] >= 0:                                   # behind the board
                continue
            p_C = view.points_C(pts)
            proj = project_points(camera, p_C)
            # the lens model holds inside the rays the image sees: count those, pinhole-checked
            near = pin.in_image(project_points(pin, p_C).uv, margin=-0.25 * camera.width)
            inside = proj.in_front & near & camera.in_image(proj.uv, margin)
            if inside.mean() >= min_visible and _min_spacing(proj.uv[inside]) >= min_spacing_px:
                views.append(view)
                break
        else:
            raise ValueError(f"no view of the board in stratum {i} after {max_tries} draws "
                             f"(board too large or small for the image?)")
    return views


def coverage(camera: CameraIntrinsics, image_points, cells=(3, 3)) -> np.ndarray:
    """(rows, cols) counts of ``image_points`` (n, 2) px in a grid of ``cells`` (cols, rows)
    over the image: a calibration wants none empty."""
    uv = np.asarray(image_points, float).reshape(-1, 2)
    cx, cy = cells
    col = np.clip(((uv[:, 0] + 0.5) / camera.width * cx).astype(int), 0, cx - 1)
    row = np.clip(((uv[:, 1] + 0.5) / camera.height * cy).astype(int), 0, cy - 1)
    out = np.zeros((cy, cx), int)
    np.add.at(out, (row, col), 1)
    return out


__all__ = ["CalibrationView", "make_views", "grid_shape", "coverage"]
