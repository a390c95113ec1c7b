"""A learned relative-pose regressor (Bateux et al. 2018): a small CNN on the stacked current
and desired grey regions predicting the pose of the desired camera in the current one.

    [I, I*] -> (normalise) -> encoder of :func:`~drake_vs.perception.learned_embedding.build_network`
            (two input channels) -> tanh -> linear (6) -> times the label scale
            = (t (m), theta u (rad)) of X_C_Cd

The label scale (the training labels' standard deviations, :class:`~drake_vs.perception.
learned_training.TrainingResult`) is saved with the model.  :meth:`LearnedPose.estimate`
returns X_C_Cd as a Drake ``RigidTransform`` (theta u to a rotation by Drake's
``AngleAxis``), and the time the network took (s).

``at_goal="subtract"`` (default): the network's output for the desired image itself (its
bias at the goal) is subtracted from every output, as Bateux et al. 2018 servo on the
difference of the network's poses for the current and the desired image -- so the loop's
fixed point is the goal image exactly, whatever the network's error there; "keep": the
output as it is.
"""
from __future__ import annotations

import copy
import time

import numpy as np
from pydrake.common.eigen_geometry import AngleAxis
from pydrake.math import RigidTransform, RotationMatrix

from drake_vs.perception import learned_threads
from drake_vs.perception.learned_embedding import EncoderSpec, require_torch


def pose_of(label: np.ndarray) -> RigidTransform:
    """(t, theta u) (m, rad) to the RigidTransform (Drake's AngleAxis; a zero angle: identity)."""
    t, tu = np.asarray(label[:3], float), np.asarray(label[3:6], float)
    angle = float(np.linalg.norm(tu))
    R = RotationMatrix() if angle < 1e-15 else RotationMatrix(AngleAxis(angle, tu / angle))
    return RigidTransform(R, t)


class LearnedPose:
    """X_C_Cd from the current grey region (H, W) and the desired one given at construction.
    ``network``: the trained 2-channel network (pose head included), ``spec`` its shape,
    ``label_scale`` (6,) the output scale, ``dtype`` float64 (default) or float32; ``threads``:
    torch's intra-op threads while it runs (process-wide, set before each inference and left
    so: :mod:`~drake_vs.perception.learned_threads`; None: torch's count as it is)."""

    def __init__(self, network, spec: EncoderSpec, desired_region: np.ndarray, label_scale, dtype: str = "float64",
                 at_goal: str = "subtract", threads: int | None = None):
        self.torch = require_torch()
        if dtype not in ("float32", "float64"):
            raise ValueError(f"dtype must be float32 or float64, got {dtype!r}")
        self.threads = learned_threads.checked(threads)
        self.spec = spec
        self.dtype = getattr(self.torch, dtype)
        self.network = copy.deepcopy(network).eval().to(self.dtype)     # the caller's stays as it was
        for p in self.network.parameters():
            p.requires_grad_(False)
        desired = np.asarray(desired_region, dtype=np.float64).reshape(spec.shape)
        self._desired = (desired - spec.mean) / spec.std
        self.label_scale = np.asarray(label_scale, dtype=float).reshape(6)
        if not (np.all(np.isfinite(self.label_scale)) and np.all(self.label_scale > 0)):
            raise ValueError(f"the label scale must be 6 positive numbers, got {label_scale}")
        if at_goal not in ("subtract", "keep"):
            raise ValueError(f"at_goal must be 'subtract' or 'keep', got {at_goal!r}")
        self.bias = np.zeros(6)
        if at_goal == "subtract":
            self.bias = self.label(desired)

    def label(self, region: np.ndarray) -> np.ndarray:
        """The predicted (t, theta u) of X_C_Cd (m, rad)."""
        x = (np.asarray(region, dtype=np.float64).reshape(self.spec.shape) - self.spec.mean) / self.spec.std
        stacked = np.ascontiguousarray(np.stack([x, self._desired])[None])
        learned_threads.use(self.torch, self.threads)
        with self.torch.no_grad():
            out = self.network(self.torch.from_numpy(stacked).to(self.dtype))[0].double().numpy()
        return out * self.label_scale - self.bias

    def estimate(self, region: np.ndarray) -> tuple[RigidTransform, float]:
        """(X_C_Cd, the inference time in s)."""
        t0 = time.perf_counter()
        label = self.label(region)
        return pose_of(label), time.perf_counter() - t0


__all__ = ["LearnedPose", "pose_of"]
