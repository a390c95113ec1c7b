"""Batched IBVS for Monte Carlo campaigns: R independent free-flying-camera runs stepped at once.

Everything here is plain numpy and vectorised over the run axis R (no Python
loop over runs); the Python loops that remain run over the 6x6 structure of the
normal equations only.  Shapes put the run axis first: R runs of n points each
(the same n for every run, n >= 3, typically 4 or more).

Conventions (as in the rest of the package):

* camera frame C: X right, Y down, Z forward; normalised image coordinates
  x = X/Z, y = Y/Z (dimensionless); depths Z in m;
* camera twist (vx, vy, vz, wx, wy, wz) in the camera frame, m/s and rad/s
  (a body twist);
* point interaction matrix rows as :func:`drake_vs.features.point.point_interaction_matrix`,
  features stacked per point (x1, y1, x2, y2, ...), error e = s - s*;
* free-flying update X_WC <- X_WC * exp(twist * T), the exact SE(3) exponential.

The control law is the classic v = -lambda L_hat^+ e of :class:`drake_vs.task.ServoLaw`
with a constant gain, without the optional continuity, feed-forward and
saturation terms.
"""
from __future__ import annotations

import numpy as np

__all__ = ["batch_servo_step", "batch_se3_exp", "BatchFreeFlyingIbvs"]

_INTERACTIONS = ("current", "desired", "mean")
_SMALL_ANGLE = 1e-3          # rad; below it batch_se3_exp uses Taylor series (error < 1e-21)
_PIVOT_RTOL = 1e-12          # Cholesky pivot d_j <= rtol * A_jj counts as non-positive


# --- interaction matrix and normal equations, run axis last internally -----------------------

def _columns(x, y, iz):
    """Columns of the stacked interaction matrix, shape (6, 2, n, R).

    ``x``, ``y``, ``iz`` = 1/Z have shape (n, R).  [:, 0] are the x-rows, [:, 1]
    the y-rows of each point, so C[:, k, i, r] is row (2 i + k) of run r's L.
    """
    n, R = x.shape
    C = np.empty((6, 2, n, R))
    xy = x * y
    np.negative(iz, out=C[0, 0])
    C[1, 0] = 0.0
    np.multiply(x, iz, out=C[2, 0])
    C[3, 0] = xy
    np.multiply(x, x, out=C[4, 0])
    C[4, 0] += 1.0
    np.negative(C[4, 0], out=C[4, 0])
    C[5, 0] = y
    C[0, 1] = 0.0
    C[1, 1] = C[0, 0]
    np.multiply(y, iz, out=C[2, 1])
    np.multiply(y, y, out=C[3, 1])
    C[3, 1] += 1.0
    np.negative(xy, out=C[4, 1])
    np.negative(x, out=C[5, 1])
    return C


def _cholesky_solve(A, b, pivot_rtol=_PIVOT_RTOL):
    """Solve A u = b for R symmetric positive definite 6x6 systems at once.

    ``A`` (6, 6, R) (only its lower triangle is read), ``b`` (6, R); returns u
    (R, 6).  Hand-unrolled Cholesky A = G G^T over arrays of shape (R,), then the
    two triangular solves.  A run whose pivot d_j (the squared diagonal of G) is
    not above ``pivot_rtol * A_jj`` -- non-positive, or so small that column j is
    numerically in the span of the previous ones -- gets NaN, never garbage.
    """
    m = A.shape[0]
    G = [[None] * m for _ in range(m)]       # G[i][j], i >= j, lower factor
    inv = [None] * m                         # 1 / G[j][j]
    pivots = np.empty((m, A.shape[-1]))
    with np.errstate(invalid="ignore", divide="ignore"):
        for j in range(m):
            Gj = G[j]
            d = A[j, j]
            for k in range(j):
                d = d - Gj[k] * Gj[k]
            pivots[j] = d
            inv[j] = 1.0 / np.sqrt(d)            # NaN (or inf) for a bad pivot
            for i in range(j + 1, m):
                Gi = G[i]
                s = A[i, j]
                for k in range(j):
                    s = s - Gi[k] * Gj[k]
                Gi[j] = s * inv[j]
        # forward: G y = b
        y = [None] * m
        for i in range(m):
            s = b[i]
            for k in range(i):
                s = s - G[i][k] * y[k]
            y[i] = s * inv[i]
        # backward: G^T u = y
        u = np.empty((A.shape[-1], m))
        for i in range(m - 1, -1, -1):
            s = y[i]
            for k in range(i + 1, m):
                s = s - G[k][i] * u[:, k]
            u[:, i] = s * inv[i]
        diag = A[np.arange(m), np.arange(m)]
        bad = ~np.all(pivots > pivot_rtol * diag, axis=0)      # NaN pivots count as bad
    if bad.any():
        u[bad] = np.nan
    return u


def _servo_twists(x, y, iz, e, x_star, y_star, iz_star, gain, interaction, damping,
                  pivot_rtol):
    """Core of :func:`batch_servo_step`, run axis last: x, y, iz (n, R), e (2, n, R)."""
    if interaction == "current":
        C = _columns(x, y, iz)
    elif interaction == "desired":
        C = _columns(x_star, y_star, iz_star)
    else:
        C = _columns(x, y, iz)
        C += _columns(x_star, y_star, iz_star)
        C *= 0.5
    m = C.shape[1] * C.shape[2]
    C = C.reshape(6, m, -1)
    A = np.einsum("ikr,jkr->ijr", C, C)            # L_hat^T L_hat, (6, 6, R)
    if damping:
        A[np.arange(6), np.arange(6)] += damping * damping
    b = np.einsum("ikr,kr->ir", C, e.reshape(m, -1))   # L_hat^T e, (6, R)
    u = _cholesky_solve(A, b, pivot_rtol)              # L_hat^+ e, (R, 6)
    gain = np.asarray(gain, dtype=float)
    u *= -gain[:, None] if gain.ndim else -gain
    return u


def _as_run_last(xy, Z, R, n, name):
    """(R or broadcast, n, 2) and (R or broadcast, n) -> x, y, 1/Z each (n, R), contiguous."""
    xy = np.broadcast_to(np.asarray(xy, dtype=float), (R, n, 2))
    xy_T = np.ascontiguousarray(xy.transpose(2, 1, 0))
    if Z is None:
        return xy_T[0], xy_T[1], None
    Z = np.broadcast_to(np.asarray(Z, dtype=float), (R, n))
    return xy_T[0], xy_T[1], np.ascontiguousarray(1.0 / Z.T)


def batch_servo_step(xy, Z, xy_star, Z_star=None, gain=0.5, interaction="current",
                     damping=0.0, *, pivot_rtol: float = _PIVOT_RTOL) -> np.ndarray:
    """Camera twists v = -gain * L_hat^+ e of R point-IBVS runs at once, shape (R, 6).

    Parameters (R runs, n points each, normalised image coordinates, depths in m):

    * ``xy`` (R, n, 2): current x = X/Z, y = Y/Z of each point;
    * ``Z`` (R, n): the depths the current interaction matrix uses (m); may be
      None with ``interaction="desired"``;
    * ``xy_star`` (R, n, 2) or broadcastable, e.g. (n, 2): desired features s*;
    * ``Z_star`` (R, n) or broadcastable: desired depths, needed for "desired"
      and "mean";
    * ``gain``: lambda in 1/s, a scalar or one per run (R,);
    * ``interaction``: L_hat = L(s, Z) ("current"), L(s*, Z*) ("desired") or
      their mean (L + L*)/2 ("mean");
    * ``damping``: mu >= 0 (in the units of L's singular values).

    Returns the camera twists (vx, vy, vz, wx, wy, wz) in the camera frame, m/s
    and rad/s, with e = s - s* stacked (x1, y1, x2, y2, ...).

    L_hat^+ e is computed from the normal equations (L_hat^T L_hat + mu^2 I) u = L_hat^T e
    by a Cholesky factorisation vectorised over runs.  With ``damping=0`` this is
    exactly the pseudo-inverse solution for a full-column-rank L_hat (rank 6:
    n >= 3 points in general position, not collinear nor on the critical
    cylinder, depths > 0); its relative accuracy is about cond(L_hat)^2 * 1e-16,
    i.e. 1e-10 for cond 1e3.  With ``damping > 0`` it is the damped least
    squares solution of :class:`drake_vs.linalg.DampedLeastSquares`.  Runs whose
    L_hat is (numerically) rank-deficient have no unique solution: a pivot of
    the factorisation that is not above ``pivot_rtol * A_jj`` (A = L_hat^T L_hat
    + mu^2 I; the default 1e-12 means a column of L_hat within about 1e-6 rad of
    the span of the previous ones) makes that run's twist NaN rather than
    garbage.  Use ``damping > 0`` for such runs (the SVD-truncated
    :class:`drake_vs.linalg.PseudoInverse` of the scalar path is not reproduced).
    """
    interaction = str(getattr(interaction, "value", interaction))
    if interaction not in _INTERACTIONS:
        raise ValueError(f"interaction must be one of {', '.join(_INTERACTIONS)}, got {interaction!r}")
    if not damping >= 0.0:
        raise ValueError(f"damping must be >= 0, got {damping}")
    xy = np.asarray(xy, dtype=float)
    if xy.ndim != 3 or xy.shape[-1] != 2:
        raise ValueError(f"xy must have shape (R, n, 2), got {xy.shape}")
    R, n = xy.shape[:2]
    if n < 3:
        raise ValueError(f"IBVS on points needs at least 3 points per run, got {n}")
    if interaction != "current" and Z_star is None:
        raise ValueError(f"the '{interaction}' interaction matrix needs the desired depths Z_star")
    if interaction != "desired" and Z is None:
        raise ValueError(f"the '{interaction}' interaction matrix needs the current depths Z")
    x, y, iz = _as_run_last(xy, Z if interaction != "desired" else None, R, n, "xy")
    xs, ys, izs = _as_run_last(xy_star, Z_star, R, n, "xy_star")
    e = np.stack([x - xs, y - ys])
    return _servo_twists(x, y, iz, e, xs, ys, izs, gain, interaction, damping, pivot_rtol)


# --- SE(3) exponential --------------------------------------------------------------------

def batch_se3_exp(twists, dt: float = 1.0) -> np.ndarray:
    """Exact SE(3) exponentials of R body twists held for ``dt`` s: (R, 4, 4) transforms.

    Vectorised twin of :func:`drake_vs.se3.se3_exp`; it exists only because
    Drake's ``RigidTransform`` is not vectorised (one Python call per pose).
    ``twists`` (R, 6) = (vx, vy, vz, wx, wy, wz) in the moving frame, m/s and
    rad/s; row r of the result is X_AB with X_WC(t + dt) = X_WC(t) @ X_AB.

    Closed form, with w = omega dt, v = v_lin dt, theta = |w|:
    R = cos(theta) I + A [w]x + B w w^T (Rodrigues) and p = V v with the SO(3)
    left Jacobian V = A I + B [w]x + C w w^T, where A = sin(theta)/theta,
    B = (1 - cos theta)/theta^2, C = (theta - sin theta)/theta^3.  Below
    1e-3 rad A, B, C come from their Taylor series to theta^4 (truncation error
    below 1e-21).
    """
    tw = np.asarray(twists, dtype=float)
    if tw.ndim != 2 or tw.shape[1] != 6:
        raise ValueError(f"twists must have shape (R, 6), got {tw.shape}")
    v = tw[:, :3] * dt
    w = tw[:, 3:] * dt
    wx, wy, wz = w[:, 0], w[:, 1], w[:, 2]
    th2 = wx * wx + wy * wy + wz * wz
    th = np.sqrt(th2)
    small = th < _SMALL_ANGLE
    safe = np.where(small, 1.0, th)
    s = np.sin(safe)
    h = np.sin(0.5 * safe)
    A = s / safe
    B = 2.0 * h * h / (safe * safe)            # (1 - cos)/theta^2 without cancellation
    C = (safe - s) / (safe * safe * safe)
    if small.any():
        t2 = th2[small]
        A[small] = 1.0 - t2 / 6.0 * (1.0 - t2 / 20.0)
        B[small] = 0.5 - t2 / 24.0 * (1.0 - t2 / 30.0)
        C[small] = 1.0 / 6.0 - t2 / 120.0 * (1.0 - t2 / 42.0)
    c = 1.0 - B * th2                           # cos(theta)
    X = np.empty((tw.shape[0], 4, 4))
    Rm = X[:, :3, :3]
    np.multiply((B[:, None] * w)[:, :, None], w[:, None, :], out=Rm)     # B w w^T
    Aw = A[:, None] * w
    Rm[:, 0, 0] += c
    Rm[:, 1, 1] += c
    Rm[:, 2, 2] += c
    Rm[:, 0, 1] -= Aw[:, 2]
    Rm[:, 1, 0] += Aw[:, 2]
    Rm[:, 0, 2] += Aw[:, 1]
    Rm[:, 2, 0] -= Aw[:, 1]
    Rm[:, 1, 2] -= Aw[:, 0]
    Rm[:, 2, 1] += Aw[:, 0]
    vx, vy, vz = v[:, 0], v[:, 1], v[:, 2]
    wxv = np.stack([wy * vz - wz * vy, wz * vx - wx * vz, wx * vy - wy * vx], axis=1)
    wv = wx * vx + wy * vy + wz * vz
    X[:, :3, 3] = A[:, None] * v + B[:, None] * wxv + (C * wv)[:, None] * w
    X[:, 3, :3] = 0.0
    X[:, 3, 3] = 1.0
    return X


# --- the batched free-flying-camera loop ----------------------------------------------------

class BatchFreeFlyingIbvs:
    """R free-flying-camera point-IBVS runs, stepped together (true depth, no delay).

    The batched twin of :func:`drake_vs.free_flying.MakeFreeFlyingDiagram` for a
    constant gain and the SVD-free normal-equation solve of :func:`batch_servo_step`.

    * ``X_WC`` (R, 4, 4): initial camera poses in the world (m), homogeneous;
    * ``p_W`` (n, 3) or (R, n, 3): target points in the world frame (m);
    * ``xy_star`` (n, 2) or (R, n, 2): desired normalised coordinates s*;
    * ``period``: the servo period T (s); ``gain``: lambda (1/s), scalar or (R,);
    * ``interaction``, ``Z_star`` (R or broadcast, n; m), ``damping``: as in
      :func:`batch_servo_step`.

    Each :meth:`step` projects the points from the current poses, computes the
    twists from the true depths, and applies them over one period:
    X_WC <- X_WC @ exp(twist T).  A run with a point at Z <= 0, or whose solve
    failed (NaN twist), is held still for that step (twist 0), as the Drake
    controller does for an invalid view.  Image bounds are not checked.
    """

    def __init__(self, X_WC, p_W, xy_star, period: float, gain=0.5, *,
                 interaction: str = "current", Z_star=None, damping: float = 0.0):
        X_WC = np.array(X_WC, dtype=float)
        if X_WC.ndim != 3 or X_WC.shape[1:] != (4, 4):
            raise ValueError(f"X_WC must have shape (R, 4, 4), got {X_WC.shape}")
        if not period > 0:
            raise ValueError(f"period must be positive, got {period}")
        R = X_WC.shape[0]
        p_W = np.asarray(p_W, dtype=float)
        n = p_W.shape[-2]
        self.X_WC = X_WC
        self.p_W = np.broadcast_to(p_W, (R, n, 3))
        self.period = float(period)
        self.gain = gain
        self.interaction = str(getattr(interaction, "value", interaction))
        self.damping = float(damping)
        self.xy_star = np.broadcast_to(np.asarray(xy_star, dtype=float), (R, n, 2))
        self.Z_star = None if Z_star is None else np.broadcast_to(
            np.asarray(Z_star, dtype=float), (R, n))
        # desired features, run axis last, for the internal solver
        self._xs, self._ys, self._izs = _as_run_last(self.xy_star, self.Z_star, R, n, "xy_star")
        if self.interaction != "current" and self._izs is None:
            raise ValueError(f"the '{self.interaction}' interaction matrix needs Z_star")
        self.twist = np.zeros((R, 6))          # twist applied over the last step
        self.steps = 0

    @property
    def num_runs(self) -> int:
        return self.X_WC.shape[0]

    @property
    def num_points(self) -> int:
        return self.p_W.shape[1]

    def points_in_camera(self) -> np.ndarray:
        """p_C (R, n, 3): the target points in each camera frame (m)."""
        R_WC = self.X_WC[:, :3, :3]
        d = self.p_W - self.X_WC[:, None, :3, 3]
        return d @ R_WC                                  # row-vector form of R_CW (p_W - p_WC)

    def project(self):
        """(xy (R, n, 2) normalised coordinates, Z (R, n) depths in m) at the current poses."""
        p_C = self.points_in_camera()
        Z = p_C[..., 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            return p_C[..., :2] / Z[..., None], Z

    def step(self):
        """One servo period for every run: returns (error_norm (R,), visible (R,) bool).

        ``error_norm`` = ||s - s*|| at the poses *before* the update (normalised
        units; NaN for a run with a point at Z <= 0), the quantity the Drake
        diagram logs as ``diagnostics[0]`` at the same step; ``visible`` is True
        where every point has Z > 0.
        """
        p_C = self.points_in_camera().transpose(2, 1, 0)      # (3, n, R) view
        Z = p_C[2]
        visible = np.all(Z > 0.0, axis=0)
        with np.errstate(divide="ignore", invalid="ignore"):
            iz = 1.0 / Z
            x = p_C[0] * iz
            y = p_C[1] * iz
            e = np.stack([x - self._xs, y - self._ys])     # (2, n, R)
            err = np.sqrt(np.einsum("kir,kir->r", e, e))
            twist = _servo_twists(x, y, iz, e, self._xs, self._ys, self._izs, self.gain,
                                  self.interaction, self.damping, _PIVOT_RTOL)
        err[~visible] = np.nan
        ok = visible & np.isfinite(twist).all(axis=1)
        if not ok.all():
            twist[~ok] = 0.0
        self.twist = twist
        self.X_WC = self.X_WC @ batch_se3_exp(twist, self.period)
        self.steps += 1
        return err, visible
