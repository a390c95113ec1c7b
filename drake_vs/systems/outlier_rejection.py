"""RANSAC outlier rejection of the point features, as its own small system."""
from __future__ import annotations

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem

from drake_vs.perception.outliers import ransac_inliers


class OutlierRejection(LeafSystem):
    """Replaces the point features that disagree with the target's pose by where that pose
    puts them (:func:`drake_vs.perception.outliers.ransac_inliers`).

    .. code-block:: yaml

        name: outlier_rejection
        input_ports:
        - features      # 2n normalised image coordinates (x1, y1, ...), NaN when unseen
        output_ports:
        - features      # 2n, the outliers replaced by the inliers' reprojection
        - inliers       # n, 1.0 for an inlier, 0.0 for an outlier or an unseen point

    ``object_points`` (n, 3) m in O; ``threshold`` the inlier reprojection error
    (normalised units).  An unseen point stays NaN (the law's own rule for it applies).
    """

    def __init__(self, object_points, threshold: float):
        super().__init__()
        self._P = np.asarray(object_points, dtype=float).reshape(-1, 3)
        n = self._P.shape[0]
        if not threshold > 0:
            raise ValueError(f"threshold must be positive, got {threshold}")
        self._threshold = float(threshold)
        self._in = self.DeclareVectorInputPort("features", 2 * n)
        self.DeclareVectorOutputPort("features", 2 * n, self._CalcFeatures)
        self.DeclareVectorOutputPort("inliers", n, self._CalcInliers)

    def _split(self, context):
        xy = self._in.Eval(context).reshape(-1, 2)
        mask, model = ransac_inliers(xy, self._P, self._threshold)
        return xy, mask, model

    def _CalcFeatures(self, context, output: BasicVector):
        xy, mask, model = self._split(context)
        out = np.where(mask[:, None], xy, model)
        out[~np.all(np.isfinite(xy), axis=1)] = np.nan
        output.SetFromVector(out.reshape(-1))

    def _CalcInliers(self, context, output: BasicVector):
        output.SetFromVector(self._split(context)[1].astype(float))


__all__ = ["OutlierRejection"]
