"""Quadrature-point laws: consistent tangents by finite differences, and the uniaxial reduction."""

import numpy as np
import pytest
from fd_tangent import central_difference_tangent

from icebond.macro import tensor
from icebond.macro.card import MaterialCard, uniaxial_response
from icebond.macro.laws import init_history, law_from_card
from icebond.macro.laws.base import j2_return

BASE = {"elastic": {"youngs_modulus": 3.0e8, "poisson": 0.3}}
PRONY = {"shear_weights": [0.3, 0.2], "times": [0.05, 2.0]}
CARDS = {
    "elastic": {"law": "elastic", **BASE},
    "prony": {"law": "prony", **BASE, "prony": {**PRONY, "bulk_weights": [0.4], "bulk_times": [0.5]}},
    "norton": {"law": "norton", **BASE, "norton": {"A": 1.0e-20, "n": 3.0}},
    "prony-norton": {"law": "prony-norton", **BASE, "prony": PRONY, "norton": {"A": 1.0e-20, "n": 3.0}},
    "norton-linear": {"law": "norton", **BASE, "norton": {"A": 1.0e-14, "n": 1.0}},
}
# strain-hardening dashpot ṗ = A q^n p^(-α): n in {0.3, 1, 3}, α in {0, 0.5}, both laws that use it.
# A is chosen per n so that the creep term matters at the test points (q/q_trial between ~0.005 and
# ~0.99 over Δt = 0.1 and 50 s at stresses of a few MPa)
A_FOR_N = {0.3: 1.0e-5, 1.0: 1.0e-12, 3.0: 1.0e-21}
for _n, _A in A_FOR_N.items():
    for _alpha in (0.0, 0.5):
        _no = {"A": _A, "n": _n, "hardening": _alpha}
        CARDS[f"norton n={_n} a={_alpha}"] = {"law": "norton", **BASE, "norton": _no}
        CARDS[f"prony-norton n={_n} a={_alpha}"] = {"law": "prony-norton", **BASE, "prony": PRONY, "norton": _no}

# norton-branches (tests/macro/test_macro_branches.py has its own checks): relaxation times ~ s^(1-n)/a,
# about 0.06 s and 6 s at strains ~1e-2, so Δt = 0.1 and 50 s span partial to complete relaxation
for _n, _alpha in ((0.4, 0.4), (1.0, 0.0)):
    CARDS[f"norton-branches n={_n} a={_alpha}"] = {
        "law": "norton-branches",
        **BASE,
        "branches": {"weights": [0.5, 0.3], "rates": [1.0, 0.01], "n": _n, "hardening": _alpha},
    }


def _history_after_a_step(law, rng, pts):
    """History at a generic state: one loading step of random strain, so all variables are non-zero."""
    eps0 = 1e-2 * rng.standard_normal((6, *pts))
    hist = init_history(law, pts)
    return law.update(eps0, hist, 0.3).history, eps0


@pytest.mark.parametrize("name", list(CARDS))
@pytest.mark.parametrize("dt", [0.0, 0.1, 50.0])
def test_tangent_matches_finite_differences(name, dt):
    """Central differences of the stress update; error O(h^2) ~ 1e-10 relative, so 1e-6 is tight."""
    law = law_from_card(MaterialCard.from_dict(CARDS[name]))
    rng = np.random.default_rng(1)
    pts = (3, 2)
    hist, eps0 = _history_after_a_step(law, rng, pts)
    eps = eps0 + 5e-3 * rng.standard_normal((6, *pts))
    res = law.update(eps, hist, dt)
    h = 1e-7
    fd = central_difference_tangent(law, eps, hist, dt, h)
    scale = np.abs(res.tangent).max()
    assert np.abs(res.tangent - fd).max() < 1e-6 * scale
    # the deviatoric part on its own scale: after a long step with n < 1 the creep has relaxed the
    # shear stiffness to ~1e-4 of the bulk entries, which the check above would not see (measured
    # <= 5e-8 of the deviatoric part for n = 0.3, Δt = 50 s; <= 3e-10 otherwise)
    dev = np.eye(6)
    dev[:3, :3] -= 1.0 / 3.0
    pcp = lambda c: np.einsum("ik,kl...,lj->ij...", dev, c, dev)  # noqa: E731
    assert np.abs(pcp(res.tangent - fd)).max() < 1e-6 * np.abs(pcp(res.tangent)).max()
    for k, v in hist.items():  # inputs untouched
        assert np.array_equal(v, _history_after_a_step(law, np.random.default_rng(1), pts)[0][k])


@pytest.mark.parametrize("n", [0.3, 1.0, 3.0])
@pytest.mark.parametrize("alpha", [0.0, 0.5])
def test_return_solves_the_scalar_equation(n, alpha):
    """q + 3G [p_new(q) - p_old] = q_trial with p_new = ((1+α)(p_old^(1+α)/(1+α) + Δt A q^n))^(1/(1+α)),
    evaluated here independently, over creep-free to creep-dominated steps (Δt A q^n from 1e-4 to 1e4
    times the elastic strain q/3G), virgin and hardened points.  Tolerance 1e-12 of q_trial: the
    solver stops at 1e-14; evaluating p_new - p_old here cancels to ~3G·eps·p_old <= 1e-13 q_trial."""
    G = 3.0e8 / 2.6
    qt, p_old, r = (
        a.ravel()
        for a in np.meshgrid(np.geomspace(1e3, 1e7, 9), [0.0, 1e-6, 1e-3], np.geomspace(1e-4, 1e4, 9), indexing="ij")
    )
    for dtA_scale in np.unique(r):
        pick = r == dtA_scale
        dtA = dtA_scale * 1e5 ** (1 - n) / (3 * G)  # creep/elastic ratio r at q = 100 kPa
        q, dq = j2_return(qt[pick], G, dtA, n, p_old[pick], alpha)
        a1 = 1 + alpha
        p_new = (a1 * (p_old[pick] ** a1 / a1 + dtA * q**n)) ** (1 / a1)
        assert np.all((q > 0) & (q <= qt[pick]))
        assert np.abs(q + 3 * G * (p_new - p_old[pick]) - qt[pick]).max() <= 1e-12 * qt[pick].max()
        gprime = 1 + 3 * G * dtA * n * q ** (n - 1) * p_new**-alpha
        assert np.allclose(dq, 1 / gprime, rtol=1e-12, atol=0)


@pytest.mark.parametrize(
    "n, alpha, p_old, expected",
    [
        (0.4, 0.5, 0.0, "predictor"),
        (0.4, 0.0, 1e-3, "predictor"),
        (1.0, 0.5, 0.0, "predictor"),
        (3.0, 0.5, 0.0, 1.0),
        (1.5, 0.5, 0.0, "finite"),
        (1.0, 0.0, 0.0, "finite"),
        (1.0, 0.5, 1e-3, "finite"),
    ],
)
def test_tangent_at_exactly_zero_stress(n, alpha, p_old, expected):
    """At q_trial = 0: 1/g'(0) where g'(0) is finite (n = 1: 1/(1 + 3GΔtA p_old^(-α)); n = 1 + α from
    rest: 1/(1 + 3G ((1+α)ΔtA)^(1/(1+α)))), else the elastic predictor 1, never the singular 0."""
    G, dtA = 1e8, 1e-12
    _, dq = j2_return(np.zeros(1), G, dtA, n, np.full(1, p_old), alpha)
    if expected == "predictor":
        assert dq[0] == 1.0
    elif expected == "finite":
        slope = 3 * G * (dtA * p_old**-alpha if p_old > 0 or alpha == 0 else ((1 + alpha) * dtA) ** (1 / (1 + alpha)))
        assert dq[0] == pytest.approx(1 / (1 + slope), rel=1e-14) and dq[0] < 1
    else:
        assert dq[0] == expected


def test_unloaded_point_with_sublinear_creep_keeps_the_elastic_stiffness():
    """n < 1 with hardening from rest: at zero strain the predictor tangent is the elastic one."""
    card = {"law": "norton", **BASE, "norton": {"A": 1e-5, "n": 0.4, "hardening": 0.5}}
    law = law_from_card(MaterialCard.from_dict(card))
    res = law.update(np.zeros((6, 1)), init_history(law, (1,)), 10.0)
    G, K = 3.0e8 / 2.6, 3.0e8 / 1.2
    assert np.allclose(res.tangent[..., 0], tensor.isotropic_tangent(K, G, (1,))[..., 0], rtol=1e-14)
    assert np.all(res.stress == 0) and res.creep_increment[0] == 0


@pytest.mark.parametrize("name", ["norton", "prony-norton"])
def test_tangent_symmetric_and_creep_reduces_shear(name):
    law = law_from_card(MaterialCard.from_dict(CARDS[name]))
    eps = np.zeros((6, 1))
    eps[0] = 1e-2
    res = law.update(eps, init_history(law, (1,)), 1e4)
    c = res.tangent[..., 0]
    assert np.allclose(c, c.T, rtol=0, atol=1e-9 * np.abs(c).max())
    assert res.creep_increment[0] > 0
    assert tensor.von_mises(res.stress)[0] < 3.0e8 * 1e-2


def _point_uniaxial(law, times, axial_strain):
    """Drive a single point under uniaxial stress: axial strain given, lateral strains by Newton on
    sigma_22 = sigma_33 = 0 with the law's own tangent (the 3D path the FEM bar takes)."""
    hist = init_history(law, (1,))
    lat = 0.0
    out = []
    t_prev = times[0]
    for t, ea in zip(times, axial_strain):
        for _ in range(30):
            eps = np.zeros((6, 1))
            eps[0], eps[1], eps[2] = ea, lat, lat
            res = law.update(eps, hist, t - t_prev)
            r = res.stress[1, 0]
            if abs(r) < 1e-9 * max(1.0, abs(res.stress[0, 0])):
                break
            lat -= r / (res.tangent[1, 1, 0] + res.tangent[1, 2, 0])
        hist, t_prev = res.history, t
        out.append(res.stress[0, 0])
    return np.array(out)


@pytest.mark.parametrize("name", list(CARDS))
def test_3d_law_under_uniaxial_stress_equals_1d_integrator(name):
    """Same time discretisation in both, so they agree to solver tolerance (1e-8 relative)."""
    card = MaterialCard.from_dict(CARDS[name])
    times = np.concatenate([[0.0], np.linspace(0.01, 0.5, 10), np.geomspace(0.6, 3e3, 30)])
    strain = np.minimum(times / 0.5, 1.0) * 2e-3
    ref = uniaxial_response(card, times, strain=strain).stress
    got = _point_uniaxial(law_from_card(card), times, strain)
    assert np.abs(got - ref).max() < 1e-8 * np.abs(ref).max()
