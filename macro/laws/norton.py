"""Elasticity in series with a strain-hardening J2 Norton dashpot, backward Euler with radial return.

ε = ε_e + ε_cr,  σ = K tr ε_e 1 + 2G dev ε_e,  ṗ = A q^n p^(-α),  ε̇_cr = 3/2 ṗ s/q
(uniaxial: ε̇ = A |σ|^n p^(-α) sign σ; α = 0: ε̇_cr = 3/2 A q^(n-1) s).

Backward Euler keeps the deviatoric stress parallel to the elastic trial stress
s_trial = 2G (dev ε - ε_cr,old); H = p^(1+α)/(1+α) is advanced by H += Δt A q^n and the equivalent
stress solves q + 3G [p_new(q) - p_old] = q_trial (:func:`macro.laws.base.j2_return`; α = 0:
q + 3 G Δt A q^n = q_trial).  The consistent tangent is the standard radial-return one (Simo & Hughes
1998, §3.3) with dq/dq_trial = 1/(1 + 3GΔtA n q^(n-1) p_new^(-α)).

History: ``eps_cr`` creep strain (6,), ``p_cr`` accumulated equivalent creep strain.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from .. import tensor
from .base import LawUpdate, j2_stress_and_tangent, relaxation_modulus
from .registry import (
    CardLaw,
    CardTable,
    fail,
    finite_positive,
    kernel,
    number,
    take,
)


@dataclass(frozen=True)
class NortonParams:
    """[norton]: the strain-hardening J2 dashpot ṗ = A q^n p^(-α)."""

    A: float  # Pa^-n s^-1
    n: float  # stress exponent, > 0
    hardening: float = 0.0  # α in ṗ = A q^n p^(-α), >= 0


def _read(no: dict, source: str) -> NortonParams:
    take(no, "norton", source, required=("A", "n"), optional=("hardening",))
    return NortonParams(
        number(no, "norton.A", source),
        number(no, "norton.n", source),
        number(no, "norton.hardening", source) if "hardening" in no else 0.0,
    )


def _write(p: NortonParams) -> dict:
    out = {"A": p.A, "n": p.n}
    if p.hardening != 0.0:  # old cards (no hardening) round-trip unchanged
        out["hardening"] = p.hardening
    return out


def _check(p: NortonParams, source: str) -> None:
    finite_positive(source, "norton.A", p.A)
    if not math.isfinite(p.n) or p.n <= 0.0:
        fail(source, "norton.n", p.n, "a finite stress exponent n > 0")
    finite_positive(source, "norton.hardening", p.hardening, strict=False)


TABLE = CardTable(
    "norton",
    NortonParams,
    _read,
    _write,
    _check,
    lambda p, a: replace(p, A=p.A * a),
    rates=("A",),
    doc="A (Pa^-n/s), n [, hardening]: the J2 dashpot p' = A q^n p^-hardening",
)


def own_dashpot(card) -> tuple[float, float, float]:
    """(A, n, α) of the card's [norton] dashpot: the shaft's closed forms hold for it exactly."""
    return card.norton.A, card.norton.n, card.norton.hardening


@dataclass(frozen=True)
class Norton:
    bulk_modulus: float
    shear_modulus: float
    A: float
    n: float
    hardening: float = 0.0
    name = "norton"

    @classmethod
    def from_card(cls, card) -> "Norton":
        return cls(
            card.elastic.bulk_modulus, card.elastic.shear_modulus, card.norton.A, card.norton.n, card.norton.hardening
        )

    def history_fields(self) -> dict:
        return {"eps_cr": (6,), "p_cr": ()}

    def update(self, eps: np.ndarray, history: dict, dt) -> LawUpdate:
        G, K = self.shear_modulus, self.bulk_modulus
        s_trial = 2.0 * G * (tensor.deviator(eps) - history["eps_cr"])
        stress, tangent, dp, deps_cr = j2_stress_and_tangent(
            K, G, eps, s_trial, 0.0, dt * self.A, self.n, history["p_cr"], self.hardening
        )
        new = {"eps_cr": history["eps_cr"] + deps_cr, "p_cr": history["p_cr"] + dp}
        return LawUpdate(stress, tangent, new, dp)


LAW = CardLaw(
    "norton",
    ("norton",),
    Norton.from_card,
    integrate=kernel("integrate_prony_norton"),
    relaxation_modulus=relaxation_modulus,
    norton=own_dashpot,
    doc="elasticity in series with a strain-hardening J2 Norton dashpot",
)
