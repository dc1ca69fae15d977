"""Interaction laws, chosen by name (the same names in case files and the Python API).

Each law lives in one file: its parameters (a frozen dataclass), its bundle (the NamedTuple of arrays
the step loop hands its kernel) and its kernel, registered for that bundle with
laws/interface.py `implements`. This registry maps names to them; adding a law is its file plus one
line here, or, for a law outside the package, one call of `register_bond_law` (or an entry point in
the group ``icebond.bond_laws`` naming a module that makes that call, for case files run by the
``icebond`` command).

A bond law owns its data:

* ``table``: the dataclass of its case table [bond_material] (``law = "<name>"`` selects it). The engine
  reads ``youngs_modulus``, ``poisson`` (the time step) and ``diameter`` (bonding) from it, and calls
  ``check(t)`` (each key against its expectation, one line naming it on failure) and
  ``kernel_params(temperature)`` (an object whose ``packed()`` is the vector its bundle carries). Optional:
  ``check_with_case(t)``, ``summary(temperature)`` (keys for summary.json) and
  ``creep_rate(stress, temperature)`` (the creep diagnostics of a run).
* ``history``: its per-bond history, name -> initial value from (number of bonds, unit vectors i -> j).
  micro/state.py Bonds carries it; checkpoints and the migration between ranks take their lists from it.
* ``outputs``: which history a ParaView frame shows per bond, by the name it has there; the name
  ``normal_stress_Pa`` is also the curve's RMS bond stress.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from . import creep_bond
from .hertz_mindlin import ContactMaterial, HertzMindlinPairs, HertzMindlinWalls


@dataclass(frozen=True)
class BondLaw:
    table: type  # its [bond_material] table (see above)
    arrays: type  # bundle; .of(simulation) gives a Simulation's bonds as one
    history: dict  # name -> initial(n_bonds, unit_vectors)
    outputs: dict = field(default_factory=dict)  # ParaView name -> history name
    in_package: bool = False  # it steps in the package loop itself (else a copy under its own name: micro/stepper.py)

    @property
    def history_names(self) -> tuple:
        return tuple(self.history)


@dataclass(frozen=True)
class ContactLaw:
    params: type
    pairs: type  # bundle of the particle pairs; .of(simulation)
    walls: type  # bundle of the walls; .of(simulation)


_CREEP = BondLaw(
    creep_bond.CreepBondMaterial, creep_bond.CreepBondArrays, creep_bond.HISTORY, creep_bond.OUTPUTS, in_package=True
)
# A bond law with A = 0 is the purely elastic bond; "elastic" is that case under its own name.
BOND_LAWS = {"creep": _CREEP, "elastic": _CREEP}
CONTACT_LAWS = {"hertz_mindlin": ContactLaw(ContactMaterial, HertzMindlinPairs, HertzMindlinWalls)}
ENTRY_POINTS = "icebond.bond_laws"


def register_bond_law(name: str, law: BondLaw) -> None:
    """Add a bond law from outside the package under `name` (the value of [bond_material] law)."""
    if name in BOND_LAWS and BOND_LAWS[name] is not law:
        raise ValueError(f"bond law {name!r} is registered already")
    for key in ("youngs_modulus", "poisson", "diameter", "law"):
        if key not in getattr(law.table, "__dataclass_fields__", {}):
            raise ValueError(
                f"bond law {name!r}: its table {law.table.__name__} has no key {key!r} (every bond "
                f"table has youngs_modulus, poisson, diameter and law)"
            )
    BOND_LAWS[name] = law


def _load_entry_points(name: str) -> None:
    """Import the modules the installed distributions name for `name` (they register their laws)."""
    from importlib.metadata import entry_points

    for ep in entry_points(group=ENTRY_POINTS):
        if ep.name == name:
            ep.load()


def bond_law(name: str) -> BondLaw:
    if name not in BOND_LAWS:
        _load_entry_points(name)
    try:
        return BOND_LAWS[name]
    except KeyError:
        raise ValueError(f"bond law {name!r}: expected one of {sorted(BOND_LAWS)}") from None


def contact_law(name: str) -> ContactLaw:
    try:
        return CONTACT_LAWS[name]
    except KeyError:
        raise ValueError(f"contact law {name!r}: expected one of {sorted(CONTACT_LAWS)}") from None
