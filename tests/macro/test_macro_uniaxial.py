"""The 1D uniaxial integrator of the card against closed-form creep and relaxation of every law."""

import numpy as np
import pytest

from icebond.macro.card import MaterialCard, uniaxial_response

E, NU = 3.0e8, 0.3
G0, K = E / (2 * (1 + NU)), E / (3 * (1 - 2 * NU))
ELASTIC = {"youngs_modulus": E, "poisson": NU}


def card(law, **tables):
    return MaterialCard.from_dict({"law": law, "elastic": ELASTIC, **tables})


def test_elastic_is_hooke():
    t = np.linspace(0, 1, 5)
    r = uniaxial_response(card("elastic"), t, strain=1e-3 * t)
    assert np.allclose(r.stress, E * 1e-3 * t, rtol=1e-14, atol=0)
    assert np.allclose(r.lateral_strain, -NU * 1e-3 * t, rtol=1e-12, atol=0)


def test_prony_ramp_and_hold_relaxation_exact_to_round_off():
    """Equal bulk and shear spectra keep nu constant, so E(t) = E0 (g_inf + sum g_i e^(-t/tau_i)) and
    every strain component is piecewise linear: the recursive update is exact, whatever the step."""
    g, tau = np.array([0.3, 0.2]), np.array([0.05, 2.0])
    c = card(
        "prony", prony={"shear_weights": list(g), "times": list(tau), "bulk_weights": list(g), "bulk_times": list(tau)}
    )
    t_r, rate = 0.4, 5e-3
    t = np.concatenate([np.linspace(0, t_r, 7), t_r + np.geomspace(1e-3, 20.0, 40)])
    r = uniaxial_response(c, t, strain=rate * np.minimum(t, t_r))
    m = np.minimum(t, t_r)
    exact = (
        rate
        * E
        * (
            (1 - g.sum()) * m
            + np.sum(g[:, None] * tau[:, None] * (np.exp(-(t - m) / tau[:, None]) - np.exp(-t / tau[:, None])), axis=0)
        )
    )
    assert np.abs(r.stress - exact).max() < 1e-12 * np.abs(exact).max()


def _sls(g1, tau):
    return card("prony", prony={"shear_weights": [g1], "times": [tau]})


def test_prony_step_relaxation_with_elastic_bulk_second_order():
    """Shear SLS + elastic bulk relaxes in uniaxial stress as E_inf + (E0 - E_inf) e^(-b t) with
    b = (3K + G_inf)/((3K + G0) tau) (Laplace interconversion).  The lateral strain is not linear in a
    step, so the update is second order: error < 2e-5 at dt = tau/100 and falling ~4x per halving."""
    g1, tau, eps = 0.6, 1.0, 1e-3
    ginf = G0 * (1 - g1)
    e_inf = 9 * K * ginf / (3 * K + ginf)
    b = (3 * K + ginf) / ((3 * K + G0) * tau)
    errs = []
    for nsteps in (500, 1000):
        t = np.linspace(0, 5 * tau, nsteps + 1)
        r = uniaxial_response(_sls(g1, tau), t, strain=np.full_like(t, eps))
        exact = eps * (e_inf + (E - e_inf) * np.exp(-b * t))
        errs.append(np.abs(r.stress - exact).max() / (E * eps))
    assert errs[0] < 2e-5
    assert 3.5 < errs[0] / errs[1] < 4.5


def _shear_creep_compliance(t, g1, tau):
    ginf = G0 * (1 - g1)
    return 1 / ginf - (1 / ginf - 1 / G0) * np.exp(-t * ginf / (G0 * tau))


def test_prony_creep_sls():
    """eps(t) = sigma/(9K) + sigma J_G(t)/3 with the SLS shear compliance; second order in dt."""
    g1, tau, sig = 0.6, 1.0, 1e5
    t = np.linspace(0, 8 * tau, 801)
    r = uniaxial_response(_sls(g1, tau), t, stress=np.full_like(t, sig))
    exact = sig / (9 * K) + sig * _shear_creep_compliance(t, g1, tau) / 3
    assert np.abs(r.strain - exact).max() < 1e-4 * exact.max()
    assert r.strain[0] == pytest.approx(sig / E, rel=1e-12)


def test_norton_creep_exact():
    """Constant stress: the backward-Euler dashpot rate is constant, so eps = sigma/E + A sigma^n t exactly."""
    A, n, sig = 1e-20, 3.0, 2e6
    t = np.concatenate([[0.0], np.geomspace(1.0, 1e5, 25)])
    r = uniaxial_response(card("norton", norton={"A": A, "n": n}), t, stress=np.full_like(t, sig))
    assert np.allclose(r.strain, sig / E + A * sig**n * t, rtol=1e-13, atol=0)
    assert np.allclose(r.creep_strain, A * sig**n * t, rtol=1e-13, atol=0)


@pytest.mark.parametrize("n", [1.0, 3.0, 5.0])
def test_norton_relaxation_closed_form(n):
    """sigma^(1-n) = sigma0^(1-n) + (n-1) E A t (n = 1: exponential).  Backward Euler is first order:
    with 4000 steps the error is < 0.5 % and halves when the steps are doubled."""
    A = 1e-20 if n == 3 else (1e-14 if n == 1 else 1e-33)
    eps = 1e-2
    s0 = E * eps
    # power laws decay slowly: 30 'relaxation times' is sigma/sigma0 ~ 0.13 (n=3); n=1: e^-6
    t_end = (6.0 if n == 1 else 30.0) / (E * A * s0 ** (n - 1))
    errs = []
    for sub in (2, 4):
        t = (
            np.linspace(0, t_end, 2001)
            if n == 1
            # exponential decay: uniform steps
            else np.concatenate([[0.0], np.geomspace(1e-4 * t_end, t_end, 2000)])
        )
        r = uniaxial_response(card("norton", norton={"A": A, "n": n}), t, strain=np.full_like(t, eps), substeps=sub)
        exact = s0 * np.exp(-E * A * t) if n == 1 else (s0 ** (1 - n) + (n - 1) * E * A * t) ** (1 / (1 - n))
        errs.append(np.max(np.abs(r.stress / exact - 1)))
    assert errs[0] < 5e-3
    assert 1.7 < errs[0] / errs[1] < 2.3


def test_prony_norton_creep_closed_form():
    """Series law at constant stress: eps = sigma/(9K) + sigma J_G(t)/3 + A sigma^n t."""
    g1, tau, A, n, sig = 0.6, 1.0, 1e-20, 3.0, 2e6
    c = card("prony-norton", prony={"shear_weights": [g1], "times": [tau]}, norton={"A": A, "n": n})
    t = np.linspace(0, 8 * tau, 801)
    r = uniaxial_response(c, t, stress=np.full_like(t, sig))
    exact = sig / (9 * K) + sig * _shear_creep_compliance(t, g1, tau) / 3 + A * sig**n * t
    assert np.abs(r.strain - exact).max() < 1e-4 * exact.max()
    assert np.allclose(r.creep_strain, A * sig**n * t, rtol=1e-13)


@pytest.mark.parametrize("law", ["norton", "prony-norton"])
@pytest.mark.parametrize("n, alpha", [(0.4, 0.5), (3.0, 0.4), (0.1, 2.0)])
def test_hardening_creep_at_constant_stress_is_exact_for_any_step(law, n, alpha):
    """ṗ = A σ^n p^(-α) from rest: p(t) = ((1+α) A σ^n t)^(1/(1+α)).  Backward Euler in
    H = p^(1+α)/(1+α) advances H by Δt A σ^n, exact at constant stress whatever the step: one step per
    interval (steps growing from 1e-3 s to ~1e4 s) and 50 substeps agree with it to round-off (the
    sums of Δt round at ~1e-15; 1e-10 leaves room), in tension and compression."""
    A = {0.4: 2e-10, 3.0: 1e-26, 0.1: 1e-10}[n]  # creep strain ~0.05 at 1e5 s
    tables = {"norton": {"A": A, "n": n, "hardening": alpha}}
    if law == "prony-norton":
        tables["prony"] = {"shear_weights": [0.6], "times": [1.0]}
    c = card(law, **tables)
    t = np.concatenate([[0.0], np.geomspace(1e-3, 1e5, 25)])
    for sig in (2e6, -2e6):
        exact = np.sign(sig) * ((1 + alpha) * A * abs(sig) ** n * t) ** (1 / (1 + alpha))
        for substeps in (1, 50):
            r = uniaxial_response(c, t, stress=np.full_like(t, sig), substeps=substeps)
            assert np.allclose(r.creep_strain, exact, rtol=1e-10, atol=0)
    assert 1e-3 < abs(exact[-1]) < 1.0  # the creep is large, not negligible


def _hardening_relaxation(n, alpha, A, eps):
    """Norton at constant strain, σ = E (ε - p), ṗ = A σ^n p^(-α): separating variables,
    t(p) = ∫_0^p x^α (E (ε - x))^(-n) dx / A = t_full I_(p/ε)(1+α, 1-n) (regularised incomplete beta,
    n < 1), and the stress reaches 0 in the finite time t_full = ε^(1+α-n) B(1+α, 1-n) / (A E^n)."""
    from scipy import optimize, special

    t_full = eps ** (1 + alpha - n) * special.beta(1 + alpha, 1 - n) / (A * E**n)

    def stress(t):
        if t >= t_full:
            return 0.0
        p = optimize.brentq(
            lambda x: t_full * special.betainc(1 + alpha, 1 - n, x / eps) - t, 0.0, eps, xtol=1e-22, rtol=1e-15
        )
        return E * (eps - p)

    return t_full, stress


def test_hardening_relaxation_sublinear_converges_at_first_order():
    """n = 0.4, α = 0.5, strain held from t = 0 until σ has dropped to ~1 % (0.9 t_full), 40 intervals
    growing geometrically.  Against a 256-substep reference the errors at 4, 8, 16 substeps halve per
    doubling (ratios within 1.8-2.2, measured 1.99, 2.05: the reference's own error, 1e-4 of σ0, shows
    in the last one); against the incomplete-beta closed form the ratios are 1.96, 1.98 (within
    1.9-2.1) and the error at 16 substeps is < 0.5 % of σ0 (measured 0.157 %)."""
    n, alpha, A, eps = 0.4, 0.5, 1e-5, 1e-3
    c = card("norton", norton={"A": A, "n": n, "hardening": alpha})
    t_full, stress = _hardening_relaxation(n, alpha, A, eps)
    t = np.concatenate([[0.0], np.geomspace(1e-4 * t_full, 0.9 * t_full, 40)])
    hold = np.full_like(t, eps)
    ref = uniaxial_response(c, t, strain=hold, substeps=256).stress
    exact = np.array([stress(tk) for tk in t])
    s0 = E * eps
    self_errs, exact_errs = [], []
    for sub in (4, 8, 16):
        r = uniaxial_response(c, t, strain=hold, substeps=sub).stress
        self_errs.append(np.abs(r - ref).max() / s0)
        exact_errs.append(np.abs(r - exact).max() / s0)
    for errs, (lo, hi) in ((self_errs, (1.8, 2.2)), (exact_errs, (1.9, 2.1))):
        assert lo < errs[0] / errs[1] < hi and lo < errs[1] / errs[2] < hi, errs
    assert exact_errs[-1] < 5e-3
    assert np.abs(ref - exact).max() / s0 < 1.5e-4  # the reference itself, ~1/16 of 16 substeps
    assert exact[-1] < 0.02 * s0 and np.all(np.diff(ref) <= 0)


def test_sublinear_norton_relaxes_completely_in_finite_time():
    """n < 1: past t_full the closed form is σ = 0; the backward-Euler stress has become negligible."""
    n, alpha, A, eps = 0.4, 0.5, 1e-5, 1e-3
    t_full, _ = _hardening_relaxation(n, alpha, A, eps)
    c = card("norton", norton={"A": A, "n": n, "hardening": alpha})
    t = np.concatenate([[0.0], np.linspace(0.01, 3.0, 300) * t_full])
    r = uniaxial_response(c, t, strain=np.full_like(t, eps), substeps=4)
    assert np.all(r.stress >= 0) and r.stress[-1] < 1e-3 * E * eps


def test_bad_arguments():
    c = card("elastic")
    with pytest.raises(ValueError, match="exactly one of strain= or stress="):
        uniaxial_response(c, [0, 1])
    with pytest.raises(ValueError, match="non-decreasing"):
        uniaxial_response(c, [1, 0], strain=[0, 1])
    with pytest.raises(ValueError, match="shape of times"):
        uniaxial_response(c, [0, 1], stress=[0, 1, 2])
