"""Fiducial-marker detection on images (numpy + OpenCV only; no Drake import).

Pixel convention: OpenCV's, the centre of the top-left pixel is (0, 0) -- the convention of
:class:`drake_vs.core.camera.CameraIntrinsics`.  Corners come in ``cv2.aruco``'s order:
top-left, top-right, bottom-right, bottom-left of the upright marker, the order of
:func:`drake_vs.perception.tag.tag_corners_O`.

Corner refinement: ``refine=True`` ("edges"): ``cv2.aruco.ArucoDetector`` with
``CORNER_REFINE_SUBPIX`` decodes the marker, then :func:`refine_corners_by_edges` fits a line
to each outer edge from grey-level profiles across it and intersects adjacent lines (mean
0.011 px, max 0.10 px on renders; about 1.5 ms on top of ``cv2.aruco``).  ``"apriltag"``
(``CORNER_REFINE_APRILTAG``) is corrected by :func:`apriltag_pixel_offset` (its pixel centres
are at (0.5, 0.5)); ``extra_subpix=True`` adds a ``cv2.cornerSubPix`` pass (biased inward, off
by default).

Theory: docs/theory/image_measurement.md (the methods compared)
"""
from __future__ import annotations

import dataclasses
import math

import cv2
import numpy as np

#: ``dictionary`` names accepted by :func:`detect_tag_corners`.
DICTIONARIES = {
    "apriltag_36h11": cv2.aruco.DICT_APRILTAG_36h11,
    "apriltag_25h9": cv2.aruco.DICT_APRILTAG_25h9,
    "apriltag_16h5": cv2.aruco.DICT_APRILTAG_16h5,
    "4x4_50": cv2.aruco.DICT_4X4_50,
    "aruco_original": cv2.aruco.DICT_ARUCO_ORIGINAL,
}

#: Refinement methods by name -> the ``cv2.aruco`` corner refinement they start from.
#: ``refine=True`` means "edges"; ``refine=False`` means "none".
REFINE_METHODS = {
    "edges": cv2.aruco.CORNER_REFINE_SUBPIX,       # + refine_corners_by_edges
    "none": cv2.aruco.CORNER_REFINE_NONE,
    "subpix": cv2.aruco.CORNER_REFINE_SUBPIX,
    "contour": cv2.aruco.CORNER_REFINE_CONTOUR,
    "apriltag": cv2.aruco.CORNER_REFINE_APRILTAG,
}

#: Corners nearer than this to the image border (px) are flagged invalid.
DEFAULT_BORDER_MARGIN = 2.0


@dataclasses.dataclass(frozen=True)
class Detection:
    """One marker detection.

    ``corners`` (4, 2): pixels (OpenCV convention), ``cv2.aruco`` order; all NaN
    when not found.  ``valid`` (4,) bool: found and at least ``border_margin`` px
    inside the image (a corner at the border may be clipped).  ``found``: the
    requested id was decoded.  ``num_other_markers``: decoded markers of other ids.
    """

    corners: np.ndarray
    valid: np.ndarray
    found: bool
    tag_id: int
    num_other_markers: int = 0

    @staticmethod
    def not_found(tag_id: int, num_other_markers: int = 0) -> "Detection":
        return Detection(np.full((4, 2), np.nan), np.zeros(4, dtype=bool), False, int(tag_id),
                         num_other_markers)


def to_gray(image) -> np.ndarray:
    """uint8 grey image from grey (H, W) / (H, W, 1), RGB (H, W, 3) or RGBA (H, W, 4) input.

    Colour input is read as RGB(A) (Drake's order, not OpenCV's BGR).  Float input
    is taken as [0, 1] if its maximum is <= 1, else as [0, 255].
    """
    img = np.asarray(image)
    if img.ndim == 3 and img.shape[2] == 1:
        img = img[:, :, 0]
    if img.ndim not in (2, 3) or (img.ndim == 3 and img.shape[2] not in (3, 4)):
        raise ValueError(f"image must be (H, W), (H, W, 1), (H, W, 3) or (H, W, 4); got {img.shape}")
    if img.dtype != np.uint8:
        if np.issubdtype(img.dtype, np.floating):
            img = np.nan_to_num(img.astype(float))
            img = img * (255.0 if img.size and img.max() <= 1.0 else 1.0)
        img = np.clip(img, 0, 255).astype(np.uint8)
    img = np.ascontiguousarray(img)
    if img.ndim == 3 and img.size == 0:
        return np.zeros(img.shape[:2], np.uint8)
    if img.ndim == 3:
        img = cv2.cvtColor(img, cv2.COLOR_RGBA2GRAY if img.shape[2] == 4 else cv2.COLOR_RGB2GRAY)
    return img


_DETECTORS: dict = {}


def make_detector(dictionary: str = "apriltag_36h11", method: str = "edges"):
    """A configured ``cv2.aruco.ArucoDetector`` (cached per (dictionary, method)).

    Its corners are raw: for ``method="apriltag"`` they still carry
    :func:`apriltag_pixel_offset`.
    """
    key = (dictionary, method)
    det = _DETECTORS.get(key)
    if det is None:
        if dictionary not in DICTIONARIES:
            raise ValueError(f"unknown dictionary {dictionary!r}; known: {sorted(DICTIONARIES)}")
        if method not in REFINE_METHODS:
            raise ValueError(f"unknown refinement {method!r}; known: {sorted(REFINE_METHODS)}")
        params = cv2.aruco.DetectorParameters()
        params.cornerRefinementMethod = REFINE_METHODS[method]
        params.cornerRefinementMaxIterations = 100     # subpix / contour only
        params.cornerRefinementMinAccuracy = 0.001     # px; default 0.1 stops early
        det = cv2.aruco.ArucoDetector(cv2.aruco.getPredefinedDictionary(DICTIONARIES[dictionary]),
                                      params)
        _DETECTORS[key] = det
    return det


_APRILTAG_OFFSET: list = []


def apriltag_pixel_offset() -> float:
    """What ``CORNER_REFINE_APRILTAG`` adds to OpenCV-convention corners (px, both axes).

    Measured once on a synthetic, axis-aligned tag36h11 marker whose black square
    covers whole pixels (so its true corners are known exactly), rounded to a
    multiple of 0.5 px.  0.5 with OpenCV 4.x/5.1 (AprilTag's pixel-centre-at-0.5
    convention).
    """
    if not _APRILTAG_OFFSET:
        ppc, quiet, tag_id = 8, 2, 0
        marker = cv2.aruco.generateImageMarker(
            cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_APRILTAG_36h11), tag_id, 8 * ppc, 1)
        img = np.full((8 * ppc + 2 * quiet * ppc + 20,) * 2, 255, np.uint8)
        o = 10 + quiet * ppc                      # first black pixel (row and column)
        img[o:o + 8 * ppc, o:o + 8 * ppc] = marker
        a, b = o - 0.5, o + 8 * ppc - 0.5         # OpenCV-convention edges of the square
        true = np.array([[a, a], [b, a], [b, b], [a, b]])
        corners, ids, _ = make_detector("apriltag_36h11", "apriltag").detectMarkers(img)
        if ids is None or len(ids) != 1:
            raise RuntimeError("cv2.aruco (apriltag refinement) failed on a synthetic marker")
        shift = float(np.mean(np.asarray(corners[0], dtype=float).reshape(4, 2) - true))
        _APRILTAG_OFFSET.append(round(2.0 * shift) / 2.0)
    return _APRILTAG_OFFSET[0]


def refine_corners_by_edges(gray: np.ndarray, corners, *, iterations: int = 2,
                            halfwidth: float | None = None, step: float = 0.25) -> np.ndarray:
    """Sub-pixel corners from straight-line fits to the four grey-level edges of the marker.

    For each side of the quadrilateral ``corners`` (4, 2) (OpenCV pixels, any
    winding), 8 to 48 intensity profiles are sampled across the edge (bilinear,
    +- ``halfwidth`` px, default 0.45 of a cell clipped to [1.5, 6] px, so a profile
    stays inside the black border and the quiet zone), between 12 % and 88 % of the
    side.  Each profile's edge position is its *area* estimate -- for a profile
    normalised to [0, 1] between its dark and bright ends, the step position that
    has the same integral -- which is unbiased for any symmetric blur and uses the
    grey levels that texture filtering (or optics) put along an edge, even an
    axis-aligned one.  A line is fitted to the edge points (total least squares,
    one round of outlier rejection), adjacent lines are intersected, and the whole
    is repeated ``iterations`` times around the new corners.  A corner that would
    move more than ``max(2 px, cell / 5)``, or a side with too few usable
    profiles, keeps its input value.
    Straight edges assume an undistorted (pinhole) image.
    """
    g = np.asarray(gray, dtype=np.float32)
    c0 = np.asarray(corners, dtype=float).reshape(4, 2)
    if not np.all(np.isfinite(c0)):
        return c0.copy()
    cell = np.linalg.norm(np.roll(c0, -1, axis=0) - c0, axis=1).min() / 8.0
    max_move = max(2.0, 0.2 * cell)
    c = c0.copy()
    for _ in range(max(1, int(iterations))):
        new = _edge_pass(g, c, halfwidth, step)
        if new is None:
            break
        c = np.where((np.linalg.norm(new - c0, axis=1) <= max_move)[:, None], new, c)
    return c


def _line_fit(p: np.ndarray, w: np.ndarray):
    """Weighted total-least-squares lines through points p (4, N, 2), weights w (4, N).

    Returns unit normals (4, 2) and offsets (4,) with normal . x = offset on the line.
    """
    sw = w.sum(axis=1)
    mu = (w[..., None] * p).sum(axis=1) / sw[:, None]
    q = p - mu[:, None, :]
    cov = np.einsum("kn,kni,knj->kij", w, q, q)
    _, vecs = np.linalg.eigh(cov)
    normal = vecs[:, :, 0]                      # smallest eigenvalue: across the line
    return normal, np.einsum("ki,ki->k", normal, mu)


def _edge_pass(g: np.ndarray, c: np.ndarray, halfwidth, step):
    """One edge-fit pass (see :func:`refine_corners_by_edges`); None if it cannot be done."""
    sides = np.roll(c, -1, axis=0) - c                                  # (4, 2), side k: c[k] -> c[k+1]
    lengths = np.linalg.norm(sides, axis=1)
    if not np.all(lengths > 8.0):
        return None
    cell = lengths.min() / 8.0
    R = float(np.clip(0.45 * cell, 1.5, 6.0)) if halfwidth is None else float(halfwidth)
    d = np.linspace(-R, R, int(math.ceil(2.0 * R / step)) + 1)          # (D,)
    m = max(2, int(round(0.5 / step)))          # samples averaged for each end level
    t = sides / lengths[:, None]
    n = np.stack([-t[:, 1], t[:, 0]], axis=1)
    mid = c + 0.5 * sides
    n *= np.where(np.einsum("ki,ki->k", n, mid - c.mean(axis=0)) < 0, -1.0, 1.0)[:, None]  # outward
    N = int(np.clip(lengths.min() / 2.0, 8, 48))
    s = np.linspace(0.12, 0.88, N)
    base = c[:, None, :] + s[None, :, None] * sides[:, None, :]       # (4, N, 2)
    pts = (base[:, :, None, :] + d[None, None, :, None] * n[:, None, None, :]).astype(np.float32)
    prof = cv2.remap(g, pts[..., 0].reshape(4 * N, -1), pts[..., 1].reshape(4 * N, -1),
                     cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    prof = prof.astype(float).reshape(4, N, -1)                          # dark (inside) -> bright
    lo, hi = prof[..., :m].mean(axis=2), prof[..., -m:].mean(axis=2)
    contrast = hi - lo
    ok = contrast > np.maximum(10.0, 0.3 * np.median(contrast, axis=1, keepdims=True))
    if np.any(ok.sum(axis=1) < 4):
        return None
    f = np.clip((prof - lo[..., None]) / np.where(ok, contrast, 1.0)[..., None], 0.0, 1.0)
    e = d[-1] - np.trapezoid(f, d, axis=2)      # step position with the same area
    p = base + e[..., None] * n[:, None, :]
    w = ok.astype(float)
    for _ in range(2):                           # fit, drop outliers, refit
        normal, off = _line_fit(p, w)
        r = np.abs(np.einsum("kni,ki->kn", p, normal) - off[:, None])
        med = np.array([np.median(r[k][w[k] > 0]) for k in range(4)])
        w = w * (r <= np.maximum(0.2, 3.0 * med)[:, None])
        if np.any(w.sum(axis=1) < 4):
            return None
    normal, off = _line_fit(p, w)
    out = c.copy()
    for k in range(4):                            # corner k = side k-1 x side k
        A = np.array([normal[k - 1], normal[k]])
        if abs(np.linalg.det(A)) > 1e-3:
            out[k] = np.linalg.solve(A, [off[k - 1], off[k]])
    return out


def _refine_subpix(gray: np.ndarray, corners: np.ndarray) -> np.ndarray:
    """A ``cv2.cornerSubPix`` pass, window ~ a third of a cell (half-width 2..5 px)."""
    side = np.mean(np.linalg.norm(corners - np.roll(corners, 1, axis=0), axis=1))
    half = int(np.clip(round(0.3 * side / 8.0), 2, 5))
    pts = corners.astype(np.float32).reshape(-1, 1, 2).copy()
    crit = (cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_MAX_ITER, 100, 0.001)
    cv2.cornerSubPix(gray, pts, (half, half), (-1, -1), crit)
    out = pts.reshape(4, 2).astype(float)
    # Do not let the pass jump to another corner: keep the original where it moved > half.
    moved = np.linalg.norm(out - corners, axis=1) > half
    out[moved] = corners[moved]
    return out


def _find(gray, dictionary: str, method: str, tag_id: int):
    """(corners (4, 2) in OpenCV's convention or None, number of other ids seen)."""
    corners_list, ids, _ = make_detector(dictionary, method).detectMarkers(gray)
    if ids is None or len(ids) == 0:
        return None, 0
    ids = np.asarray(ids).reshape(-1)
    hits = [np.asarray(c, dtype=float).reshape(4, 2) for c, i in zip(corners_list, ids) if i == tag_id]
    others = int(np.sum(ids != tag_id))
    if not hits:
        return None, others
    corners = max(hits, key=lambda c: abs(cv2.contourArea(c.astype(np.float32))))
    if REFINE_METHODS[method] == cv2.aruco.CORNER_REFINE_APRILTAG:
        corners = corners - apriltag_pixel_offset()
    return corners, others


#: px of the image around a search ``window`` searched with it (detect_tag_corners)
WINDOW_PAD = 10


def detect_tag_corners(image, tag_id: int, dictionary: str = "apriltag_36h11", refine=True,
                       *, extra_subpix: bool = False,
                       border_margin: float = DEFAULT_BORDER_MARGIN, window=None) -> Detection:
    """Find marker ``tag_id`` in ``image`` (grey, RGB or RGBA; Drake colour images are RGBA).

    ``window``: (x0, y0, w, h) px, search only that part of the image (a camera's region of
    interest: the rest is blank) and :data:`WINDOW_PAD` px of the blank around it (cut at
    the window's edge, the rendered plate's contour would touch the searched image's border,
    and ArUco drops such candidates: measured, the tag is then missed); the corners are
    still in the whole image's pixels and judged against its borders.

    ``refine``: True (= "edges", see the module docstring), False (= "none"), or a
    name from :data:`REFINE_METHODS`.  ``extra_subpix`` runs a further ``cv2.cornerSubPix`` pass (not recommended:
    inward bias).  If the id is seen more than once, the largest detection is
    returned.  Corners are in OpenCV's pixel convention for every method.
    """
    method = "edges" if refine is True else "none" if refine is False else str(refine)
    if method not in REFINE_METHODS:
        raise ValueError(f"unknown refinement {method!r}; known: {sorted(REFINE_METHODS)}")
    image = np.asarray(image)
    h, w = image.shape[:2]
    x0 = y0 = 0
    if window is not None:
        x0, y0, ww, wh = (int(v) for v in window)
        x1, y1 = min(w, x0 + ww + WINDOW_PAD), min(h, y0 + wh + WINDOW_PAD)
        x0, y0 = max(0, x0 - WINDOW_PAD), max(0, y0 - WINDOW_PAD)
        image = image[y0:y1, x0:x1]
    gray = to_gray(image)
    if gray.size == 0:
        return Detection.not_found(tag_id)
    corners, others = _find(gray, dictionary, method, tag_id)
    if corners is None:
        return Detection.not_found(tag_id, others)
    if method == "edges":
        corners = refine_corners_by_edges(gray, corners)
    if extra_subpix:
        corners = _refine_subpix(gray, corners)
    corners = corners + np.array([x0, y0], dtype=float)
    u, v = corners[:, 0], corners[:, 1]
    valid = ((u >= -0.5 + border_margin) & (u <= w - 0.5 - border_margin)
             & (v >= -0.5 + border_margin) & (v <= h - 0.5 - border_margin)
             & np.isfinite(u) & np.isfinite(v))
    return Detection(corners, valid, True, int(tag_id), others)


def sample_depth(depth_image, corners, *, window: int = 7, inset: float | None = None,
                 min_valid_fraction: float = 0.5, extrapolate: bool = True,
                 outlier_tolerance: float = 0.02) -> np.ndarray:
    """Depth (m) at each corner, from a small window just inside the quadrilateral.

    ``depth_image``: (H, W) or (H, W, 1) float depth in metres (Drake ImageDepth32F,
    Z along the optical axis; 0 / inf / NaN = no return).  ``corners``: (n, 2)
    pixels, OpenCV convention, the corners of a convex polygon (the marker).

    Each ``window`` x ``window`` px window is centred ``inset`` px from its corner
    toward the polygon's centroid (default ``window / sqrt(2) + 1``: an upright
    square's window lies inside the marker, clear of its edges).  Its pixels with a
    return are reduced to those within ``outlier_tolerance`` (relative) of their
    median -- the robust part.  With ``extrapolate`` (default) a plane
    1/Z = a + b u + c v, exact for a planar target under a pinhole camera, is
    fitted to them by least squares and evaluated *at the corner*; this removes the
    inset's bias on tilted tags (several mm at 40 degrees otherwise).  Without it,
    or if the fit is ill-posed, the median is returned.  NaN when the corner is NaN,
    the window leaves the image, or fewer than ``min_valid_fraction`` of its pixels
    have a return.
    """
    d = np.asarray(depth_image, dtype=float)
    if d.ndim == 3:
        d = d[:, :, 0]
    corners = np.asarray(corners, dtype=float).reshape(-1, 2)
    out = np.full(len(corners), np.nan)
    if d.size == 0:
        return out
    H, W = d.shape
    finite = np.all(np.isfinite(corners), axis=1)
    centroid = corners.mean(axis=0) if np.all(finite) else None
    inset = (window / math.sqrt(2.0) + 1.0) if inset is None else float(inset)
    r = window // 2
    dv, du = np.mgrid[-r:r + 1, -r:r + 1]
    for k, c in enumerate(corners):
        if not finite[k]:
            continue
        p = c.copy()
        if centroid is not None:
            to_c = centroid - c
            n = np.linalg.norm(to_c)
            if n > 0:
                p = c + to_c / n * min(inset, 0.5 * n)
        iu, iv = int(round(p[0])), int(round(p[1]))
        if iu - r < 0 or iv - r < 0 or iu + r >= W or iv + r >= H:
            continue
        patch = d[iv - r:iv + r + 1, iu - r:iu + r + 1]
        good = np.isfinite(patch) & (patch > 0)
        if good.sum() < max(1, math.ceil(min_valid_fraction * patch.size)):
            continue
        med = float(np.median(patch[good]))
        keep = good & (np.abs(patch - med) <= outlier_tolerance * med)
        out[k] = med
        if extrapolate and keep.sum() >= 6:
            # 1/Z affine in pixels; coordinates relative to the corner itself.
            A = np.column_stack([np.ones(keep.sum()), (iu + du)[keep] - c[0], (iv + dv)[keep] - c[1]])
            sol, _, rank, _ = np.linalg.lstsq(A, 1.0 / patch[keep], rcond=None)
            if rank == 3 and sol[0] > 0:
                z = 1.0 / sol[0]
                if abs(z - med) <= 0.25 * med:       # a sane extrapolation only
                    out[k] = z
    return out


__all__ = ["Detection", "DICTIONARIES", "REFINE_METHODS", "to_gray", "make_detector",
           "apriltag_pixel_offset", "refine_corners_by_edges", "detect_tag_corners",
           "sample_depth"]
