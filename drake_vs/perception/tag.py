"""AprilTag (tag36h11) markers: texture, Drake model files, corner geometry (placing one in
a scene: :func:`drake_vs.diagrams.scene.add_tag`).

``size`` is always the **marker side** (m): the outer black square, border included, white
quiet zone excluded -- ``cv2.aruco``'s marker length.  A cell is ``size / 8``; the plate adds
``quiet_zone_cells`` (1) white cells on every side.

Tag frame O: origin at the marker's centre on its printed face, +x right and +y up as the tag is
read upright, +z out of the printed face (OpenCV's marker frame); :func:`tag_corners_O` lists the
corners in ``cv2.aruco``'s order (top-left, top-right, bottom-right, bottom-left).  A camera C
(X right, Y down, Z forward) seeing the tag upright and head-on has R_CO = diag(1, -1, -1).

Texture resolution: ``pixels_per_cell`` 8 by default -- RenderEngineVtk's bilinear sampling then
gives each edge a ramp about one texel wide, whose grey levels the corner refinement uses; a much
finer texture is mipmapped to a sharp, aliased edge.  The model is one textured quad in z = 0 of
O (no thickness; mirrored from behind), generated deterministically and written atomically, so
concurrent processes may share one cache folder.

Theory: docs/theory/image_measurement.md
"""
from __future__ import annotations

import argparse
import dataclasses
import os
import tempfile

import cv2
import numpy as np

#: Cells across a tag36h11 marker: 6 data bits + a 1-cell black border on each side.
TAG36H11_CELLS = 8
#: Default folder for generated tag files (override with ``$DRAKE_VS_TAG_CACHE``).
DEFAULT_CACHE_DIR = os.environ.get(
    "DRAKE_VS_TAG_CACHE", os.path.join(tempfile.gettempdir(), "drake_vs_tags"))

_FAMILY = "tag36h11"


def _dictionary():
    return cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_APRILTAG_36h11)


def num_tag_ids() -> int:
    """Number of distinct ids in the tag36h11 family (587)."""
    return int(_dictionary().bytesList.shape[0])


def _check_id(tag_id: int) -> int:
    if int(tag_id) != tag_id or not 0 <= tag_id < num_tag_ids():
        raise ValueError(f"tag36h11 id must be an integer in [0, {num_tag_ids()}), got {tag_id}")
    return int(tag_id)


def tag_image(tag_id: int, pixels_per_cell: int = 8, quiet_zone_cells: int = 1) -> np.ndarray:
    """Grey (uint8) image of tag36h11 ``tag_id``: the marker plus a white quiet zone.

    The image is ``pixels_per_cell * (8 + 2 * quiet_zone_cells)`` pixels square;
    the marker occupies the central ``8 * pixels_per_cell`` pixels, the image is
    upright (row 0 is the top of the tag).  With whole pixels per cell the cell
    edges fall exactly on texel edges, so the image itself is pure black and white
    (see "Texture resolution" in the module docstring for the choice of 8).
    """
    tag_id = _check_id(tag_id)
    if pixels_per_cell < 1 or quiet_zone_cells < 0:
        raise ValueError("pixels_per_cell must be >= 1 and quiet_zone_cells >= 0")
    marker = cv2.aruco.generateImageMarker(_dictionary(), tag_id, TAG36H11_CELLS * pixels_per_cell, 1)
    q = quiet_zone_cells * pixels_per_cell
    return cv2.copyMakeBorder(marker, q, q, q, q, cv2.BORDER_CONSTANT, value=255)


def tag_corners_O(size: float) -> np.ndarray:
    """(4, 3) corners of the marker (outer black square of side ``size``, m) in frame O.

    Order = ``cv2.aruco``'s: top-left, top-right, bottom-right, bottom-left of the
    upright tag, i.e. (-s/2, s/2), (s/2, s/2), (s/2, -s/2), (-s/2, -s/2), z = 0.
    """
    if not size > 0:
        raise ValueError(f"tag size must be positive, got {size}")
    h = 0.5 * float(size)
    return np.array([[-h, h, 0.0], [h, h, 0.0], [h, -h, 0.0], [-h, -h, 0.0]])


def plate_side(size: float, quiet_zone_cells: int = 1) -> float:
    """Side (m) of the whole plate: the marker plus its quiet zone."""
    return float(size) * (TAG36H11_CELLS + 2 * quiet_zone_cells) / TAG36H11_CELLS


@dataclasses.dataclass(frozen=True)
class TagFiles:
    """Paths of one generated tag model (all in one folder)."""

    png: str
    mtl: str
    obj: str
    sdf: str
    size: float              # marker side, m
    plate_side: float        # marker + quiet zone, m
    tag_id: int


def _write_atomic(path: str, data: bytes) -> None:
    """Write ``data`` to ``path`` unless an identical file is already there (atomic rename)."""
    try:
        with open(path, "rb") as f:
            if f.read() == data:
                return
    except OSError:
        pass
    fd, tmp = tempfile.mkstemp(dir=os.path.dirname(path), prefix=".tmp_")
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
        os.chmod(tmp, 0o644)                    # mkstemp makes 0600
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def _fmt(x: float) -> str:
    return f"{x:.9g}"


def write_tag_model(tag_id: int, size: float, out_dir: str | None = None, *,
                    pixels_per_cell: int = 8, quiet_zone_cells: int = 1) -> TagFiles:
    """Generate the PNG texture, an OBJ + MTL quad and an SDFormat model of a tag.

    The quad lies in z = 0 of the tag frame O (see the module docstring), spans the
    plate (marker + quiet zone), faces +z, and is textured so that the tag reads
    upright with +y up.  The SDF model (``<name>tag36h11_<id>``) has one link whose
    frame is O, with the quad as its visual; it has no collision geometry.
    Returns the paths.  Deterministic; existing identical files are left untouched.
    """
    tag_id = _check_id(tag_id)
    if not size > 0:
        raise ValueError(f"tag size must be positive, got {size}")
    out_dir = os.path.abspath(out_dir or DEFAULT_CACHE_DIR)
    os.makedirs(out_dir, exist_ok=True)
    img_stem = f"{_FAMILY}_{tag_id:05d}_ppc{pixels_per_cell}_q{quiet_zone_cells}"
    model_stem = f"{img_stem}_{size * 1000:.6g}mm"
    png_path = os.path.join(out_dir, img_stem + ".png")
    mtl_path = os.path.join(out_dir, model_stem + ".mtl")
    obj_path = os.path.join(out_dir, model_stem + ".obj")
    sdf_path = os.path.join(out_dir, model_stem + ".sdf")

    gray = tag_image(tag_id, pixels_per_cell, quiet_zone_cells)
    ok, png = cv2.imencode(".png", cv2.cvtColor(gray, cv2.COLOR_GRAY2BGR),
                           [cv2.IMWRITE_PNG_COMPRESSION, 9])
    if not ok:
        raise RuntimeError("PNG encoding of the tag texture failed")
    _write_atomic(png_path, png.tobytes())

    mtl = (f"# {_FAMILY} id {tag_id} (generated by drake_vs.perception.tag)\n"
           "newmtl tag\n"
           "Ka 1 1 1\nKd 1 1 1\nKs 0 0 0\nNs 1\nd 1\nillum 1\n"
           f"map_Kd {os.path.basename(png_path)}\n")
    _write_atomic(mtl_path, mtl.encode())

    h = 0.5 * plate_side(size, quiet_zone_cells)
    # OBJ texture coordinates: (0, 0) is the bottom-left of the image, v up.
    obj = (f"# {_FAMILY} id {tag_id}, marker side {_fmt(size)} m, plate {_fmt(2 * h)} m,\n"
           "# frame O: origin at the marker centre, x right, y up, z out of the face.\n"
           f"mtllib {os.path.basename(mtl_path)}\n"
           f"v {_fmt(-h)} {_fmt(-h)} 0\nv {_fmt(h)} {_fmt(-h)} 0\n"
           f"v {_fmt(h)} {_fmt(h)} 0\nv {_fmt(-h)} {_fmt(h)} 0\n"
           "vt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\n"
           "vn 0 0 1\n"
           "usemtl tag\n"
           "f 1/1/1 2/2/1 3/3/1\nf 1/1/1 3/3/1 4/4/1\n")
    _write_atomic(obj_path, obj.encode())

    sdf = f"""<?xml version="1.0"?>
<!-- {_FAMILY} id {tag_id}: marker (outer black square) side {_fmt(size)} m, plate {_fmt(2 * h)} m.
     Link frame = tag frame O: origin at the marker centre, x right, y up, z out of the face. -->
<sdf version="1.9">
  <model name="{_FAMILY}_{tag_id}">
    <link name="tag">
      <inertial>
        <mass>0.01</mass>
        <inertia><ixx>1e-6</ixx><iyy>1e-6</iyy><izz>2e-6</izz><ixy>0</ixy><ixz>0</ixz><iyz>0</iyz></inertia>
      </inertial>
      <visual name="face">
        <geometry><mesh><uri>{os.path.basename(obj_path)}</uri></mesh></geometry>
      </visual>
    </link>
  </model>
</sdf>
"""
    _write_atomic(sdf_path, sdf.encode())
    return TagFiles(png=png_path, mtl=mtl_path, obj=obj_path, sdf=sdf_path, size=float(size),
                    plate_side=2 * h, tag_id=tag_id)


def main(argv=None) -> int:
    """``python -m drake_vs.perception.tag --id 0 --size 0.1 --out models/tags``: write a tag model."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--id", type=int, default=0, help="tag36h11 id")
    p.add_argument("--size", type=float, default=0.1, help="marker (black square) side, m")
    p.add_argument("--out", default=DEFAULT_CACHE_DIR, help="output folder")
    p.add_argument("--pixels-per-cell", type=int, default=8)
    p.add_argument("--quiet-zone-cells", type=int, default=1)
    a = p.parse_args(argv)
    files = write_tag_model(a.id, a.size, a.out, pixels_per_cell=a.pixels_per_cell,
                            quiet_zone_cells=a.quiet_zone_cells)
    for f in (files.png, files.mtl, files.obj, files.sdf):
        print(f)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
