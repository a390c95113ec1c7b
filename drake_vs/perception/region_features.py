"""Dark regions on a bright background measured on images: their image moments in normalised
coordinates, for :class:`drake_vs.core.features.image_moments.MomentFeatures` (a polygon)
and :class:`drake_vs.core.features.ellipse.ImageEllipse` (a disc).

Pipeline (numpy + OpenCV): 1. segmentation (Otsu's threshold, the dark pixels' 8-connected
components; those touching the image border are not candidates); 2. choice of the candidate
nearest the predicted centroid within ``max_distance`` (normalised) and with an area within
``max_area_ratio`` of the predicted one; 3. each pixel's coverage of dark from the grey levels
(not clipped) around the component (``halo`` px); 4. the coverage's moments
(:func:`drake_vs.core.features.image_moments.weighted_image_moments`, order 3 -- 4 when asked
--, a pixel a unit square unless ``pixel="point"``), then the features.

Conventions: OpenCV pixels (the centre of the top-left pixel at (0, 0)) through
:class:`drake_vs.core.camera.CameraIntrinsics`; normalised x right, y down.

Theory: docs/theory/image_measurement.md (and the measured accuracy)
"""
from __future__ import annotations

import dataclasses

import cv2
import numpy as np

from drake_vs.core.features.image_moments import RegionMoments, weighted_image_moments
from drake_vs.perception.detection import to_gray


@dataclasses.dataclass(frozen=True)
class DarkRegions:
    """The dark components of a grey image: ``labels`` (H, W) int32 (0 background),
    ``stats`` and ``centroids`` (pixels) as ``cv2.connectedComponentsWithStats`` gives them,
    ``threshold`` the grey level used."""

    gray: np.ndarray
    labels: np.ndarray
    stats: np.ndarray
    centroids: np.ndarray
    threshold: float

    def candidates(self) -> list[int]:
        """Labels of the components not touching the image border."""
        h, w = self.labels.shape
        out = []
        for k in range(1, self.stats.shape[0]):
            x, y, bw, bh, _ = self.stats[k]
            if x > 0 and y > 0 and x + bw < w and y + bh < h:
                out.append(k)
        return out


def dark_regions(image, threshold: float | None = None) -> DarkRegions:
    """Segment ``image`` (grey or RGB(A), see :func:`~drake_vs.perception.detection.to_gray`)
    into dark components (module docstring, step 1); ``threshold``: a grey level, or None
    for Otsu's."""
    gray = to_gray(image)
    if threshold is None:
        thr, dark = cv2.threshold(gray, 0, 255, cv2.THRESH_BINARY_INV | cv2.THRESH_OTSU)
    else:
        thr, dark = cv2.threshold(gray, float(threshold), 255, cv2.THRESH_BINARY_INV)
    _, labels, stats, centroids = cv2.connectedComponentsWithStats(dark, connectivity=8)
    return DarkRegions(gray, labels, stats, centroids, float(thr))


def region_moments(regions: DarkRegions, label: int, camera, *, halo: int = 3, pixel: str = "square",
                   order: int = 3) -> RegionMoments:
    """The moments (normalised, ``order`` 3 or 4) of component ``label`` of ``regions`` from
    the grey levels around it (module docstring, steps 3-4; ``pixel``: how a pixel counts,
    :data:`~drake_vs.core.features.image_moments.PIXEL_MODELS`)."""
    h, w = regions.labels.shape
    x, y, bw, bh, _ = regions.stats[label]
    pad = halo + 4
    u0, v0 = max(int(x) - pad, 0), max(int(y) - pad, 0)
    u1, v1 = min(int(x + bw) + pad, w), min(int(y + bh) + pad, h)
    g = regions.gray[v0:v1, u0:u1].astype(np.float64)
    lab = regions.labels[v0:v1, u0:u1]
    mask = (lab == label).astype(np.uint8)
    kernel = np.ones((3, 3), np.uint8)
    inner = cv2.erode(mask, kernel, iterations=2).astype(bool)
    near = cv2.dilate(mask, kernel, iterations=halo).astype(bool)
    ring = cv2.dilate(mask, kernel, iterations=halo + 3).astype(bool) & ~near & (lab == 0)
    if not inner.any() or not ring.any():
        raise ValueError("the region is too small or has no background around it")
    dark, bright = float(np.median(g[inner])), float(np.median(g[ring]))
    if not bright - dark > 10.0:
        raise ValueError(f"the region has no contrast (dark {dark:.0f}, bright {bright:.0f})")
    # not clipped to [0, 1]: clipping would turn the noise of the background in the halo
    # (and of the interior) into a bias of the moments
    weights = (bright - g) / (bright - dark)
    weights[~near] = 0.0
    # another dark component within the halo is not this region's
    weights[(lab != label) & (lab != 0)] = 0.0
    return weighted_image_moments(weights, camera.fx, camera.fy, camera.cx, camera.cy, origin=(u0, v0),
                                  pixel=pixel, order=order)


def find_region(regions: DarkRegions, camera, predicted_xy, predicted_area: float | None = None, *,
                max_distance: float = 0.1, max_area_ratio: float = 2.0) -> int | None:
    """The candidate component nearest the predicted centroid ``predicted_xy`` (normalised)
    within the gates (module docstring, step 2), or None."""
    u = camera.fx * float(predicted_xy[0]) + camera.cx
    v = camera.fy * float(predicted_xy[1]) + camera.cy
    best, best_d = None, np.inf
    area_px = None if predicted_area is None else float(predicted_area) * camera.fx * camera.fy
    for k in regions.candidates():
        cu, cv_ = regions.centroids[k]
        d = float(np.hypot((cu - u) / camera.fx, (cv_ - v) / camera.fy))
        if d > max_distance:
            continue
        if area_px is not None:
            ratio = regions.stats[k, cv2.CC_STAT_AREA] / area_px
            if not (1.0 / max_area_ratio <= ratio <= max_area_ratio):
                continue
        if d < best_d:
            best, best_d = k, d
    return best


def measure_region(image, camera, predicted_xy, predicted_area: float | None = None, *,
                   regions: DarkRegions | None = None, pixel: str = "square", order: int = 3,
                   **gates) -> RegionMoments | None:
    """The moments of the dark region of ``image`` nearest its prediction (the steps of the
    module docstring), or None when no component passes the gates or its moments cannot be
    measured.  ``regions``: a segmentation of the same image to reuse; ``pixel``, ``order``:
    as :func:`region_moments`."""
    regions = regions if regions is not None else dark_regions(image)
    k = find_region(regions, camera, predicted_xy, predicted_area, **gates)
    if k is None:
        return None
    try:
        return region_moments(regions, k, camera, pixel=pixel, order=order)
    except ValueError:
        return None


__all__ = ["DarkRegions", "dark_regions", "region_moments", "find_region", "measure_region"]
