"""Classic frozen-wall (shaft) thickness formulas, to put next to the FEM result.

a: excavation (inner) radius, p: earth pressure on the frozen wall, σ: design strength of the frozen
ground (here from the card: σ_f = σ_0 (rate/rate_0)^k at a design strain rate).

* Lamé–Clapeyron (elastic, strength at the inner wall; Tresca with σ_θ(a) - σ_r(a) <= σ):
  E = a [ sqrt(σ / (σ - 2p)) - 1 ],  defined for σ > 2p.
* Domke (1915; elasto-plastic, the whole wall plastic):  E = a [ 0.29 (p/σ) + 2.3 (p/σ)² ].
* Deformation criterion (after Vyalov): the wall is thick enough when the inner-wall convergence at the
  end of the unsupported period t stays below an allowable value u_allow.  Vyalov's original formula
  uses his power-hardening creep law and the unsupported height; here the criterion is evaluated with
  the card's own law in the plane-strain closed form: u(t) = u_elastic(a) + u_creep(a, t), with the
  Lamé displacement and the creep of the stationary stress field (macro.closed_forms): for plain Norton
  the Odqvist/Finnie–Heller steady rate times t; with strain hardening (card ``norton.hardening`` = α
  > 0, no steady state) the exact stationary solution of the hardening law, u_creep ∝ t^(1/(1+α)) in
  the Odqvist field of exponent n/(1+α).  Solved for the outer radius by bisection.  It neglects the
  primary (redistribution) creep from the Lamé field, which the FEM includes.

  The law ``norton-branches`` (parallel Maxwell branches with power-law dashpots) has neither a
  steady nor a stationary-stress closed form for the tube.  For it the criterion is evaluated as Vyalov
  did with his creep tests: an equivalent power-hardening law ε_cr = ((1+α) A σ^n t)^(1/(1+α)) is
  fitted (least squares in log ε_cr) to the card's own uniaxial creep curves over the stresses
  p/2 .. 8p and the times t/1000 .. t (:func:`equivalent_hardening_law`, ε_cr = ε - σ/E with the
  glassy E), and used in the closed form above; its fit error is reported with it.  That adds the
  approximation of the equivalent law (and of J2 creep for branches that creep with the elastic ν) to
  the stationary-field one; the FEM has neither.
"""

from __future__ import annotations

import math

import numpy as np

from .closed_forms import lame_displacement, norton_tube_creep_convergence

EQUIVALENT_STRESSES = (0.5, 1.0, 2.0, 4.0, 8.0)  # x p: the tube's stationary q spans ~p .. several p
EQUIVALENT_TIMES = 25  # log-spaced samples over t/1000 .. t


def equivalent_hardening_law(card, p: float, t: float) -> dict:
    """(A, n, α) of ε_cr = ((1+α) A σ^n t)^(1/(1+α)) fitted to the card's uniaxial creep at constant
    stress (σ = EQUIVALENT_STRESSES x p, times t/1000 .. t): log ε_cr = c0 + c1 log σ + c2 log t is
    linear, c2 = 1/(1+α), c1 = n c2, c0 = c2 log((1+α) A).  α is kept >= 0 (c2 <= 1: a creep that
    accelerates is fitted as steady).  Exact when the card is a single branch without an equilibrium
    spring (test)."""
    from .uniaxial import uniaxial_response

    if not (p > 0 and t > 0):
        raise ValueError(f"equivalent_hardening_law: expected p > 0 and t > 0, got p = {p!r}, t = {t!r}")
    E = card.elastic.youngs_modulus
    times = np.concatenate([[0.0], np.geomspace(t * 1e-3, t, EQUIVALENT_TIMES)])
    rows, rhs = [], []
    for f in EQUIVALENT_STRESSES:
        sigma = f * p
        r = uniaxial_response(card, times, stress=np.full(times.size, sigma), substeps=4)
        creep = np.abs(r.strain[1:]) - sigma / E
        ok = creep > 0
        rows += [[1.0, math.log(sigma), math.log(tk)] for tk in times[1:][ok]]
        rhs += list(np.log(creep[ok]))
    if len(rhs) < 3:
        raise ValueError("equivalent_hardening_law: the card does not creep at these stresses and times")
    X, y = np.array(rows), np.array(rhs)
    c = np.linalg.lstsq(X, y, rcond=None)[0]
    if c[2] > 1.0:  # α < 0 is outside the law: refit with c2 = 1 (steady creep)
        c01 = np.linalg.lstsq(X[:, :2], y - X[:, 2], rcond=None)[0]
        c = np.array([c01[0], c01[1], 1.0])
    c2 = float(c[2])
    alpha = 1.0 / c2 - 1.0
    n = float(c[1]) / c2
    A = math.exp(float(c[0]) / c2) / (1.0 + alpha)
    err = np.exp(X @ c - y) - 1.0
    return {
        "A": A,
        "n": n,
        "hardening": alpha,
        "stresses_Pa": [f * p for f in EQUIVALENT_STRESSES],
        "times_s": [float(times[1]), float(times[-1])],
        "rms_relative_error": float(np.sqrt(np.mean(err**2))),
        "note": "power-hardening law fitted to the card's uniaxial creep curves (Vyalov's procedure); "
        "the deformation criterion uses it in the stationary-field closed form",
    }


def lame_clapeyron_thickness(a: float, p: float, sigma: float) -> float:
    return a * (math.sqrt(sigma / (sigma - 2 * p)) - 1) if sigma > 2 * p else math.inf


def domke_thickness(a: float, p: float, sigma: float) -> float:
    x = p / sigma
    return a * (0.29 * x + 2.3 * x * x)


def convergence_estimate(a, b, p, E, nu, A, n, t, hardening=0.0) -> float:
    """Inward inner-wall convergence after time t (elastic + creep of the stationary stress field)."""
    u = -lame_displacement(a, b, p, E, nu, a)
    return u + (norton_tube_creep_convergence(a, b, p, A, n, t, hardening) if A > 0 else 0.0)


def deformation_criterion_thickness(a, p, E, nu, A, n, t, u_allow, hardening=0.0) -> float:
    """Smallest wall thickness with convergence_estimate <= u_allow (inf if none up to b = 50 a)."""
    lo, hi = a * (1 + 1e-6), 50 * a
    if convergence_estimate(a, hi, p, E, nu, A, n, t, hardening) > u_allow:
        return math.inf
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if convergence_estimate(a, mid, p, E, nu, A, n, t, hardening) > u_allow:
            lo = mid
        else:
            hi = mid
        if hi - lo < 1e-10 * a:
            break
    return hi - a
