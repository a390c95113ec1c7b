"""A textured planar panel for direct visual servoing: any image file on a w x h rectangle,
as a quad Drake renders (PNG + OBJ/MTL with ``map_Kd``, generated into a cache folder like
:mod:`drake_vs.perception.tag`'s models), and the default texture we ship.

Geometry: the panel frame O has its origin at the panel's centre, x right, y down, z into the
panel (a camera at cMo = (0, 0, d) with no rotation looks straight at it, upright); the textured
face is seen from z < 0, the image's top-left corner at (-w/2, -h/2) m, its rows along +y.  The
texture is stored in grey.  Default texture (``models/textures/pink_noise.png``,
:func:`pink_noise`): seeded 1/f noise, 600 x 430 texels; regenerate with
``python -m drake_vs.perception.texture models/textures/pink_noise.png``.

Checks: a texture file's header is read first to refuse more than :data:`MAX_TEXELS` texels,
then Pillow decodes it fully (it raises on a truncated or corrupt file), then OpenCV gives the
grey levels.  :func:`information` judges the desired image: at least
:data:`MIN_GRADIENT_SHARE` of the region with a slope over :data:`MIN_GRADIENT` grey levels per
pixel, and the luminance interaction matrix's condition number at most :data:`MAX_CONDITION`.

Theory: docs/theory/photometric.md
"""
from __future__ import annotations

import dataclasses
import hashlib
import os
import sys
import warnings

import cv2
import numpy as np
from PIL import Image, UnidentifiedImageError

from drake_vs.core.features.luminance import grey, image_gradient

from drake_vs.perception.tag import DEFAULT_CACHE_DIR, _fmt, _write_atomic

#: A texture whose grey levels vary less than this (std) is textureless: refused.
MIN_TEXTURE_STD = 2.0
#: the most texels a texture may have (a 20000^2 image took a minute to load and render), by its header
MAX_TEXELS = 16 * 10**6
#: grey levels per pixel: a slope under 2 is within a grey level of the uint8 image's rounding over the
#: derivative kernel's reach; the share of the region above it must be at least MIN_GRADIENT_SHARE
MIN_GRADIENT = 2.0
MIN_GRADIENT_SHARE = 0.05
#: the largest condition number of the desired image's interaction matrix (module docstring)
MAX_CONDITION = 1e4


#: The default texture, relative to the models folder (``drake_vs.diagrams.robot_model.models_dir``).
DEFAULT_TEXTURE = os.path.join("textures", "pink_noise.png")


def pink_noise(width: int = 600, height: int = 430, seed: int = 7, beta: float = 1.0,
               finest_texels: float = 4.0) -> np.ndarray:
    """Grey uint8 (height, width): seeded white noise shaped to an amplitude spectrum
    f^-beta (1/f for beta = 1, the spectrum of natural images) from the image's size down to
    a period of ``finest_texels`` texels (Gaussian roll-off there), stretched to [0, 255]."""
    rng = np.random.default_rng(seed)
    noise = rng.normal(size=(height, width))
    fy = np.fft.fftfreq(height)[:, None]
    fx = np.fft.rfftfreq(width)[None, :]
    f = np.hypot(fx, fy)
    f[0, 0] = 1.0
    fmax = 1.0 / finest_texels
    amp = np.where(f >= 1.0 / max(width, height), f ** -beta, 0.0) * np.exp(-(f / fmax) ** 2)
    shaped = np.fft.irfft2(np.fft.rfft2(noise) * amp, s=(height, width))
    lo, hi = np.percentile(shaped, [0.5, 99.5])
    return np.clip(np.rint(255 * (shaped - lo) / (hi - lo)), 0, 255).astype(np.uint8)


#: ``target.texture.image: "skimage:NAME"``: a sample image bundled in the scikit-image wheel
SKIMAGE_PREFIX = "skimage:"
#: the skimage.data photographs and textures we accept, by function name, with the file the
#: wheel ships them in (skimage/data/): each is read from that file, never fetched (others
#: of skimage.data are downloaded at first use); licences: docs/protocols/look_at.md
SKIMAGE_IMAGES = {"astronaut": "astronaut.png", "brick": "brick.png", "camera": "camera.png",
                  "chelsea": "chelsea.png", "coffee": "coffee.png", "coins": "coins.png",
                  "grass": "grass.png", "gravel": "gravel.png", "moon": "moon.png", "page": "page.png",
                  "text": "text.png"}


def skimage_name(path: str) -> str | None:
    """NAME of a ``skimage:NAME`` texture (also when a caller made it a path: the part after
    the last component that starts with ``skimage:``), else None."""
    if path.startswith(SKIMAGE_PREFIX):
        return path[len(SKIMAGE_PREFIX):]
    at = path.rfind(os.sep + SKIMAGE_PREFIX)
    return None if at < 0 else path[at + len(os.sep + SKIMAGE_PREFIX):]


def skimage_file(name: str) -> str:
    """The file of the bundled scikit-image sample ``name`` (:data:`SKIMAGE_IMAGES`);
    ValueError when scikit-image is not installed or ``name`` is not one of them."""
    if name not in SKIMAGE_IMAGES:
        raise ValueError(f"'{SKIMAGE_PREFIX}{name}' is not a scikit-image sample image we read from the wheel; "
                         f"give one of {', '.join(SKIMAGE_PREFIX + n for n in sorted(SKIMAGE_IMAGES))}")
    try:
        import skimage.data
    except ImportError:
        raise ValueError(f"'{SKIMAGE_PREFIX}{name}' needs scikit-image (pip install 'drake-vs[protocols]')") from None
    path = os.path.join(os.path.dirname(os.path.abspath(skimage.data.__file__)), SKIMAGE_IMAGES[name])
    if not os.path.isfile(path):
        raise ValueError(f"'{SKIMAGE_PREFIX}{name}': this scikit-image does not ship {SKIMAGE_IMAGES[name]} in its "
                         "wheel (it would be downloaded; we read bundled files only)")
    return path


def load_texture(path: str) -> np.ndarray:
    """The grey uint8 image of an image file OpenCV reads, or of ``skimage:NAME`` (a
    scikit-image sample, :func:`skimage_file`); ValueError naming what is wrong (missing,
    not an image, textureless, not a bundled sample)."""
    name = skimage_name(path)
    if name is not None:
        path = skimage_file(name)
    if not os.path.isfile(path):
        raise ValueError(f"no such texture file: {path}")
    _check_file(path)
    if name is None:
        img = cv2.imread(path, cv2.IMREAD_GRAYSCALE)
    else:                                   # skimage's grey: OpenCV's RGB -> grey of the decoded colours
        img = cv2.imread(path, cv2.IMREAD_COLOR)
        img = None if img is None else cv2.cvtColor(img, cv2.COLOR_BGR2GRAY)
    if img is None:
        raise ValueError(f"{path} is not an image OpenCV can read")
    if min(img.shape) < 8:
        raise ValueError(f"the texture {path} is {img.shape[1]}x{img.shape[0]} texels: too small")
    std = float(img.std())
    if std < MIN_TEXTURE_STD:
        raise ValueError(f"the texture {path} is textureless (grey-level std {std:.2f} < "
                         f"{MIN_TEXTURE_STD}): photometric VS has nothing to servo on")
    return img


def _check_file(path: str) -> None:
    """Refuse (ValueError naming ``path``) a file whose header gives more than
    :data:`MAX_TEXELS` texels, before decoding it, and one Pillow cannot decode whole
    (truncated, corrupt); a format Pillow does not know is left to OpenCV."""
    too_many = f"more than the {MAX_TEXELS // 10**6} million the renderer is given (downsample it)"
    try:
        with warnings.catch_warnings():         # Pillow's own size warning: our bound is lower
            warnings.simplefilter("ignore", Image.DecompressionBombWarning)
            im = Image.open(path)                # reads the header only
        with im:
            w, h = im.size
            if w * h > MAX_TEXELS:
                raise ValueError(f"the texture {path} is {w}x{h} texels by its header, {too_many}")
            im.load()
    except Image.DecompressionBombError:
        raise ValueError(f"the texture {path} claims over {2 * Image.MAX_IMAGE_PIXELS} texels in its header, "
                         f"{too_many}") from None
    except UnidentifiedImageError:
        return
    except ValueError:
        raise
    except Exception as ex:  # noqa: BLE001 - a decoder's error on a user's file is bad input
        raise ValueError(f"the texture {path} cannot be decoded whole ({type(ex).__name__}: {ex}): "
                         "a truncated or corrupt image file") from None


def information(feature, image: np.ndarray, depth: float) -> dict:
    """What the grey ``image`` (H, W) gives photometric VS over ``feature``'s region at
    constant ``depth`` (m): ``gradient_share`` (of the region's pixels with a slope over
    :data:`MIN_GRADIENT` grey levels per pixel), ``condition`` (of its interaction matrix L_I)
    and ``problems`` (one line per bound of the module docstring it misses; [] when usable)."""
    I = grey(image)
    Iu, Iv = image_gradient(I)
    share = float((np.hypot(feature.crop(Iu), feature.crop(Iv)) > MIN_GRADIENT).mean())
    sv = np.linalg.svd(feature.interaction_matrix(I, depth), compute_uv=False)
    condition = float(sv[0] / sv[-1]) if sv[-1] > 0 else float("inf")
    problems = []
    if share < MIN_GRADIENT_SHARE:
        problems.append(f"{100 * share:.2g} % of the region has a grey-level slope over {MIN_GRADIENT:g} per px "
                        f"(at least {100 * MIN_GRADIENT_SHARE:g} % needed)")
    if not condition <= MAX_CONDITION:
        problems.append(f"its interaction matrix's condition number is {condition:.3g} (at most {MAX_CONDITION:g}: "
                        "a motion the image does not show, e.g. along stripes)")
    return {"gradient_share": share, "condition": condition, "problems": problems}


def check_information(feature, image: np.ndarray, depth: float) -> dict:
    """:func:`information` of the desired ``image``; ValueError saying what it lacks."""
    info = information(feature, image, depth)
    if info["problems"]:
        raise ValueError("the desired image at the goal carries too little information for photometric VS: "
                         + "; ".join(info["problems"]))
    return info


@dataclasses.dataclass(frozen=True)
class PanelFiles:
    png: str
    mtl: str
    obj: str
    size: tuple[float, float]


def write_panel_model(texture_path: str, size, cache_dir: str | None = None) -> PanelFiles:
    """The panel's PNG / MTL / OBJ for ``texture_path`` on a ``size`` (w, h) m rectangle,
    into ``cache_dir`` (named by a hash of the texture's grey levels and the size)."""
    w, h = (float(s) for s in size)
    if not (0 < w < 100 and 0 < h < 100):
        raise ValueError(f"the panel size must be in (0, 100) m, got {size}")
    img = load_texture(texture_path)
    key = hashlib.sha1(img.tobytes() + repr((img.shape, round(w, 9), round(h, 9))).encode()).hexdigest()[:16]
    out = os.path.abspath(cache_dir or DEFAULT_CACHE_DIR)
    os.makedirs(out, exist_ok=True)
    stem = os.path.join(out, "panel_" + key)
    files = PanelFiles(stem + ".png", stem + ".mtl", stem + ".obj", (w, h))
    if not all(os.path.exists(p) for p in (files.png, files.mtl, files.obj)):
        ok, png = cv2.imencode(".png", cv2.cvtColor(img, cv2.COLOR_GRAY2BGR))
        if not ok:
            raise RuntimeError("PNG encoding of the panel texture failed")
        _write_atomic(files.png, png.tobytes())
        _write_atomic(files.mtl, ("newmtl panel\nKa 1 1 1\nKd 1 1 1\nKs 0 0 0\nNs 1\nd 1\nillum 1\n"
                                  f"map_Kd {os.path.basename(files.png)}\n").encode())
        x, y = w / 2, h / 2
        # the image's top-left corner (texture v = 1) at (-w/2, -h/2); the face looks down -z
        obj = (f"# textured panel {_fmt(w)} x {_fmt(h)} m, frame O at its centre, seen from z < 0\n"
               f"mtllib {os.path.basename(files.mtl)}\n"
               f"v {_fmt(-x)} {_fmt(-y)} 0\nv {_fmt(x)} {_fmt(-y)} 0\nv {_fmt(x)} {_fmt(y)} 0\n"
               f"v {_fmt(-x)} {_fmt(y)} 0\n"
               "vt 0 1\nvt 1 1\nvt 1 0\nvt 0 0\nvn 0 0 -1\nusemtl panel\n"
               "f 1/1/1 3/3/1 2/2/1\nf 1/1/1 4/4/1 3/3/1\n")
        _write_atomic(files.obj, obj.encode())
    return files


def main(argv=None) -> int:
    """Write the default texture: ``python -m drake_vs.perception.texture models/textures/pink_noise.png``."""
    args = sys.argv[1:] if argv is None else argv
    if len(args) != 1:
        print("usage: python -m drake_vs.perception.texture PATH.png")
        return 2
    path = args[0]
    ok, png = cv2.imencode(".png", pink_noise(), [cv2.IMWRITE_PNG_COMPRESSION, 9])
    _write_atomic(path, png.tobytes())
    print(path)
    return 0


__all__ = ["SKIMAGE_PREFIX", "SKIMAGE_IMAGES", "skimage_name", "skimage_file", "MIN_TEXTURE_STD", "MAX_TEXELS", "MIN_GRADIENT", "MIN_GRADIENT_SHARE", "MAX_CONDITION",
           "DEFAULT_TEXTURE", "information", "check_information", "pink_noise", "load_texture", "PanelFiles",
           "write_panel_model"]

if __name__ == "__main__":
    raise SystemExit(main())
