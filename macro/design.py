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

  The law ``norton-branches`` (parallel Maxwell branches with power-law dashpots, volumetric creep,
  an equilibrium spring) has neither a steady nor a stationary-stress closed form for the tube (for
  n ≠ 1 the stresses redistribute and depend on the whole history), so no estimate is made for it:
  :func:`estimate_unavailable` gives the reason that the shaft's ``design.json`` reports instead.
"""
from __future__ import annotations

import math

from .closed_forms import lame_displacement, norton_tube_creep_convergence


def estimate_unavailable(card) -> str | None:
    """Why the deformation-criterion estimate does not apply to the card's law (None when it does)."""
    if card.law == "norton-branches":
        return ("law 'norton-branches' has no steady or stationary-stress closed form for the tube "
                "(its branch stresses redistribute with the history); use the FEM convergence")
    return None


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
