"""Tracking a moving target: where the goal camera pose is at time t, how far the camera
is from it, and how late it follows.

The target translates (:class:`drake_vs.core.motion.TargetTrajectory`): its frame O is at
X_WO(t) = (R_WO, p_WO(0) + offset(t)).  The goal is a camera pose relative to the target,
X_OC*, so the goal in the world moves with it: X_WC*(t) = X_WO(t) X_OC*.  Frames: W world,
O target, C camera; metres, seconds, radians.
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np
from scipy.optimize import minimize_scalar

from drake_vs.core import se3
from drake_vs.core.motion import TargetTrajectory


def target_positions(t: np.ndarray, p_WO0: np.ndarray, motion: TargetTrajectory | None) -> np.ndarray:
    """p_WO(t) (N, 3), m: the target frame's origin in the world at each time."""
    t = np.asarray(t, dtype=float).reshape(-1)
    p = np.tile(np.asarray(p_WO0, dtype=float), (t.size, 1))
    if motion is not None:
        p += np.array([motion.offset(float(s)) for s in t]).reshape(-1, 3)
    return p


def goal_poses(t: np.ndarray, X_WC_goal0, motion: TargetTrajectory | None) -> list:
    """X_WC*(t): the goal camera pose at each time, given the goal at t = 0 (the target
    translates, so the goal translates with it and keeps its orientation)."""
    p0 = X_WC_goal0.translation()
    R = X_WC_goal0.rotation()
    return [type(X_WC_goal0)(R, p) for p in target_positions(t, p0, motion)]


def pose_errors(X_WC: list, X_goal: list) -> tuple[np.ndarray, np.ndarray]:
    """(position error m, rotation error rad) of each camera pose against its goal."""
    err = [se3.pose_error(a, b) for a, b in zip(X_WC, X_goal)]
    return (np.array([e[0] for e in err], dtype=float), np.array([e[1] for e in err], dtype=float))


@dataclasses.dataclass(frozen=True)
class TrackingFigures:
    """Steady-state tracking over the last ``window`` s of a run.

    ``pixel_error_rms``: RMS over the window's samples that have the features of the
    per-point RMS pixel error (px); the pose figures use every sample (the pose is known);
    ``position_error_rms`` (m) / ``rotation_error_rms_deg``: RMS pose error against the
    moving goal; ``position_error_max`` (m); ``lag``: the delay tau (s) for which the
    goal path delayed by tau, p*(t - tau), best matches the camera path over the window
    (least RMS distance; 0 for a camera on the goal; None for a still target);
    ``samples``: how many samples the window held."""
    window: float
    samples: int
    pixel_error_rms: float | None
    position_error_rms: float | None
    rotation_error_rms_deg: float | None
    position_error_max: float | None
    lag: float | None


def _rms(x: np.ndarray) -> float | None:
    x = np.asarray(x, dtype=float)
    x = x[np.isfinite(x)]
    return float(math.sqrt(np.mean(x * x))) if x.size else None


def tracking_figures(t: np.ndarray, pixel_error_rms: np.ndarray, p_WC: np.ndarray,
                     X_WC_goal0, motion: TargetTrajectory | None, window: float,
                     rotation_error: np.ndarray | None = None) -> TrackingFigures:
    """The :class:`TrackingFigures` of a run: ``t`` (N,) s, ``pixel_error_rms`` (N,) px,
    ``p_WC`` (N, 3) camera positions (m), the goal at t = 0 (or None: no pose figures),
    the target's ``motion``, the trailing ``window`` (s), ``rotation_error`` (N,) rad."""
    t = np.asarray(t, dtype=float)
    if not (math.isfinite(window) and window > 0):
        raise ValueError(f"tracking window must be a positive number of seconds, got {window}")
    keep = t >= (t[-1] - window - 1e-12) if t.size else np.zeros(0, bool)
    pix = np.asarray(pixel_error_rms, dtype=float)[keep]
    dp_rms = dr_rms = dp_max = lag = None
    if X_WC_goal0 is not None and t.size:
        tw, pw = t[keep], np.asarray(p_WC, dtype=float)[keep]
        goal = target_positions(tw, X_WC_goal0.translation(), motion)
        dp = np.linalg.norm(pw - goal, axis=1)
        dp_rms = _rms(dp)
        dp_max = float(np.nanmax(dp)) if np.isfinite(dp).any() else None
        if rotation_error is not None:
            r = _rms(np.asarray(rotation_error, dtype=float)[keep])
            dr_rms = None if r is None else math.degrees(r)
        moving = motion is not None and (any(motion.velocity) or any(motion.amplitude))
        if moving and tw.size >= 2:
            lag = _lag(tw, pw, X_WC_goal0.translation(), motion, window)
    return TrackingFigures(float(window), int(keep.sum()), _rms(pix), dp_rms, dr_rms, dp_max, lag)


def _lag(t: np.ndarray, p: np.ndarray, p_goal0: np.ndarray, motion: TargetTrajectory,
         window: float) -> float:
    """argmin over tau in [0, window] (at most half a period of an oscillating target, where
    the cost is unimodal) of the RMS of ||p(t) - p*(t - tau)|| (bounded Brent)."""
    ok = np.all(np.isfinite(p), axis=1)
    t, p = t[ok], p[ok]

    def cost(tau: float) -> float:
        d = p - target_positions(t - tau, p_goal0, motion)
        return float(np.mean(np.sum(d * d, axis=1)))

    upper = float(window) if motion.frequency_hz <= 0 else min(float(window), 0.5 / motion.frequency_hz)
    res = minimize_scalar(cost, bounds=(0.0, upper), method="bounded",
                          options={"xatol": 1e-5})
    return float(res.x)


__all__ = ["target_positions", "goal_poses", "pose_errors", "TrackingFigures", "tracking_figures"]
