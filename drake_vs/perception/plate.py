"""A printed plate for region features: dark shapes (polygons, discs) on a white rectangle, as a
textured quad Drake renders (the route of :mod:`drake_vs.perception.tag`: PNG + OBJ/MTL with
``map_Kd`` + an SDFormat wrapper, generated deterministically into a cache folder, nothing
downloaded).

Geometry: everything in the target frame O of the tag (origin at the tag's centre, x right,
y up, z out of the face), in the plane z = 0: the plate is the rectangle ``size`` (w, h) m
centred at ``center`` (x, y); each polygon is a list of (x, y[, 0]) vertices and each disc a
(center (x, y[, 0]), radius) in O.  The quad faces +z like the tag.

Texture: ``texels_per_m`` texels per metre (1000: 1 mm a texel, about 1.5 px at 0.4 m for
the 600 px camera, magnified, as the tag's texture is), drawn by area sampling (each shape
filled on an 8x supersampled grid, reduced with ``cv2.resize`` INTER_AREA), so the texels on
a boundary carry its sub-texel position as grey levels; the shapes are ``dark`` on ``bright``
grey levels.
"""
from __future__ import annotations

import dataclasses
import hashlib
import os

import cv2
import numpy as np

from drake_vs.perception.tag import DEFAULT_CACHE_DIR, _fmt, _write_atomic

SUPERSAMPLE = 8


@dataclasses.dataclass(frozen=True)
class PlateFiles:
    png: str
    mtl: str
    obj: str
    sdf: str


def _xy(points) -> np.ndarray:
    p = np.asarray(points, dtype=float)
    if p.ndim != 2 or p.shape[1] not in (2, 3) or p.shape[0] < 3:
        raise ValueError(f"a polygon needs (n >= 3, 2 or 3) vertices, got shape {p.shape}")
    if p.shape[1] == 3 and np.any(np.abs(p[:, 2]) > 1e-9):
        raise ValueError("the plate's shapes lie in the plane z = 0 of O")
    return p[:, :2]


def _inset(P: np.ndarray, d: float) -> np.ndarray:
    """A simple polygon (n, 2) with every edge moved inward by ``d`` (adjacent offset lines
    intersected: exact for any simple polygon while d is small against its edges)."""
    x, y = P[:, 0], P[:, 1]
    sign = np.sign(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))     # orientation
    lines = []
    for a, b in zip(P, np.roll(P, -1, axis=0)):
        t = (b - a) / np.linalg.norm(b - a)
        n = sign * np.array([-t[1], t[0]])          # inward for either orientation
        lines.append((n, n @ a + d))
    return np.array([np.linalg.solve([lines[k - 1][0], lines[k][0]], [lines[k - 1][1], lines[k][1]])
                     for k in range(len(P))])


def plate_image(size, center, polygons=(), discs=(), *, texels_per_m: float = 1000.0,
                dark: int = 25, bright: int = 255) -> np.ndarray:
    """The plate's texture (H, W) uint8, row 0 at the top (+y of O), column 0 at the left."""
    w, h = (float(v) for v in size)
    cx, cy = (float(v) for v in center[:2])
    W, H = int(round(w * texels_per_m)), int(round(h * texels_per_m))
    k = SUPERSAMPLE
    fine = np.full((H * k, W * k), bright, np.uint8)

    def to_fine(p):           # O (x, y) -> fine texel coordinates (centres at integers)
        u = (p[:, 0] - (cx - w / 2)) / w * W
        v = ((cy + h / 2) - p[:, 1]) / h * H
        return np.column_stack([k * u - 0.5, k * v - 0.5])

    shapes = [_xy(P) for P in polygons]
    for c, r in discs:
        t = np.linspace(0.0, 2 * np.pi, 1440, endpoint=False)
        c = np.asarray(c, dtype=float)[:2]
        shapes.append(c + float(r) * np.column_stack([np.cos(t), np.sin(t)]))
    for P in shapes:
        # LINE_8 fills the fine pixels whose centres lie up to the rounded edge: the polygon
        # grows by half a fine pixel, hence the inset
        cv2.fillPoly(fine, [np.round(_inset(to_fine(P), 0.5) * 256).astype(np.int32)], int(dark),
                     lineType=cv2.LINE_8, shift=8)
    return cv2.resize(fine, (W, H), interpolation=cv2.INTER_AREA)


def write_plate_model(size, center, polygons=(), discs=(), out_dir: str | None = None, *,
                      texels_per_m: float = 1000.0) -> PlateFiles:
    """Generate the plate's PNG, OBJ/MTL quad and SDF (module docstring); deterministic (the
    file names hash the arguments), existing identical files are left untouched."""
    w, h = (float(v) for v in size)
    if not (w > 0 and h > 0):
        raise ValueError(f"the plate's size must be positive, got {size}")
    cx, cy = (float(v) for v in center[:2])
    key = repr((round(w, 9), round(h, 9), round(cx, 9), round(cy, 9),
                [np.round(_xy(P), 9).tolist() for P in polygons],
                [(np.round(np.asarray(c, float)[:2], 9).tolist(), round(float(r), 9)) for c, r in discs],
                float(texels_per_m)))
    stem = "plate_" + hashlib.sha1(key.encode()).hexdigest()[:16]
    out_dir = os.path.abspath(out_dir or DEFAULT_CACHE_DIR)
    os.makedirs(out_dir, exist_ok=True)
    paths = PlateFiles(*(os.path.join(out_dir, stem + ext) for ext in (".png", ".mtl", ".obj", ".sdf")))
    img = plate_image(size, center, polygons, discs, texels_per_m=texels_per_m)
    ok, png = cv2.imencode(".png", cv2.cvtColor(img, cv2.COLOR_GRAY2BGR), [cv2.IMWRITE_PNG_COMPRESSION, 9])
    if not ok:
        raise RuntimeError("PNG encoding of the plate texture failed")
    _write_atomic(paths.png, png.tobytes())
    _write_atomic(paths.mtl, ("newmtl plate\nKa 1 1 1\nKd 1 1 1\nKs 0 0 0\nNs 1\nd 1\nillum 1\n"
                              f"map_Kd {os.path.basename(paths.png)}\n").encode())
    x0, x1, y0, y1 = cx - w / 2, cx + w / 2, cy - h / 2, cy + h / 2
    obj = (f"# plate {_fmt(w)} x {_fmt(h)} m at ({_fmt(cx)}, {_fmt(cy)}) in the tag frame O\n"
           f"mtllib {os.path.basename(paths.mtl)}\n"
           f"v {_fmt(x0)} {_fmt(y0)} 0\nv {_fmt(x1)} {_fmt(y0)} 0\n"
           f"v {_fmt(x1)} {_fmt(y1)} 0\nv {_fmt(x0)} {_fmt(y1)} 0\n"
           "vt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\nvn 0 0 1\nusemtl plate\n"
           "f 1/1/1 2/2/1 3/3/1\nf 1/1/1 3/3/1 4/4/1\n")
    _write_atomic(paths.obj, obj.encode())
    sdf = f"""<?xml version="1.0"?>
<sdf version="1.9">
  <model name="{stem}">
    <link name="plate">
      <visual name="face">
        <geometry><mesh><uri>{os.path.basename(paths.obj)}</uri></mesh></geometry>
      </visual>
    </link>
  </model>
</sdf>
"""
    _write_atomic(paths.sdf, sdf.encode())
    return paths


__all__ = ["PlateFiles", "plate_image", "write_plate_model"]
