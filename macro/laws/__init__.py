"""Constitutive laws of the material card, one law per file, each with its parameter tables and its
registry entry (:mod:`macro.laws.registry`: :func:`card_law` by the card's ``law`` name)."""

from __future__ import annotations

from . import elastic, norton, norton_branches, prony, prony_norton
from .base import LawUpdate, creep_strain, equivalent_creep_strain, init_history
from .elastic import Elastic
from .norton import Norton, NortonParams
from .norton_branches import BranchesParams, NortonBranches, compact_per_branch, per_branch
from .prony import Prony, PronyParams
from .prony_norton import PronyNorton
from .registry import TABLES, CardError, CardLaw, CardTable, card_law, law_names, register_card_law, register_card_table

# the package's own, in this order: the order of the tables on a card and of the laws in messages
for _table in (prony.TABLE, norton.TABLE, norton_branches.TABLE):
    register_card_table(_table)
for _law in (elastic.LAW, prony.LAW, norton.LAW, prony_norton.LAW, norton_branches.LAW):
    register_card_law(_law)


def law_from_card(card):
    """The quadrature-point law for a :class:`macro.card.MaterialCard`."""
    return card_law(card.law).point_law(card)


__all__ = [
    "TABLES",
    "law_from_card",
    "card_law",
    "law_names",
    "register_card_law",
    "register_card_table",
    "CardLaw",
    "CardTable",
    "CardError",
    "LawUpdate",
    "init_history",
    "creep_strain",
    "equivalent_creep_strain",
    "Elastic",
    "Prony",
    "Norton",
    "PronyNorton",
    "NortonBranches",
    "PronyParams",
    "NortonParams",
    "BranchesParams",
    "per_branch",
    "compact_per_branch",
]
