"""Independent 1-D reference for the temperature tests: stationary Norton creep of a thick cylinder whose
creep coefficient varies with the radius, A(r) = A a_T(T(r)) (plane strain, inner face free, external
pressure p).

At steady state the elastic strains no longer change, so the strain rates are creep rates: isochoric, and
with ε̇_z = 0 the radial velocity is u̇ = C/r (C < 0: inward), ε̇_θ = -ε̇_r = C/r², the equivalent rate
ε̇_eq = (2/√3)|C|/r² and, from the Norton law ε̇_eq = A(r) q^n with s_z = 0, q = (√3/2)|σ_θ - σ_r|:

    q(r) = ((2/√3) |C| / (A(r) r²))^(1/n),   σ_θ - σ_r = -(2/√3) q(r).

Equilibrium dσ_r/dr = (σ_θ - σ_r)/r with σ_r(a) = 0 and σ_r(b) = -p fixes |C| by one quadrature,

    p = (2/√3)^(1+1/n) |C|^(1/n) ∫_a^b (A(r) r²)^(-1/n) dr/r,

and σ_r(r) = -(2/√3) ∫_a^r q(s)/s ds, σ_z = (σ_r + σ_θ)/2; the inner wall moves inward at |C|/a.
For a uniform A this is the Odqvist/Finnie–Heller field of macro.closed_forms (checked in the tests).
The integrals are done by scipy's adaptive quadrature to 1e-12 relative, i.e. exactly for our purpose.
"""

from __future__ import annotations

import numpy as np
from scipy.integrate import quad

K = 2.0 / np.sqrt(3.0)


def log_profile(a, b, t_a, t_b):
    """Steady conduction through a thick cylinder: T(r) = T_a + (T_b - T_a) ln(r/a)/ln(b/a)."""
    return lambda r: t_a + (t_b - t_a) * np.log(np.asarray(r, dtype=float) / a) / np.log(b / a)


def stationary_tube(a, b, p, n, A_of_r):
    """(inner-wall inward rate m/s, function r -> (σ_r, σ_θ, σ_z)) of the stationary creep field."""
    integral = quad(lambda r: (A_of_r(r) * r * r) ** (-1.0 / n) / r, a, b, epsabs=0, epsrel=1e-12, limit=200)[0]
    C = (p / (K ** (1.0 + 1.0 / n) * integral)) ** n

    def q(r):
        return (K * C / (A_of_r(r) * r * r)) ** (1.0 / n)

    def stresses(r):
        r = np.atleast_1d(np.asarray(r, dtype=float))
        sr = np.array([-K * quad(lambda s: q(s) / s, a, x, epsabs=0, epsrel=1e-12, limit=200)[0] for x in r.ravel()])
        sr = sr.reshape(r.shape)
        st = sr - K * q(r)
        return sr, st, 0.5 * (sr + st)

    return C / a, stresses
