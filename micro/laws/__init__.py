"""Interaction laws, chosen by name (the same names in case files and the Python API).

Each law lives in one file: its parameters (a frozen dataclass), its bundle (the NamedTuple of arrays
the step loop hands its kernel) and its kernel, registered for that bundle with
laws/interface.py `implements`. This registry maps names to them; adding a law is its file plus one
line here (and its name among the choices its case table accepts).
"""
from __future__ import annotations

from dataclasses import dataclass

from .creep_bond import CreepBondArrays, CreepBondParams
from .hertz_mindlin import ContactMaterial, HertzMindlinPairs, HertzMindlinWalls


@dataclass(frozen=True)
class BondLaw:
    params: type   # parameters; .packed() gives the vector the bundle carries
    arrays: type   # bundle; .of(simulation) gives a Simulation's bonds as one


@dataclass(frozen=True)
class ContactLaw:
    params: type
    pairs: type    # bundle of the particle pairs; .of(simulation)
    walls: type    # bundle of the walls; .of(simulation)


# A bond law with A = 0 is the purely elastic bond; "elastic" is that case under its own name.
BOND_LAWS = {"creep": BondLaw(CreepBondParams, CreepBondArrays), "elastic": BondLaw(CreepBondParams, CreepBondArrays)}
CONTACT_LAWS = {"hertz_mindlin": ContactLaw(ContactMaterial, HertzMindlinPairs, HertzMindlinWalls)}


def bond_law(name: str) -> BondLaw:
    try:
        return BOND_LAWS[name]
    except KeyError:
        raise ValueError(f"bond law {name!r}: expected one of {sorted(BOND_LAWS)}") from None


def contact_law(name: str) -> ContactLaw:
    try:
        return CONTACT_LAWS[name]
    except KeyError:
        raise ValueError(f"contact law {name!r}: expected one of {sorted(CONTACT_LAWS)}") from None
