"""Batched IBVS for Monte Carlo campaigns: R independent free-flying-camera runs stepped at once.

Everything here is plain numpy and vectorised over the run axis R (no Python
loop over runs); the Python loops that remain run over the 6x6 structure of the
normal equations only.  Public shapes put the run axis first: R runs of n
points each (the same n for every run, n >= 3, typically 4 or more).
Internally arrays keep the run axis *last* (contiguous (R,) rows), which is
what makes the hand-unrolled 6x6 algebra fast.

Conventions (as in the rest of the package):

* camera frame C: X right, Y down, Z forward; normalised image coordinates
  x = X/Z, y = Y/Z (dimensionless); depths Z in m; world frame W, poses X_WC
  as 4x4 homogeneous transforms (translation in m);
* camera twist (vx, vy, vz, wx, wy, wz) in the camera frame, m/s and rad/s
  (a body twist);
* point interaction matrix rows as :func:`drake_vs.core.features.point.point_interaction_matrix`,
  features stacked per point (x1, y1, x2, y2, ...), error e = s - s*;
* free-flying update X_WC <- X_WC * exp(twist * T), the exact SE(3) exponential.

The control law is the classic v = -lambda L_hat^+ e of :class:`drake_vs.core.task.ServoLaw`
with a constant gain, without the optional continuity, feed-forward and
saturation terms.
"""
from __future__ import annotations

import numpy as np

__all__ = ["batch_servo_step", "batch_se3_exp", "BatchFreeFlyingIbvs"]

_INTERACTIONS = ("current", "desired", "mean")
_SMALL_ANGLE = 1e-3          # rad; below it batch_se3_exp uses Taylor series (error < 1e-21)
_PIVOT_RTOL = 1e-8           # a Cholesky pivot d_j <= rtol * A_jj counts as non-positive
_DIAG = (np.arange(6), np.arange(6))


# --- interaction matrix and normal equations (run axis last) --------------------------------

def _columns(x, y, iz):
    """Columns of the stacked interaction matrices, shape (6, 2, n, R).

    ``x``, ``y``, ``iz`` = 1/Z have shape (n, R).  C[:, 0] holds the x-rows and
    C[:, 1] the y-rows of each point: C[:, k, i, r] is row 2 i + k of run r's L.
    """
    n, R = x.shape
    C = np.empty((6, 2, n, R))
    xy = x * y
    np.negative(iz, out=C[0, 0])
    C[1, 0] = 0.0
    np.multiply(x, iz, out=C[2, 0])
    C[3, 0] = xy
    np.multiply(x, x, out=C[4, 0])
    np.subtract(-1.0, C[4, 0], out=C[4, 0])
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

    ``A`` (6, 6, R) (only its upper triangle A[i, j], j >= i, is read), ``b``
    (6, R); returns u (6, R).  Hand-unrolled Cholesky A = G G^T over arrays of
    shape (R,), then the two triangular solves.  A run with a pivot d_j (the
    square of G_jj) not above ``pivot_rtol * A_jj`` -- non-positive, NaN, or so
    small that column j is numerically in the span of the previous ones -- gets
    a NaN solution, never garbage.
    """
    m = A.shape[0]
    G = [[None] * m for _ in range(m)]       # G[i][j], i >= j: the lower factor
    inv = [None] * m                         # 1 / G_jj
    pivots = np.empty((m, A.shape[-1]))
    with np.errstate(invalid="ignore", divide="ignore"):
        for j in range(m):
            Gj = G[j]
            d = A[j, j]
            for k in range(j):
                d = d - Gj[k] * Gj[k]
            pivots[j] = d
            inv[j] = 1.0 / np.sqrt(d)        # NaN or inf for a bad pivot
            for i in range(j + 1, m):
                Gi = G[i]
                s = A[j, i]
                for k in range(j):
                    s = s - Gi[k] * Gj[k]
                Gi[j] = s * inv[j]
        y = [None] * m                       # forward: G y = b
        for i in range(m):
            s = b[i]
            for k in range(i):
                s = s - G[i][k] * y[k]
            y[i] = s * inv[i]
        u = np.empty_like(pivots)            # backward: G^T u = y
        for i in range(m - 1, -1, -1):
            s = y[i]
            for k in range(i + 1, m):
                s = s - G[k][i] * u[k]
            np.multiply(s, inv[i], out=u[i])
        bad = ~np.all(pivots > pivot_rtol * A[_DIAG], axis=0)   # NaN compares False
    if bad.any():
        u[:, bad] = np.nan
    return u


def _servo_twists(x, y, iz, e, x_star, y_star, iz_star, gain, interaction, damping, pivot_rtol):
    """Core of :func:`batch_servo_step`, run axis last: x, y, iz (n, R), e (2, n, R) -> (6, R)."""
    if interaction == "current":
        C = _columns(x, y, iz)
    elif interaction == "desired":
        C = _columns(x_star, y_star, iz_star)
    else:
        C = _columns(x, y, iz)
        C += _columns(x_star, y_star, iz_star)
        C *= 0.5
    R = C.shape[-1]
    C = C.reshape(6, -1, R)
    A = np.empty((6, 6, R))                 # upper triangle of L_hat^T L_hat
    for i in range(6):
        np.einsum("kr,jkr->jr", C[i], C[i:], out=A[i, i:])
    if damping:
        A[_DIAG] += damping * damping
    b = np.einsum("ikr,kr->ir", C, e.reshape(-1, R))   # L_hat^T e
    u = _cholesky_solve(A, b, pivot_rtol)              # L_hat^+ e
    gain = np.asarray(gain, dtype=float)
    u *= -gain
    return u


def _run_last(a, shape):
    """Broadcast ``a`` to ``shape`` (run axis first) and return it contiguous with axes reversed."""
    a = np.broadcast_to(np.asarray(a, dtype=float), shape)
    return np.ascontiguousarray(a.T)


def batch_servo_step(xy, Z, xy_star, Z_star=None, gain=0.5, interaction="current",
                     damping=0.0, *, pivot_rtol: float = _PIVOT_RTOL) -> np.ndarray:
    """Camera twists v = -gain * L_hat^+ e of R point-IBVS runs at once, shape (R, 6).

    Parameters (R runs, n points each; normalised image coordinates, depths in m):

    * ``xy`` (R, n, 2): current x = X/Z, y = Y/Z of each point;
    * ``Z`` (R, n) or broadcastable: the depths the current interaction matrix
      uses (m); may be None with ``interaction="desired"``;
    * ``xy_star`` (R, n, 2) or broadcastable, e.g. (n, 2): desired features s*;
    * ``Z_star`` (R, n) or broadcastable: desired depths (m), needed for
      "desired" and "mean";
    * ``gain``: lambda in 1/s, a scalar or one per run (R,);
    * ``interaction``: L_hat = L(s, Z) ("current"), L(s*, Z*) ("desired") or
      their mean (L + L*)/2 ("mean");
    * ``damping``: mu >= 0, in the units of L_hat's singular values.

    Returns the camera twists (vx, vy, vz, wx, wy, wz) in the camera frame, m/s
    and rad/s, for e = s - s* stacked (x1, y1, x2, y2, ...).

    L_hat^+ e is the solution of the normal equations
    (L_hat^T L_hat + mu^2 I) u = L_hat^T e, by a Cholesky factorisation
    vectorised over runs.  With ``damping=0`` this equals the pseudo-inverse
    L_hat^+ e exactly when L_hat has full column rank 6 (n >= 3 points in
    general position: not collinear, not on the singular cylinder, depths > 0);
    its relative accuracy is about cond(L_hat)^2 * 1e-16 (1e-10 at cond 1e3).
    With ``damping > 0`` it is the damped least squares solution of
    :class:`drake_vs.core.linalg.DampedLeastSquares`.

    A rank-deficient L_hat (coincident or collinear points, ...) has no unique
    solution: such runs should use ``damping > 0``.  With ``damping=0`` a run
    whose factorisation meets a pivot d_j not above ``pivot_rtol * A_jj``
    (A = L_hat^T L_hat + mu^2 I) gets a NaN twist instead of garbage.  Since
    d_j / A_jj >= 1 / cond(A) = 1 / cond(L_hat)^2, the default 1e-8 never
    rejects a run with cond(L_hat) below 1e4 (whose twist is accurate to about
    1e-8 or better); roundoff can make an exactly rank-deficient L_hat look regular, so
    the test is not a guarantee: it catches nearly all of them.  With
    ``damping = mu`` every pivot is at least mu^2, so a run with
    mu^2 > pivot_rtol * max_j A_jj is never rejected.  The SVD truncation of
    :class:`drake_vs.core.linalg.PseudoInverse` is not reproduced.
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
    gain = np.asarray(gain, dtype=float)
    if gain.ndim and gain.shape != (R,):
        raise ValueError(f"gain must be a scalar or have shape ({R},), got {gain.shape}")
    xy_T = _run_last(xy, (R, n, 2))
    xs_T = _run_last(xy_star, (R, n, 2))
    iz = None if Z is None else 1.0 / _run_last(Z, (R, n))
    iz_star = None if Z_star is None else 1.0 / _run_last(Z_star, (R, n))
    e = xy_T - xs_T
    u = _servo_twists(xy_T[0], xy_T[1], iz, e, xs_T[0], xs_T[1], iz_star, gain,
                      interaction, damping, pivot_rtol)
    return np.ascontiguousarray(u.T)


# --- SE(3) exponential (run axis last) ------------------------------------------------------

def _se3_exp(v, w):
    """Rotations (3, 3, R) and translations (3, R) of exp of body twists v, w (3, R), already * dt."""
    th2 = np.einsum("kr,kr->r", w, w)
    th = np.sqrt(th2)
    small = th < _SMALL_ANGLE
    safe = np.where(small, 1.0, th)
    s = np.sin(safe)
    h = np.sin(0.5 * safe)
    isafe = 1.0 / safe
    A = s * isafe                              # sin(theta)/theta
    B = 2.0 * h * h * isafe * isafe            # (1 - cos theta)/theta^2, without cancellation
    C = (safe - s) * (isafe * isafe * isafe)   # (theta - sin theta)/theta^3
    if small.any():
        t2 = th2[small]
        A[small] = 1.0 - t2 / 6.0 * (1.0 - t2 / 20.0)
        B[small] = 0.5 - t2 / 24.0 * (1.0 - t2 / 30.0)
        C[small] = 1.0 / 6.0 - t2 / 120.0 * (1.0 - t2 / 42.0)
    c = 1.0 - B * th2                          # cos(theta)
    Rot = (B * w)[:, None, :] * w[None, :, :]  # B w w^T
    Aw = A * w
    Rot[0, 0] += c
    Rot[1, 1] += c
    Rot[2, 2] += c
    Rot[0, 1] -= Aw[2]
    Rot[1, 0] += Aw[2]
    Rot[0, 2] += Aw[1]
    Rot[2, 0] -= Aw[1]
    Rot[1, 2] -= Aw[0]
    Rot[2, 1] += Aw[0]
    wxv = np.empty_like(v)
    np.subtract(w[1] * v[2], w[2] * v[1], out=wxv[0])
    np.subtract(w[2] * v[0], w[0] * v[2], out=wxv[1])
    np.subtract(w[0] * v[1], w[1] * v[0], out=wxv[2])
    p = A * v
    p += B * wxv
    p += (C * np.einsum("kr,kr->r", w, v)) * w   # V v, V = A I + B [w]x + C w w^T
    return Rot, p


def batch_se3_exp(twists, dt: float = 1.0) -> np.ndarray:
    """Exact SE(3) exponentials of R body twists held for ``dt`` s: (R, 4, 4) transforms.

    A vectorised twin of :func:`drake_vs.core.se3.se3_exp`; it exists only because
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
    tw_T = tw.T * dt
    Rot, p = _se3_exp(tw_T[:3], tw_T[3:])
    X = np.zeros((tw.shape[0], 4, 4))
    X[:, :3, :3] = Rot.transpose(2, 0, 1)
    X[:, :3, 3] = p.T
    X[:, 3, 3] = 1.0
    return X


# --- the batched free-flying-camera loop ----------------------------------------------------

class BatchFreeFlyingIbvs:
    """R free-flying-camera point-IBVS runs, stepped together (true depth, no delay).

    The batched twin of :func:`drake_vs.diagrams.free_flying.MakeFreeFlyingDiagram` for a
    constant gain, with the normal-equation solve of :func:`batch_servo_step`.

    * ``X_WC`` (R, 4, 4): initial camera poses in the world, homogeneous (m);
    * ``p_W`` (n, 3) or (R, n, 3): target points in the world frame (m);
    * ``xy_star`` (n, 2) or (R, n, 2): desired normalised coordinates s*;
    * ``period``: the servo period T (s); ``gain``: lambda (1/s), scalar or (R,);
    * ``interaction``, ``Z_star`` ((n,) or (R, n), m), ``damping``: as in
      :func:`batch_servo_step`.

    Each :meth:`step` projects the points from the current poses, computes the
    twists from the true depths, and applies them over one period:
    X_WC <- X_WC @ exp(twist T).  A run with a point at Z <= 0, or whose solve
    failed (NaN), is held still for that step (zero twist), as the Drake
    controller does for an invalid view.  Image bounds are not checked.
    """

    def __init__(self, X_WC, p_W, xy_star, period: float, gain=0.5, *,
                 interaction: str = "current", Z_star=None, damping: float = 0.0):
        X_WC = np.asarray(X_WC, dtype=float)
        if X_WC.ndim != 3 or X_WC.shape[1:] != (4, 4):
            raise ValueError(f"X_WC must have shape (R, 4, 4), got {X_WC.shape}")
        if not period > 0:
            raise ValueError(f"period must be positive, got {period}")
        interaction = str(getattr(interaction, "value", interaction))
        if interaction not in _INTERACTIONS:
            raise ValueError(f"interaction must be one of {', '.join(_INTERACTIONS)}")
        if interaction != "current" and Z_star is None:
            raise ValueError(f"the '{interaction}' interaction matrix needs Z_star")
        if not damping >= 0.0:
            raise ValueError(f"damping must be >= 0, got {damping}")
        R = X_WC.shape[0]
        p_W = np.asarray(p_W, dtype=float)
        n = p_W.shape[-2]
        if p_W.shape not in ((n, 3), (R, n, 3)) or n < 3:
            raise ValueError(f"p_W must have shape (n, 3) or ({R}, n, 3), n >= 3, got {p_W.shape}")
        self.period = float(period)
        self.gain = np.asarray(gain, dtype=float)
        if self.gain.ndim and self.gain.shape != (R,):
            raise ValueError(f"gain must be a scalar or have shape ({R},)")
        self.interaction = interaction
        self.damping = float(damping)
        # run axis last: rotations (3, 3, R), translations (3, R), points (3, n, R or 1)
        # (copies: the state is updated in place and must not alias the caller's arrays)
        self._R_WC = np.array(X_WC[:, :3, :3].transpose(1, 2, 0), order="C")
        self._p_WC = np.array(X_WC[:, :3, 3].T, order="C")
        self._p_W = np.array(p_W.T if p_W.ndim == 3 else p_W.T[:, :, None], order="C")
        self._xy_star = np.array(_run_last(xy_star, (R, n, 2)))
        self._iz_star = None if Z_star is None else 1.0 / _run_last(Z_star, (R, n))
        self._twist = np.zeros((6, R))
        self.steps = 0

    @property
    def num_runs(self) -> int:
        return self._p_WC.shape[1]

    @property
    def num_points(self) -> int:
        return self._p_W.shape[1]

    @property
    def X_WC(self) -> np.ndarray:
        """Current camera poses (R, 4, 4), a fresh array."""
        X = np.zeros((self.num_runs, 4, 4))
        X[:, :3, :3] = self._R_WC.transpose(2, 0, 1)
        X[:, :3, 3] = self._p_WC.T
        X[:, 3, 3] = 1.0
        return X

    @property
    def twist(self) -> np.ndarray:
        """Twists (R, 6) applied over the last step (zero for held runs)."""
        return self._twist.T.copy()

    def _points_in_camera(self):
        d = self._p_W - self._p_WC[:, None, :]
        return np.einsum("kjr,knr->jnr", self._R_WC, d)      # R_CW (p_W - p_WC), (3, n, R)

    def project(self):
        """(xy (R, n, 2) normalised coordinates, Z (R, n) depths in m) at the current poses.

        xy is meaningless where Z <= 0 (a point at or behind the camera plane).
        """
        p_C = self._points_in_camera()
        with np.errstate(divide="ignore", invalid="ignore"):
            return (p_C[:2] / p_C[2]).T.copy(), p_C[2].T.copy()

    def step(self):
        """One servo period for every run: returns (error_norm (R,), visible (R,) bool).

        ``error_norm`` = ||s - s*|| at the poses *before* the update (normalised
        units; NaN for a run with a point at Z <= 0): the quantity the Drake
        diagram logs as ``diagnostics[0]`` at the same step.  ``visible`` is True
        where every point has Z > 0.
        """
        err, visible, _, _ = self.step_with_projection()
        return err, visible

    def step_with_projection(self):
        """:meth:`step`, also returning what it saw before the update: the normalised
        coordinates xy (2, n, R) and the depths Z (n, R) (run axis last)."""
        p_C = self._points_in_camera()
        visible = np.all(p_C[2] > 0.0, axis=0)
        with np.errstate(divide="ignore", invalid="ignore"):
            iz = 1.0 / p_C[2]
            xy = p_C[:2] * iz
            e = xy - self._xy_star
            err = np.sqrt(np.einsum("kir,kir->r", e, e))
            xs = self._xy_star
            twist = _servo_twists(xy[0], xy[1], iz, e, xs[0], xs[1], self._iz_star, self.gain,
                                  self.interaction, self.damping, _PIVOT_RTOL)
        ok = visible & np.isfinite(twist).all(axis=0)
        if not ok.all():
            err[~visible] = np.nan
            twist[:, ~ok] = 0.0
        self._twist = twist
        twist = twist * self.period
        Rot, p = _se3_exp(twist[:3], twist[3:])
        self._p_WC += np.einsum("ikr,kr->ir", self._R_WC, p)
        self._R_WC = np.einsum("ikr,kjr->ijr", self._R_WC, Rot)
        self.steps += 1
        return err, visible, xy, p_C[2]
