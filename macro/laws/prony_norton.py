"""Generalised Maxwell solid (Prony) in series with a J2 Norton dashpot (the card's combined law).

Total strain ε = ε_ve + ε_cr with the same stress on both: σ follows the Prony recursion
(:mod:`macro.laws.prony`) applied to the viscoelastic strain ε_ve = ε - ε_cr, and the dashpot creeps
with ṗ = A q^n p^(-α), ε̇_cr = 3/2 ṗ s/q (backward Euler in H = p^(1+α)/(1+α), see
:func:`macro.laws.base.j2_return`).  Within a step the Prony stress is affine in the new
viscoelastic deviator, s = 2 G_alg e_ve + 2 s_off, so with Δε_cr = Δp · 3/2 s/q the stress stays
parallel to the trial s_trial = 2 G_alg (dev ε - ε_cr,old) + 2 s_off and the Norton return applies
unchanged with G replaced by the algorithmic modulus G_alg = G0 (g∞ + Σ g_i γ_i).  The volume strain
is purely viscoelastic (J2 creep is isochoric).  Each step solves one scalar equation per point; the
tangent is the radial-return tangent with (K_alg, G_alg).

History: ``eps`` total strain, ``eps_cr``, ``p_cr``, ``h`` (m, 6), ``hb`` (mk,) (Prony variables act on
the viscoelastic strain).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .. import tensor
from .base import LawUpdate, j2_stress_and_tangent, relaxation_modulus
from .norton import own_dashpot
from .prony import RelaxingModulus, shear_and_bulk
from .registry import CardLaw, kernel


@dataclass(frozen=True)
class PronyNorton:
    shear: RelaxingModulus
    bulk: RelaxingModulus
    A: float
    n: float
    hardening: float = 0.0
    name = "prony-norton"

    @classmethod
    def from_card(cls, card) -> "PronyNorton":
        return cls(*shear_and_bulk(card), card.norton.A, card.norton.n, card.norton.hardening)

    def history_fields(self) -> dict:
        return {
            "eps": (6,),
            "eps_cr": (6,),
            "p_cr": (),
            "h": (len(self.shear.weights), 6),
            "hb": (len(self.bulk.weights),),
        }

    def update(self, eps: np.ndarray, history: dict, dt) -> LawUpdate:
        e_ve_old = tensor.deviator(history["eps"]) - history["eps_cr"]
        th_new, th_old = tensor.trace(eps), tensor.trace(history["eps"])
        g_alg, s_off = self.shear.step(dt, history["h"], e_ve_old)
        k_alg, p_off = self.bulk.step(dt, history["hb"], th_old)
        s_trial = 2.0 * (g_alg * (tensor.deviator(eps) - history["eps_cr"]) + s_off)
        stress, tangent, dp, deps_cr = j2_stress_and_tangent(
            k_alg, g_alg, eps, s_trial, p_off, dt * self.A, self.n, history["p_cr"], self.hardening
        )
        eps_cr = history["eps_cr"] + deps_cr
        e_ve_new = tensor.deviator(eps) - eps_cr
        new = {
            "eps": eps.copy(),
            "eps_cr": eps_cr,
            "p_cr": history["p_cr"] + dp,
            "h": self.shear.advance(dt, history["h"], e_ve_old, e_ve_new),
            "hb": self.bulk.advance(dt, history["hb"], th_old, th_new),
        }
        return LawUpdate(stress, tangent, new, dp)


LAW = CardLaw(
    "prony-norton",
    ("prony", "norton"),
    PronyNorton.from_card,
    integrate=kernel("integrate_prony_norton"),
    relaxation_modulus=relaxation_modulus,
    norton=own_dashpot,
    doc="a Prony series in series with a strain-hardening J2 Norton dashpot",
)
