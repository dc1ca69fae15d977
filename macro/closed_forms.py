"""Closed-form solutions used for verification and in the design checks (SI units, compression < 0).

Thick-walled cylinder a <= r <= b, inner face free, external pressure p > 0, plane strain:

* Lamé (elastic):  σ_r = -p b²/(b²-a²) (1 - a²/r²),  σ_θ = -p b²/(b²-a²) (1 + a²/r²),  σ_z = ν(σ_r+σ_θ),
  u(r) = (1+ν)/E [ (1-2ν) C₁ r + C₂ / r ] with C₁ = -p b²/(b²-a²), C₂ = -p a²b²/(b²-a²).
* Steady Norton creep (Odqvist; Finnie & Heller 1959), ε̇ = 3/2 A q^(n-1) s, incompressible creep:
  with c = 2/n,  σ_r = -p (1 - (a/r)^c) / (1 - (a/b)^c),  σ_θ = -p (1 - (1-c)(a/r)^c) / (1 - (a/b)^c),
  σ_z = (σ_r+σ_θ)/2, and the inner-wall convergence rate
  u̇(a) = (√3/2)^(n+1) A a [ (2p/n) / (1 - (a/b)^c) ]^n  (inward).
  Derivation: incompressibility and ε̇_z = 0 give u̇ = C/r; the Norton rate gives
  σ_θ - σ_r ∝ r^(-c), and equilibrium dσ_r/dr = (σ_θ - σ_r)/r with σ_r(a) = 0, σ_r(b) = -p fixes the
  constant.  n = 1 gives back Lamé for the stresses.
* Strain-hardening Norton creep ṗ = A q^n p^(-α) (the card's ``norton.hardening`` = α > 0) has no
  steady state, but with elastic strains neglected it has an exact stationary-stress solution: the
  stresses stay fixed and p(r, t) = ((1+α) A q(r)^n t)^(1/(1+α)) integrates the law point by point.
  Compatibility (u = C(t)/r, p = (2/√3) C/r²) then needs q ∝ r^(-2(1+α)/n), which is the Odqvist field
  above with the exponent N = n/(1+α).  The inner wall moves inward by
  u(a, t) = (√3/2) a ((1+α) A q_a^n t)^(1/(1+α)),  q_a = (√3/2) (2p/N) / (1 - (a/b)^(2/N)),
  i.e. ∝ t^(1/(1+α)) (Vyalov's power-hardening convergence); α = 0 gives u̇(a) t above.

Silo (Janssen 1895): σ_v(z) = γ D/(4 μ K) (1 - e^(-4 μ K z / D)), wall pressure σ_h = K σ_v, wall shear
μ σ_h, with z the depth below the free surface, D the diameter, μ the wall friction coefficient and K
the lateral pressure ratio.
"""

from __future__ import annotations

import numpy as np


def lame_external(a, b, p, r):
    f = -p * b**2 / (b**2 - a**2)
    r = np.asarray(r, dtype=float)
    return f * (1 - a**2 / r**2), f * (1 + a**2 / r**2)


def lame_displacement(a, b, p, E, nu, r):
    """Radial displacement (outward positive) in plane strain."""
    c1 = -p * b**2 / (b**2 - a**2)
    c2 = -p * a**2 * b**2 / (b**2 - a**2)
    r = np.asarray(r, dtype=float)
    return (1 + nu) / E * ((1 - 2 * nu) * c1 * r + c2 / r)


def norton_tube_stresses(a, b, p, n, r):
    c = 2.0 / n
    r = np.asarray(r, dtype=float)
    d = 1 - (a / b) ** c
    sr = -p * (1 - (a / r) ** c) / d
    st = -p * (1 - (1 - c) * (a / r) ** c) / d
    return sr, st, 0.5 * (sr + st)


def norton_tube_convergence_rate(a, b, p, A, n):
    """Steady inward velocity of the inner wall (m/s)."""
    q = (2 * p / n) / (1 - (a / b) ** (2.0 / n))
    return (np.sqrt(3) / 2) ** (n + 1) * A * a * q**n


def norton_tube_creep_convergence(a, b, p, A, n, t, hardening=0.0):
    """Inward creep displacement of the inner wall after time t in the stationary stress field (m):
    u̇(a) t for plain Norton, (√3/2) a ((1+α) A q_a^n t)^(1/(1+α)) with strain hardening α."""
    if hardening == 0.0:
        return norton_tube_convergence_rate(a, b, p, A, n) * t
    a1 = 1.0 + hardening
    N = n / a1
    q_a = (np.sqrt(3) / 2) * (2 * p / N) / (1 - (a / b) ** (2.0 / N))
    return (np.sqrt(3) / 2) * a * (a1 * A * q_a**n * t) ** (1.0 / a1)


def janssen_vertical(depth, unit_weight, diameter, friction, ratio):
    depth = np.asarray(depth, dtype=float)
    lam = 4 * friction * ratio / diameter
    return unit_weight / lam * (1 - np.exp(-lam * depth)) if lam > 0 else unit_weight * depth


def janssen_wall_pressure(depth, unit_weight, diameter, friction, ratio):
    return ratio * janssen_vertical(depth, unit_weight, diameter, friction, ratio)
