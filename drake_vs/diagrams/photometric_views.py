"""The rendered views of a photometric scene around its goal: the PCA subspace's training views
(look-at views of the goal's fixation point), their rendered regions, and the PCA basis
trained on them, read from or written to a cache file.

The scene is a :class:`~drake_vs.diagrams.photometric.TexturedScene` (or anything with its
``render(X_WC) -> (grey, depth)``), the feature a
:class:`~drake_vs.core.features.luminance.Luminance` (its region's ``value`` and ``shape``).
Where the cache file is and what its key holds is the caller's (the app names it after the
scenario)."""
from __future__ import annotations

import math
import os

import numpy as np
from pydrake.math import RigidTransform, RotationMatrix

from drake_vs.core.features.subspace import PcaBasis, load_basis
from drake_vs.core.se3 import look_at


def training_views(X_WO: RigidTransform, X_goal: RigidTransform, *, views: int, position_noise: float,
                   roll_deg: float, seed: int) -> list[RigidTransform]:
    """The PCA's training camera poses: ``views`` look-at views of the goal's fixation point
    (where the goal's optical axis meets the plane z = 0 of the panel frame X_WO), from the goal
    position X_goal moved uniformly in +/- ``position_noise`` m, rolled uniformly by
    +/- ``roll_deg``; seeded by ``seed``."""
    p, R = X_goal.translation(), X_goal.rotation().matrix()
    n, o = X_WO.rotation().matrix()[:, 2], X_WO.translation()
    z = R[:, 2]
    s = float(n @ (o - p)) / float(n @ z)
    fixation = p + s * z
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(views):
        position = p + rng.uniform(-position_noise, position_noise, 3)
        X = look_at(position, fixation, R[:, 0])
        roll = math.radians(rng.uniform(-roll_deg, roll_deg))
        out.append(X @ RigidTransform(RotationMatrix.MakeZRotation(roll), np.zeros(3)))
    return out


def render_regions(scene, feature, views) -> np.ndarray:
    """(len(views), region pixels): the feature's value of the scene rendered at each view X_WC."""
    return np.array([feature.value(scene.render(X)[0]) for X in views])


def pca_basis(scene, feature, views, k: int, cache_path: str | None = None) -> tuple[PcaBasis, bool]:
    """(the PCA basis of ``k`` vectors of the regions rendered at ``views``, read from the cache):
    a basis of the feature's size and ``k`` at ``cache_path`` is read (True); else (no file, a
    damaged one, another shape) the views are rendered, the basis trained and written there
    atomically (False).  ValueError when the views do not give ``k`` directions
    (:meth:`~drake_vs.core.features.subspace.PcaBasis.fit`)."""
    if cache_path is not None and os.path.exists(cache_path):
        try:
            basis = load_basis(cache_path)
            if basis.U.shape == (feature.size, k):
                return basis, True
        except (OSError, ValueError, KeyError):
            pass                            # a damaged cache file: train again
    basis = PcaBasis.fit(render_regions(scene, feature, views), k, feature.shape)
    if cache_path is not None:
        os.makedirs(os.path.dirname(cache_path), exist_ok=True)
        tmp = cache_path + f".{os.getpid()}.tmp.npz"
        basis.save(tmp)
        os.replace(tmp, cache_path)
    return basis, False


__all__ = ["training_views", "render_regions", "pca_basis"]
