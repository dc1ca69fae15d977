"""The card laws by name: what a law of the material card brings, and the registry the card, the 1D
integrator, the temperature shift and the shaft's design check ask instead of knowing law names.

A law is one file that declares

* its parameter tables (:class:`CardTable`: ``[prony]``, ``[norton]``, ``[branches]``, or its own): the
  dataclass the card holds, how a TOML table is read into it and written back, its consistency check,
  and which of its numbers are rates (every rate × a in reduced time ξ = a t: the time scale of the
  micro experiments and the temperature shift factor);
* the law itself (:class:`CardLaw`): the tables it uses, its 3D quadrature-point law (``point_law``,
  :mod:`macro.laws.base`), optionally a fast 1D integrator of the two uniaxial paths (without one the
  point law is driven along them, :func:`macro.uniaxial.integrate_point_law`), optionally a closed-form
  relaxation modulus, and what the shaft's closed forms may use of it (``norton``);

and registers them (:func:`register_card_table`, :func:`register_card_law`).  A law outside the
package registers from its own module, imported by the user or named in the entry-point group
``icebond.card_laws`` of its distribution (loaded on the first lookup of a name not registered yet).
The coupling level adds the law's fit and its report panel (:func:`icebond.coupling.fit.common.register_law_fit`).

The table readers below give one line naming the table, the key, the value and what was expected
(:class:`CardError`), as every card error does.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Callable

from icebond.common.schema import InputError

ENTRY_POINT_GROUP = "icebond.card_laws"


class CardError(InputError):
    """A material card is missing a parameter or holds an inconsistent one (message: one line)."""


@dataclass(frozen=True)
class CardTable:
    """One parameter table of the card, ``[name]``."""

    name: str
    params: type  # the frozen dataclass the card holds
    read: Callable[[dict, str], Any]  # (the TOML table, source) -> params; CardError
    write: Callable[[Any], dict]  # params -> the TOML table (read(write(p)) == p)
    check: Callable[[Any, str], None]  # (params, source): CardError on an inconsistent one
    scale_rates: Callable[[Any, float], Any]  # (params, a) -> the params in reduced time (rates × a)
    rates: tuple[str, ...] = ()  # the keys that are rates or times (what scale_rates scales)
    doc: str = ""  # one line: what the table holds


@dataclass(frozen=True)
class CardLaw:
    """A constitutive law of the card, ``law = "name"``."""

    name: str
    tables: tuple[str, ...]  # the parameter tables it uses (besides [elastic])
    point_law: Callable[[Any], Any]  # card -> the 3D law at quadrature points (from_card)
    # (card, times, control, stress_control, confined, substeps) -> rows axial strain, axial stress,
    # radial strain, lateral stress, axial creep strain; None: the point law driven along the path
    integrate: Callable | None = None
    relaxation_modulus: Callable | None = None  # (card, t) -> E(t), closed form; None: a strain step
    norton: Callable | None = None  # card -> (A, n, α) of its own dashpot, exact; None: no
    creeps: bool = True  # False: no creep at all (elastic, prony)
    doc: str = ""


TABLES: dict[str, CardTable] = {}
LAWS: dict[str, CardLaw] = {}
_loaded_entry_points = False


def register_card_table(table: CardTable) -> CardTable:
    """Add a parameter table; registering the same name again with another table is refused."""
    if not isinstance(table, CardTable):
        raise TypeError(f"register_card_table: expected a CardTable, got {type(table).__name__}")
    if table.name in ("law", "elastic", "strength", "temperature") or (
        table.name in TABLES and TABLES[table.name] is not table
    ):
        raise ValueError(f"card table [{table.name}] is already defined: choose another name")
    TABLES[table.name] = table
    return table


def register_card_law(law: CardLaw) -> CardLaw:
    """Add a law; its tables must be registered first, and a name is registered once."""
    if not isinstance(law, CardLaw):
        raise TypeError(f"register_card_law: expected a CardLaw, got {type(law).__name__}")
    if law.name in LAWS and LAWS[law.name] is not law:
        raise ValueError(f"card law {law.name!r} is already registered: choose another name")
    missing = [t for t in law.tables if t not in TABLES]
    if missing:
        raise ValueError(
            f"card law {law.name!r} uses the table(s) {missing}, which are not registered (register_card_table first)"
        )
    LAWS[law.name] = law
    return law


def _load_entry_points() -> None:
    global _loaded_entry_points
    if _loaded_entry_points:
        return
    _loaded_entry_points = True
    from importlib.metadata import entry_points

    for ep in entry_points(group=ENTRY_POINT_GROUP):
        ep.load()  # the module registers its tables and law (and its fit) when imported


def law_names() -> tuple[str, ...]:
    """Every registered law, the package's first (the entry points of installed plug-ins loaded)."""
    _load_entry_points()
    return tuple(LAWS)


def card_law(name: str) -> CardLaw:
    if name not in LAWS:
        _load_entry_points()
    try:
        return LAWS[name]
    except KeyError:
        raise CardError(f"law = {name!r}: expected one of {', '.join(LAWS)}") from None


def kernel(name: str) -> Callable:
    """A 1D integrator of :mod:`macro.uniaxial` by name, bound on first use (the card is read without
    loading numba)."""

    def integrate(card, *path):
        from .. import uniaxial

        return getattr(uniaxial, name)(card, *path)

    integrate.__name__ = name
    return integrate


# -- the readers the tables share ------------------------------------------------------------------
def take(table: dict, name: str, source: str, required=(), optional=()) -> dict:
    for key in table:
        if key not in required and key not in optional:
            allowed = ", ".join((*required, *optional))
            raise CardError(f"{source}: unknown key {name}.{key} = {table[key]!r}; expected {allowed}")
    for key in required:
        if key not in table:
            raise CardError(f"{source}: key {name}.{key} is missing")
    return table


def number(table: dict, dotted: str, source: str) -> float:
    value = table[dotted.split(".")[-1]]
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise CardError(f"{source}: {dotted} = {value!r}: expected a number")
    return float(value)


def numbers(table: dict, dotted: str, source: str) -> tuple[float, ...]:
    value = table[dotted.split(".")[-1]]
    if (
        not isinstance(value, (list, tuple))
        or not value
        or any(isinstance(v, bool) or not isinstance(v, (int, float)) for v in value)
    ):
        raise CardError(f"{source}: {dotted} = {value!r}: expected a non-empty list of numbers")
    return tuple(float(v) for v in value)


def number_or_numbers(table: dict, dotted: str, source: str) -> float | tuple[float, ...]:
    value = table[dotted.split(".")[-1]]
    if isinstance(value, (list, tuple)):
        return numbers(table, dotted, source)
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise CardError(
            f"{source}: {dotted} = {value!r}: expected a number or a non-empty list of numbers (one per weight)"
        )
    return float(value)


def fail(source: str, dotted: str, value, expected: str):
    raise CardError(f"{source}: {dotted} = {value!r}: expected {expected}")


def finite_positive(source: str, dotted: str, value, strict: bool = True) -> None:
    if not math.isfinite(value) or (value <= 0 if strict else value < 0):
        fail(source, dotted, value, "a finite number > 0" if strict else "a finite number >= 0")


def check_series(source: str, wname: str, weights, tname: str, times, per: str = "relaxation time") -> None:
    if len(weights) != len(times):
        raise CardError(
            f"{source}: {wname} has {len(weights)} entries but {tname} has {len(times)}: expected one {per} per weight"
        )
    for i, g in enumerate(weights):
        if not math.isfinite(g) or g < 0:
            fail(source, f"{wname}[{i}]", g, "a weight >= 0")
    for i, tau in enumerate(times):
        finite_positive(source, f"{tname}[{i}]", tau)
    if sum(weights) > 1.0 + 1e-12:
        fail(
            source,
            wname,
            list(weights),
            f"weights with sum <= 1 (the long-term fraction 1 - sum = {1 - sum(weights):.4g} < 0)",
        )
