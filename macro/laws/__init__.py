"""Constitutive laws at quadrature points, chosen by the card's ``law`` name (one law per file)."""
from __future__ import annotations

from .base import LawUpdate, creep_strain, equivalent_creep_strain, init_history
from .elastic import Elastic
from .norton import Norton
from .norton_branches import NortonBranches
from .prony import Prony
from .prony_norton import PronyNorton

REGISTRY = {"elastic": Elastic, "prony": Prony, "norton": Norton, "prony-norton": PronyNorton,
            "norton-branches": NortonBranches}


def law_from_card(card):
    """The quadrature-point law for a :class:`macro.card.MaterialCard`."""
    return REGISTRY[card.law].from_card(card)


__all__ = ["REGISTRY", "law_from_card", "LawUpdate", "init_history", "creep_strain",
           "equivalent_creep_strain", "Elastic", "Prony", "Norton", "PronyNorton",
           "NortonBranches"]
