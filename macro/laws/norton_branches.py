"""A spring in parallel with Maxwell branches whose dashpots are strain-hardening power laws.

With C~ the isotropic elasticity tensor of Young's modulus 1 and the card's Poisson ratio ν,

    σ = E_inf C~:ε + Σ_i E_i C~:s_i,     ε = s_i + ε_cr,i   (s_i: branch i's elastic strain)

E_i = w_i E (card ``branches.weights``), E_inf = (1 - Σ w_i) E, so E is the glassy modulus.  Branch
creep flows along the branch's own elastic strain, measured in the energy norm |s| = sqrt(s:C~:s)
(for uniaxial stress |s| = |axial strain|):

    ε̇_cr,i = ṗ_i s_i/|s_i|,   ṗ_i = a_i |s_i|^n_i p_i^(-α_i)

(a_i = ``rates``, n_i = ``n``, α_i = ``hardening``; p_i the accumulated branch creep strain in the same
norm).  Each branch therefore creeps with the elastic Poisson ratio (volumetric creep included; ν does not
relax) and under uniaxial stress every branch stays uniaxial: σ = E_inf ε + Σ E_i s_i with
ṡ_i = ε̇ - a_i |s_i|^n_i p_i^(-α_i) sign s_i and lateral strain -ν ε.  n_i = 1, α_i = 0 for every
branch is a Prony series with equal bulk and shear spectra, τ_i = 1/a_i.  The branches are coupled
only through ε, so nothing ties their exponents together: the card's ``n`` and ``hardening`` are one
number or one per branch, and the law holds one per branch either way (``n``, ``hardening`` tuples).
Below, a, n and α are branch i's a_i, n_i and α_i.

Step (backward Euler on H = p^(1+α)/(1+α), as the hardening Norton dashpot): the trial
s_t = s_old + (ε_new - ε_old) keeps its direction, s_new = (x/x_t) s_t with x_t = |s_t|, and x solves
x + Δp(x) = x_t, Δp(x) = ((1+α)(H_old + Δt a x^n))^(1/(1+α)) - p_old — the scalar equation of the J2
return with 3G = 1, solved by :func:`macro.laws.base.j2_return` (Newton in a shrinking bracket with
bisection, n < 1 allowed).  Consistent tangent

    dσ/dε = E_inf C~ + Σ_i E_i [ r C~ + (dx - r) (C~:N)⊗(C~:N) ],   N = s_t/x_t, r = x/x_t,
    dx = dx/dx_t = 1/(1 + Δt a n x^(n-1) p_new^(-α)).

At exactly x_t = 0, r = dx = the value j2_return gives there: its consistent limit where finite
(n > 1: 1; n = 1: 1/(1 + Δt a p_old^(-α))), the elastic predictor 1 where the limit is 0 (n < 1, or
p_old = 0 with n < 1 + α), which would leave an unloaded body without stiffness.  Δt = 0 is elastic.

History: ``eps`` total strain (6,), ``s`` branch elastic strains (m, 6), ``p`` branch creep (m,), and
for the outputs ``p_cr`` = Σ E_i p_i / Σ E_i and ``eps_cr`` = ε - Σ E_i s_i / Σ E_i (the creep strain of
the branch ensemble; both 0 without branch stiffness).  ``creep_increment`` is the E_i-weighted mean Δp.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from .. import tensor
from .base import LawUpdate, hardening_increment, j2_return
from .registry import (
    CardError,
    CardLaw,
    CardTable,
    check_series,
    fail,
    finite_positive,
    kernel,
    number_or_numbers,
    numbers,
    take,
)


def per_branch(value, m: int, what: str = "value") -> tuple[float, ...]:
    """One float per branch: a number is every branch's, a sequence must have one entry per branch."""
    if isinstance(value, (tuple, list, np.ndarray)):
        out = tuple(float(v) for v in value)
        if len(out) != m:
            raise ValueError(f"{what} has {len(out)} entries for {m} branches")
        return out
    return (float(value),) * m


def compact_per_branch(values):
    """A per-branch sequence as one number when every branch has the same value (old cards round-trip)."""
    if not isinstance(values, (tuple, list, np.ndarray)):
        return float(values)
    v = [float(x) for x in values]
    return v[0] if v and all(x == v[0] for x in v) else v


@dataclass(frozen=True)
class BranchesParams:
    """Maxwell branches of the ``norton-branches`` law: branch i is a spring E_i = weights[i]·E in
    series with the dashpot ṗ_i = rates[i] |s_i|^n_i p_i^(-α_i) (s_i the branch's elastic strain).
    ``n`` and ``hardening`` are one number for every branch or a tuple with one per weight."""

    weights: tuple[float, ...]
    rates: tuple[float, ...]  # a_i, 1/s
    n: float | tuple[float, ...]  # exponent(s), > 0
    hardening: float | tuple[float, ...] = 0.0  # α >= 0

    @property
    def infinity(self) -> float:
        """E_inf / E = 1 - Σ weights (the equilibrium spring)."""
        return 1.0 - sum(self.weights)

    @property
    def exponents(self) -> tuple[tuple[float, ...], tuple[float, ...]]:
        """(n_i, α_i) of every branch, one entry per weight."""
        m = len(self.weights)
        return per_branch(self.n, m, "branches.n"), per_branch(self.hardening, m, "branches.hardening")


def _read(br: dict, source: str) -> BranchesParams:
    take(br, "branches", source, required=("weights", "rates", "n"), optional=("hardening",))
    return BranchesParams(
        numbers(br, "branches.weights", source),
        numbers(br, "branches.rates", source),
        number_or_numbers(br, "branches.n", source),
        number_or_numbers(br, "branches.hardening", source) if "hardening" in br else 0.0,
    )


def _write(b: BranchesParams) -> dict:
    out = {"weights": list(b.weights), "rates": list(b.rates), "n": compact_per_branch(b.n)}
    if any(a != 0.0 for a in b.exponents[1]):
        out["hardening"] = compact_per_branch(b.hardening)
    return out


def _check(b: BranchesParams, source: str) -> None:
    check_series(source, "branches.weights", b.weights, "branches.rates", b.rates, per="rate")
    for key in ("n", "hardening"):
        value = getattr(b, key)
        if isinstance(value, tuple) and len(value) != len(b.weights):
            raise CardError(
                f"{source}: branches.{key} has {len(value)} entries but branches.weights "
                f"has {len(b.weights)}: expected one number, or one per weight"
            )
    ns, alphas = b.exponents
    for i, n in enumerate(ns):
        if not math.isfinite(n) or n <= 0.0:
            fail(source, "branches.n" + (f"[{i}]" if isinstance(b.n, tuple) else ""), n, "a finite exponent n > 0")
    for i, a in enumerate(alphas):
        finite_positive(
            source, "branches.hardening" + (f"[{i}]" if isinstance(b.hardening, tuple) else ""), a, strict=False
        )


TABLE = CardTable(
    "branches",
    BranchesParams,
    _read,
    _write,
    _check,
    lambda b, a: replace(b, rates=tuple(r * a for r in b.rates)),
    rates=("rates",),
    doc="weights, rates (1/s), n [, hardening]: Maxwell branches with power-law dashpots",
)


@dataclass(frozen=True)
class NortonBranches:
    youngs_modulus: float
    poisson: float
    weights: tuple
    rates: tuple
    n: tuple  # n_i; a number given here is every branch's
    hardening: tuple = 0.0  # α_i; likewise
    name = "norton-branches"

    def __post_init__(self):
        # one entry per branch whatever was passed, so update never branches on the form and two
        # laws that integrate alike compare (and hash) equal
        m = len(self.weights)
        object.__setattr__(self, "weights", tuple(float(w) for w in self.weights))
        object.__setattr__(self, "rates", tuple(float(a) for a in self.rates))
        object.__setattr__(self, "n", per_branch(self.n, m, "NortonBranches: n"))
        object.__setattr__(self, "hardening", per_branch(self.hardening, m, "NortonBranches: hardening"))

    @classmethod
    def from_card(cls, card) -> "NortonBranches":
        b = card.branches
        n, alpha = b.exponents
        return cls(card.elastic.youngs_modulus, card.elastic.poisson, tuple(b.weights), tuple(b.rates), n, alpha)

    # unit-modulus elasticity C~ (E = 1, the card's ν)
    @property
    def unit_bulk(self) -> float:
        return 1.0 / (3.0 * (1.0 - 2.0 * self.poisson))

    @property
    def unit_shear(self) -> float:
        return 1.0 / (2.0 * (1.0 + self.poisson))

    def history_fields(self) -> dict:
        m = len(self.weights)
        return {"eps": (6,), "s": (m, 6), "p": (m,), "eps_cr": (6,), "p_cr": ()}

    def update(self, eps: np.ndarray, history: dict, dt) -> LawUpdate:
        pts = eps.shape[1:]
        E = self.youngs_modulus
        e_i = E * np.asarray(self.weights, dtype=float)
        e_inf = E - e_i.sum()
        e_sum = e_i.sum()
        c_unit = tensor.isotropic_tangent(self.unit_bulk, self.unit_shear, pts)
        de = eps - history["eps"]
        total = e_inf * eps  # E_inf ε + Σ E_i s_i (strain-like)
        tangent = e_inf * c_unit
        s_new = np.empty_like(history["s"])
        p_new = np.empty_like(history["p"])
        dp_mean = np.zeros(pts)
        for i, (ei, a, n, alpha) in enumerate(zip(e_i, self.rates, self.n, self.hardening)):
            s_t = history["s"][i] + de
            cs = tensor.contract(c_unit, s_t)
            x_t = np.sqrt(np.maximum(np.einsum("i...,i...->...", s_t, cs), 0.0))
            p_old = history["p"][i]
            x, dx = j2_return(x_t, 1.0 / 3.0, dt * a, n, p_old, alpha)
            safe = x_t > 0
            ratio = np.where(safe, x / np.where(safe, x_t, 1.0), dx)
            s_new[i] = ratio * s_t
            # Δp from the converged x (accurate where Δp << x_t, unlike x_t - x); 0 for dt = 0
            dp = hardening_increment(dt * a * x**n, p_old, alpha)[0] if np.any(np.asarray(dt) > 0) else np.zeros(pts)
            p_new[i] = p_old + dp
            total = total + ei * s_new[i]
            cn = cs / np.where(safe, x_t, 1.0)
            tangent = tangent + ei * (ratio * c_unit + (dx - ratio) * np.einsum("i...,j...->ij...", cn, cn))
            if e_sum > 0:
                dp_mean = dp_mean + (ei / e_sum) * dp
        stress = tensor.contract(c_unit, total)
        if e_sum > 0:
            eps_cr = eps - np.einsum("i,i...->...", e_i, s_new) / e_sum
            p_cr = np.einsum("i,i...->...", e_i, p_new) / e_sum
        else:
            eps_cr, p_cr = np.zeros_like(eps), np.zeros(pts)
        new = {"eps": eps.copy(), "s": s_new, "p": p_new, "eps_cr": eps_cr, "p_cr": p_cr}
        return LawUpdate(stress, tangent, new, dp_mean)


LAW = CardLaw(
    "norton-branches",
    ("branches",),
    NortonBranches.from_card,
    integrate=kernel("integrate_branches"),
    doc="a spring in parallel with Maxwell branches whose dashpots are strain-hardening power laws",
)
