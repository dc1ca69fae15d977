"""The material card: the interface between the coupling level (which fits it) and the macro level.

A card is a small TOML (or JSON) document in SI units describing one small-strain law::

    law = "prony-norton"            # also "elastic", "prony", "norton", "norton-branches", or a plug-in's
    [elastic]                       # instantaneous (glassy) moduli
    youngs_modulus = 3.0e8
    poisson = 0.3
    [prony]                         # G(t)/G0 = g_inf + sum g_i exp(-t/tau_i); bulk optional
    shear_weights = [0.3, 0.2]
    times = [0.05, 2.0]
    [norton]                        # strain-hardening Norton dashpot (below)
    A = 1.0e-20                     # Pa^-n s^-1
    n = 3.0                         # any n > 0
    # hardening = 0.4               # alpha >= 0, optional (default 0: plain Norton)
    [strength]                      # optional: sigma_f = sigma_0 (rate/rate_0)^k
    sigma_0 = 5.0e6
    rate_0 = 1.0e-3
    k = 0.1

The Norton dashpot (laws ``norton`` and ``prony-norton``) is J2, deviatoric and isochoric with strain
hardening on the accumulated equivalent creep strain p = ∫ sqrt(2/3 ε̇_cr:ε̇_cr) dt::

    ṗ = A q^n p^(-α),   ε̇_cr = 3/2 ṗ s/q          (uniaxial: ε̇_cr = A |σ|^n p^(-α) sign σ)

with q the von Mises stress, s the stress deviator, α = ``hardening``.  α = 0 is plain Norton creep
(ε̇_cr = 3/2 A q^(n-1) s).  At constant stress from p = 0 it integrates to the time-hardening power law
p(t) = ((1+α) A q^n t)^(1/(1+α)) (Vyalov type, ε ∝ t^(1/(1+α))).  n < 1 is allowed (the ice bonds of
the micro model creep with m = 0.1 and the homogenised exponent comes out below 1).  ``to_dict`` writes
``hardening`` only when it is not 0, so a card without it round-trips unchanged.

The law ``norton-branches`` (:mod:`macro.laws.norton_branches`) is a spring in parallel with Maxwell
branches whose dashpots are strain-hardening power laws; it takes ``[elastic]`` (glassy moduli,
E = E_inf + Σ E_i) and ``[branches]`` instead of ``[prony]``/``[norton]``::

    law = "norton-branches"
    [elastic]
    youngs_modulus = 1.4e8
    poisson = 0.1
    [branches]                      # branch i: spring E_i = weights[i] E with a Norton dashpot
    weights = [0.5, 0.3]            # >= 0, sum <= 1; E_inf = (1 - sum) E is the equilibrium spring
    rates = [10.0, 0.3]             # a_i (1/s) in ṗ_i = a_i |s_i|^n p_i^(-α), one per weight
    n = 0.4                         # > 0: one for every branch, or a list, one per weight
    hardening = 0.4                 # α >= 0, optional (default 0, written only when not 0); also a list

``n`` and ``hardening`` given as lists give each branch its own exponents (the fitted dictionary of
``icebond coupling fit --law norton-branches``); ``to_dict`` writes a list only where the branches
differ, so a card with one (n, α) round-trips as scalars.

Each law and its tables are a registry entry (:mod:`macro.laws.registry`; one file per law in
:mod:`macro.laws`): a law from outside the package registers its own table and law and is read, checked,
written and scaled in time like these (``card.<table>``; ``card.tables`` holds every law table).

The optional table ``[temperature]`` (:mod:`macro.temperature`) makes the card temperature-dependent::

    [temperature]
    reference = 263.15              # K: the rate parameters above hold at this temperature
    law = "arrhenius"               # shift factor a_T = exp(-Q/R (1/T - 1/T_ref)), R = 8.314462618 J/(mol K)
    activation_energy = 7.8e4       # Q, J/mol (law = "arrhenius")
    range = [248.15, 273.15]        # K: the temperatures the fit covered (validity; optional)
    # law = "table": temperatures = [248.15, 263.15, 273.15] (K > 0, strictly increasing),
    #   shift = [0.19, 1.0, 6.9] (> 0); ln a_T linear in 1/T between the points, end segments extended,
    #   read relative to the reference: a_T = s(T)/s(reference)

The law is thermorheologically simple: at temperature T it runs in reduced time dξ = a_T(T) dt, i.e.
every rate of the card is multiplied by a_T — Prony 1/τ_i, Norton A, branch rates a_i — while the
elastic moduli, weights and exponents stay; the strength reads σ_f = σ_0 (rate/(a_T rate_0))^k.  A card
without [temperature] is temperature-independent as before, and a run that is given a temperature with
such a card is refused (naming the card) rather than silently run at the card's unknown temperature.

The fit's own tables are typed too (:data:`EXTRA_TABLES`), and kept in ``MaterialCard.extra`` and
written back out, so a card survives load/save and its provenance reaches the macro outputs:

* ``[validity]`` (the ranges the macro runs are checked against): only the known ranges, each
  ``[low, high]`` of two finite numbers >= 0 with low <= high (``time_s``, ``stress_Pa``, ``strain``,
  ``strain_rate_per_s``, ``creep_stress_Pa``, ``relaxation_strain``, ``relaxation_times_s``,
  ``branch_rates_per_s``), and ``confined_tests`` (true/false). A range written as a string
  (``time_s = "12 s"``) or with a word in it is refused, never read character by character;
* ``[provenance]``: ``time_scale`` > 0, ``seeds``, ``n_experiments``, ``temperature_K`` typed, any other
  key free-form; ``[uncertainty]``, ``[fit_error]``, ``[holdout]``, ``[temperature_fit]``: the fit's
  report, free-form values with the keys the tools read typed; ``[notes]``: free-form.

Any other top-level table is carried along free-form (its values anything TOML holds), unless its
name is close to a typed table's: a misspelt ``[validty]`` would leave the card without its range, so
it is refused with a "did you mean".  Validation stops at the first problem with one line that names the table, the key, the
value and what was expected (``CardError``).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from icebond.common import atomic
from icebond.common.schema import (
    Table,
    boolean,
    check_table,
    integer,
    list_of,
    number,
    read_json,
    read_toml,
    string,
    toml_value,
    value_range,
)

from . import temperature as _temperature
from .laws import TABLES, card_law, law_names
from .laws.norton import NortonParams
from .laws.norton_branches import BranchesParams, compact_per_branch, per_branch
from .laws.prony import PronyParams
from .laws.registry import CardError, fail, finite_positive
from .laws.registry import number as _number
from .laws.registry import numbers as _numbers
from .laws.registry import take as _take
from .temperature import TemperatureParams


def _law_tables() -> tuple[str, ...]:
    return ("elastic", *TABLES, "strength", "temperature")


MAX_MODULUS = 1.0e13  # Pa: stiffer than any solid (diamond 1.2e12 Pa)


_RANGE_KEYS = {
    "time_s": "s",
    "stress_Pa": "Pa",
    "strain": "",
    "strain_rate_per_s": "1/s",
    "creep_stress_Pa": "Pa",
    "relaxation_strain": "",
    "relaxation_times_s": "s",
    "branch_rates_per_s": "1/s",
}
_REPORT_VALUE = toml_value()
EXTRA_TABLES = {
    "validity": Table({**{k: value_range(unit=u) for k, u in _RANGE_KEYS.items()}, "confined_tests": boolean()}),
    "provenance": Table(
        {
            "time_scale": number(minimum=0.0, open_min=True),
            "seeds": list_of(integer(minimum=0), what="seeds (integers >= 0)", nonempty=False),
            "n_experiments": integer(minimum=0),
            "temperature_K": number(minimum=0.0, open_min=True, unit="K"),
            **{
                k: string()
                for k in (
                    "case",
                    "case_sha256",
                    "icebond_version",
                    "fit_icebond_version",
                    "date",
                    "experiments_folder",
                    "experiments_sha256",
                    "method",
                    "time_scale_note",
                )
            },
        },
        rest=_REPORT_VALUE,
    ),
    "holdout": Table(
        {
            "experiments": list_of(string(), what="experiment names", nonempty=False),
            "target_rms": number(minimum=0.0),
            "max_rms": number(minimum=0.0),
            "within_target": boolean(),
        },
        rest=_REPORT_VALUE,
    ),
    "fit_error": Table({"metric": string(), "max": number(minimum=0.0)}, rest=_REPORT_VALUE),
    "uncertainty": Table({"method": string()}, rest=_REPORT_VALUE),
    "temperature_fit": Table(rest=_REPORT_VALUE),
    "notes": Table(rest=_REPORT_VALUE),
}
_FREE_TABLE = Table(rest=_REPORT_VALUE)  # any other table: carried along, free-form


@dataclass(frozen=True)
class ElasticParams:
    youngs_modulus: float
    poisson: float

    @property
    def shear_modulus(self) -> float:
        return self.youngs_modulus / (2.0 * (1.0 + self.poisson))

    @property
    def bulk_modulus(self) -> float:
        return self.youngs_modulus / (3.0 * (1.0 - 2.0 * self.poisson))


@dataclass(frozen=True)
class StrengthParams:
    sigma_0: float
    rate_0: float
    k: float

    def strength(self, rate):
        """Uniaxial strength at equivalent strain rate ``rate`` (scalar or array, 1/s)."""

        return self.sigma_0 * (np.asarray(rate, dtype=float) / self.rate_0) ** self.k


@dataclass(frozen=True)
class MaterialCard:
    law: str
    elastic: ElasticParams
    tables: dict[str, Any] = field(default_factory=dict)  # the law's parameter tables by name (laws.TABLES)
    strength: StrengthParams | None = None
    extra: dict[str, Any] = field(default_factory=dict)
    source: str = field(default="card", compare=False)
    temperature: TemperatureParams | None = None

    def __post_init__(self):
        _validate(self)

    @property
    def prony(self) -> PronyParams | None:
        return self.tables.get("prony")

    @property
    def norton(self) -> NortonParams | None:
        return self.tables.get("norton")

    @property
    def branches(self) -> BranchesParams | None:
        return self.tables.get("branches")

    def __getattr__(self, name):
        # a plug-in law's table by its name (card.<table>), None when this card's law does not use it
        tables = self.__dict__.get("tables")
        if tables is not None and name in TABLES:
            return tables.get(name)
        raise AttributeError(f"{type(self).__name__!r} object has no attribute {name!r}")

    # -- conversions -------------------------------------------------------------------------------
    @classmethod
    def from_dict(cls, data: dict, source: str = "card") -> "MaterialCard":
        if not isinstance(data, dict):
            raise CardError(f"{source}: expected a table of keys, got {type(data).__name__}")
        law = data.get("law")
        if law is None:
            raise CardError(f"{source}: key 'law' is missing; expected one of {', '.join(law_names())}")
        if not isinstance(law, str) or law not in law_names():
            raise CardError(f"{source}: law = {law!r}: expected one of {', '.join(law_names())}")
        law_tables = _law_tables()
        for key, value in data.items():
            if key != "law" and key not in law_tables and not isinstance(value, dict):
                raise CardError(
                    f"{source}: top-level key {key!r} = {value!r}: expected only 'law' and "
                    "tables (extra information belongs in a table such as [provenance])"
                )
        for table in law_tables:
            if table in data and not isinstance(data[table], dict):
                raise CardError(f"{source}: {table} = {data[table]!r}: expected a table [{table}]")
        used = card_law(law).tables
        for table in TABLES:
            if table in data and table not in used:
                raise CardError(
                    f"{source}: table [{table}] is given but law = {law!r} does not use it "
                    f"(remove it or choose a law that includes {table})"
                )
            if table in used and table not in data:
                raise CardError(f"{source}: table [{table}] is missing; law = {law!r} needs it")
        if "elastic" not in data:
            raise CardError(f"{source}: table [elastic] is missing (youngs_modulus, poisson)")

        el = _take(data["elastic"], "elastic", source, required=("youngs_modulus", "poisson"))
        elastic = ElasticParams(_number(el, "elastic.youngs_modulus", source), _number(el, "elastic.poisson", source))
        tables = {name: t.read(data[name], source) for name, t in TABLES.items() if name in data}
        strength = None
        if "strength" in data:
            st = _take(data["strength"], "strength", source, required=("sigma_0", "rate_0", "k"))
            strength = StrengthParams(
                _number(st, "strength.sigma_0", source),
                _number(st, "strength.rate_0", source),
                _number(st, "strength.k", source),
            )
        temperature = _parse_temperature(data["temperature"], source) if "temperature" in data else None
        extra = {k: v for k, v in data.items() if k != "law" and k not in law_tables}
        return cls(law, elastic, tables, strength, extra, source, temperature)

    @staticmethod
    def typed_extra(extra: dict, source: str) -> dict:
        """The fit's tables checked against :data:`EXTRA_TABLES` (converted: ranges as lists of floats)."""
        out = {}
        for key, value in extra.items():
            if key == "law" or key in _law_tables():
                raise CardError(
                    f"{source}: extra entry {key!r}: expected a table whose name is not one of the law's tables"
                )
            if key not in EXTRA_TABLES:
                import difflib

                near = difflib.get_close_matches(key, [*EXTRA_TABLES, *_law_tables()], n=1, cutoff=0.75)
                if near:  # a misspelt [validity] would leave the card without its range: refuse it
                    raise CardError(
                        f"{source}: unknown table [{key}] (did you mean [{near[0]}]?); the typed "
                        f"tables are {', '.join((*_law_tables(), *EXTRA_TABLES))}"
                    )
            out[key] = check_table(value, EXTRA_TABLES.get(key, _FREE_TABLE), key, source, CardError)
        return out

    def to_dict(self) -> dict:
        out: dict[str, Any] = {
            "law": self.law,
            "elastic": {"youngs_modulus": self.elastic.youngs_modulus, "poisson": self.elastic.poisson},
        }
        for name, t in TABLES.items():
            if name in self.tables:
                out[name] = t.write(self.tables[name])
        if self.strength is not None:
            out["strength"] = {"sigma_0": self.strength.sigma_0, "rate_0": self.strength.rate_0, "k": self.strength.k}
        if self.temperature is not None:
            out["temperature"] = _temperature.to_table(self.temperature)
        out.update(self.extra)
        return out

    def write_toml(self, path) -> Path:
        import tomli_w

        return atomic.write_text(Path(path), tomli_w.dumps(self.to_dict()))

    def write_json(self, path) -> Path:
        return atomic.write_json(Path(path), self.to_dict())


def load_card(path) -> MaterialCard:
    """Read a card from ``.toml`` or ``.json`` (chosen by suffix; anything else is read as TOML)."""
    path = Path(path)
    read = read_json if path.suffix.lower() == ".json" else read_toml
    return MaterialCard.from_dict(read(path, "card", CardError), source=str(path))


# -- validation ------------------------------------------------------------------------------------
def _parse_temperature(table: dict, source: str) -> TemperatureParams:
    te = _take(
        table,
        "temperature",
        source,
        required=("reference", "law"),
        optional=("activation_energy", "temperatures", "shift", "range"),
    )
    if not isinstance(te["law"], str):
        raise CardError(f"{source}: temperature.law = {te['law']!r}: expected one of {', '.join(_temperature.LAWS)}")
    needs = {"arrhenius": ("activation_energy",), "table": ("temperatures", "shift")}.get(te["law"], ())
    for key in needs:
        if key not in te:
            raise CardError(f"{source}: key temperature.{key} is missing; law = {te['law']!r} needs it")
    rng = _numbers(te, "temperature.range", source) if "range" in te else None
    return TemperatureParams(
        _number(te, "temperature.reference", source),
        te["law"],
        _number(te, "temperature.activation_energy", source) if "activation_energy" in te else None,
        _numbers(te, "temperature.temperatures", source) if "temperatures" in te else None,
        _numbers(te, "temperature.shift", source) if "shift" in te else None,
        rng,
    )


def _fail(card: MaterialCard, dotted: str, value, expected: str):
    fail(card.source, dotted, value, expected)


def _validate(card: MaterialCard) -> None:
    names = law_names()
    if card.law not in names:
        _fail(card, "law", card.law, "one of " + ", ".join(names))
    e = card.elastic
    finite_positive(card.source, "elastic.youngs_modulus", e.youngs_modulus)
    if e.youngs_modulus > MAX_MODULUS:
        _fail(
            card,
            "elastic.youngs_modulus",
            e.youngs_modulus,
            f"a modulus <= {MAX_MODULUS:g} Pa (diamond's is 1.2e12 Pa: a larger one is a unit slip)",
        )
    if not (-1.0 < e.poisson < 0.5):
        _fail(card, "elastic.poisson", e.poisson, "a Poisson ratio with -1 < nu < 0.5")
    unknown = [name for name in card.tables if name not in TABLES]
    if unknown:
        raise CardError(f"{card.source}: tables {unknown}: expected registered law tables ({', '.join(TABLES)})")
    used = card_law(card.law).tables
    for name, t in TABLES.items():
        present = card.tables.get(name) is not None
        if present and name not in used:
            raise CardError(f"{card.source}: [{name}] is given but law = {card.law!r} does not use it")
        if not present and name in used:
            raise CardError(f"{card.source}: [{name}] is missing; law = {card.law!r} needs it")
        if present:
            if not isinstance(card.tables[name], t.params):
                raise CardError(f"{card.source}: [{name}] = {card.tables[name]!r}: expected a {t.params.__name__}")
            t.check(card.tables[name], card.source)
    if card.strength is not None:
        finite_positive(card.source, "strength.sigma_0", card.strength.sigma_0)
        finite_positive(card.source, "strength.rate_0", card.strength.rate_0)
        finite_positive(card.source, "strength.k", card.strength.k, strict=False)
    if card.temperature is not None:
        bad = _temperature.problems(card.temperature)
        if bad is not None:
            _fail(card, *bad)
    # checked, and stored as checked (a range given as a tuple or with ints reads back as the card writes it)
    object.__setattr__(card, "extra", MaterialCard.typed_extra(card.extra, card.source))


def __getattr__(name):
    # The 1D integrator lives in macro.uniaxial (which knows cards only by their attributes and imports
    # nothing of this module); its two names stay importable from here for the callers that import them
    # with the card, loaded on first use so that the card API does not load numba.
    if name == "LAWS":  # the registered law names (plug-ins included), as a tuple
        return law_names()
    if name in ("UniaxialResponse", "uniaxial_response"):
        from . import uniaxial

        return getattr(uniaxial, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


# UniaxialResponse and uniaxial_response come from macro.uniaxial through __getattr__ above
__all__ = [
    "BranchesParams",
    "CardError",
    "ElasticParams",
    "MaterialCard",
    "NortonParams",
    "PronyParams",
    "StrengthParams",
    "TemperatureParams",
    "UniaxialResponse",  # noqa: F822 (module __getattr__)
    "load_card",
    "uniaxial_response",  # noqa: F822 (module __getattr__)
    "LAWS",  # noqa: F822 (module __getattr__)
    "compact_per_branch",
    "per_branch",
]
