"""Subspace features of direct visual servoing (Marchand 2019, 2020): the luminance
region projected on k basis images, s = U^T (vec I - mean), L_s = U^T L_I.

* :class:`PcaBasis` -- U the first k principal components of training images (rendered
  around the goal by the caller), by numpy's thin SVD of the centred images.
* :class:`DctBasis` -- the first k coefficients of the region's 2D DCT-II (orthonormal,
  ``cv2.dct``) in zig-zag order (JPEG's: by anti-diagonal, alternating direction); U is then
  the matching DCT basis images, applied without forming it: s = zigzag(dct(I))[:k] and
  L_s's columns are zigzag(dct(column of L_I as an image))[:k].

Both take the luminance region (:class:`~drake_vs.core.features.luminance.Luminance`) as a
flat row-major vector of grey levels; ``project(v)`` gives U^T v for a vector or the columns
of a matrix (the mean is subtracted by ``value`` only).  Bases save to / load from ``.npz``.

Theory: docs/theory/photometric.md
"""
from __future__ import annotations

import dataclasses

import cv2
import numpy as np


def zigzag_indices(rows: int, cols: int) -> np.ndarray:
    """Flat (row-major) indices of a (rows, cols) array in zig-zag order: by anti-diagonal
    i + j, odd diagonals top to bottom, even ones bottom to top (JPEG's order)."""
    i, j = np.meshgrid(np.arange(rows), np.arange(cols), indexing="ij")
    d = (i + j).ravel()
    # along a diagonal: even d runs up (decreasing i), odd d runs down (increasing i)
    along = np.where(d % 2 == 0, -i.ravel(), i.ravel())
    order = np.lexsort((along, d))
    return order


@dataclasses.dataclass(frozen=True)
class PcaBasis:
    """``mean`` (m,) and ``U`` (m, k), orthonormal columns, of a region of ``shape``."""

    mean: np.ndarray
    U: np.ndarray
    shape: tuple[int, int]
    kind = "pca"

    def __post_init__(self):
        # U^T as contiguous rows and U^T mean, once: the projections are (k, m) @ (m,)
        Ut = np.ascontiguousarray(np.asarray(self.U, dtype=float).T)
        object.__setattr__(self, "_Ut", Ut)
        object.__setattr__(self, "_Ut_mean", Ut @ np.asarray(self.mean, dtype=float))

    @property
    def k(self) -> int:
        return self.U.shape[1]

    @staticmethod
    def fit(images: np.ndarray, k: int, shape: tuple[int, int]) -> "PcaBasis":
        """The k leading principal components of ``images`` (N, m): N >= k training regions."""
        X = np.asarray(images, dtype=float)
        if X.ndim != 2 or X.shape[1] != shape[0] * shape[1]:
            raise ValueError(f"training images must be (N, {shape[0] * shape[1]}), got {X.shape}")
        if not 1 <= k <= min(X.shape):
            raise ValueError(f"PCA needs 1 <= k <= min(N, m) = {min(X.shape)}, got k = {k}")
        mean = X.mean(axis=0)
        _, S, Vt = np.linalg.svd(X - mean, full_matrices=False)
        if S[k - 1] <= 1e-9 * max(S[0], 1e-300):
            raise ValueError(f"the training images span fewer than k = {k} directions "
                             "(textureless, or too few distinct views)")
        return PcaBasis(mean=mean, U=np.ascontiguousarray(Vt[:k].T), shape=tuple(shape))

    def project(self, v: np.ndarray) -> np.ndarray:
        return self._Ut @ v

    def value(self, region: np.ndarray) -> np.ndarray:
        return self._Ut @ region - self._Ut_mean

    def save(self, path: str) -> None:
        np.savez(path, kind="pca", mean=self.mean, U=self.U, shape=np.array(self.shape))


@dataclasses.dataclass(frozen=True)
class DctBasis:
    """The first ``k`` zig-zag DCT coefficients of a region of ``shape`` (even sides:
    ``cv2.dct`` takes even-sized arrays)."""

    k: int
    shape: tuple[int, int]
    kind = "dct"

    def __post_init__(self):
        h, w = self.shape
        if h % 2 or w % 2:
            raise ValueError(f"the DCT needs a region of even sides (cv2.dct), got {w}x{h}")
        if not 1 <= self.k <= h * w:
            raise ValueError(f"the DCT has 1 <= k <= {h * w} coefficients, got k = {self.k}")
        object.__setattr__(self, "_order", zigzag_indices(h, w)[:self.k])

    def project(self, v: np.ndarray) -> np.ndarray:
        h, w = self.shape
        if v.ndim == 1:
            return cv2.dct(np.ascontiguousarray(v.reshape(h, w), dtype=float)).ravel()[self._order]
        return np.column_stack([self.project(np.ascontiguousarray(v[:, j])) for j in range(v.shape[1])])

    def value(self, region: np.ndarray) -> np.ndarray:
        return self.project(region)

    def save(self, path: str) -> None:
        np.savez(path, kind="dct", k=self.k, shape=np.array(self.shape))


def load_basis(path: str):
    """A basis saved by ``save``."""
    with np.load(path, allow_pickle=False) as f:
        kind = str(f["kind"])
        shape = tuple(int(s) for s in f["shape"])
        if kind == "pca":
            return PcaBasis(mean=f["mean"], U=f["U"], shape=shape)
        return DctBasis(k=int(f["k"]), shape=shape)


__all__ = ["zigzag_indices", "PcaBasis", "DctBasis", "load_basis"]
