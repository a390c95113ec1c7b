r"""Analytic stability model of a sampled visual-servo loop with delay (numpy, SciPy, python-control).

Per mode of L L_hat^+ (eigenvalue mu, possibly complex), the sampled law with d whole samples
and a fraction f = tau / T of delay: e[k+1] = e[k] - g mu ((1 - f) e[k-d] + f e[k-d-1]),
g = lambda T.  Its characteristic polynomial, poles, spectral radius, the stable gain bound
(numerical, :func:`max_stable_gain`, and closed form for f = 0,
:func:`max_stable_gain_closed_form`), the fastest gain, settling, margins, and the loop with a
joint controller's dynamics (:func:`joint_loop_matrix`).  The generic numerics are SciPy's
(``brentq``, ``minimize_scalar``, ``cont2discrete``); python-control (imported inside
:func:`open_loop`, :func:`joint_loop_open_loop`, :func:`control_closed_loop_poles` and
:func:`control_margins` only: it imports matplotlib.pyplot) gives an independent check.  Plots
live in :mod:`drake_vs.app.stability_plots`.

Units: T and tau in seconds, lambda in 1/s, g = lambda T and f = tau / T dimensionless,
settling "steps" in samples, settling time in seconds.

Theory: docs/theory/latency_stability.md
"""
from __future__ import annotations

import dataclasses
import math
import warnings
from typing import Callable, Sequence

import numpy as np
import scipy.optimize
import scipy.signal

Number = complex | float

__all__ = [
    "characteristic_polynomial",
    "closed_loop_poles",
    "spectral_radius",
    "max_stable_gain",
    "max_stable_gain_closed_form",
    "crossing_gains",
    "fastest_gain",
    "fastest_gain_closed_form",
    "settling_steps",
    "modal_residues",
    "simulated_settling_steps",
    "gain_margin",
    "simulate_modal",
    "companion_matrix",
    "modal_step",
    "ModeStability",
    "StabilityReport",
    "analyze",
    "eigenvalues_of_sampled_map",
    "phase_margin_closed_form",
    "open_loop",
    "control_closed_loop_poles",
    "control_margins",
    "ControlMargins",
    "joint_loop_matrix",
    "joint_loop_open_loop",
    "max_stable_gain_joint_loop",
]


# --------------------------------------------------------------------------------------------
# Validation helpers
# --------------------------------------------------------------------------------------------

def _check_d(d: int) -> int:
    if isinstance(d, bool) or int(d) != d or d < 0:
        raise ValueError(f"delay d must be a non-negative whole number of samples, got {d!r}")
    return int(d)


def _check_f(tau_fraction: float) -> float:
    f = float(tau_fraction)
    if not (0.0 <= f <= 1.0) or not math.isfinite(f):
        raise ValueError(f"tau_fraction = τ/T must lie in [0, 1] (1 = one more whole sample), got {tau_fraction!r}")
    return f


def _mu(mu: Number) -> complex | float:
    m = complex(mu)
    if not (math.isfinite(m.real) and math.isfinite(m.imag)):
        raise ValueError(f"mu must be finite, got {mu!r}")
    if m == 0:
        raise ValueError("mu must be non-zero (a zero eigenvalue is an uncontrolled mode)")
    return m.real if m.imag == 0 else m


# --------------------------------------------------------------------------------------------
# Polynomial, poles, spectral radius
# --------------------------------------------------------------------------------------------

def characteristic_polynomial(g: float, d: int, mu: Number = 1.0, tau_fraction: float = 0.0) -> np.ndarray:
    """Characteristic polynomial of one delayed mode, coefficients highest power first.

    g = λT (dimensionless), d whole samples of delay, mu eigenvalue of L̂⁺L, tau_fraction
    f = τ/T ∈ [0, 1).  Returns z^(d+1) − z^d + gμ (length d + 2) when f = 0, otherwise
    z^(d+2) − z^(d+1) + gμ(1−f) z + gμ f (length d + 3).  Complex dtype iff mu is complex.
    """
    d, f, m = _check_d(d), _check_f(tau_fraction), _mu(mu)
    gm = float(g) * m
    if f == 0.0:
        c = np.zeros(d + 2, dtype=complex if isinstance(gm, complex) else float)
        c[0], c[1] = 1.0, -1.0
        c[-1] += gm
        return c
    c = np.zeros(d + 3, dtype=complex if isinstance(gm, complex) else float)
    c[0], c[1] = 1.0, -1.0
    c[-2] += gm * (1.0 - f)
    c[-1] += gm * f
    return c


def closed_loop_poles(g: float, d: int, mu: Number = 1.0, tau_fraction: float = 0.0) -> np.ndarray:
    """Closed-loop poles (roots of :func:`characteristic_polynomial`), sorted by decreasing modulus."""
    r = np.roots(characteristic_polynomial(g, d, mu, tau_fraction)).astype(complex)
    return r[np.argsort(-np.abs(r), kind="stable")]


def spectral_radius(g: float, d: int, mu: Number = 1.0, tau_fraction: float = 0.0) -> float:
    """Largest pole modulus: the mode decays as radius^k per sample (stable iff < 1)."""
    return float(np.max(np.abs(closed_loop_poles(g, d, mu, tau_fraction))))


# --------------------------------------------------------------------------------------------
# Gain bounds
# --------------------------------------------------------------------------------------------

def max_stable_gain_closed_form(d: int, mu: Number = 1.0) -> float:
    """Closed-form bound on g = λT for τ = 0: 2 sin(π / (2(2d+1))) for μ = 1.

    For μ = |μ|e^{iφ}: (2/|μ|) sin((π/2 − |φ|)/(2d+1)) (boundary locus, see module docstring),
    and 0 when Re μ ≤ 0.
    """
    d, m = _check_d(d), complex(_mu(mu))
    if m.real <= 0:
        return 0.0
    phi = abs(math.atan2(m.imag, m.real))
    return 2.0 * math.sin((math.pi / 2 - phi) / (2 * d + 1)) / abs(m)


def _spectral_radii(gains: np.ndarray, d: int, mu: Number, f: float) -> np.ndarray:
    """Spectral radius for many gains at once (batched companion-matrix eigenvalues)."""
    gains = np.asarray(gains, dtype=float)
    A0 = companion_matrix(1.0, d, mu, f)
    base = companion_matrix(0.0, d, mu, f)
    A = base[None, :, :] + gains[:, None, None] * (A0 - base)[None, :, :]
    return np.max(np.abs(np.linalg.eigvals(A)), axis=1)


def _upper_gain(d: int, mu: Number, f: float) -> float:
    """A gain at which the mode is surely unstable (doubling from the τ=0 magnitude bound 2/|μ|)."""
    g = 2.0 / abs(complex(mu))
    for _ in range(200):
        if spectral_radius(g, d, mu, f) > 1.0:
            return g
        g *= 2.0
    raise RuntimeError("no unstable gain found (this cannot happen for μ ≠ 0)")


def max_stable_gain(d: int, mu: Number = 1.0, tau_fraction: float = 0.0, *, rtol: float = 1e-13) -> float:
    """Largest g = λT such that all poles are strictly inside the unit circle for every gain in (0, g).

    Computed numerically from the spectral radius only (no closed form): an unstable gain G is
    found by doubling, the interval (0, G] is scanned on a union of a log-spaced grid
    (1000 points down to 1e-9 G, so narrow stable intervals are caught) and a linear grid
    (2000 points), evaluated with batched companion-matrix eigenvalues, and the first
    stable→unstable transition is refined by :func:`scipy.optimize.brentq` on the continuous
    radius(g) − 1 to relative tolerance ``rtol``.  Returns 0.0 if no positive gain is stable
    (Re μ ≤ 0).
    This is the supremum of the stable interval that starts at g = 0⁺ (the practical bound
    when raising the gain from zero).
    """
    d, f, m = _check_d(d), _check_f(tau_fraction), _mu(mu)
    G = _upper_gain(d, m, f)
    grid = np.unique(np.concatenate([np.geomspace(1e-9 * G, G, 1000), np.linspace(G / 2000, G, 2000)]))
    stable = _spectral_radii(grid, d, m, f) < 1.0
    if stable[-1]:  # guard against an eigen-solver / root-finder disagreement at G
        stable[-1] = False
    if not stable[0]:
        return 0.0
    first_bad = int(np.argmin(stable))  # stable[-1] is False by construction of G
    lo, hi = float(grid[first_bad - 1]), float(grid[first_bad])
    return _unit_radius_gain(lambda g: spectral_radius(g, d, m, f), lo, hi, rtol)


def _unit_radius_gain(radius: Callable[[float], float], lo: float, hi: float, rtol: float) -> float:
    """The gain in [lo, hi] where the continuous ``radius(g)`` crosses 1 (radius(lo) < 1 ≤ radius(hi)).

    :func:`scipy.optimize.brentq` on radius(g) − 1, to the bracket width rtol·g.  The bracket
    comes from a scan whose radii may be computed differently (batched eigenvalues against
    np.roots): should the two disagree at an end, that end is within rounding of the
    crossing and is returned.
    """
    h_lo, h_hi = radius(lo) - 1.0, radius(hi) - 1.0
    if h_lo >= 0.0:
        return lo
    if h_hi < 0.0:
        return hi
    rtol = max(float(rtol), 4.0 * np.finfo(float).eps)
    return float(scipy.optimize.brentq(lambda g: radius(g) - 1.0, lo, hi, xtol=0.5 * rtol * lo, rtol=rtol))


def crossing_gains(d: int, mu: Number = 1.0, tau_fraction: float = 0.0, n: int = 20000) -> np.ndarray:
    """All positive gains at which a pole lies on the unit circle (boundary locus), ascending.

    Independent of :func:`max_stable_gain`: z = e^{iω} is a root iff
    gμ = z^(d+1)(1 − z) / ((1−f) z + f); the ω where the right-hand side divided by μ is real
    and positive are located by sign changes of its imaginary part on a grid of n points in
    (0, 2π) and refined by :func:`scipy.optimize.brentq` on Im B(ω).  The smallest entry is
    g_max when Re μ > 0.
    """
    d, f, m = _check_d(d), _check_f(tau_fraction), complex(_mu(mu))

    def B(w):
        z = np.exp(1j * w)
        return z ** (d + 1) * (1 - z) / (m * ((1 - f) * z + f))

    w = np.linspace(0.0, 2 * np.pi, n + 1)[1:-1]
    with np.errstate(divide="ignore", invalid="ignore"):
        b = B(w)
    out = []
    im = b.imag
    for i in np.nonzero(np.sign(im[:-1]) * np.sign(im[1:]) <= 0)[0]:
        with np.errstate(divide="ignore", invalid="ignore"):
            root = scipy.optimize.brentq(lambda x: B(x).imag, w[i], w[i + 1], xtol=1e-15, rtol=1e-15)
            val = B(root)
        if np.isfinite(val) and val.real > 0 and abs(val.imag) < 1e-8 * max(1.0, abs(val)):
            out.append(val.real)
    return np.array(sorted(out))


def fastest_gain_closed_form(d: int) -> tuple[float, float]:
    """For μ = 1, τ = 0: the radius-minimising gain and radius, (d^d/(d+1)^(d+1), d/(d+1)).

    At that gain z = d/(d+1) is a double root (the real dominant pole meets the next one);
    d = 0 gives the deadbeat gain 1 with radius 0.
    """
    d = _check_d(d)
    r = d / (d + 1)
    return r**d / (d + 1), r


def fastest_gain(d: int, mu: Number = 1.0, tau_fraction: float = 0.0) -> tuple[float, float]:
    """The gain g = λT minimising the spectral radius (fastest asymptotic convergence).

    Returns (g, radius).  Dense scan of (0, g_max) followed by golden-section refinement
    (:func:`scipy.optimize.minimize_scalar`, ``method="golden"``) on the bracket around the best
    grid point (the radius is continuous but has kinks where poles meet, so no derivatives or
    parabolic steps are used).  Raises ValueError if no gain is stable.
    """
    d, f, m = _check_d(d), _check_f(tau_fraction), _mu(mu)
    gmax = max_stable_gain(d, m, f)
    if gmax <= 0:
        raise ValueError(f"no stable gain for d={d}, mu={mu}, tau_fraction={f}")
    grid = np.linspace(0.0, gmax, 2002)[1:-1]
    rho = _spectral_radii(grid, d, m, f)
    i = int(np.argmin(rho))
    a = float(grid[i - 1]) if i > 0 else 0.0
    b = float(grid[i + 1]) if i + 1 < len(grid) else gmax
    cand = [(float(rho[i]), float(grid[i]))]

    def radius(x):
        return spectral_radius(x, d, m, f)

    # golden section needs an interior point below both ends: the best grid point, unless a
    # neighbour ties with it (for d = 0 the radius is symmetric about its minimum, which then
    # falls midway between two grid points), else one of the golden points of [a, b]
    ra, rb = radius(a), radius(b)
    for x in (float(grid[i]), a + 0.381966 * (b - a), a + 0.618034 * (b - a)):
        if radius(x) < min(ra, rb):
            res = scipy.optimize.minimize_scalar(radius, bracket=(a, x, b), method="golden", tol=1e-15,
                                                 options={"maxiter": 500})
            if a <= res.x <= b:
                cand.append((radius(float(res.x)), float(res.x)))
            break
    r, g = min(cand)
    return float(g), float(r)


def gain_margin(g: float, d: int, mu: Number = 1.0, tau_fraction: float = 0.0) -> float:
    """Gain margin max_stable_gain / g (dimensionless; > 1 means stable with that much headroom)."""
    if not g > 0:
        raise ValueError(f"gain must be positive, got {g}")
    return max_stable_gain(d, mu, tau_fraction) / float(g)


# --------------------------------------------------------------------------------------------
# Time response
# --------------------------------------------------------------------------------------------

def simulate_modal(g: float, d: int, steps: int, mu: Number = 1.0, tau_fraction: float = 0.0,
                   e0: Number = 1.0) -> np.ndarray:
    """Iterate e[k+1] = e[k] − gμ((1−f) e[k−d] + f e[k−d−1]) from e[0] = e0 and zero history.

    Returns e[0..steps] (length steps + 1); complex iff mu or e0 is complex.  This is the
    difference equation itself, independent of the polynomial machinery.
    """
    d, f, m = _check_d(d), _check_f(tau_fraction), _mu(mu)
    if steps < 0:
        raise ValueError("steps must be >= 0")
    cplx = isinstance(m, complex) or isinstance(e0, complex)
    dt = complex if cplx else float
    h = d + 2  # history offset: e[k] is stored at index k + h
    e = np.zeros(steps + 1 + h, dtype=dt)
    e[h] = e0
    gm = float(g) * m
    a, b = gm * (1.0 - f), gm * f
    for k in range(steps):
        i = k + h
        e[i + 1] = e[i] - a * e[i - d] - b * e[i - d - 1]
    return e[h:]


def modal_residues(g: float, d: int, mu: Number = 1.0, tau_fraction: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """Poles z_i and residues r_i with e[k] = Σ r_i z_i^k (k ≥ 0) for e0 = 1 and zero history.

    The z-transform of that response is E(z) = z^n / P(z), n = deg P (:func:`characteristic_polynomial`),
    so r_i = z_i^(n−1) / P'(z_i).  Sorted by decreasing |z_i|.  Ill-conditioned (huge,
    cancelling residues) near repeated poles; :func:`settling_steps` avoids that.
    """
    z = closed_loop_poles(g, d, mu, tau_fraction)
    n = len(z)
    r = np.array([z[i] ** (n - 1) / np.prod(z[i] - np.delete(z, i)) for i in range(n)], dtype=complex)
    return z, r


def _dominant_response(z: np.ndarray, k: np.ndarray, band: float = 0.1) -> np.ndarray:
    """|Contribution to e[k] (e0 = 1, zero history) of the dominant poles|, for an array of k.

    The group S holds every pole of modulus ≥ (1 − band)·ρ: a complex μ splits a conjugate
    pair into two poles of slightly different moduli, both of which matter, and a pole
    nearly coinciding with a dominant one (a near-double root, whose residues cancel) is
    within band·ρ of it, hence in S too.  By partial fractions of E(z) = z^n / P(z),
    the contribution of S is the divided difference over S of φ(w) = w^(k+n−1) / ∏_{j∉S}(w − z_j),
    which stays finite as poles of S merge (the derivative φ' is used when two coincide).
    """
    n = len(z)
    rho = float(np.max(np.abs(z)))
    S = np.nonzero(np.abs(z) >= (1.0 - band) * rho)[0].tolist()
    others = np.array([z[j] for j in range(n) if j not in S], dtype=complex)
    m = (k + n - 1).astype(float)

    def phi(w):
        return np.power(w, m) / np.prod(w - others) if len(others) else np.power(w, m)

    if len(S) == 2 and abs(z[S[0]] - z[S[1]]) < 1e-7 * rho:
        w = 0.5 * (z[S[0]] + z[S[1]])
        c = phi(w) * (m / w - np.sum(1.0 / (w - others)))
    else:
        c = np.zeros(len(k), dtype=complex)
        for i in S:
            rest = np.array([z[j] for j in S if j != i], dtype=complex)
            c = c + phi(z[i]) / np.prod(z[i] - rest)
    return np.abs(c)


def settling_steps(g: float, d: int, mu: Number = 1.0, tau_fraction: float = 0.0, tol: float = 0.02,
                   method: str = "dominant") -> int | float:
    """Samples n after which the mode stays within ``tol`` of its initial error (e0 = 1, zero history).

    ``method="radius"``: the rule of thumb n = ceil(ln tol / ln ρ), the envelope ρ^k of the
    dominant pole alone (ignores its residue, which for d ≥ 1 is > 1 and makes the true
    response up to a few samples slower).
    ``method="dominant"`` (default): the exact contribution of the dominant poles (modulus
    ≥ 0.9ρ, which includes any pole nearly coincident with the dominant one) to the
    response, from the partial fractions of E(z) = z^n/P(z) (no time stepping of the
    difference equation), and n = 1 + the last sample where it exceeds tol.  It differs from the simulated response only by the faster
    sub-dominant terms: within ±1 sample of :func:`simulated_settling_steps` in the tests, for
    overdamped, critically damped (:func:`fastest_gain`) and oscillatory gains.
    Returns 1 for deadbeat (ρ = 0), ``math.inf`` if ρ ≥ 1 (unstable or marginal).
    """
    if not 0 < tol < 1:
        raise ValueError("tol must lie in (0, 1)")
    if method not in ("dominant", "radius"):
        raise ValueError(f"method must be 'dominant' or 'radius', got {method!r}")
    z = closed_loop_poles(g, d, mu, tau_fraction)
    rho = float(np.max(np.abs(z)))
    if rho >= 1.0:
        return math.inf
    if rho <= 1e-12:
        return 1
    n_radius = max(1, math.ceil(math.log(tol) / math.log(rho) - 1e-9))
    if method == "radius":
        return n_radius
    K = int(min(2_000_000, 10 * n_radius + 200 + 20 * len(z) / -math.log(rho)))
    k = np.arange(K + 1)
    above = np.nonzero(_dominant_response(z, k) > tol)[0]
    return 1 if len(above) == 0 else max(1, int(above[-1]) + 1)


def simulated_settling_steps(g: float, d: int, mu: Number = 1.0, tau_fraction: float = 0.0,
                             tol: float = 0.02, max_steps: int = 100000) -> int | float:
    """First k after which |e| stays ≤ tol·|e0| in :func:`simulate_modal` (unit e0, zero history).

    Simulates 10x the radius-based estimate plus a margin, at most ``max_steps`` samples, returns
    ``math.inf`` if the response has not settled by then.
    """
    pred = settling_steps(g, d, mu, tau_fraction, tol, method="radius")
    n = max_steps if not math.isfinite(pred) else int(min(max_steps, 10 * pred + 200 + 20 * (d + 2)))
    e = np.abs(simulate_modal(g, d, n, mu, tau_fraction, 1.0))
    bad = np.nonzero(e > tol)[0]
    if len(bad) == 0:
        return 0
    last = int(bad[-1])
    return math.inf if last >= n - (d + 2) else last + 1


# --------------------------------------------------------------------------------------------
# Companion form (state-space of the modal equation)
# --------------------------------------------------------------------------------------------

def companion_matrix(g: float, d: int, mu: Number = 1.0, tau_fraction: float = 0.0) -> np.ndarray:
    """State matrix A for x[k] = (e[k], e[k−1], …, e[k−n+1]), x[k+1] = A x[k].

    n = d + 1 when f = 0, otherwise d + 2; its eigenvalues are the closed-loop poles.
    """
    d, f, m = _check_d(d), _check_f(tau_fraction), _mu(mu)
    n = d + 1 if f == 0 else d + 2
    A = np.zeros((n, n), dtype=complex if isinstance(m, complex) else float)
    A[0, 0] = 1.0
    A[0, d] -= g * m * (1.0 - f)
    if f:
        A[0, d + 1] -= g * m * f
    A[1:, :-1] += np.eye(n - 1)
    return A


def modal_step(g: float, d: int, mu: Number = 1.0, tau_fraction: float = 0.0) -> Callable[[np.ndarray], np.ndarray]:
    """Black-box one-sample map of the delayed modal equation (no matrix), for the Jacobian tool."""
    d, f, m = _check_d(d), _check_f(tau_fraction), _mu(mu)
    a, b = g * m * (1.0 - f), g * m * f

    def step(x: np.ndarray) -> np.ndarray:
        x = np.asarray(x)
        new = x[0] - a * x[d] - (b * x[d + 1] if f else 0.0)
        return np.concatenate([[new], x[:-1]])

    return step


def eigenvalues_of_sampled_map(step: Callable[[np.ndarray], np.ndarray], x0: np.ndarray,
                               eps: float | np.ndarray = 1e-6) -> tuple[np.ndarray, np.ndarray]:
    """Linearise a black-box map x_{k+1} = step(x_k) at x0 by central differences.

    J[:, j] = (step(x0 + h_j e_j) − step(x0 − h_j e_j)) / (2 h_j), with h_j = eps · max(1, |x0_j|)
    (eps may be a vector to give each coordinate its own scale).  Returns (eigenvalues of J
    sorted by decreasing modulus, J).  Error per entry ≈ h²·|step'''|/6 (truncation; zero for
    an affine map) + ε_mach·|step(x0)|/h (rounding), minimised near h ≈ (3 ε_mach)^{1/3} ≈ 1e-5
    for unit-scale states; the default 1e-6 favours accuracy on nearly linear maps (≈1e-10
    rounding error).  If the map is noisy with amplitude δ (e.g. a variable-step integrator
    in a Drake Simulator), the error is ≈ δ/h: use a fixed-step or tightly-toleranced
    integrator and an eps well above δ.  States whose components differ in scale should be
    normalised or given a vector eps.  Uses 2n evaluations of ``step``.
    """
    x0 = np.asarray(x0, dtype=float).ravel()
    n = x0.size
    h = np.broadcast_to(np.asarray(eps, dtype=float), (n,)) * np.maximum(1.0, np.abs(x0))
    if np.any(h <= 0):
        raise ValueError("eps must be positive")
    cols = []
    for j in range(n):
        dx = np.zeros(n)
        dx[j] = h[j]
        fp = np.asarray(step(x0 + dx)).ravel()
        fm = np.asarray(step(x0 - dx)).ravel()
        if fp.shape != (n,) or fm.shape != (n,):
            raise ValueError(f"step must map R^{n} to R^{n}, got shape {fp.shape}")
        cols.append((fp - fm) / (2.0 * h[j]))
    J = np.stack(cols, axis=1)
    w = np.linalg.eigvals(J)
    return w[np.argsort(-np.abs(w), kind="stable")], J


# --------------------------------------------------------------------------------------------
# Report
# --------------------------------------------------------------------------------------------

def _c(z: Number):
    z = complex(z)
    return float(z.real) if z.imag == 0 else [float(z.real), float(z.imag)]


def _f(x: float):
    """JSON-friendly float: inf / nan (unstable, or no stable gain) become None."""
    return None if not math.isfinite(x) else float(x)


@dataclasses.dataclass
class ModeStability:
    """Stability of one mode μ at the configured gain (g = λT)."""

    mu: complex
    g_max: float              # largest stable λT (dimensionless)
    lambda_max: float         # largest stable λ (1/s)
    g_fastest: float          # radius-minimising λT
    lambda_fastest: float     # radius-minimising λ (1/s)
    radius_fastest: float     # spectral radius at g_fastest (per sample)
    radius: float             # spectral radius at the configured gain (per sample)
    stable: bool
    gain_margin: float        # g_max / g
    settling_steps: float     # predicted samples to 2 % (inf if unstable)
    settling_time: float      # settling_steps · T (s)
    poles: np.ndarray         # closed-loop poles at the configured gain

    def to_dict(self) -> dict:
        return {
            "mu": _c(self.mu), "g_max": self.g_max, "lambda_max": self.lambda_max,
            "g_fastest": _f(self.g_fastest), "lambda_fastest": _f(self.lambda_fastest),
            "radius_fastest": _f(self.radius_fastest), "radius": self.radius, "stable": bool(self.stable),
            "gain_margin": self.gain_margin, "settling_steps": _f(self.settling_steps),
            "settling_time": _f(self.settling_time),
            "poles": [[float(z.real), float(z.imag)] for z in self.poles],
        }


@dataclasses.dataclass
class StabilityReport:
    """Stability of the sampled loop (gain ``lambda_`` in 1/s, period T in s, delay d samples + tau s)."""

    lambda_: float
    T: float
    d: int
    tau: float
    tau_fraction: float
    tol: float
    modes: list[ModeStability]

    @property
    def g(self) -> float:
        """Configured λT."""
        return self.lambda_ * self.T

    # the worst case over the modes
    stable = property(lambda self: all(m.stable for m in self.modes))
    lambda_max = property(lambda self: min(m.lambda_max for m in self.modes), doc="1/s")
    g_max = property(lambda self: min(m.g_max for m in self.modes), doc="largest stable lambda T")
    gain_margin = property(lambda self: min(m.gain_margin for m in self.modes), doc="g_max / g")
    settling_time = property(lambda self: max(m.settling_time for m in self.modes), doc="s")

    def to_dict(self) -> dict:
        return {
            "lambda": self.lambda_, "T": self.T, "d": self.d, "tau": self.tau,
            "tau_fraction": self.tau_fraction, "g": self.g, "tol": self.tol, "stable": self.stable,
            "lambda_max": self.lambda_max, "g_max": self.g_max, "gain_margin": self.gain_margin,
            "settling_time": _f(self.settling_time), "modes": [m.to_dict() for m in self.modes],
        }


def analyze(lambda_: float, T: float, d: int, mu_values: Sequence[Number] = (1.0,), tau: float = 0.0,
            tol: float = 0.02) -> StabilityReport:
    """Stability report for gain ``lambda_`` (1/s), period T (s), d whole samples + tau (s) of delay.

    tau ≥ T is folded into d (d += floor(tau/T), tau -= floor(tau/T)·T), which is exact.
    For each μ: g_max and λ_max = g_max/T, the fastest gain, the spectral radius, predicted
    settling steps and time (to ``tol`` of the initial error), gain margin and poles at λT.
    """
    if not (lambda_ > 0 and T > 0 and tau >= 0):
        raise ValueError("need lambda_ > 0, T > 0, tau >= 0")
    d = _check_d(d)
    extra = int(math.floor(tau / T))
    d, tau = d + extra, tau - extra * T
    f = tau / T
    g = lambda_ * T
    modes = []
    for mu in mu_values:
        m = _mu(mu)
        gmax = max_stable_gain(d, m, f)
        try:
            gf, rf = fastest_gain(d, m, f)
        except ValueError:
            gf, rf = math.nan, math.nan
        rho = spectral_radius(g, d, m, f)
        n = settling_steps(g, d, m, f, tol)
        modes.append(ModeStability(
            mu=complex(m), g_max=gmax, lambda_max=gmax / T, g_fastest=gf, lambda_fastest=gf / T,
            radius_fastest=rf, radius=rho, stable=rho < 1.0, gain_margin=gmax / g,
            settling_steps=float(n), settling_time=float(n) * T,
            poles=closed_loop_poles(g, d, m, f)))
    return StabilityReport(lambda_=float(lambda_), T=float(T), d=d, tau=float(tau), tau_fraction=f,
                           tol=tol, modes=modes)


# =============================================================================
# The loop with the joint controller's dynamics
# =============================================================================
def _discrete(A: np.ndarray, B: np.ndarray, t: float) -> tuple[np.ndarray, np.ndarray]:
    """(Phi, Gamma) of x' = A x + B u over t with u held: zero-order hold by
    :func:`scipy.signal.cont2discrete` (the augmented matrix exponential)."""
    n = A.shape[0]
    Phi, Gam, *_ = scipy.signal.cont2discrete((A, B.reshape(n, 1), np.zeros((1, n)), np.zeros((1, 1))),
                                              float(t), method="zoh")
    return Phi, Gam[:, 0]


def _joint_loop_open(T: float, d: int, tau_fraction: float, kp: float, kd: float,
                     mu: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """(A, B) of the joint-loop model with the loop open at the command: x[k+1] = A x[k] + B c_k,
    state (x1, x2, e, c_{k-1} .. c_{k-d-1}) as in :func:`joint_loop_matrix`, output e_k = x[2]."""
    A = np.array([[0.0, 1.0, 0.0], [-kp, -kd, 0.0], [mu * kp, mu * kd, 0.0]])
    B = np.array([0.0, 1.0, 0.0])
    tau = tau_fraction * T
    Phi_a, Gam_a = _discrete(A, B, tau)              # [0, tau): the older command
    Phi_b, Gam_b = _discrete(A, B, T - tau)          # [tau, T): the newer command
    Phi = Phi_b @ Phi_a
    G_old = Phi_b @ Gam_a                            # c_{k-d-1}
    G_new = Gam_b                                    # c_{k-d}
    m = d + 1                                        # stored commands c_{k-1} .. c_{k-d-1}
    n = 3 + m
    M = np.zeros((n, n))
    b = np.zeros(n)
    M[:3, :3] = Phi
    # new plant state: uses c_{k-d} (= the input c_k if d == 0) and c_{k-d-1}
    if d == 0:
        b[:3] += G_new
    else:
        M[:3, 3 + d - 1] += G_new
    M[:3, 3 + d] += G_old
    # shift the command history: c_k becomes the newest stored one
    b[3] = 1.0
    for j in range(1, m):
        M[3 + j, 3 + j - 1] = 1.0
    return M, b


def joint_loop_matrix(g: float, T: float, d: int, tau_fraction: float, kp: float, kd: float,
                      mu: float = 1.0) -> np.ndarray:
    """Closed-loop matrix of one mode when the arm follows its command through a joint
    loop H(s) = (kd s + kp) / (s^2 + kd s + kp) (inverse dynamics, PD on position with
    velocity feed-forward: each joint, hence the camera twist of a mode, follows its
    command through H).  The command of sample k, c_k = -(g / T) e_k, acts from
    kT + dT + tau on; the error integrates mu times the actual velocity.

    State: (x1, x2, e) of H and the error, then the commands c_{k-1} .. c_{k-d-1}."""
    A, b = _joint_loop_open(T, d, tau_fraction, kp, kd, mu)
    c_now = np.zeros(A.shape[0])
    c_now[2] = -g / T                                # c_k = -lambda e_k
    return A + np.outer(b, c_now)


def max_stable_gain_joint_loop(T: float, d: int, tau_fraction: float, kp: float, kd: float,
                               mu: float = 1.0, g_hi: float = 4.0, *, rtol: float = 1e-13) -> float:
    """Largest lambda T with the loop of :func:`joint_loop_matrix` stable.

    The spectral radius of the closed-loop matrix is continuous in g: an unstable gain is found
    by doubling from ``g_hi``, then :func:`scipy.optimize.brentq` on radius(g) − 1 over
    [1e-6, that gain] (relative tolerance ``rtol``).  0.0 if even g = 1e-6 is unstable."""
    def radius(g):
        return float(np.max(np.abs(np.linalg.eigvals(joint_loop_matrix(g, T, d, tau_fraction, kp, kd, mu)))))
    lo, hi = 1e-6, float(g_hi)
    if radius(lo) >= 1.0:
        return 0.0
    while radius(hi) < 1.0:
        hi *= 2.0
    return _unit_radius_gain(radius, lo, hi, rtol)


def joint_loop_open_loop(g: float, T: float, d: int, tau_fraction: float, kp: float, kd: float,
                         mu: float = 1.0):
    """The joint-loop model's open loop L(z) = (g/T) · E(z)/C(z) as a python-control discrete
    state space (dt = T): 1 + L = 0 has the eigenvalues of :func:`joint_loop_matrix` as roots."""
    control = python_control()
    A, b = _joint_loop_open(T, d, tau_fraction, kp, kd, mu)
    C = np.zeros((1, A.shape[0]))
    C[0, 2] = g / T
    return control.ss(A, b.reshape(-1, 1), C, np.zeros((1, 1)), float(T))


# =============================================================================
# The sampled loop as a python-control transfer function
# =============================================================================

def python_control():
    """The python-control module, imported on first use: it takes most of a second to import
    (with matplotlib), which the analytic models never need (only the cross-checks below and the
    stability plots use it; tests/core/test_stability.py)."""
    import control
    return control


def phase_margin_closed_form(g: float, d: int, mu: float = 1.0) -> float:
    """Phase margin (degrees) of L(z) = gμ z^(-d) / (z − 1) (τ = 0, real μ > 0, 0 < gμ < 2).

    |L(e^{iω})| = gμ / (2 sin(ω/2)) = 1 at ω_c = 2 asin(gμ/2) (rad/sample), where the phase is
    −dω_c − (π/2 + ω_c/2): PM = 90° − (d + ½) ω_c.  The gain μ only scales g.
    """
    d, m = _check_d(d), _mu(mu)
    if isinstance(m, complex) or m < 0:
        raise ValueError("the closed-form phase margin is for a real, positive mu")
    gm = float(g) * m
    if not 0 < gm < 2:
        raise ValueError(f"need 0 < g mu < 2 for a gain crossover, got {gm}")
    wc = 2.0 * math.asin(gm / 2.0)
    return 90.0 - math.degrees((d + 0.5) * wc)


def open_loop(g: float, d: int, mu: float = 1.0, tau_fraction: float = 0.0, T: float | bool = True):
    """The sampled loop's open loop as a python-control discrete transfer function.

    L(z) = gμ z^(-d) / (z − 1) for f = 0 (the ZOH-sampled integrator μT/(z − 1) times λ and
    z^(-d)), and L(z) = gμ ((1 − f) z + f) / (z^(d+1) (z − 1)) with a fractional delay f = τ/T:
    1 + L(z) = 0 is :func:`characteristic_polynomial`.  ``T`` is the sampling period in s
    (frequencies in rad/s), or True for an unspecified one (rad/sample).  Real μ only
    (python-control's systems have real coefficients).
    """
    control = python_control()
    d, f, m = _check_d(d), _check_f(tau_fraction), _mu(mu)
    if isinstance(m, complex):
        raise ValueError("python-control transfer functions need a real mu")
    gm = float(g) * m
    if f == 0.0:
        return control.tf([gm], np.polymul([1.0, -1.0], [1.0] + [0.0] * d), T)
    return control.tf([gm * (1.0 - f), gm * f], np.polymul([1.0, -1.0], [1.0] + [0.0] * (d + 1)), T)


def control_closed_loop_poles(L) -> np.ndarray:
    """Poles of the unit negative-feedback loop L / (1 + L) by python-control, sorted by decreasing modulus."""
    control = python_control()
    p = np.asarray(control.poles(control.feedback(L, 1)), dtype=complex)
    return p[np.argsort(-np.abs(p), kind="stable")]


@dataclasses.dataclass
class ControlMargins:
    """python-control's margins of a discrete open loop (frequencies in rad/s if dt = T, else rad/sample)."""

    gain_margin: float        # inf if no phase crossover
    phase_margin: float       # degrees, inf if no gain crossover
    phase_crossover: float    # ω where the phase crosses −180° (nan if none)
    gain_crossover: float     # ω where |L| = 1 (nan if none)
    nyquist_point: bool       # the phase crossover is at the Nyquist frequency (see control_margins)

    def to_dict(self) -> dict:
        return {"gain_margin": _f(self.gain_margin), "phase_margin": _f(self.phase_margin),
                "phase_crossover": _f(self.phase_crossover), "gain_crossover": _f(self.gain_crossover),
                "nyquist_point": self.nyquist_point}


def control_margins(L, epsw: float | None = None) -> ControlMargins:
    """Gain and phase margins of the discrete open loop L by :func:`control.stability_margins`.

    Crossovers below ``epsw`` (default 1e-6 of the Nyquist frequency) are ignored: the loop's
    integrator puts a pole at z = 1 (ω = 0), where rounding can make L real and negative,
    which python-control would otherwise report as a phase crossover with a zero gain margin
    (it does for the joint-loop model's state space converted to a transfer function).

    python-control 0.10's discrete-time margins keep only the crossovers with 0 ≤ arg z < π, so
    a phase crossover exactly at the Nyquist frequency (z = −1: the d = 0 loop gμ/(z − 1)) is
    missed and the gain margin comes back infinite.  When python-control finds no phase
    crossover, L(−1) is evaluated (python-control's frequency response) and, if it is real and
    negative, the gain margin is 1/|L(−1)| at ω = π/T (``nyquist_point`` True).
    """
    control = python_control()
    dt = 1.0 if L.dt is True else float(L.dt)
    if epsw is None:
        epsw = 1e-6 * math.pi / dt
    with warnings.catch_warnings():  # python-control evaluates L at its pole z = 1 (and warns)
        warnings.simplefilter("ignore", RuntimeWarning)
        gm, pm, _, wpc, wgc, _ = control.stability_margins(L, epsw=epsw)
        nyq = False
        if not math.isfinite(gm):
            Lm1 = complex(np.asarray(L(-1.0)).ravel()[0])
            if Lm1.real < 0 and abs(Lm1.imag) <= 1e-9 * abs(Lm1):
                gm, wpc, nyq = 1.0 / abs(Lm1), math.pi / dt, True
    return ControlMargins(float(gm), float(pm), float(wpc), float(wgc), nyq)
