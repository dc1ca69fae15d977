"""Solid bond with Norton creep (Chan et al. 2022, Eqs. 3-15): the ice bridge between two particles.

Per bond (particles i < j, n = (x_j - x_i)/L):

* normal: eps = (L - L0)/L0, sigma = E (eps - eps_cr), capped at the yield strength, then relaxed by
  creep d(eps_cr)/dt = A sign(sigma) |sigma|^m (sigma in Pa, so A is in Pa^-m s^-1);
* tangential: the elastic shear displacement u_t (of j relative to i) is carried with the bond
  (Eq. 8), incremented by the relative tangential velocity at the bond centre and shrunk by the
  same creep law on tau = |u_t| G / L0 (Eqs. 9-12);
* torsion M_t and bending M_b, incremental from the relative angular velocity (G J / L0, E I / L0);
* breakage (each switchable): Eq. 13 sigma_n + |M_b| R_b / I >= sigma_max, Eq. 14
  |F_t| / A_b + |M_t| R_b / J >= tau_max, Eq. 15 eps >= eps_max (or <= -eps_max_compressive).

Why the creep step is "exact" rather than the paper's explicit Eq. 6: for m < 1 the explicit update
dt*A*|sigma|^m is stiff as sigma -> 0 (its derivative ~ sigma^(m-1) is unbounded), so a bond near zero
stress chatters around zero and can flip sign. During a step the total strain is frozen after the
elastic predictor, so d sigma/dt = -E A sign(sigma) |sigma|^m has the closed-form solution

    |sigma|^(1-m) -> |sigma|^(1-m) - (1-m) E A dt     (m != 1),   |sigma| exp(-E A dt)  (m = 1),

which reaches zero in finite time for m < 1 and never crosses it. We use that: it is the paper's law
integrated exactly within each step, unconditionally stable, monotone, and identical to Eq. 6 to first
order in dt when dt*m*E*A*|sigma|^(m-1) << 1. The same update relaxes tau with G in place of E.
A = 0 gives the purely elastic bond.

Why the step's loading is spread over the step once creep is fast. Applying a step's whole strain
increment at its start and then relaxing ("split") is exact for a strain jump, but the particles move
during the whole step. Where the relative creep of one step x = dt E A |sigma|^(m-1) is small the two
readings differ by x/2 of the step's increment (below 5e-4 of it for x < 1e-3, where the split is kept).
Where x is large - a bond loaded at a rate its creep outruns - the split leaves the bond one step's
increment E eps_dot dt (minus its relaxation), a stress proportional to dt, instead of the steady
flow stress (eps_dot / A)^(1/m) of the law: numerical viscosity that changed the curve of a creeping
specimen at first order in the step (the creeping alpha-alumina low-rate runs, sigma in Pa). There
the update is s = R(s_old) + d psi: the old stress relaxes exactly (R, above), and the increment d
enters evenly over the step, weighted by psi = (1 - rho) / y, where y = dt E A |s|^(m-1) and
rho = R(s) / s are the relative creep and the exact relaxation ratio of the end stress itself; solved
for |s| (loaded_weight). In steady flow (s_old = s) the step then gives s - R(s) = d psi, i.e.
E A |s|^m dt = E eps_dot dt: the flow stress (eps_dot / A)^(1/m) for any m and any dt. It is exact for
m = 1 (psi = (1 - e^-y) / y, linear Maxwell) and for a frozen strain (d = 0) (tests/micro/test_creep_bond.py);
in the transients between it is a first-order step, and where y >> 1 one step from far off the flow
stress can miss the ODE's end value by a large part of that step's change - no better than the split
there. What it removes is the step-proportional stress of steady flow, which the split kept in every
step (measured with benchmarks/step_sensitivity.py: docs/paper/README.md).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from icebond.common.constants import MELTING_POINT
from icebond.common.schema import is_finite_number

from ..jit import inlined, kernel
from . import ice_temperature
from .fixed_power import TABLE_SIZE, fixed_power, libm_table, power_table
from .interface import bond_forces, implements
from .scatter import add_pair_force

# Indices into the packed parameter vector the kernel takes (numba treats module ints as constants).
(P_E, P_G, P_A, P_M, P_SY, P_SY_C, P_SMAX, P_TMAX, P_EMAX, P_EMAX_C, P_TY, P_TY_C, P_SIGN_STRAIN, P_EXPLICIT) = range(
    14
)
N_PARAMS = 14
# after them the tables of |s|^(m-1) (the relative creep) and of (1 - y)^(1/(1-m)) (the relaxation)
P_POW = N_PARAMS
P_POW_RELAX = N_PARAMS + TABLE_SIZE
N_PACKED = N_PARAMS + 2 * TABLE_SIZE


@dataclass(frozen=True)
class CreepBondParams:
    """Bond material. Strengths set to inf switch that criterion off; yield_strength inf = no yield.

    tangential_yield: tau is capped at the yield strength too (x yield_compression_ratio while the
    bond is in compression), by scaling the shear displacement (MUSEN's TANGENTIAL_YIELD).
    stress_sign_by_strain: the stress criterion (Eq. 13) takes the normal stress as +|sigma| when the
    total strain is positive and -|sigma| otherwise (MUSEN), instead of the sign of sigma itself.
    explicit_creep: MUSEN's creep numerics - the force from the (capped) stress, then the explicit
    update eps_cr += dt A |sigma|^m sign(sigma) and |u_t| -= dt A tau^m L0 - instead of the exact
    integration within the step (module docstring)."""

    youngs_modulus: float
    poisson: float
    creep_A: float = 0.0
    creep_m: float = 1.0
    yield_strength: float = math.inf
    yield_compression_ratio: float = 1.0
    normal_strength: float = math.inf
    shear_strength: float = math.inf
    fracture_strain: float = math.inf
    fracture_strain_compressive: float = math.inf
    tangential_yield: bool = False
    stress_sign_by_strain: bool = False
    explicit_creep: bool = False

    @property
    def shear_modulus(self) -> float:
        return self.youngs_modulus / (2.0 * (1.0 + self.poisson))

    def packed(self) -> np.ndarray:
        p = np.empty(N_PACKED)
        p[P_E] = self.youngs_modulus
        p[P_G] = self.shear_modulus
        p[P_A] = self.creep_A
        p[P_M] = self.creep_m
        p[P_SY] = self.yield_strength
        p[P_SY_C] = self.yield_strength * self.yield_compression_ratio
        p[P_SMAX] = self.normal_strength
        p[P_TMAX] = self.shear_strength
        p[P_EMAX] = self.fracture_strain
        p[P_EMAX_C] = self.fracture_strain_compressive
        p[P_TY] = self.yield_strength if self.tangential_yield else math.inf
        p[P_TY_C] = self.yield_strength * self.yield_compression_ratio if self.tangential_yield else math.inf
        p[P_SIGN_STRAIN] = 1.0 if self.stress_sign_by_strain else 0.0
        p[P_EXPLICIT] = 1.0 if self.explicit_creep else 0.0
        p[P_POW:P_POW_RELAX], p[P_POW_RELAX:] = creep_power_tables(self.creep_m)
        return p


def creep_power_tables(m: float) -> tuple[np.ndarray, np.ndarray]:
    """The kernel's power tables (fixed_power.py) for creep exponent m: of m - 1 (the relative creep
    k dt s^(m-1)) and of 1 / (1 - m) (a step's relaxation ratio; none for m = 1, which takes exp)."""
    return power_table(m - 1.0), power_table(1.0 / (1.0 - m) if m != 1.0 else math.nan)


def bond_section(diameter):
    """Area, second moment I and polar moment J = 2 I of a circular bond cross-section."""
    d = np.asarray(diameter, dtype=float)
    return np.pi * d**2 / 4.0, np.pi * d**4 / 64.0, np.pi * d**4 / 32.0


SPREAD_X = 1e-3  # relative creep of one step above which the step's loading is spread over the step
ROUNDOFF = 4.0 * 2.220446049250313e-16  # an increment below this x the size of its terms is no loading


@kernel
def _psi(y, m):
    """psi = (1 - rho) / y and its first two derivatives in y, rho(y) = (1 - (1-m) y)^(1/(1-m)) the
    exact relaxation ratio of one step at relative creep y (e^-y for m = 1; 0 once fully relaxed).
    Below y = 1e-3 the series 1 + C1 y + C2 y^2 + C3 y^3 (c = 1 - m: C1 = -m/2,
    C2 = c^2/3 - c/2 + 1/6, C3 = c^3/4 - 11 c^2/24 + c/4 - 1/24; the omitted terms are y^4 times
    coefficients that grow with |c|: within 1e-11 of the closed form at y = 1e-3 for m = 0.1 to 3,
    tests/micro/test_creep_bond.py), which also spares the derivatives their cancellation."""
    c = 1.0 - m
    if y < 1e-3:
        c1 = -0.5 * m
        c2 = c * c / 3.0 - 0.5 * c + 1.0 / 6.0
        c3 = c * c * c / 4.0 - 11.0 * c * c / 24.0 + 0.25 * c - 1.0 / 24.0
        return 1.0 + y * (c1 + y * (c2 + y * c3)), c1 + y * (2.0 * c2 + 3.0 * y * c3), 2.0 * c2 + 6.0 * c3 * y
    if m == 1.0:
        return _psi_given_rho(y, m, math.exp(-y), -math.expm1(-y))
    inner = 1.0 - c * y
    if inner <= 0.0:
        return _psi_given_rho(y, m, 0.0, 1.0)
    one_rho = -math.expm1(math.log1p(-c * y) / c)
    return _psi_given_rho(y, m, 1.0 - one_rho, one_rho)


@kernel
def _psi_given_rho(y, m, rho, one_rho):
    """_psi at y >= 1e-3 from rho and 1 - rho (the caller's relaxation ratio at y, R(s) / s: 1 - rho
    then carries rho's round-off over y, below 1e-12 of psi), without a transcendental function. With
    rho' = -rho / (1 - (1-m) y): psi' = (rho y / inner - (1 - rho)) / y^2 and
    psi'' = -m rho / (y inner^2) - 2 psi' / y."""
    iy = 1.0 / y  # two reciprocals instead of five divisions: they sit on the loaded step's chain
    if rho == 0.0:  # fully relaxed within the step: psi = 1/y
        return iy, -iy * iy, 2.0 * iy * iy * iy
    i_inner = 1.0 / (1.0 - (1.0 - m) * y)
    dp = (rho * y * i_inner - one_rho) * (iy * iy)
    return one_rho * iy, dp, (-m * rho * i_inner * i_inner - 2.0 * dp) * iy


@kernel
def _lower_end(a, b, e, k_dt, m, hi):
    """A log |s| below the loaded step's root: below the nearest point of the segment r + d [0, 1] to 0
    and the loading's stiff steady state (|d| / k_dt)^(1/m), lowered until |r + d psi| exceeds it."""
    lo = math.log(e / (k_dt * k_dt)) / (2.0 * m) if m > 0.0 else hi
    dist2 = a - b * b / e if 0.0 < -b < e else min(a, a + 2.0 * b + e)
    if dist2 > 0.0:
        lo = min(lo, 0.5 * math.log(dist2))
    lo = min(lo, hi) - 1.0
    for _ in range(200):
        p = _psi(k_dt * math.exp((m - 1.0) * lo), m)[0]
        L2 = a + 2.0 * b * p + e * p * p
        if L2 > 0.0 and 0.5 * math.log(L2) - lo > 0.0:
            break
        lo -= 2.0
    return lo


@kernel
def _half_log1p(u):
    """log(1 + u) / 2; the series to u^3 for |u| < 1e-3 (omitted u^4 / 8 < 1.3e-13), as the loaded
    step's first evaluation nearly always lands there."""
    if abs(u) < 1e-3:
        return 0.5 * u * (1.0 - u * (0.5 - u / 3.0))
    return 0.5 * math.log1p(u)


@kernel
def loaded_weight(a, b, e, k_dt, m, q0, y0, rho0):
    """psi of the loaded step s = r + d psi (module docstring): r the exactly relaxed old stress, d the
    step's increment (vectors in the bond's plane or scalars), given a = r.r, b = r.d, e = d.d, and
    q0 > 0 a guess of |s| (the old stress: in steady flow one evaluation then suffices), else 0, with
    y0 = k_dt q0^(m-1) its relative creep (NaN: not computed) and rho0 = R(q0) / q0 its relaxation
    ratio, both known to the caller, so that the first evaluation needs no transcendental function.

    |s| = q solves |r + d psi(y)| = q with y = k_dt q^(m-1): Newton on log q, kept inside a bracket
    (the root lies below log(|r| + |d|), and the function is positive far enough below it), to about
    1e-8 of |s| (module docstring: a step's first-order error in a transient is far larger)."""
    if e == 0.0:  # no increment: s = r whatever psi is
        return 1.0
    if m == 1.0:
        return _psi(k_dt, 1.0)[0]
    if a == 0.0 and m < 1.0:
        # old stress fully relaxed: in stiff flow (1 - m) y >= 1, psi = 1/y and |s| = (|d| / k_dt)^(1/m)
        d_abs = math.sqrt(e)
        q = (d_abs / k_dt) ** (1.0 / m)
        if (1.0 - m) * d_abs >= q:  # y = k_dt q^(m-1) = |d| / q
            return q / d_abs
    # Newton from the old stress (in steady flow the root itself), else from the trial |r + d|; the
    # bracket [lo, hi] is tightened by every evaluation, its ends computed only if a step leaves it.
    # H(w) = log |r + d psi| - w at w = log q; at the old stress its log is taken only if needed.
    lo, hi = -math.inf, math.inf
    if q0 > 0.0:
        y = y0 if y0 == y0 else k_dt * q0 ** (m - 1.0)
        p, dp, d2p = _psi(y, m) if y < 1e-3 else _psi_given_rho(y, m, rho0, 1.0 - rho0)
        L2 = a + 2.0 * b * p + e * p * p
        H = _half_log1p(L2 / (q0 * q0) - 1.0) if L2 > 0.0 else math.inf  # s through 0: below the root
        w = math.nan
    else:
        t2 = a + 2.0 * b + e
        w = 0.5 * math.log(t2) if t2 > 0.0 else math.log(math.sqrt(a) + math.sqrt(e)) - 1.0
        y = k_dt * math.exp((m - 1.0) * w)
        p, dp, d2p = _psi(y, m)
        L2 = a + 2.0 * b * p + e * p * p
        H = 0.5 * math.log(L2) - w if L2 > 0.0 else math.inf
    for _ in range(100):
        if H == 0.0:
            return p
        dy = (m - 1.0) * y  # d y / d w
        iL2 = 1.0 / L2
        dH = (b + e * p) * iL2 * dp * dy - 1.0 if L2 > 0.0 else 0.0
        i_dH = 1.0 / dH
        step = -H * i_dH if dH < 0.0 else math.nan
        if dH < 0.0 and abs(step) < 0.1:
            # Newton: w + step misses log |s| by about |H_ww| / (2 |H_w|) step^2, H_ww = g_ww of
            # g = log |r + d psi(w)|: |g_ww| <= 3 (e / L2) psi_w^2 + sqrt(e / L2) |psi_ww| by Cauchy-Schwarz
            # ((b + e psi)^2 <= e L2), with psi_w = psi' y_w and psi_ww = psi'' y_w^2 + psi' y_ww
            # (y_w = (m-1) y, y_ww = (m-1) y_w); psi at w + step from its derivative adds |psi_ww| step^2 / 2
            # times |d| / |s|. Both at this w (the step is short: < 0.1 in log |s|). Accepted when they add
            # up to below 1e-8 of |s|: far below a step's first-order error in a transient, and in steady
            # flow the first evaluation is the root
            sr2 = e * iL2
            sr = math.sqrt(sr2)
            pw = dp * dy
            pww = d2p * dy * dy + dp * (m - 1.0) * dy
            if ((3.0 * sr2 * pw * pw + sr * abs(pww)) * -i_dH + sr * abs(pww)) * step * step <= 2e-8:
                return p + pw * step
        if w != w:
            w = math.log(q0)
        if H > 0.0:
            lo = w
        else:
            hi = w
        wn = w + step
        if not (lo < wn < hi):
            if hi == math.inf:
                hi = math.log(math.sqrt(a) + math.sqrt(e))
            if lo == -math.inf:
                lo = _lower_end(a, b, e, k_dt, m, hi)
            wn = wn if lo < wn < hi else 0.5 * (lo + hi)
        w = wn
        if hi - lo < 1e-13:
            break
        y = k_dt * math.exp((m - 1.0) * w)
        p, dp, d2p = _psi(y, m)
        L2 = a + 2.0 * b * p + e * p * p
        H = 0.5 * math.log(L2) - w if L2 > 0.0 else math.inf
    return _psi(k_dt * math.exp((m - 1.0) * w), m)[0]


@kernel
def creep_relax(s, k_dt, m):
    """Exact solution of ds/dt = -k s^m over one step for s >= 0 (k_dt = k * dt).

    s_new^(1-m) = s^(1-m) - (1-m) k dt, i.e. s_new = s (1 - y)^(1/(1-m)) with y = (1-m) x and
    x = k dt s^(m-1) the relative decrease an explicit step would make. For x < 1e-3 (nearly every bond,
    nearly every step) (1 - y)^a is summed as its series,
    1 - a y + a(a-1)/2 y^2 - a(a-1)(a-2)/6 y^3, whose first omitted term is ~ x^4/24 < 5e-14: one pow
    instead of two, same result to round-off. (libm's pow; the kernel's tables: fixed_power.py)
    """
    x = relative_creep(s, k_dt, m, libm_table(m - 1.0))
    return relax_at(s, x, m, libm_table(1.0 / (1.0 - m) if m != 1.0 else math.nan))


@inlined
def relative_creep(s, k_dt, m, pow_m1):
    """x = k dt s^(m-1) (0 for s = 0 or no creep); pow_m1 the power table of m - 1."""
    if k_dt == 0.0 or s == 0.0:
        return 0.0
    if m == 1.0:
        return k_dt
    return k_dt * fixed_power(s, pow_m1)


@inlined
def relax_at(s, x, m, pow_relax):
    """creep_relax given the relative creep x of s; pow_relax the power table of 1 / (1 - m)."""
    return s * relax_ratio(x, m, pow_relax)


@inlined
def relax_ratio(x, m, pow_relax):
    """R(s) / s at relative creep x: (1 - (1-m) x)^(1/(1-m)). Below x = 1e-3 its series (creep_relax) with
    a y = x, a (a-1) y^2 / 2 = m x^2 / 2 and (a-2) y / 3 = (2m - 1) x / 3, which needs no division:
    the tangential step's scale comes straight from it, on the bond's longest chain of dependent
    operations (the step is bound by that chain's latency, not by its operation count)."""
    if x == 0.0:
        return 1.0
    if m == 1.0:
        return math.exp(-x)
    if x < 1e-3:
        return 1.0 - x * (1.0 - 0.5 * m * x * (1.0 - (2.0 * m - 1.0) / 3.0 * x))
    q = 1.0 - (1.0 - m) * x
    if q <= 0.0:  # only for m < 1: the stress has fully relaxed within this step
        return 0.0
    return fixed_power(q, pow_relax)


@kernel
def creep_thresholds(k_dt, m):
    """The stresses that decide a step's creep regime without a pow per bond (one call per kernel call):
    s_split, the stress beyond which the relative creep x = k_dt s^(m-1) of one step is below SPREAD_X
    (the split; above it for m < 1, below it for m > 1; unused for m = 1, where x = k_dt), and s_gone,
    the stress at or below which one step relaxes it fully ((1 - m) x >= 1, m < 1 only; else -1)."""
    if m < 1.0:
        return (k_dt / SPREAD_X) ** (1.0 / (1.0 - m)), ((1.0 - m) * k_dt) ** (1.0 / (1.0 - m))
    if m > 1.0:
        return (SPREAD_X / k_dt) ** (1.0 / (m - 1.0)), -1.0
    return math.nan, -1.0


@kernel
def creeps_little(s, k_dt, m, s_split):
    """relative_creep(s, k_dt, m) < SPREAD_X, by the threshold of creep_thresholds (s >= 0)."""
    if s == 0.0:
        return True
    if m < 1.0:
        return s > s_split
    if m > 1.0:
        return s < s_split
    return k_dt < SPREAD_X


@inlined
def relaxed_old(q0, k_dt, m, s_gone, pow_m1, pow_relax):
    """(x, R(q0)) of the loaded step's old stress q0 >= 0: its relative creep and its exact relaxation;
    at or below s_gone (creep_thresholds) it relaxes fully, R = 0, and x (NaN) is not computed: it is
    needed only if the stiff closed form of loaded_weight does not apply."""
    if q0 <= s_gone:
        return math.nan, 0.0
    x = relative_creep(q0, k_dt, m, pow_m1)
    return x, relax_at(q0, x, m, pow_relax)


@inlined
def creep_normal(trial, s_old, k_dt, m, scale, s_split, s_gone, pow_m1, pow_relax):
    """Creep of one step for the normal stress: `trial` = s_old + the step's elastic increment (after
    the yield cap), `scale` = E (|eps| + |eps_cr|), the size of the terms the increment was computed
    from (an increment at their round-off is no loading); s_split, s_gone from creep_thresholds, pow_m1
    and pow_relax the power tables of m - 1 and 1 / (1 - m) (fixed_power.py). The
    split where a step's creep is small, the loaded step above SPREAD_X (module docstring)."""
    q = abs(trial)
    if creeps_little(q, k_dt, m, s_split):
        rel = relax_at(q, relative_creep(q, k_dt, m, pow_m1), m, pow_relax)
        return rel if trial >= 0.0 else -rel
    q0 = abs(s_old)
    x_old, r = relaxed_old(q0, k_dt, m, s_gone, pow_m1, pow_relax)
    rho0 = r / q0 if q0 > 0.0 else 1.0
    if s_old < 0.0:
        r = -r
    d = trial - s_old
    if abs(d) <= ROUNDOFF * scale:
        return r
    return r + d * loaded_weight(r * r, r * d, d * d, k_dt, m, q0, x_old, rho0)


@kernel
def _cos_sin(phi):
    """cos and sin; the series is exact to double precision for the tiny angles of one step."""
    if abs(phi) < 1e-2:
        p2 = phi * phi
        return (
            1.0 - p2 * (0.5 - p2 * (1.0 / 24.0 - p2 / 720.0)),
            phi * (1.0 - p2 * (1.0 / 6.0 - p2 * (1.0 / 120.0 - p2 / 5040.0))),
        )
    return math.cos(phi), math.sin(phi)


@kernel
def _carry(ax, ay, az, wx, wy, wz, s, nx, ny, nz, c, sn):
    """Carry a vector with the bond: the smallest rotation taking n_prev to n (w = n_prev x n,
    s = 1/(1 + n_prev.n), Rodrigues without trig), then the spin about n (cos c, sin sn), then
    back exactly into the tangent plane (round-off would otherwise accumulate)."""
    bx = wy * az - wz * ay
    by = wz * ax - wx * az
    bz = wx * ay - wy * ax
    ax = ax + bx + (wy * bz - wz * by) * s
    ay = ay + by + (wz * bx - wx * bz) * s
    az = az + bz + (wx * by - wy * bx) * s
    d = (nx * ax + ny * ay + nz * az) * (1.0 - c)
    rx = ax * c + (ny * az - nz * ay) * sn + nx * d
    ry = ay * c + (nz * ax - nx * az) * sn + ny * d
    rz = az * c + (nx * ay - ny * ax) * sn + nz * d
    d = rx * nx + ry * ny + rz * nz
    return rx - d * nx, ry - d * ny, rz - d * nz


@kernel
def creep_bond_forces(
    x, v, w, f, t, bonds, L0, area, inertia, radius_b, eps_cr, sigma_n, ut, mt, mb, n_prev, broken, params, dt
):
    """Add the forces and moments of every intact bond to f and t; update its history in place.

    Every bond given is evaluated (under MPI: every bond with an owned end, on both sides). Returns the
    number of bonds that broke in this call. Broken bonds are skipped; the state of a bond that breaks
    is frozen at the moment of breakage.
    """
    E = params[P_E]
    G = params[P_G]
    A = params[P_A]
    m = params[P_M]
    sy = params[P_SY]
    sy_c = params[P_SY_C]
    smax = params[P_SMAX]
    tmax = params[P_TMAX]
    emax = params[P_EMAX]
    emax_c = params[P_EMAX_C]
    ty = params[P_TY]
    ty_c = params[P_TY_C]
    sign_by_strain = params[P_SIGN_STRAIN] != 0.0
    explicit = params[P_EXPLICIT] != 0.0
    if params.shape[0] != N_PACKED:
        raise ValueError("creep bond parameters: not a CreepBondParams.packed() vector (wrong length)")
    pow_m1 = params[P_POW:P_POW_RELAX]
    pow_relax = params[P_POW_RELAX:N_PACKED]
    iE = 1.0 / E
    a_dt = A * dt
    kn_dt = E * A * dt
    kt_dt = G * A * dt
    sn_split, sn_gone = creep_thresholds(kn_dt, m)
    st_split, st_gone = creep_thresholds(kt_dt, m)
    n_broke = 0
    for k in range(bonds.shape[0]):
        if broken[k]:
            continue
        i = bonds[k, 0]
        j = bonds[k, 1]
        bx = x[j, 0] - x[i, 0]
        by = x[j, 1] - x[i, 1]
        bz = x[j, 2] - x[i, 2]
        L = math.sqrt(bx * bx + by * by + bz * bz)
        # divisions are the costliest operations here: one reciprocal each for L, L0, I
        il = 1.0 / L
        nx = bx * il
        ny = by * il
        nz = bz * il
        l0 = L0[k]
        il0 = 1.0 / l0
        # carry the history with the bond: tilt from n_prev to n, then spin about n (Eq. 8's T)
        px = n_prev[k, 0]
        py = n_prev[k, 1]
        pz = n_prev[k, 2]
        phi = 0.5 * dt * ((w[i, 0] + w[j, 0]) * nx + (w[i, 1] + w[j, 1]) * ny + (w[i, 2] + w[j, 2]) * nz)
        cphi, sphi = _cos_sin(phi)
        wx = py * nz - pz * ny
        wy = pz * nx - px * nz
        wz = px * ny - py * nx
        cpn = px * nx + py * ny + pz * nz
        if cpn <= -0.999999:  # flipped through itself in one step: nothing sensible to carry
            wx = wy = wz = 0.0
            cpn = 1.0
        srot = 1.0 / (1.0 + cpn)
        ux, uy, uz = _carry(ut[k, 0], ut[k, 1], ut[k, 2], wx, wy, wz, srot, nx, ny, nz, cphi, sphi)
        gx, gy, gz = _carry(mb[k, 0], mb[k, 1], mb[k, 2], wx, wy, wz, srot, nx, ny, nz, cphi, sphi)
        # relative velocity of j w.r.t. i at the bond centre
        h = 0.5 * L
        sx = w[i, 0] + w[j, 0]
        sy_ = w[i, 1] + w[j, 1]
        sz = w[i, 2] + w[j, 2]
        vrx = v[j, 0] - v[i, 0] - h * (sy_ * nz - sz * ny)
        vry = v[j, 1] - v[i, 1] - h * (sz * nx - sx * nz)
        vrz = v[j, 2] - v[i, 2] - h * (sx * ny - sy_ * nx)
        vn = vrx * nx + vry * ny + vrz * nz
        dux = (vrx - vn * nx) * dt
        duy = (vry - vn * ny) * dt
        duz = (vrz - vn * nz) * dt
        wrx = w[j, 0] - w[i, 0]
        wry = w[j, 1] - w[i, 1]
        wrz = w[j, 2] - w[i, 2]
        wn = wrx * nx + wry * ny + wrz * nz
        I = inertia[k]
        kt_rot = G * 2.0 * I * il0
        kb_rot = E * I * il0
        torsion = mt[k] - wn * dt * kt_rot
        gx -= (wrx - wn * nx) * dt * kb_rot
        gy -= (wry - wn * ny) * dt * kb_rot
        gz -= (wrz - wn * nz) * dt * kb_rot
        # normal: elastic predictor, yield return, creep (split or loaded step, module docstring)
        eps = (L - l0) * il0
        sig = E * (eps - eps_cr[k])
        compressed = sig < 0.0
        if sig > sy:
            sig = sy
        elif sig < -sy_c:
            sig = -sy_c
        # explicit (MUSEN): the force takes the capped stress, the creep strain moves after it
        creep_step = 0.0
        if explicit:
            creep_step = a_dt * abs(sig) ** m
            if sig <= 0.0:
                creep_step = -creep_step
        elif A > 0.0:
            sig = creep_normal(
                sig, sigma_n[k], kn_dt, m, E * (abs(eps) + abs(eps_cr[k])), sn_split, sn_gone, pow_m1, pow_relax
            )
        # tangential: predictor, optional yield cap (radial return of u_t), creep shrinks |u_t| (Eq. 10-11)
        tx = ux + dux
        ty_ = uy + duy
        tz = uz + duz
        umag = math.sqrt(tx * tx + ty_ * ty_ + tz * tz)
        tau = umag * G * il0
        cap = ty_c if compressed else ty
        if tau > cap:
            scale = cap / tau
            tx *= scale
            ty_ *= scale
            tz *= scale
            dux = tx - ux
            duy = ty_ - uy
            duz = tz - uz
            umag *= scale
            tau = cap
        if explicit:
            if umag > 0.0:  # not clamped: a step that creeps more than |u_t| reverses it, as in MUSEN
                scale = 1.0 - a_dt * tau**m * l0 / umag
                ux = tx * scale
                uy = ty_ * scale
                uz = tz * scale
                tau = math.sqrt(ux * ux + uy * uy + uz * uz) * G * il0
            else:
                ux = tx
                uy = ty_
                uz = tz
        elif umag > 0.0 and A > 0.0:
            if creeps_little(tau, kt_dt, m, st_split):
                scale = relax_ratio(relative_creep(tau, kt_dt, m, pow_m1), m, pow_relax)
                ux = tx * scale
                uy = ty_ * scale
                uz = tz * scale
                tau *= scale
            else:  # loaded step on the shear displacement: r = the carried old one, relaxed
                uo = math.sqrt(ux * ux + uy * uy + uz * uz)
                tau_old = uo * G * il0
                x_old, r_old = relaxed_old(tau_old, kt_dt, m, st_gone, pow_m1, pow_relax)
                scale = r_old / tau_old if uo > 0.0 else 1.0
                ux *= scale
                uy *= scale
                uz *= scale
                g2 = (G * il0) ** 2
                psi = loaded_weight(
                    (ux * ux + uy * uy + uz * uz) * g2,
                    (ux * dux + uy * duy + uz * duz) * g2,
                    (dux * dux + duy * duy + duz * duz) * g2,
                    kt_dt,
                    m,
                    tau_old,
                    x_old,
                    scale,
                )
                ux += dux * psi
                uy += duy * psi
                uz += duz * psi
                tau = math.sqrt(ux * ux + uy * uy + uz * uz) * G * il0
        else:
            ux = tx
            uy = ty_
            uz = tz
        ab = area[k]
        rb = radius_b[k]
        mbmag = math.sqrt(gx * gx + gy * gy + gz * gz)
        iI = 1.0 / I
        sig_n = sig
        if sign_by_strain:  # tension or compression by the total strain (MUSEN)
            sig_n = abs(sig) if eps > 0.0 else -abs(sig)
        if (
            sig_n + mbmag * rb * iI >= smax
            or tau + abs(torsion) * rb * 0.5 * iI >= tmax
            or eps >= emax
            or eps <= -emax_c
        ):
            broken[k] = True
            n_broke += 1
            continue
        eps_cr[k] = eps - sig * iE
        if explicit:
            eps_cr[k] += creep_step
        sigma_n[k] = sig
        ut[k, 0] = ux
        ut[k, 1] = uy
        ut[k, 2] = uz
        mb[k, 0] = gx
        mb[k, 1] = gy
        mb[k, 2] = gz
        mt[k] = torsion
        n_prev[k, 0] = nx
        n_prev[k, 1] = ny
        n_prev[k, 2] = nz
        # force on j (on i the opposite): tension pulls j back towards i, shear restores u_t
        kt = G * ab * il0
        fx = -sig * ab * nx - kt * ux
        fy = -sig * ab * ny - kt * uy
        fz = -sig * ab * nz - kt * uz
        add_pair_force(f, i, f, j, fx, fy, fz)
        # the shear force acts at the centre: torque (h n) x (-F_j) on both particles
        cx = -h * (ny * (-kt * uz) - nz * (-kt * uy))
        cy = -h * (nz * (-kt * ux) - nx * (-kt * uz))
        cz = -h * (nx * (-kt * uy) - ny * (-kt * ux))
        mx = torsion * nx + gx
        my = torsion * ny + gy
        mz = torsion * nz + gz
        t[j, 0] += cx + mx
        t[j, 1] += cy + my
        t[j, 2] += cz + mz
        t[i, 0] += cx - mx
        t[i, 1] += cy - my
        t[i, 2] += cz - mz
    return n_broke


# the Bonds arrays (micro/state.py) the kernel reads and updates, in its argument order
BOND_ARRAYS = ("pairs", "L0", "area", "inertia", "radius", "eps_cr", "sigma_n", "ut", "mt", "mb", "n_prev", "broken")


class CreepBondArrays(NamedTuple("CreepBondFields", [(n, np.ndarray) for n in BOND_ARRAYS + ("params",)])):
    """The law's bundle: every bond's geometry and history (micro/state.py Bonds, BOND_ARRAYS) and the
    packed parameters (CreepBondParams.packed) as `params`."""

    __slots__ = ()

    @classmethod
    def of(cls, sim) -> "CreepBondArrays":
        """The bundle of a Simulation's bonds (views, no copies)."""
        return cls(*(getattr(sim.b, n) for n in BOND_ARRAYS), sim.bond_params)


@implements(bond_forces, CreepBondArrays)
@kernel
def creep_bond_step(P, B, n_local, dt):
    return creep_bond_forces(
        P.x,
        P.v,
        P.w,
        P.f,
        P.t,
        B.pairs,
        B.L0,
        B.area,
        B.inertia,
        B.radius,
        B.eps_cr,
        B.sigma_n,
        B.ut,
        B.mt,
        B.mb,
        B.n_prev,
        B.broken,
        B.params,
        dt,
    )


def bond_energy(x, bonds, L0, area, inertia, eps_cr, ut, mt, mb, broken, params):
    """Elastic energy stored in the intact bonds (for conservation tests)."""
    E, G = params[P_E], params[P_G]
    k = np.nonzero(~broken)[0]
    L = np.linalg.norm(x[bonds[k, 1]] - x[bonds[k, 0]], axis=1)
    l0, ab, I = L0[k], area[k], inertia[k]
    eps_el = (L - l0) / l0 - eps_cr[k]
    return float(
        np.sum(
            0.5 * E * ab * l0 * eps_el**2
            + 0.5 * (G * ab / l0) * np.einsum("ij,ij->i", ut[k], ut[k])
            + 0.5 * mt[k] ** 2 / (G * 2 * I / l0)
            + 0.5 * np.einsum("ij,ij->i", mb[k], mb[k]) / (E * I / l0)
        )
    )


# --- what the law keeps per bond, and its table in a case file ------------------------------------


def _zeros(shape):
    return lambda n, unit: np.zeros((n,) + shape)


# per-bond history: name -> its value at bonding, from (number of bonds, unit vectors i -> j).
# micro/state.py Bonds carries these; checkpoints and the migration between ranks take their names from here.
HISTORY = {
    "eps_cr": _zeros(()),
    "sigma_n": _zeros(()),
    "ut": _zeros((3,)),
    "mt": _zeros(()),
    "mb": _zeros((3,)),
    "n_prev": lambda n, unit: np.array(unit, dtype=float).reshape(n, 3),
}
# the history a ParaView frame shows per bond, by the name it has there (Pa, -)
OUTPUTS = {"normal_stress_Pa": "sigma_n", "creep_strain": "eps_cr"}

BREAKAGE_CRITERIA = ("normal", "shear", "strain")
CREEP_STRESS_UNITS = {"Pa": 1.0, "MPa": 1.0e6}
STRESS_SIGNS = ("stress", "total_strain")
CREEP_INTEGRATIONS = ("exact", "explicit")


@dataclass
class CreepBondMaterial:
    """The case's [bond_material] for law = "creep" (and "elastic", the same law with creep_A = 0).

    Strengths are at reference_temperature; at the run's temperature creep_A takes the Arrhenius factor
    and the strengths the linear law of laws/ice_temperature.py. `breakage` lists the criteria in use
    (Eq. 13 "normal", Eq. 14 "shear", Eq. 15 "strain"); the others are off whatever their value."""

    youngs_modulus: float
    poisson: float
    diameter: float
    creep_A: float
    creep_m: float
    normal_strength: float
    shear_strength: float
    yield_strength: float = math.inf
    yield_compression_ratio: float = 1.0
    fracture_strain: float = math.inf
    fracture_strain_compressive: float = math.inf
    breakage: list = field(default_factory=lambda: list(BREAKAGE_CRITERIA))
    law: str = "creep"
    # the stress unit A is read with: the paper prints A as "(-)"; its code (MUSEN) evaluates A sigma^m
    # with sigma in Pa. "MPa" reads the same A for sigma in MPa, i.e. A_Pa = A 10^(-6 m)
    creep_stress_unit: str = "Pa"
    # activation_energy is one Q (J/mol) or [Q_cold, Q_warm] switching at activation_switch_temperature
    reference_temperature: float = 263.15
    activation_energy: float | list = field(default_factory=lambda: [6.0e4, 1.15e5])
    activation_switch_temperature: float = 263.15
    strength_temperature_coefficient: float = 0.0  # 1/K; strengths x (1 + c (T_ref - T)); 0: off
    # where the paper is silent, what its code (MUSEN's ModelSBCreep) can do (docs/musen_parity.md):
    tangential_yield: bool = False  # cap tau at yield_strength as well (MUSEN's TANGENTIAL_YIELD)
    stress_sign: str = "stress"  # Eq. 13's tension/compression: by the stress, or "total_strain" (MUSEN)
    creep_integration: str = "exact"  # "exact" within each step, or MUSEN's "explicit" update

    def check(self, t):
        t.positive("youngs_modulus")
        t.between("poisson", -1.0, 0.5, open_hi=True)
        t.positive("diameter")
        t.non_negative("creep_A")
        t.non_negative("creep_m")
        t.positive("normal_strength")
        t.positive("shear_strength")
        t.positive("yield_strength")
        t.positive("yield_compression_ratio")
        t.positive("fracture_strain")
        t.positive("fracture_strain_compressive")
        t.choice("creep_stress_unit", list(CREEP_STRESS_UNITS))
        for c in self.breakage:
            if c not in BREAKAGE_CRITERIA:
                t.fail("breakage", self.breakage, f"a list drawn from {list(BREAKAGE_CRITERIA)}")
        if self.law == "elastic" and self.creep_A != 0.0:
            t.fail("creep_A", self.creep_A, "0 for law = 'elastic' (or law = 'creep')")
        t.positive("reference_temperature")
        if self.reference_temperature > MELTING_POINT:
            t.fail(
                "reference_temperature", self.reference_temperature, f"a temperature of ice, <= {MELTING_POINT} K (0 C)"
            )
        t.positive("activation_switch_temperature")
        q = self.activation_energy
        pair = isinstance(q, list) and len(q) == 2 and all(is_finite_number(v) for v in q)
        if not ((is_finite_number(q) and q >= 0) or (pair and min(q) >= 0)):
            t.fail(
                "activation_energy",
                q,
                "an activation energy >= 0 in J/mol, or a pair [Q_cold, Q_warm] "
                "(below / above activation_switch_temperature)",
            )
        t.choice("stress_sign", list(STRESS_SIGNS))
        t.choice("creep_integration", list(CREEP_INTEGRATIONS))
        if not math.isfinite(self.strength_temperature_coefficient):
            t.fail("strength_temperature_coefficient", self.strength_temperature_coefficient, "a finite number in 1/K")

    def check_with_case(self, t):
        """What needs the rest of the case (after every table passed its own check)."""
        temperature = t.case.temperature
        if 1.0 + self.strength_temperature_coefficient * (self.reference_temperature - temperature) <= 0.0:
            t.fail(
                "strength_temperature_coefficient",
                self.strength_temperature_coefficient,
                f"a coefficient that keeps the strengths positive at [loading] temperature = {temperature} K "
                f"(1 + c (T_ref - T) > 0)",
            )

    @property
    def creep_A_pa(self) -> float:
        """The creep coefficient for sigma in Pa: A sigma_Pa^m = A (sigma_Pa / u)^m for the case's unit u."""
        if self.law == "elastic":
            return 0.0
        if self.creep_stress_unit == "Pa":
            return self.creep_A
        return self.creep_A * CREEP_STRESS_UNITS[self.creep_stress_unit] ** (-self.creep_m)

    def temperature_factors(self, temperature: float) -> tuple[float, float]:
        """(creep, strength) factors at `temperature` (K; both exactly 1 at the reference)."""
        creep = ice_temperature.creep_factor(
            temperature, self.reference_temperature, self.activation_energy, self.activation_switch_temperature
        )
        strength = ice_temperature.strength_factor(
            temperature, self.reference_temperature, self.strength_temperature_coefficient
        )
        return creep, strength

    def kernel_params(self, temperature: float) -> CreepBondParams:
        """The kernel's parameters at `temperature` (K)."""
        on = set(self.breakage)
        creep, strength = self.temperature_factors(temperature)
        return CreepBondParams(
            youngs_modulus=self.youngs_modulus,
            poisson=self.poisson,
            creep_A=0.0 if self.law == "elastic" else self.creep_A_pa * creep,
            creep_m=self.creep_m,
            yield_strength=self.yield_strength * strength,
            yield_compression_ratio=self.yield_compression_ratio,
            normal_strength=self.normal_strength * strength if "normal" in on else math.inf,
            shear_strength=self.shear_strength * strength if "shear" in on else math.inf,
            fracture_strain=self.fracture_strain if "strain" in on else math.inf,
            fracture_strain_compressive=self.fracture_strain_compressive if "strain" in on else math.inf,
            tangential_yield=self.tangential_yield,
            stress_sign_by_strain=self.stress_sign == "total_strain",
            explicit_creep=self.creep_integration == "explicit",
        )

    def creep_rate(self, stress: float, temperature: float) -> float:
        """The bond's creep rate A |sigma|^m (1/s) at a normal stress (Pa) and temperature (K)."""
        if self.law == "elastic":
            return 0.0
        return self.creep_A_pa * self.temperature_factors(temperature)[0] * abs(stress) ** self.creep_m

    def summary(self, temperature: float) -> dict:
        """What a run's summary.json records of the bond law."""
        creep, strength = self.temperature_factors(temperature)
        return {
            "creep_stress_unit": self.creep_stress_unit,
            "creep_temperature_factor": creep,
            "strength_temperature_factor": strength,
        }
