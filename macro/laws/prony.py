"""Generalised Maxwell solid (Prony series) with the exact recursive update.

Shear: s(t) = ∫ 2 G(t - t') de(t'), G(t) = G0 (g∞ + Σ g_i e^(-t/τ_i)); bulk likewise with K(t)
(elastic when the card gives no bulk weights).  With the internal variables
h_i(t) = ∫ g_i e^(-(t-t')/τ_i) de(t') the stress is s = 2 G0 (g∞ e + Σ h_i), and for strain that is
linear within a step of length Δt

    h_i ← β_i h_i + g_i γ_i Δe,   β_i = e^(-Δt/τ_i),   γ_i = (1 - β_i) τ_i / Δt   (γ_i = 1 at Δt = 0)

which is exact (Simo & Hughes 1998, §10.3), so relaxation under piecewise-linear strain is reproduced
to round-off.  The algorithmic shear modulus is G0 (g∞ + Σ g_i γ_i).

History: ``eps`` (total strain at the end of the last step), ``h`` (m, 6) deviatoric and ``hb`` (mk,)
volumetric internal variables.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from .. import tensor
from .base import LawUpdate, relaxation_modulus
from .registry import (
    CardError,
    CardLaw,
    CardTable,
    check_series,
    kernel,
    numbers,
    take,
)


@dataclass(frozen=True)
class PronyParams:
    """[prony]: G(t)/G0 = g_inf + Σ g_i exp(-t/τ_i), the bulk modulus likewise when bulk_* are given."""

    shear_weights: tuple[float, ...]
    times: tuple[float, ...]
    bulk_weights: tuple[float, ...] | None = None
    bulk_times: tuple[float, ...] | None = None

    @property
    def shear_infinity(self) -> float:
        return 1.0 - sum(self.shear_weights)

    @property
    def bulk_infinity(self) -> float:
        return 1.0 - sum(self.bulk_weights or ())


def _read(pr: dict, source: str) -> PronyParams:
    take(pr, "prony", source, required=("shear_weights", "times"), optional=("bulk_weights", "bulk_times"))
    if ("bulk_weights" in pr) != ("bulk_times" in pr):
        missing = "bulk_times" if "bulk_weights" in pr else "bulk_weights"
        raise CardError(f"{source}: prony.{missing} is missing; bulk_weights and bulk_times come together")
    return PronyParams(
        numbers(pr, "prony.shear_weights", source),
        numbers(pr, "prony.times", source),
        numbers(pr, "prony.bulk_weights", source) if "bulk_weights" in pr else None,
        numbers(pr, "prony.bulk_times", source) if "bulk_times" in pr else None,
    )


def _write(p: PronyParams) -> dict:
    out = {"shear_weights": list(p.shear_weights), "times": list(p.times)}
    if p.bulk_weights is not None:
        out["bulk_weights"] = list(p.bulk_weights)
        out["bulk_times"] = list(p.bulk_times)
    return out


def _check(p: PronyParams, source: str) -> None:
    check_series(source, "prony.shear_weights", p.shear_weights, "prony.times", p.times)
    if (p.bulk_weights is None) != (p.bulk_times is None):
        raise CardError(f"{source}: prony.bulk_weights and prony.bulk_times come together")
    if p.bulk_weights is not None:
        check_series(source, "prony.bulk_weights", p.bulk_weights, "prony.bulk_times", p.bulk_times)


def _scale_rates(p: PronyParams, a: float) -> PronyParams:
    return replace(
        p,
        times=tuple(t / a for t in p.times),
        bulk_times=None if p.bulk_times is None else tuple(t / a for t in p.bulk_times),
    )


TABLE = CardTable(
    "prony",
    PronyParams,
    _read,
    _write,
    _check,
    _scale_rates,
    rates=("times", "bulk_times"),
    doc="shear_weights, times (s) [, bulk_weights, bulk_times]: G(t)/G0 = g_inf + sum g_i exp(-t/tau_i)",
)


def relaxation_coefficients(times: np.ndarray, dt):
    """β_i = e^(-Δt/τ_i) and γ_i = (1 - β_i) τ_i/Δt for one step: shape (m,) for a number Δt, (m, *pts)
    for a field of (reduced) time steps (one per point, from a temperature field)."""
    times = np.asarray(times, dtype=float)
    if np.ndim(dt) == 0:
        x = dt / times
        beta = np.exp(-x)
        gamma = -np.expm1(-x) / x if dt > 0 else np.ones_like(x)
        return beta, gamma
    x = np.asarray(dt, dtype=float)[None] / times.reshape(-1, *(1,) * np.ndim(dt))
    beta = np.exp(-x)
    with np.errstate(divide="ignore", invalid="ignore"):
        gamma = np.where(x > 0, -np.expm1(-x) / x, 1.0)
    return beta, gamma


def _weighted(weights, gamma, dt):
    """w_i γ_i with w broadcast over the point axes of a field Δt."""
    w = np.asarray(weights)
    return w.reshape(-1, *(1,) * np.ndim(dt)) * gamma


def _per_component(c, strain, dt):
    """Coefficients (m,) or (m, *pts) shaped to multiply internal variables (m, *strain.shape)."""
    return c.reshape(c.shape[0], *(1,) * (strain.ndim - np.ndim(dt)), *np.shape(dt))


@dataclass(frozen=True)
class RelaxingModulus:
    """M(t) = M0 (m∞ + Σ m_i e^(-t/τ_i)) and its one-step recursion (used for shear and for bulk)."""

    modulus: float
    weights: tuple = ()
    times: tuple = ()

    @property
    def infinity(self) -> float:
        return 1.0 - float(np.sum(self.weights))

    def step(self, dt, h: np.ndarray, strain_old: np.ndarray):
        """Algorithmic modulus M_alg and stress offset f such that stress = M_alg strain_new + f
        (per unit of 'modulus' weighting, strain is either a deviator (6, ...) or a volume strain).
        dt: a number, or one (reduced) time step per point; M_alg is then a field too."""
        if not self.weights:
            return self.modulus, 0.0
        beta, gamma = relaxation_coefficients(self.times, dt)
        wg = _weighted(self.weights, gamma, dt)
        total = np.sum(wg, axis=0)
        m_alg = self.modulus * (self.infinity + (float(total) if np.ndim(dt) == 0 else total))
        offset = self.modulus * np.sum(
            _per_component(beta, strain_old, dt) * h - _per_component(wg, strain_old, dt) * strain_old, axis=0
        )
        return m_alg, offset

    def advance(self, dt, h: np.ndarray, strain_old: np.ndarray, strain_new: np.ndarray):
        if not self.weights:
            return h
        beta, gamma = relaxation_coefficients(self.times, dt)
        wg = _weighted(self.weights, gamma, dt)
        return _per_component(beta, strain_old, dt) * h + _per_component(wg, strain_old, dt) * (strain_new - strain_old)


def shear_and_bulk(card):
    p = card.prony
    shear = RelaxingModulus(card.elastic.shear_modulus, tuple(p.shear_weights), tuple(p.times))
    if p.bulk_weights is not None:
        bulk = RelaxingModulus(card.elastic.bulk_modulus, tuple(p.bulk_weights), tuple(p.bulk_times))
    else:
        bulk = RelaxingModulus(card.elastic.bulk_modulus)
    return shear, bulk


@dataclass(frozen=True)
class Prony:
    shear: RelaxingModulus
    bulk: RelaxingModulus
    name = "prony"

    @classmethod
    def from_card(cls, card) -> "Prony":
        return cls(*shear_and_bulk(card))

    def history_fields(self) -> dict:
        return {"eps": (6,), "h": (len(self.shear.weights), 6), "hb": (len(self.bulk.weights),)}

    def update(self, eps: np.ndarray, history: dict, dt) -> LawUpdate:
        pts = eps.shape[1:]
        e_new, e_old = tensor.deviator(eps), tensor.deviator(history["eps"])
        th_new, th_old = tensor.trace(eps), tensor.trace(history["eps"])
        g_alg, s_off = self.shear.step(dt, history["h"], e_old)
        k_alg, p_off = self.bulk.step(dt, history["hb"], th_old)
        stress = 2.0 * (g_alg * e_new + s_off)
        stress[:3] += k_alg * th_new + p_off
        new = {
            "eps": eps.copy(),
            "h": self.shear.advance(dt, history["h"], e_old, e_new),
            "hb": self.bulk.advance(dt, history["hb"], th_old, th_new),
        }
        return LawUpdate(stress, tensor.isotropic_tangent(k_alg, g_alg, pts), new, np.zeros(pts))


LAW = CardLaw(
    "prony",
    ("prony",),
    Prony.from_card,
    integrate=kernel("integrate_prony_norton"),
    relaxation_modulus=relaxation_modulus,
    creeps=False,
    doc="generalised Maxwell solid (Prony series), linear viscoelastic",
)
