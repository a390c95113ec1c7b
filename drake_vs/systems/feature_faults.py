"""Measurement faults on point features, for testing robust laws and filters (free-flying)."""
from __future__ import annotations

import math

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem

from drake_vs.core.camera import CameraIntrinsics
from drake_vs.core.noise import instant_rng


class FeatureFaults(LeafSystem):
    """Adds Gaussian noise and a gross outlier to normalised point features.

    .. code-block:: yaml

        name: feature_faults
        input_ports:
        - features      # 2n normalised image coordinates (x1, y1, ...), NaN when unseen
        output_ports:
        - features      # 2n, the same with the faults

    ``noise_px``: std (px) of Gaussian noise on every coordinate; ``outlier_point`` /
    ``outlier_px``: that point is displaced by (du, dv) px at every sample.  Pixels are
    turned into normalised units with the camera's fx, fy.  The noise is drawn from a
    generator seeded by ``seed`` and the context time (microseconds), so every system that
    reads the output at one instant sees the same measurement.
    """

    def __init__(self, camera: CameraIntrinsics, num_points: int, *, noise_px: float = 0.0,
                 outlier_point: int | None = None, outlier_px=(0.0, 0.0), seed: int = 0):
        super().__init__()
        n = int(num_points)
        if not (math.isfinite(noise_px) and noise_px >= 0):
            raise ValueError(f"noise_px must be a finite std >= 0, got {noise_px}")
        if outlier_point is not None and not 0 <= outlier_point < n:
            raise ValueError(f"outlier_point must be a point index in [0, {n}), got {outlier_point}")
        scale = np.tile([1.0 / camera.fx, 1.0 / camera.fy], n)
        self._noise = noise_px * scale
        self._offset = np.zeros(2 * n)
        if outlier_point is not None:
            self._offset[2 * outlier_point:2 * outlier_point + 2] = (
                np.asarray(outlier_px, dtype=float).reshape(2) * scale[:2])
        self._seed = int(seed)
        self._in = self.DeclareVectorInputPort("features", 2 * n)
        self.DeclareVectorOutputPort("features", 2 * n, self._CalcFeatures)

    def _CalcFeatures(self, context, output: BasicVector):
        s = self._in.Eval(context) + self._offset
        if self._noise.any():
            s = s + self._noise * instant_rng(self._seed, context.get_time()).standard_normal(s.size)
        output.SetFromVector(s)


__all__ = ["FeatureFaults"]
