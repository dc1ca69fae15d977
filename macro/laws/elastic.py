"""Linear isotropic elasticity (Hooke) with the card's instantaneous moduli: σ = K tr ε 1 + 2G dev ε."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .. import tensor
from .base import LawUpdate, relaxation_modulus
from .registry import CardLaw, kernel


@dataclass(frozen=True)
class Elastic:
    bulk_modulus: float
    shear_modulus: float
    name = "elastic"

    @classmethod
    def from_card(cls, card) -> "Elastic":
        return cls(card.elastic.bulk_modulus, card.elastic.shear_modulus)

    def history_fields(self) -> dict:
        return {}

    def update(self, eps: np.ndarray, history: dict, dt) -> LawUpdate:
        pts = eps.shape[1:]
        c = tensor.isotropic_tangent(self.bulk_modulus, self.shear_modulus)
        stress = np.einsum("ij,j...->i...", c, eps)
        return LawUpdate(stress, np.broadcast_to(c.reshape(6, 6, *([1] * len(pts))), (6, 6, *pts)), {}, np.zeros(pts))


LAW = CardLaw(
    "elastic",
    (),
    Elastic.from_card,
    integrate=kernel("integrate_prony_norton"),
    relaxation_modulus=relaxation_modulus,
    creeps=False,
    doc="isotropic linear elasticity",
)
