"""Straight-line detection on images, as image lines (rho, theta) in normalised coordinates
for :class:`drake_vs.core.features.line.ImageLine`, and the matching of detections to the
lines a pose predicts (numpy + OpenCV; no Drake import).

Pipeline: segments by OpenCV's LSD (or ``cv2.HoughLinesP`` on Canny edges,
``segments="hough"``), sub-pixel refinement from grey-level profiles across each segment (the
area estimate of the edge, a total-least-squares line), merging of one edge's segments.
Pixels: OpenCV's, the centre of the top-left pixel at (0, 0)
(:class:`drake_vs.core.camera.CameraIntrinsics`); :func:`pixel_line_to_normalized` maps a
pixel line exactly, keeping its orientation.  A detection's normal points from the dark side
to the bright side; :func:`match_lines` compares both representations (rho, theta) and
(-rho, theta + pi) with the prediction and returns the detection in the prediction's.
Accuracy (worst edge, 100 poses): 0.06-0.08 px in rho, 0.06-0.08 deg in theta.

Theory: docs/theory/image_measurement.md
"""
from __future__ import annotations

import dataclasses
import math

import cv2
import numpy as np

from drake_vs.perception.detection import to_gray


@dataclasses.dataclass(frozen=True)
class DetectedLine:
    """One detected straight edge.  ``rho``, ``theta``: the normalised image line
    (x cos theta + y sin theta = rho), the normal pointing to the bright side;
    ``rho_px``, ``phi_px``: the same line in pixels (u cos phi + v sin phi = rho_px);
    ``endpoints_px`` (2, 2): the extent of its segments along the line; ``rms_px``:
    the edge points' residual; ``contrast``: median grey-level step; ``num_points``:
    the profiles used."""

    rho: float
    theta: float
    rho_px: float
    phi_px: float
    endpoints_px: np.ndarray
    length_px: float
    rms_px: float
    contrast: float
    num_points: int

    @property
    def s(self) -> np.ndarray:
        """(rho, theta), the feature value of :class:`~drake_vs.core.features.line.ImageLine`."""
        return np.array([self.rho, self.theta])


def pixel_line_to_normalized(rho_px: float, phi_px: float, camera) -> tuple[float, float]:
    """u cos(phi) + v sin(phi) = rho_px (pixels) -> (rho, theta) of the same line in
    normalised coordinates (``camera``: :class:`~drake_vs.core.camera.CameraIntrinsics`),
    the normal's orientation kept, theta in (-pi, pi]."""
    c, s = math.cos(phi_px), math.sin(phi_px)
    a, b = c * camera.fx, s * camera.fy
    k = math.hypot(a, b)
    return (rho_px - c * camera.cx - s * camera.cy) / k, _wrap(math.atan2(b, a))


def normalized_line_to_pixel(rho: float, theta: float, camera) -> tuple[float, float]:
    """The inverse of :func:`pixel_line_to_normalized`: (rho_px, phi_px)."""
    a, b = math.cos(theta) / camera.fx, math.sin(theta) / camera.fy
    k = math.hypot(a, b)
    return (rho + a * camera.cx + b * camera.cy) / k, _wrap(math.atan2(b, a))


def orient_like(s, reference) -> np.ndarray:
    """Of the two representations (rho, theta) and (-rho, theta + pi) of the line ``s``,
    the one whose normal is closest to ``reference``'s (theta wrapped to (-pi, pi])."""
    rho, theta = np.asarray(s, dtype=float).reshape(2)
    d = math.remainder(theta - float(np.asarray(reference, dtype=float).reshape(2)[1]), 2 * math.pi)
    if abs(d) > math.pi / 2:
        rho, theta = -rho, theta + math.pi
    return np.array([rho, _wrap(theta)])


def _wrap(a: float) -> float:
    """a wrapped to (-pi, pi]."""
    return math.pi - (math.pi - a) % (2 * math.pi)


# --- detection --------------------------------------------------------------------------

_LSD = None


def _segments(gray: np.ndarray, method: str, min_length: float) -> np.ndarray:
    """Candidate segments (k, 4) (u1, v1, u2, v2), OpenCV pixels."""
    global _LSD
    if method not in ("lsd", "hough"):
        raise ValueError(f"segments must be 'lsd' or 'hough', got {method!r}")
    if method == "lsd":
        try:
            if _LSD is None:
                _LSD = cv2.createLineSegmentDetector(cv2.LSD_REFINE_STD)
            found = _LSD.detect(gray)[0]
        except (cv2.error, AttributeError):          # an OpenCV build without LSD
            method = "hough"
        else:
            seg = np.zeros((0, 4)) if found is None else found.reshape(-1, 4).astype(float)
    if method == "hough":
        edges = cv2.Canny(cv2.GaussianBlur(gray, (5, 5), 1.0), 40, 120)
        found = cv2.HoughLinesP(edges, 1.0, math.pi / 360, threshold=max(10, int(min_length / 2)),
                                minLineLength=min_length, maxLineGap=5)
        seg = np.zeros((0, 4)) if found is None else found.reshape(-1, 4).astype(float)
    length = np.hypot(seg[:, 2] - seg[:, 0], seg[:, 3] - seg[:, 1])
    return seg[length >= min_length]


def _tls(p: np.ndarray, w: np.ndarray):
    """Weighted total-least-squares line through points p (N, 2): unit normal, offset."""
    mu = (w[:, None] * p).sum(axis=0) / w.sum()
    q = p - mu
    _, vecs = np.linalg.eigh(np.einsum("n,ni,nj->ij", w, q, q))
    normal = vecs[:, 0]
    return normal, float(normal @ mu)


def _edge_points(g: np.ndarray, p1: np.ndarray, p2: np.ndarray, halfwidth: float,
                 step: float, min_contrast: float):
    """Sub-pixel edge points across the segment p1 -> p2: (points (N, 2), normal towards the
    bright side, median contrast) or None."""
    t = p2 - p1
    length = float(np.hypot(*t))
    t = t / length
    n = np.array([-t[1], t[0]])
    margin = max(0.1 * length, 2.0 * halfwidth)
    if length - 2 * margin < 4.0:
        return None
    N = int(np.clip((length - 2 * margin) / 2.0, 4, 400))
    along = np.linspace(margin, length - margin, N)
    d = np.linspace(-halfwidth, halfwidth, int(math.ceil(2 * halfwidth / step)) + 1)
    base = p1 + along[:, None] * t                                        # (N, 2)
    pts = (base[:, None, :] + d[None, :, None] * n).astype(np.float32)    # (N, D, 2)
    prof = cv2.remap(g, pts[..., 0], pts[..., 1], cv2.INTER_LINEAR,
                     borderMode=cv2.BORDER_REPLICATE).astype(float)
    m = max(2, int(round(0.5 / step)))                 # samples averaged for each end level
    lo, hi = prof[:, :m].mean(axis=1), prof[:, -m:].mean(axis=1)
    if np.median(hi - lo) < 0:                         # orient: dark -> bright along +n
        n, prof, lo, hi = -n, prof[:, ::-1], hi, lo
    contrast = hi - lo
    ok = contrast > max(min_contrast, 0.3 * float(np.median(contrast)))
    if ok.sum() < 4:
        return None
    f = np.clip((prof[ok] - lo[ok, None]) / contrast[ok, None], 0.0, 1.0)
    e = d[-1] - np.trapezoid(f, d, axis=1)             # the step with the same area
    inside = np.abs(e) < halfwidth - 0.5               # the step inside the window
    if inside.sum() < 4:
        return None
    return base[ok][inside] + e[inside, None] * n, n, float(np.median(contrast[ok]))


def _fit(points: np.ndarray, bright: np.ndarray):
    """Line through edge points with one round of outlier rejection: (normal towards the
    bright side, offset, inlier mask) or None."""
    w = np.ones(len(points))
    for _ in range(2):
        normal, off = _tls(points, w)
        r = np.abs(points @ normal - off)
        med = float(np.median(r[w > 0]))
        w = w * (r <= max(0.2, 3.0 * 1.4826 * med))
        if w.sum() < 4:
            return None
    normal, off = _tls(points, w)
    if normal @ bright < 0:
        normal, off = -normal, -off
    return normal, off, w > 0


def _refine(g, seg, halfwidth, step, min_contrast):
    """Two profile passes on one segment: (points, normal, offset, contrast) or None."""
    p1, p2 = seg[:2].copy(), seg[2:].copy()
    for _ in range(2):
        got = _edge_points(g, p1, p2, halfwidth, step, min_contrast)
        if got is None:
            return None
        pts, bright, contrast = got
        fit = _fit(pts, bright)
        if fit is None:
            return None
        normal, off, inl = fit
        # the segment's ends projected on the fitted line: the next pass is centred on it
        p1 = p1 - (p1 @ normal - off) * normal
        p2 = p2 - (p2 @ normal - off) * normal
    return pts[inl], normal, off, contrast, np.array([p1, p2])


def _make(points, ends, normal, off, contrast, camera) -> DetectedLine:
    t = np.array([-normal[1], normal[0]])
    a = ends @ t
    ends = np.array([ends[np.argmin(a)], ends[np.argmax(a)]])
    ends = ends - (ends @ normal - off)[:, None] * normal
    rms = float(np.sqrt(np.mean((points @ normal - off) ** 2)))
    phi = _wrap(math.atan2(normal[1], normal[0]))
    rho, theta = pixel_line_to_normalized(off, phi, camera)
    return DetectedLine(rho, theta, off, phi, ends, float(a.max() - a.min()), rms, contrast,
                        len(points))


def detect_lines(image, camera, *, min_length_px: float = 20.0, halfwidth: float = 3.0,
                 step: float = 0.25, min_contrast: float = 10.0, segments: str = "lsd",
                 merge_angle: float = math.radians(2.0), merge_distance: float = 1.5,
                 max_lines: int | None = None) -> list[DetectedLine]:
    """Straight edges of ``image`` (grey (H, W), RGB(A), uint8 or float; see
    :func:`drake_vs.perception.detection.to_gray`) as :class:`DetectedLine`, longest first,
    with (rho, theta) in the normalised coordinates of ``camera``
    (:class:`~drake_vs.core.camera.CameraIntrinsics`; pinhole, no distortion).  Module
    docstring: the pipeline and the orientation."""
    gray = to_gray(image)
    g = gray.astype(np.float32)
    fitted = []
    for seg in _segments(gray, segments, min_length_px):
        r = _refine(g, seg, halfwidth, step, min_contrast)
        if r is not None:
            fitted.append(r)
    # merge the pieces of one edge (greedy, longest first)
    fitted.sort(key=lambda r: -len(r[0]))
    groups: list[list] = []
    for r in fitted:
        pts, normal, off = r[:3]
        for gr in groups:
            n0, o0 = gr[0][1], gr[0][2]
            if (normal @ n0 > math.cos(merge_angle)
                    and np.abs(pts @ n0 - o0).max() < merge_distance
                    and np.abs(gr[0][0] @ normal - off).max() < merge_distance):
                gr.append(r)
                break
        else:
            groups.append([r])
    lines = []
    for gr in groups:
        pts = np.vstack([r[0] for r in gr])
        fit = _fit(pts, gr[0][1]) if len(gr) > 1 else (gr[0][1], gr[0][2], np.ones(len(pts), bool))
        if fit is None:
            continue
        normal, off, inl = fit
        line = _make(pts[inl], np.vstack([r[4] for r in gr]), normal, off,
                     float(np.median([r[3] for r in gr])), camera)
        if line.length_px >= min_length_px * 0.5:
            lines.append(line)
    lines.sort(key=lambda l: -l.length_px)
    return lines if max_lines is None else lines[:max_lines]


# --- matching ---------------------------------------------------------------------------

def match_lines(detections, predicted, *, max_rho: float = 0.05,
                max_theta: float = math.radians(10.0)):
    """Assign detections to predicted lines.

    ``detections``: :class:`DetectedLine` or (rho, theta) pairs; ``predicted`` (m, 2):
    the expected (rho, theta), e.g. ``ImageLine.measure`` at the pose estimate.  Each
    detection is compared in both representations (module docstring); the cost is
    (d rho / max_rho)^2 + (d theta / max_theta)^2 over the pairs within both gates
    (|d rho| <= ``max_rho``, normalised; |d theta| <= ``max_theta``, rad), and the
    assignment minimises the total cost, one detection per line at most
    (``scipy.optimize.linear_sum_assignment``).

    Returns ``(s, index)``: ``s`` (m, 2) the matched detections in the prediction's
    representation (NaN rows where nothing matched), ``index`` (m,) the detection's index
    in ``detections`` (-1 where nothing matched).
    """
    from scipy.optimize import linear_sum_assignment
    P = np.asarray(predicted, dtype=float).reshape(-1, 2)
    D = np.array([d.s if isinstance(d, DetectedLine) else np.asarray(d, dtype=float).reshape(2)
                  for d in detections]).reshape(-1, 2)
    m, k = len(P), len(D)
    s = np.full((m, 2), np.nan)
    index = np.full(m, -1)
    if m == 0 or k == 0:
        return s, index
    oriented = np.empty((m, k, 2))
    for i in range(m):
        for j in range(k):
            oriented[i, j] = orient_like(D[j], P[i])
    d_rho = oriented[..., 0] - P[:, None, 0]
    d_theta = np.vectorize(_wrap)(oriented[..., 1] - P[:, None, 1])
    gate = (np.abs(d_rho) <= max_rho) & (np.abs(d_theta) <= max_theta)
    cost = np.where(gate, (d_rho / max_rho) ** 2 + (d_theta / max_theta) ** 2, 1e6)
    rows, cols = linear_sum_assignment(cost)
    for i, j in zip(rows, cols):
        if gate[i, j]:
            s[i], index[i] = oriented[i, j], j
    return s, index


__all__ = ["DetectedLine", "detect_lines", "match_lines", "orient_like",
           "pixel_line_to_normalized", "normalized_line_to_pixel"]
