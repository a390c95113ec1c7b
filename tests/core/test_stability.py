"""Tests of drake_vs.core.stability, the analytic model of the sampled, delayed servo loop."""
import json
import math

import numpy as np
import pytest

from drake_vs.core import stability as st
DS = range(5)


def _match(a, b):
    """Max distance of a greedy one-to-one matching between two sets of complex numbers."""
    a, b = list(np.asarray(a, complex)), list(np.asarray(b, complex))
    assert len(a) == len(b)
    worst = 0.0
    for x in a:
        j = int(np.argmin([abs(x - y) for y in b]))
        worst = max(worst, abs(x - b.pop(j)))
    return worst


# ----------------------------------------------------------------------------- polynomial / bound

def test_polynomial_coefficients():
    np.testing.assert_allclose(st.characteristic_polynomial(0.3, 2), [1, -1, 0, 0.3])
    np.testing.assert_allclose(st.characteristic_polynomial(0.3, 0), [1, -0.7])
    # fractional: z^(d+2) - z^(d+1) + g(1-f) z + g f
    np.testing.assert_allclose(st.characteristic_polynomial(0.4, 2, tau_fraction=0.25), [1, -1, 0, 0.3, 0.1])
    np.testing.assert_allclose(st.characteristic_polynomial(0.4, 1, tau_fraction=0.25), [1, -1, 0.3, 0.1])
    c = st.characteristic_polynomial(0.5, 1, mu=2j)
    assert c.dtype == complex and c[-1] == 1j
    with pytest.raises(ValueError):
        st.characteristic_polynomial(0.1, -1)
    with pytest.raises(ValueError):
        st.characteristic_polynomial(0.1, 1.5)
    with pytest.raises(ValueError):
        st.characteristic_polynomial(0.1, 1, tau_fraction=1.2)
    with pytest.raises(ValueError):
        st.characteristic_polynomial(0.1, 1, mu=0.0)


def test_closed_form_values_from_reference():
    expected = [2.0, 1.0, 0.618034, 0.445042]
    for d, v in enumerate(expected):
        assert st.max_stable_gain_closed_form(d) == pytest.approx(v, abs=1e-6)


@pytest.mark.parametrize("d", DS)
def test_numeric_bound_equals_closed_form(d):
    g = st.max_stable_gain(d)
    assert g == pytest.approx(st.max_stable_gain_closed_form(d), abs=1e-6)
    # and the independent boundary-locus computation agrees
    assert st.crossing_gains(d)[0] == pytest.approx(g, abs=1e-9)


@pytest.mark.parametrize("d", DS)
def test_poles_on_unit_circle_at_bound_and_inside_below(d):
    g = st.max_stable_gain(d)
    p = st.closed_loop_poles(g, d)
    n_dom = 1 if d == 0 else 2  # z = -1 for d = 0, a conjugate pair otherwise
    np.testing.assert_allclose(np.abs(p[:n_dom]), 1.0, atol=1e-6)
    if d > 0:
        assert abs(p[0] - np.conj(p[1])) < 1e-9 and abs(p[0].imag) > 0.1
    assert np.all(np.abs(st.closed_loop_poles(g * (1 - 1e-4), d)) < 1.0)
    assert st.spectral_radius(g * (1 + 1e-4), d) > 1.0


@pytest.mark.parametrize("d", DS)
@pytest.mark.parametrize("f", [0.0, 0.5])
def test_simulation_diverges_above_converges_below(d, f):
    g = st.max_stable_gain(d, tau_fraction=f)
    above = st.simulate_modal(1.02 * g, d, 3000, tau_fraction=f)
    below = st.simulate_modal(0.98 * g, d, 3000, tau_fraction=f)
    assert np.abs(above[-100:]).max() > 1e2
    assert np.abs(below[-100:]).max() < 1e-2


def test_simulate_modal_first_samples():
    # e[k+1] = e[k] - g e[k-1], e0 = 1, zero history: 1, 1, 1-g, 1-2g, ...
    g = 0.3
    np.testing.assert_allclose(st.simulate_modal(g, 1, 3), [1, 1, 1 - g, 1 - 2 * g])
    e = st.simulate_modal(g, 0, 5, e0=2.0)
    np.testing.assert_allclose(e, 2.0 * (1 - g) ** np.arange(6))
    assert st.simulate_modal(0.1, 1, 4, mu=1j).dtype == complex


def test_modal_residues_reproduce_simulation():
    for d, f, mu in [(0, 0.0, 1.0), (2, 0.0, 1.0), (3, 0.3, 1.0), (2, 0.6, 0.9 * np.exp(0.4j))]:
        g = 0.6 * st.max_stable_gain(d, mu, f)
        z, r = st.modal_residues(g, d, mu, f)
        k = np.arange(40)
        e_modal = (r[None, :] * z[None, :] ** k[:, None]).sum(axis=1)
        np.testing.assert_allclose(e_modal, st.simulate_modal(g, d, 39, mu, f), atol=1e-9)


def test_companion_matrix_eigenvalues_are_poles():
    for d, f in [(0, 0.0), (3, 0.0), (2, 0.4)]:
        A = st.companion_matrix(0.2, d, tau_fraction=f)
        assert _match(np.linalg.eigvals(A), st.closed_loop_poles(0.2, d, tau_fraction=f)) < 1e-10


# ----------------------------------------------------------------------------- fractional delay

def _hybrid_truth(lam, T, d, tau, steps, mu=1.0, sub=400):
    """Integrate ė = -μ λ v(t) with v_j = e(jT) held on [jT+dT+τ, (j+1)T+dT+τ), exactly, on a
    fine time grid (τ a multiple of T/sub), knowing nothing about the discrete model."""
    dt = T / sub
    e, cmds, out = 1.0, [], [1.0]
    for i in range(steps * sub):
        t = i * dt
        if i % sub == 0:
            cmds.append(e)  # command computed from the sample at t = jT
        j = math.floor((t - d * T - tau) / T + 1e-9)  # latest command already applied
        v = cmds[j] if j >= 0 else 0.0
        e -= mu * lam * v * dt
        if (i + 1) % sub == 0:
            out.append(e)
    return np.array(out)


@pytest.mark.parametrize("d,f", [(0, 0.25), (1, 0.5), (2, 0.75)])
def test_fractional_model_matches_hybrid_integration(d, f):
    T, lam = 0.05, 6.0
    truth = _hybrid_truth(lam, T, d, f * T, 30)
    np.testing.assert_allclose(st.simulate_modal(lam * T, d, 30, tau_fraction=f), truth, atol=1e-10)


@pytest.mark.parametrize("d", range(4))
def test_fractional_delay_limits(d):
    g = 0.7 * st.max_stable_gain(d)
    # τ = 0: same poles as the integer case (the degree-(d+2) form only adds z = 0)
    assert len(st.closed_loop_poles(g, d, tau_fraction=0.0)) == d + 1
    poly = np.polymul(st.characteristic_polynomial(g, d), [1, 0])
    c = np.zeros(d + 3)
    c[0], c[1] = 1, -1
    c[-2] += g  # the fractional formula evaluated at f = 0 (c[1] is c[-2] for d = 0)
    np.testing.assert_allclose(poly, c)
    # τ → T: tends to d + 1 (continuously), and equals it at f = 1
    assert st.max_stable_gain(d, tau_fraction=1 - 1e-9) == pytest.approx(st.max_stable_gain_closed_form(d + 1), abs=1e-6)
    assert _match(st.closed_loop_poles(g, d, tau_fraction=1.0), st.closed_loop_poles(g, d + 1)) < 1e-7
    np.testing.assert_allclose(st.simulate_modal(g, d, 50, tau_fraction=1 - 1e-12),
                               st.simulate_modal(g, d + 1, 50), atol=1e-9)
    # and a small τ barely changes the integer-d bound
    assert st.max_stable_gain(d, tau_fraction=1e-9) == pytest.approx(st.max_stable_gain(d), abs=1e-6)


@pytest.mark.parametrize("d", [1, 2, 3])
def test_fractional_bound_decreases_with_tau_for_d_ge_1(d):
    fs = np.linspace(0.0, 0.99, 12)
    b = np.array([st.max_stable_gain(d, tau_fraction=f) for f in fs])
    assert np.all(np.diff(b) < 0)
    assert b[0] == pytest.approx(st.max_stable_gain_closed_form(d), abs=1e-9)
    assert b[-1] > st.max_stable_gain_closed_form(d + 1)
    for f, g in zip(fs[1:], b[1:]):
        assert st.crossing_gains(d, 1.0, f)[0] == pytest.approx(g, abs=1e-8)


def test_fractional_bound_d0_is_jury_and_not_monotone():
    # z^2 + (g(1-f) - 1) z + g f: Jury gives g < min(1/f, 2/(1-2f)); the blend of two
    # consecutive commands damps the Nyquist oscillation, so the bound first rises.
    for f in [0.1, 0.2, 0.25, 0.4, 0.6, 0.9]:
        jury = min(1 / f, 2 / (1 - 2 * f)) if f < 0.5 else 1 / f
        assert st.max_stable_gain(0, tau_fraction=f) == pytest.approx(jury, abs=1e-6)
    assert st.max_stable_gain(0, tau_fraction=0.25) == pytest.approx(4.0, abs=1e-6)
    assert np.abs(st.simulate_modal(2.2, 0, 2000, tau_fraction=0.1)[-50:]).max() < 1e-6


# ----------------------------------------------------------------------------- complex mu

@pytest.mark.parametrize("d", [0, 1, 2, 4])
@pytest.mark.parametrize("phi", [0.3, 0.9, 1.3])
def test_complex_mu_lowers_bound(d, phi):
    gp = st.max_stable_gain(d, np.exp(1j * phi))
    gm = st.max_stable_gain(d, np.exp(-1j * phi))
    assert gp == pytest.approx(gm, abs=1e-9)
    assert 0 < gp < st.max_stable_gain(d) - 1e-3
    assert gp == pytest.approx(st.max_stable_gain_closed_form(d, np.exp(1j * phi)), abs=1e-6)
    if d == 0:
        assert gp == pytest.approx(2 * math.cos(phi), abs=1e-9)  # |1 - g e^{iφ}| < 1
    # |μ| scaling, and the simulation agrees with the bound
    assert st.max_stable_gain(d, 2.0 * np.exp(1j * phi)) == pytest.approx(gp / 2, rel=1e-9)
    mu = np.exp(1j * phi)
    steps = max(3000, int(500 / gp))  # the margin in radius shrinks with the bound
    assert np.abs(st.simulate_modal(1.03 * gp, d, steps, mu)[-100:]).max() > 10
    assert np.abs(st.simulate_modal(0.97 * gp, d, steps, mu)[-100:]).max() < 0.1


def test_complex_mu_with_nonpositive_real_part_has_no_stable_gain():
    assert st.max_stable_gain(1, 1j) == 0.0
    assert st.max_stable_gain(0, -0.5) == 0.0
    assert st.max_stable_gain_closed_form(2, np.exp(2.0j)) == 0.0
    with pytest.raises(ValueError):
        st.fastest_gain(1, -1.0)


def test_complex_mu_with_fractional_delay_matches_boundary_locus():
    mu = 0.8 * np.exp(0.5j)
    for d, f in [(0, 0.3), (2, 0.6)]:
        assert st.max_stable_gain(d, mu, f) == pytest.approx(st.crossing_gains(d, mu, f)[0], abs=1e-8)


# ----------------------------------------------------------------------------- fastest gain, settling

def test_fastest_gain_d0_is_deadbeat():
    g, r = st.fastest_gain(0)
    assert g == pytest.approx(1.0, abs=1e-6)
    assert r < 1e-6
    e = st.simulate_modal(g, 0, 3)
    assert np.abs(e[1:]).max() < 1e-6


@pytest.mark.parametrize("d", [1, 2, 3, 4])
def test_fastest_gain_is_double_root(d):
    g, r = st.fastest_gain(d)
    g_cf, r_cf = st.fastest_gain_closed_form(d)
    assert g == pytest.approx(g_cf, abs=1e-6)
    assert r == pytest.approx(r_cf, abs=1e-6)
    for s in (0.97, 1.03):
        assert st.spectral_radius(s * g, d) > r + 1e-4


def test_fastest_gain_fractional_and_complex_is_a_minimum():
    for d, mu, f in [(1, 1.0, 0.5), (2, np.exp(0.6j), 0.0), (3, 0.7, 0.3)]:
        g, r = st.fastest_gain(d, mu, f)
        gg = np.linspace(0.01, 0.99, 99) * st.max_stable_gain(d, mu, f)
        assert r <= min(st.spectral_radius(x, d, mu, f) for x in gg) + 1e-9


CASES = [(d, f, mu) for d in DS for f in (0.0, 0.4) for mu in (1.0,)] + \
        [(1, 0.0, 0.9 * np.exp(0.4j)), (3, 0.3, 1.2 * np.exp(-0.7j)), (2, 0.0, 0.6),
         # a small phase splits the conjugate pair into two poles of nearly equal modulus
         (1, 0.0, 0.9575 + 0.0548j), (4, 0.0, 1.231 - 0.0893j), (3, 0.18, 0.8066 - 0.0386j)]


@pytest.mark.parametrize("d,f,mu", CASES)
def test_settling_steps_agree_with_simulation(d, f, mu):
    gf, _ = st.fastest_gain(d, mu, f)
    gmax = st.max_stable_gain(d, mu, f)
    gains = [0.1 * gf, 0.5 * gf, gf, min(1.5 * gf, 0.5 * (gf + gmax)), 0.5 * (gf + gmax), 0.95 * gmax]
    for g in gains:
        for tol in (0.02, 0.001):
            pred = st.settling_steps(g, d, mu, f, tol)
            sim = st.simulated_settling_steps(g, d, mu, f, tol)
            assert abs(pred - sim) <= 1, (g, tol, pred, sim)
            # the definition: |e| <= tol from the simulated settle on, not just before
            e = np.abs(st.simulate_modal(g, d, 10 * sim + 50, mu, f))
            assert np.all(e[sim:] <= tol) and e[sim - 1] > tol


def test_settling_steps_radius_rule_and_edge_cases():
    for g in (0.1, 0.5, 1.7):
        assert st.settling_steps(g, 0, method="radius") == math.ceil(math.log(0.02) / math.log(abs(1 - g)))
        assert st.settling_steps(g, 0) == st.settling_steps(g, 0, method="radius")
    assert st.settling_steps(1.0, 0) == 1  # deadbeat
    # exactly repeated poles (z = 1/2 twice, e[k] = (1 + k) 2^-k): the confluent limit
    assert np.array_equal(st.closed_loop_poles(0.25, 1), [0.5, 0.5])
    assert st.settling_steps(0.25, 1) == st.simulated_settling_steps(0.25, 1) == 9
    assert st.settling_steps(1.2, 1) == math.inf
    assert st.simulated_settling_steps(1.2, 1, max_steps=2000) == math.inf
    # for d >= 1 the residue of the dominant pole is > 1: the radius rule is optimistic
    assert st.settling_steps(0.05, 3, method="radius") < st.simulated_settling_steps(0.05, 3) - 1
    with pytest.raises(ValueError):
        st.settling_steps(0.1, 1, tol=1.5)


def test_gain_margin():
    assert st.gain_margin(0.25, 1) == pytest.approx(4.0, rel=1e-9)
    assert st.gain_margin(1.0, 0) == pytest.approx(2.0, rel=1e-9)
    for d in DS:
        gmax = st.max_stable_gain_closed_form(d)
        assert st.gain_margin(gmax / 3, d) == pytest.approx(3.0, rel=1e-9)
        assert st.gain_margin(1.1 * gmax, d) < 1 and st.spectral_radius(1.1 * gmax, d) > 1
    assert st.gain_margin(0.2, 1, np.exp(0.8j)) < st.gain_margin(0.2, 1)
    with pytest.raises(ValueError):
        st.gain_margin(0.0, 1)


# ----------------------------------------------------------------------------- report

def test_analyze_report(tmp_path):
    lam, T = 5.0, 0.04  # g = 0.2
    mus = (1.0, 1.1 * np.exp(0.3j))
    rep = st.analyze(lam, T, 2, mu_values=mus, tau=0.01)
    assert rep.g == pytest.approx(0.2) and rep.tau_fraction == pytest.approx(0.25)
    m0, m1 = rep.modes
    assert m0.g_max == pytest.approx(st.max_stable_gain(2, 1.0, 0.25), rel=1e-12)
    assert m0.lambda_max == pytest.approx(m0.g_max / T)
    assert m0.gain_margin == pytest.approx(m0.g_max / 0.2)
    assert m0.lambda_fastest == pytest.approx(m0.g_fastest / T)
    assert m0.settling_time == pytest.approx(m0.settling_steps * T)
    assert m0.settling_steps == st.settling_steps(0.2, 2, 1.0, 0.25)
    assert m1.g_max < m0.g_max
    assert rep.lambda_max == pytest.approx(m1.lambda_max) and rep.stable
    assert _match(m0.poles, st.closed_loop_poles(0.2, 2, 1.0, 0.25)) < 1e-12
    assert max(abs(m0.poles)) == pytest.approx(m0.radius)
    d = json.loads(json.dumps(rep.to_dict(), allow_nan=False))
    assert d["modes"][1]["mu"] == pytest.approx([1.1 * math.cos(0.3), 1.1 * math.sin(0.3)])
    assert len(d["modes"][0]["poles"]) == 4 and d["stable"] is True

    # tau >= T folds into d; an unstable gain is reported as such, still JSON-clean
    rep2 = st.analyze(30.0, 0.04, 1, tau=0.05)
    assert rep2.d == 2 and rep2.tau == pytest.approx(0.01)
    assert not rep2.stable and rep2.gain_margin < 1
    d2 = json.loads(json.dumps(rep2.to_dict(), allow_nan=False))
    assert d2["settling_time"] is None and d2["modes"][0]["settling_steps"] is None
    rep3 = st.analyze(5.0, 0.04, 1, mu_values=(1.0, 1j))  # Re μ = 0: no stable gain at all
    d3 = json.loads(json.dumps(rep3.to_dict(), allow_nan=False))
    assert d3["modes"][1]["g_max"] == 0.0 and d3["modes"][1]["g_fastest"] is None and not rep3.stable
    # the plot of this report moved to the app layer: tests/app/test_latency.py::test_stability_plots


# ----------------------------------------------------------------------------- Jacobian of a sampled map

def test_eigenvalues_of_linear_map():
    rng = np.random.default_rng(1)
    A = rng.normal(size=(5, 5))
    A *= 0.9 / np.max(np.abs(np.linalg.eigvals(A)))
    x0 = rng.normal(size=5)
    eigs, J = st.eigenvalues_of_sampled_map(lambda x: A @ x + 3.0, x0)
    np.testing.assert_allclose(J, A, atol=1e-8)
    assert _match(eigs, np.linalg.eigvals(A)) < 1e-8
    assert np.all(np.diff(np.abs(eigs)) <= 1e-12)  # sorted by decreasing modulus
    # a large operating point: the step scales with |x0|, still accurate
    eigs2, _ = st.eigenvalues_of_sampled_map(lambda x: A @ x, 1e4 * x0)
    assert _match(eigs2, np.linalg.eigvals(A)) < 1e-8


def test_eigenvalues_of_nonlinear_map():
    rng = np.random.default_rng(2)
    A = 0.3 * rng.normal(size=(4, 4))
    x0 = rng.normal(size=4)
    _, J = st.eigenvalues_of_sampled_map(lambda x: A @ x + 0.2 * np.sin(x), x0, eps=1e-5)
    np.testing.assert_allclose(J, A + 0.2 * np.diag(np.cos(x0)), atol=1e-9)
    with pytest.raises(ValueError):
        st.eigenvalues_of_sampled_map(lambda x: x[:2], x0)


@pytest.mark.parametrize("d,f", [(0, 0.0), (1, 0.0), (3, 0.0), (2, 0.35), (4, 0.8)])
def test_eigenvalues_of_delayed_modal_map_are_analytic_poles(d, f):
    g = 0.45 * st.max_stable_gain(d, tau_fraction=f)
    step = st.modal_step(g, d, tau_fraction=f)
    n = d + 1 if f == 0 else d + 2
    x0 = np.linspace(0.2, -0.3, n)
    eigs, _ = st.eigenvalues_of_sampled_map(step, x0)
    assert _match(eigs, st.closed_loop_poles(g, d, tau_fraction=f)) < 1e-7
    assert np.max(np.abs(eigs)) == pytest.approx(st.spectral_radius(g, d, tau_fraction=f), abs=1e-7)



def test_joint_loop_model_reduces_to_the_delay_model_when_stiff():
    from drake_vs.core import stability as st
    for d, f in ((0, 0.0), (1, 0.0), (0, 0.5), (2, 0.3)):
        stiff = st.max_stable_gain_joint_loop(0.04, d, f, 1e10, 2e5)
        assert stiff == pytest.approx(st.max_stable_gain(d, 1.0, f), rel=1e-4)
    soft = st.max_stable_gain_joint_loop(1 / 30, 0, 0.51, 400.0, 40.0)
    assert soft < 0.5 * st.max_stable_gain(0, 1.0, 0.51)


# ----------------------------------------------------------------------------- python-control cross-checks

def _control_margins_raw(L):
    """python-control's own answer, without the Nyquist-point completion of st.control_margins."""
    import warnings
    import control
    with warnings.catch_warnings():     # L is evaluated at its pole z = 1
        warnings.simplefilter("ignore", RuntimeWarning)
        return control.stability_margins(L)


def test_no_matplotlib_or_control_at_import_of_the_core_module():
    import subprocess
    import sys
    code = ("import sys, drake_vs.core.stability; "
            "print('matplotlib' in sys.modules, 'control' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.split() == ["False", "False"]


@pytest.mark.parametrize("d", [0, 1, 2, 3])
@pytest.mark.parametrize("g", [0.05, 0.2])
def test_control_gain_margin_is_the_analytic_bound(d, g):
    """python-control's gain margin of L(z) = g z^-d / (z - 1) is g_max / g, g_max = 2 sin(pi/(2(2d+1)))."""
    T = 0.04
    L = st.open_loop(g, d, T=T)
    analytic = st.max_stable_gain_closed_form(d) / g
    assert st.gain_margin(g, d) == pytest.approx(analytic, rel=1e-9)
    gm, pm, _, wpc, wgc, _ = _control_margins_raw(L)
    if d == 0:
        # python-control 0.10 keeps phase crossovers with 0 <= arg z < pi: the d = 0 crossover is
        # at z = -1 exactly (the Nyquist frequency) and is missed
        assert math.isinf(gm)
    else:
        assert gm == pytest.approx(analytic, rel=1e-6)
        # the crossover frequency of the boundary locus: (d + 1/2) w T = pi/2
        assert wpc == pytest.approx(math.pi / (2 * d + 1) / T, rel=1e-6)
    cm = st.control_margins(L)
    assert cm.gain_margin == pytest.approx(analytic, rel=1e-6)
    assert cm.nyquist_point == (d == 0)
    assert cm.phase_margin == pytest.approx(pm) and cm.gain_crossover == pytest.approx(wgc)


@pytest.mark.parametrize("d", [0, 1, 2, 3])
@pytest.mark.parametrize("g", [0.05, 0.2, 0.4])
def test_control_phase_margin_is_the_closed_form(d, g):
    T = 0.04
    cm = st.control_margins(st.open_loop(g, d, T=T))
    assert cm.phase_margin == pytest.approx(st.phase_margin_closed_form(g, d), abs=1e-6)
    assert cm.gain_crossover == pytest.approx(2 * math.asin(g / 2) / T, rel=1e-9)
    # and mu only scales the gain
    cm2 = st.control_margins(st.open_loop(g / 2, d, mu=2.0, T=T))
    assert cm2.phase_margin == pytest.approx(cm.phase_margin, abs=1e-9)


@pytest.mark.parametrize("d", [0, 1, 2, 3])
@pytest.mark.parametrize("f", [0.25, 0.5, 0.8])
@pytest.mark.parametrize("mu", [1.0, 0.7])
def test_control_gain_margin_with_a_fractional_delay(d, f, mu):
    g = 0.1
    cm = st.control_margins(st.open_loop(g, d, mu, f, T=0.04))
    assert cm.gain_margin == pytest.approx(st.max_stable_gain(d, mu, f) / g, rel=1e-6)
    assert cm.gain_margin == pytest.approx(st.crossing_gains(d, mu, f)[0] / g, rel=1e-6)


@pytest.mark.parametrize("d", range(5))
@pytest.mark.parametrize("f", [0.0, 0.25, 0.6])
@pytest.mark.parametrize("mu", [1.0, 0.7])
def test_control_poles_are_the_closed_loop_poles(d, f, mu):
    for scale in (0.3, 0.9, 1.2):                   # stable and unstable gains
        g = scale * st.max_stable_gain(d, mu, f)
        p = st.control_closed_loop_poles(st.open_loop(g, d, mu, f, T=0.04))
        ours = st.closed_loop_poles(g, d, mu, f)
        assert len(p) == len(ours)
        assert _match(p, ours) < 1e-9
        assert np.max(np.abs(p)) == pytest.approx(st.spectral_radius(g, d, mu, f), abs=1e-9)


def test_open_loop_is_the_zoh_sampled_integrator_with_delay():
    """control.sample_system of lambda mu / s (zero-order hold) times z^-d is our L(z) (tau = 0)."""
    import control
    T, lam, mu = 0.04, 5.0, 0.8
    z = control.tf([1, 0], [1], T)
    w = np.array([0.3, 3.0, 30.0, 70.0])
    for d in range(4):
        sampled = control.sample_system(control.tf([lam * mu], [1, 0]), T, method="zoh") * (1 / z) ** d
        ours = st.open_loop(lam * T, d, mu, T=T)
        np.testing.assert_allclose(sampled(np.exp(1j * w * T)), ours(np.exp(1j * w * T)), rtol=1e-12)


def test_open_loop_needs_a_real_mu():
    with pytest.raises(ValueError):
        st.open_loop(0.1, 1, mu=np.exp(0.3j))


JOINT_CASES = [(0.04, 0, 0.0, 1e4, 200.0), (1 / 30, 0, 0.51, 400.0, 40.0), (0.04, 2, 0.3, 1e4, 200.0),
               (1 / 30, 1, 0.2, 1e5, 632.0)]


@pytest.mark.parametrize("T,d,f,kp,kd", JOINT_CASES)
def test_joint_loop_with_python_control(T, d, f, kp, kd):
    """The joint-loop model as a python-control state space: its closed-loop poles are the
    eigenvalues of joint_loop_matrix and its gain margin is max_stable_gain_joint_loop / g."""
    g_max = st.max_stable_gain_joint_loop(T, d, f, kp, kd)
    for g in (0.3 * g_max, 0.8 * g_max):
        L = st.joint_loop_open_loop(g, T, d, f, kp, kd)
        eigs = np.linalg.eigvals(st.joint_loop_matrix(g, T, d, f, kp, kd))
        assert _match(st.control_closed_loop_poles(L), eigs) < 1e-8
        assert st.control_margins(L).gain_margin == pytest.approx(g_max / g, rel=1e-6)
    # the bound is where the spectral radius crosses 1
    rho = lambda g: np.max(np.abs(np.linalg.eigvals(st.joint_loop_matrix(g, T, d, f, kp, kd))))  # noqa: E731
    assert rho(g_max * (1 - 1e-6)) < 1 < rho(g_max * (1 + 1e-6))


@pytest.mark.parametrize("d", [0, 1, 2])
def test_joint_loop_open_loop_is_the_zoh_sampled_joint_loop(d):
    """tau = 0: the model's open loop is lambda z^-d c2d(mu H(s) / s), H = (kd s + kp)/(s^2 + kd s + kp)."""
    import control
    T, kp, kd, mu, g = 0.04, 1e4, 200.0, 0.9, 0.3
    plant = control.tf([mu * kd, mu * kp], [1, kd, kp, 0])
    z = control.tf([1, 0], [1], T)
    sampled = (g / T) * control.sample_system(plant, T, method="zoh") * (1 / z) ** d
    ours = st.joint_loop_open_loop(g, T, d, 0.0, kp, kd, mu)
    w = np.array([0.3, 3.0, 30.0, 70.0])
    np.testing.assert_allclose(np.ravel(ours(np.exp(1j * w * T))), np.ravel(sampled(np.exp(1j * w * T))),
                               rtol=1e-9)
