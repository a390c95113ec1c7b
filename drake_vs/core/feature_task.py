"""A task of mixed features: points, lines, ellipses, moments, 3D points, theta u, ...
stacked with per-feature weights into the one law (:class:`drake_vs.core.task.ServoLaw`).

Each feature (:class:`drake_vs.core.features.base.Feature`) gives its value and interaction
matrix from the pose estimate X_CO; the goal is the pose X_CdO (cMo at the goal), where s* and
L* are evaluated once.  The law inverts the weighted task e_w = W (s - s*), L_w = W L
(W = diag of the features' weights, times a ``robust`` M-estimator's weights when given); an
angle feature contributes its wrapped error.

Measured features (``measured=True``): s comes from a detector and is passed to
:meth:`FeatureTask.terms` as ``s``; X_CO is then needed only for L's 3D information, so a law
on L* alone needs no pose (``inputs`` ("s",), else ("s", "X_CO"); unmeasured: ("X_CO",)).
What the detector measured beyond a feature's value (``measurements``) reaches the feature's L
when the feature reads it.  :attr:`FeatureTask.row_names` names the stacked rows; a feature
restricted by ``select`` contributes only those rows.  ``details``: ``rank``, the numerical rank
of the weighted L (singular values above ``rank_rcond`` times the largest).

Theory: docs/theory/conventions.md (the law, weights and rank)
"""
from __future__ import annotations

import dataclasses
from typing import Callable, Sequence

import numpy as np
from pydrake.math import RigidTransform

from drake_vs.core.features.base import Feature
from drake_vs.core.task import ServoLaw, Task, TaskTerms


@dataclasses.dataclass
class FeatureTask(Task):
    """Features of one rigid target with their weights, the goal pose X_CdO and the law;
    ``robust``: None or a callable ``weights(e) -> (m,)`` applied to the stacked error
    (after the feature weights)."""

    features: Sequence[Feature]
    X_CdO: RigidTransform
    law: ServoLaw = dataclasses.field(default_factory=ServoLaw)
    weights: Sequence[float] | None = None
    robust: Callable[[np.ndarray], np.ndarray] | None = None
    rank_rcond: float = 1e-6
    measured: bool = False

    inputs = ("X_CO",)

    def __post_init__(self):
        if self.measured:
            self.inputs = ("s", "X_CO") if self.law.needs_current else ("s",)
            if self.law.needs_current and any(getattr(f, "needs_measurement", False) for f in self.features):
                self.inputs += ("measurements",)
            else:
                self.optional_inputs = ("measurements",)
        self.features = list(self.features)
        if not self.features:
            raise ValueError("a feature task needs at least one feature")
        w = np.ones(len(self.features)) if self.weights is None else np.asarray(self.weights, float)
        if w.shape != (len(self.features),) or not np.all(np.isfinite(w)) or not np.all(w > 0):
            raise ValueError(f"one positive finite weight per feature, got {self.weights}")
        self.weights = w
        self.sizes = [int(f.size) for f in self.features]
        self.row_weights = np.repeat(w, self.sizes)
        self.s_star = np.concatenate([f.measure(self.X_CdO) for f in self.features])
        self.L_star = self._stack_L(self.s_star, self.X_CdO)

    def set_desired(self, s_star, measurements=None) -> None:
        """Replace s* by ``s_star`` (stacked, e.g. measured on an image taken at the goal pose:
        teach by showing, which cancels a measurement's bias common to both images); L* is
        re-evaluated there (its 3D information still from X_CdO).  ``measurements``: what
        the detector measured with each feature there (None, or one entry per feature): a
        feature with a ``teach(data)`` method takes its block of s* from it (a moment
        feature's goal area from the desired image), and L* uses it as L does."""
        s_star = np.array(s_star, dtype=float).reshape(-1)
        if s_star.shape != (self.size,) or not np.all(np.isfinite(s_star)):
            raise ValueError(f"s*: {self.size} finite values expected, got {s_star}")
        if measurements is None and "measurements" in self.inputs:
            raise ValueError("L at the current features needs what the detector measured with them "
                             "(measurements: a moment feature's measured moments)")
        data = None if measurements is None else self._data(measurements)
        start = 0
        for f, size, d in zip(self.features, self.sizes, data):
            if d is not None and hasattr(f, "teach"):
                s_star[start:start + size] = f.teach(d)
            start += size
        self.s_star = s_star
        self.L_star = self._stack_L(s_star, self.X_CdO, data)

    def _data(self, measurements) -> list:
        if measurements is None:
            return [None] * len(self.features)
        data = list(measurements)
        if len(data) != len(self.features):
            raise ValueError(f"measurements: one entry per feature ({len(self.features)}), got {len(data)}")
        return data

    @property
    def size(self) -> int:
        return int(sum(self.sizes))

    @property
    def row_names(self) -> list[str]:
        """The names of the stacked rows, ``<feature>.<row>`` (the order of s, L and the
        error: ``e0, e1, ...`` of the log); a kind of feature the task holds more than once
        gets its index among them (``line[2].rho``)."""
        names = [f.name for f in self.features]
        out, seen = [], {}
        for f, name in zip(self.features, names):
            k = seen.get(name, 0)
            seen[name] = k + 1
            prefix = f"{name}[{k}]" if names.count(name) > 1 else name
            out += [f"{prefix}.{r}" for r in f.row_names]
        return out

    def _split(self, s: np.ndarray) -> list[np.ndarray]:
        return np.split(np.asarray(s, dtype=float), np.cumsum(self.sizes)[:-1])

    def _stack_L(self, s: np.ndarray, X_CO: RigidTransform, data=None) -> np.ndarray:
        if data is None:            # nothing measured with the features (the goal's L*): the model's
            return np.vstack([f.interaction_matrix(si, X_CO) for f, si in zip(self.features, self._split(s))])
        return np.vstack([f.interaction_matrix_measured(si, X_CO, d) if hasattr(f, "interaction_matrix_measured")
                          else f.interaction_matrix(si, X_CO)
                          for f, si, d in zip(self.features, self._split(s), data)])

    def features_at(self, X_CO: RigidTransform) -> np.ndarray:
        """The stacked feature vector s (unweighted) at the pose X_CO."""
        return np.concatenate([f.measure(X_CO) for f in self.features])

    def error(self, s: np.ndarray) -> np.ndarray:
        """s - s* feature by feature (angles wrapped), unweighted."""
        return np.concatenate([f.error(si, ti) for f, si, ti in
                               zip(self.features, self._split(s), self._split(self.s_star))])

    def terms(self, *, xy=None, Z=None, X_CO=None, s=None, measurements=None) -> TaskTerms:
        """The terms at the measured features ``s`` (stacked, unweighted) when given, else
        at the features evaluated at X_CO; L at the current features takes its 3D
        information from X_CO (needed unless the law uses L* alone).  ``measurements``:
        what the detector measured with each feature (one entry per feature, None where
        nothing), for the features whose L reads it (``interaction_matrix_measured``)."""
        if s is None:
            if X_CO is None:
                raise ValueError("a feature task needs the pose estimate X_CO")
            s = self.features_at(X_CO)
        else:
            s = np.asarray(s, dtype=float).reshape(-1)
            if s.shape != (self.size,):
                raise ValueError(f"measured features: {self.size} values expected, got {s.shape}")
            if X_CO is None and self.law.needs_current:
                raise ValueError("L at the current features needs the pose estimate X_CO")
        e = self.error(s)
        w = self.row_weights
        if self.robust is not None:
            w = w * np.asarray(self.robust(w * e), dtype=float)
        if measurements is None and "measurements" in self.inputs:
            raise ValueError("L at the current features needs what the detector measured with them "
                             "(measurements: a moment feature's measured moments)")
        data = None if measurements is None else self._data(measurements)
        L = self._stack_L(s, X_CO, data) * w[:, None] if self.law.needs_current else None
        L_star = self.L_star * w[:, None] if self.law.needs_desired else None
        L_hat = self.law.interaction_matrix(L, L_star)
        sv = np.linalg.svd(L_hat, compute_uv=False)
        rank = int(np.sum(sv > self.rank_rcond * sv[0])) if sv.size and sv[0] > 0 else 0
        # s: the measured features (weighted), the error apart: an angle's wrapped error is
        # not s - s* (a line's theta -2.3748 against a goal near pi)
        return TaskTerms(w * s, w * self.s_star, L, L_star, error=w * e,
                         details={"rank": rank, "weights": w, "features": s})


__all__ = ["FeatureTask"]
