"""coupling.card_response: the card's law on the experiments' two paths, against macro's 1D integrator and closed forms."""

import numpy as np
import pytest
from uniaxial_reference import reference_response  # the plain-Python integrator (tests/reference/uniaxial_reference.py)

from icebond.coupling.card_response import branch_responses, relaxation_modulus, simulate, unit_responses
from icebond.macro.card import MaterialCard, uniaxial_response

E, NU = 3.0e8, 0.3
G0, K0 = E / (2 * (1 + NU)), E / (3 * (1 - 2 * NU))
M0 = K0 + 4 * G0 / 3


def card(law="prony-norton", **tables):
    base = {"law": law, "elastic": {"youngs_modulus": E, "poisson": NU}}
    if law in ("prony", "prony-norton"):
        base["prony"] = {"shear_weights": [0.3, 0.2], "times": [0.01, 0.3], "bulk_weights": [0.1], "bulk_times": [0.05]}
    if law in ("norton", "prony-norton"):
        base["norton"] = {"A": 1e-20, "n": 3.0}
    base.update(tables)
    return MaterialCard.from_dict(base)


def history():
    t = np.concatenate([np.linspace(0, 0.01, 11), 0.01 + np.geomspace(1e-3, 2, 60)])
    return t, np.minimum(t / 0.01, 1.0)


HARDENING = {"A": 1e-7, "n": 0.4, "hardening": 0.5}  # n < 1 with strain hardening, as the micro data need


@pytest.mark.parametrize("norton, tol", [({"A": 1e-20, "n": 3.0}, 1e-12), (HARDENING, 1e-10)])
@pytest.mark.parametrize("substeps", [1, 3])
def test_unconfined_path_equals_macro_uniaxial(substeps, norton, tol):
    """Same update (exact Prony recursion, backward Euler on the dashpot's hardening variable), written
    twice (the package's numba kernel, the tests' plain-Python reference): equal to round-off, for strain and stress control, with a bulk spectrum different from the
    shear one.  (With hardening the two codes form Δp = p[(1 + ΔH/H)^(1/(1+α)) - 1] with different
    branches, a few ulps apart per step: 1e-10.)"""
    c = card(norton=norton)
    t, ramp = history()
    r = simulate(c, t, strain=2e-3 * ramp, substeps=substeps)
    m = reference_response(c, t, strain=2e-3 * ramp, substeps=substeps)
    assert np.abs(r.axial_stress - m.stress).max() < tol * np.abs(m.stress).max()
    # compression-positive axial values, lateral strain positive for expansion
    assert np.abs(r.lateral_strain + m.lateral_strain).max() < tol * np.abs(m.lateral_strain).max()
    assert np.all(r.lateral_strain[1:] > 0)
    assert np.abs(r.creep_strain - m.creep_strain).max() < tol * np.abs(m.creep_strain).max()
    assert m.creep_strain[-1] > 0.05 * 2e-3  # the dashpot matters in this history
    r = simulate(c, t, stress=6e5 * ramp, substeps=substeps)
    m = reference_response(c, t, stress=6e5 * ramp, substeps=substeps)
    assert np.abs(r.axial_strain - m.strain).max() < tol * np.abs(m.strain).max()
    assert np.all(r.lateral_stress == 0)


@pytest.mark.parametrize("substeps", [1, 7])
def test_hardening_creep_at_constant_stress_is_exact_for_any_step(substeps):
    """ṗ = A σ^n p^(-α) at constant σ from p = 0 gives p = ((1+α) A σ^n t)^(1/(1+α)); backward Euler on
    H = p^(1+α)/(1+α) advances H by Δt A σ^n exactly, so the creep strain is exact to round-off even
    with one step over four decades of time (plain backward Euler on p would be 30 % off in step 1)."""
    c = card("norton", norton=HARDENING)
    t = np.concatenate([[0.0], np.geomspace(1e-4, 1.0, 9)])
    sig = 4e5
    r = simulate(c, t, stress=np.full(t.size, sig), substeps=substeps)
    a1 = 1.0 + HARDENING["hardening"]
    exact = (a1 * HARDENING["A"] * sig ** HARDENING["n"] * t) ** (1.0 / a1)
    assert np.allclose(r.creep_strain, exact, rtol=1e-12, atol=0)
    assert np.allclose(r.axial_strain, sig / E + exact, rtol=1e-12)


def test_confined_elastic_is_uniaxial_strain_modulus():
    t = np.linspace(0, 1, 5)
    r = simulate(card("elastic"), t, strain=1e-3 * t, confined=True)
    assert np.allclose(r.axial_stress, M0 * 1e-3 * t, rtol=1e-13, atol=0)
    assert np.allclose(r.lateral_stress, (K0 - 2 * G0 / 3) * 1e-3 * t, rtol=1e-13, atol=0)
    assert np.all(r.lateral_strain == 0)


def test_confined_proportional_spectrum_ramp_hold_exact():
    """Equal bulk and shear spectra: σ_a(t) = (M0/E0) x the uniaxial ramp-and-hold closed form."""
    g, tau = np.array([0.3, 0.2]), np.array([0.05, 2.0])
    c = MaterialCard.from_dict(
        {
            "law": "prony",
            "elastic": {"youngs_modulus": E, "poisson": NU},
            "prony": {"shear_weights": list(g), "times": list(tau), "bulk_weights": list(g), "bulk_times": list(tau)},
        }
    )
    t_r, rate = 0.4, 5e-3
    t = np.concatenate([np.linspace(0, t_r, 7), t_r + np.geomspace(1e-3, 20.0, 40)])
    m = np.minimum(t, t_r)
    r = simulate(c, t, strain=rate * m, confined=True)
    exact = (
        rate
        * M0
        * (
            (1 - g.sum()) * m
            + np.sum(g[:, None] * tau[:, None] * (np.exp(-(t - m) / tau[:, None]) - np.exp(-t / tau[:, None])), axis=0)
        )
    )
    assert np.abs(r.axial_stress - exact).max() < 1e-12 * np.abs(exact).max()
    # and the closed-form E(t) the fit reports is what the integrator does after a step
    step = simulate(c, t, strain=np.full_like(t, 1e-3))
    assert np.allclose(step.axial_stress / 1e-3, relaxation_modulus(c, t), rtol=1e-12)


def test_confined_norton_stress_relaxation_closed_form():
    """Elastic + Norton held at constant axial strain on the confined path: p = K ε stays, q relaxes by
    q̇ = -3 G A q^n, q(t) = (q0^(1-n) + (n-1) 3 G A t)^(1/(1-n)); backward Euler converges to it (1st order)."""
    A, n, eps = 1e-20, 3.0, 2e-3
    c = MaterialCard.from_dict(
        {"law": "norton", "elastic": {"youngs_modulus": E, "poisson": NU}, "norton": {"A": A, "n": n}}
    )
    q0 = 2 * G0 * eps
    t = np.linspace(0, 2.0, 201)
    errs = []
    for sub in (4, 8):
        r = simulate(c, t, strain=np.full_like(t, eps), confined=True, substeps=sub)
        q = r.axial_stress - r.lateral_stress
        exact = (q0 ** (1 - n) + (n - 1) * 3 * G0 * A * t) ** (1 / (1 - n))
        assert np.allclose((r.axial_stress + 2 * r.lateral_stress) / 3, K0 * eps, rtol=1e-12)
        errs.append(np.abs(q - exact).max() / q0)
    assert exact[-1] < 0.6 * q0  # the test does relax a lot
    assert errs[0] < 2e-3 and 1.8 < errs[0] / errs[1] < 2.2


def test_confined_stress_control_inverts_strain_control():
    """One step per sample: the discrete stress-controlled update is the exact inverse of the
    strain-controlled one.  With sub-steps the two histories differ between samples (linear strain vs
    linear stress), so they agree only to that interpolation difference."""
    c = card()
    t, ramp = history()
    rc = simulate(c, t, strain=2e-3 * ramp, confined=True)
    rs = simulate(c, t, stress=rc.axial_stress, confined=True)
    assert np.abs(rs.axial_strain - rc.axial_strain).max() < 1e-12 * 2e-3
    assert np.abs(rs.lateral_stress - rc.lateral_stress).max() < 1e-12 * rc.axial_stress.max()
    rc = simulate(c, t, strain=2e-3 * ramp, confined=True, substeps=8)
    rs = simulate(c, t, stress=rc.axial_stress, confined=True, substeps=8)
    assert 1e-8 < np.abs(rs.axial_strain - rc.axial_strain).max() / 2e-3 < 1e-4


def test_unit_responses_closed_form_ramp_and_jump():
    tau = np.array([1e-3, 0.1, 10.0])
    t = np.linspace(0, 1, 101)
    R = unit_responses(t, 0.5 * t, tau)
    assert np.allclose(R, 0.5 * tau * (1 - np.exp(-t[:, None] / tau)), rtol=1e-12, atol=1e-16)
    R = unit_responses(t, np.ones_like(t), tau)  # jump at t[0] from rest
    assert np.allclose(R, np.exp(-t[:, None] / tau), rtol=1e-12)


def test_the_fits_linear_model_is_the_integrated_law():
    """The fit writes every measured stress as Σ_j E_j R_τj[x] with x = ε - c (unconfined) or
    m ε - 2u c / l ε + u c (confined, axial / lateral).  Given the creep strain c, that is the integrated
    law exactly (macro's 1D integrator unconfined, coupling.card_response confined), one step per sample."""
    from icebond.coupling.fit import elastic_ratios

    g, tau = np.array([0.3, 0.2]), np.array([0.02, 0.4])
    c = MaterialCard.from_dict(
        {
            "law": "prony-norton",
            "elastic": {"youngs_modulus": E, "poisson": NU},
            "prony": {"shear_weights": list(g), "times": list(tau), "bulk_weights": list(g), "bulk_times": list(tau)},
            "norton": {"A": 1e-20, "n": 3.0},
        }
    )
    Ej = E * np.concatenate([[1 - g.sum()], g])
    t, ramp = history()
    eps = 3e-3 * ramp

    def model(x):
        return Ej[0] * x + unit_responses(t, x, tau) @ Ej[1:]

    m = uniaxial_response(c, t, strain=eps)
    assert np.abs(model(eps - m.creep_strain) - m.stress).max() < 1e-12 * np.abs(m.stress).max()
    r = simulate(c, t, strain=eps, confined=True)
    mm, ll, uu = elastic_ratios(NU)
    assert mm == pytest.approx(M0 / E) and ll == pytest.approx((K0 - 2 * G0 / 3) / E)
    cc = r.creep_strain
    assert cc[-1] > 1e-2 * eps[-1]  # creep matters in this history
    assert np.abs(model(mm * eps - 2 * uu * cc) - r.axial_stress).max() < 1e-12 * r.axial_stress.max()
    assert np.abs(model(ll * eps + uu * cc) - r.lateral_stress).max() < 1e-12 * r.axial_stress.max()


def branches_card(weights=(0.5, 0.3), rates=(50.0, 0.5), n=0.4, hardening=0.4):
    return MaterialCard.from_dict(
        {
            "law": "norton-branches",
            "elastic": {"youngs_modulus": E, "poisson": NU},
            "branches": {"weights": list(weights), "rates": list(rates), "n": n, "hardening": hardening},
        }
    )


def test_branches_single_branch_creep_is_exact_and_paths_keep_their_shape():
    """One branch without an equilibrium spring under constant stress: p = ((1+α) a (σ/E)^n t)^(1/(1+α))
    exactly (H form), for one step over four decades.  Several branches: the unconfined lateral strain
    is ν ε and the confined lateral/axial stress ratio ν/(1-ν) at all times (every branch creeps with
    the elastic ν)."""
    c = branches_card((1.0,), (5.0,), 0.4, 0.5)
    t = np.concatenate([[0.0], np.geomspace(1e-4, 1.0, 9)])
    sig = 4e5
    r = simulate(c, t, stress=np.full(t.size, sig))
    exact = (1.5 * 5.0 * (sig / E) ** 0.4 * t) ** (1.0 / 1.5)
    assert np.allclose(r.creep_strain, exact, rtol=1e-12, atol=0)
    assert np.allclose(r.axial_strain, sig / E + exact, rtol=1e-12)
    c = branches_card()
    t = np.linspace(0, 1, 101)
    eps = 1e-2 * np.minimum(t / 0.1, 1.0)
    r = simulate(c, t, strain=eps, substeps=3)
    assert np.allclose(r.lateral_strain, NU * eps, rtol=1e-14, atol=0)
    rc = simulate(c, t, strain=eps, confined=True, substeps=3)
    assert np.allclose(rc.lateral_stress[1:] / rc.axial_stress[1:], NU / (1 - NU), rtol=1e-12)
    # the equilibrium spring is what is left once the branches have relaxed (n < 1: in finite time)
    assert r.axial_stress[-1] == pytest.approx(0.2 * E * 1e-2, rel=1e-9)


def test_branches_with_their_own_exponents():
    """Per-branch (n_i, α_i): under constant stress without an equilibrium spring, two branches in
    parallel share the stress, so check the kernel's pieces instead: the unit responses with per-branch
    exponents are the columns of the scalar calls, and a card whose lists are all equal is the scalar
    card to the last bit."""
    t = np.linspace(0.0, 0.5, 41)
    x = 3e-3 * np.minimum(t / 0.05, 1.0)
    rates, n, al = np.array([50.0, 0.5, 5.0]), np.array([0.1, 0.4, 1.0]), np.array([0.0, 1.0, 0.4])
    S = branch_responses(t, x, rates, n, al, 2)
    for i in range(3):
        assert np.array_equal(S[:, i], branch_responses(t, x, rates[i : i + 1], n[i], al[i], 2)[:, 0])
        # the NumPy reference: a one-branch card without spring under the same strain, σ / E = s; on the
        # strain's scale (the fast n = 0.1 branch sits at (ẋ/a)^10 ~ 6e-30, below the reference's
        # Newton tolerance of 1e-14 of the trial strain)
        one = branches_card((1.0,), (rates[i],), n[i], al[i])
        ref = uniaxial_response(one, t, strain=x, substeps=2).stress / E
        assert np.abs(S[:, i] - ref).max() < 1e-12 * x.max()
    a = simulate(branches_card(n=[0.4, 0.4], hardening=[0.4, 0.4]), t, stress=2e5 * x / x.max())
    b = simulate(branches_card(), t, stress=2e5 * x / x.max())
    assert np.array_equal(a.axial_strain, b.axial_strain)


@pytest.mark.parametrize("substeps", [1, 3])
@pytest.mark.parametrize("exponents", [(0.4, 0.4), ([0.3, 1.0], [0.5, 0.0])])
def test_branches_unconfined_path_equals_macro_uniaxial(substeps, exponents):
    """coupling.card_response (the package's kernel) and the tests' plain-Python reference integrate a
    norton-branches card independently: same update,
    equal to round-off (both controls), with one (n, α) for all branches or one per branch."""
    c = branches_card(n=exponents[0], hardening=exponents[1])
    t, ramp = history()
    r = simulate(c, t, strain=2e-3 * ramp, substeps=substeps)
    m = reference_response(c, t, strain=2e-3 * ramp, substeps=substeps)
    assert np.abs(r.axial_stress - m.stress).max() < 1e-10 * np.abs(m.stress).max()
    r = simulate(c, t, stress=3e5 * ramp, substeps=substeps)
    m = reference_response(c, t, stress=3e5 * ramp, substeps=substeps)
    assert np.abs(r.axial_strain - m.strain).max() < 1e-10 * np.abs(m.strain).max()
