"""The material card: the interface between the coupling level (which fits it) and the macro level.

A card is a small TOML (or JSON) document in SI units describing one small-strain law::

    law = "prony-norton"            # also "elastic", "prony", "norton", "norton-branches"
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

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from icebond.common.schema import (InputError, Table, boolean, check_table, integer, list_of, number, read_json,
                                   read_toml, string, toml_value, value_range)

from icebond.common import atomic
from . import temperature as _temperature
from .temperature import TemperatureParams

LAWS = ("elastic", "prony", "norton", "prony-norton", "norton-branches")
_USES = {"elastic": set(), "prony": {"prony"}, "norton": {"norton"}, "prony-norton": {"prony", "norton"},
         "norton-branches": {"branches"}}
_OPTIONAL_TABLES = ("prony", "norton", "branches")    # present exactly when the law uses them
_LAW_TABLES = ("elastic", *_OPTIONAL_TABLES, "strength", "temperature")


MAX_MODULUS = 1.0e13   # Pa: stiffer than any solid (diamond 1.2e12 Pa)


class CardError(InputError):
    """A material card is missing a parameter or holds an inconsistent one (message: one line)."""


_RANGE_KEYS = {"time_s": "s", "stress_Pa": "Pa", "strain": "", "strain_rate_per_s": "1/s",
               "creep_stress_Pa": "Pa", "relaxation_strain": "", "relaxation_times_s": "s",
               "branch_rates_per_s": "1/s"}
_REPORT_VALUE = toml_value()
EXTRA_TABLES = {
    "validity": Table({**{k: value_range(unit=u) for k, u in _RANGE_KEYS.items()}, "confined_tests": boolean()}),
    "provenance": Table({"time_scale": number(minimum=0.0, open_min=True),
                         "seeds": list_of(integer(minimum=0), what="seeds (integers >= 0)", nonempty=False),
                         "n_experiments": integer(minimum=0),
                         "temperature_K": number(minimum=0.0, open_min=True, unit="K"),
                         **{k: string() for k in ("case", "case_sha256", "icebond_version", "fit_icebond_version",
                                                  "date", "experiments_folder", "experiments_sha256", "method",
                                                  "time_scale_note")}},
                        rest=_REPORT_VALUE),
    "holdout": Table({"experiments": list_of(string(), what="experiment names", nonempty=False),
                      "target_rms": number(minimum=0.0), "max_rms": number(minimum=0.0),
                      "within_target": boolean()}, rest=_REPORT_VALUE),
    "fit_error": Table({"metric": string(), "max": number(minimum=0.0)}, rest=_REPORT_VALUE),
    "uncertainty": Table({"method": string()}, rest=_REPORT_VALUE),
    "temperature_fit": Table(rest=_REPORT_VALUE),
    "notes": Table(rest=_REPORT_VALUE),
}
_FREE_TABLE = Table(rest=_REPORT_VALUE)   # any other table: carried along, free-form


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
class PronyParams:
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


@dataclass(frozen=True)
class NortonParams:
    A: float                  # Pa^-n s^-1
    n: float                  # stress exponent, > 0
    hardening: float = 0.0    # α in ṗ = A q^n p^(-α), >= 0


@dataclass(frozen=True)
class BranchesParams:
    """Maxwell branches of the ``norton-branches`` law: branch i is a spring E_i = weights[i]·E in
    series with the dashpot ṗ_i = rates[i] |s_i|^n_i p_i^(-α_i) (s_i the branch's elastic strain).
    ``n`` and ``hardening`` are one number for every branch or a tuple with one per weight."""
    weights: tuple[float, ...]
    rates: tuple[float, ...]  # a_i, 1/s
    n: float | tuple[float, ...]                # exponent(s), > 0
    hardening: float | tuple[float, ...] = 0.0  # α >= 0

    @property
    def infinity(self) -> float:
        """E_inf / E = 1 - Σ weights (the equilibrium spring)."""
        return 1.0 - sum(self.weights)

    @property
    def exponents(self) -> tuple[tuple[float, ...], tuple[float, ...]]:
        """(n_i, α_i) of every branch, one entry per weight."""
        m = len(self.weights)
        return per_branch(self.n, m, "branches.n"), per_branch(self.hardening, m, "branches.hardening")


def per_branch(value, m: int, what: str = "value") -> tuple[float, ...]:
    """One float per branch: a number is every branch's, a sequence must have one entry per branch."""
    if isinstance(value, (tuple, list, np.ndarray)):
        out = tuple(float(v) for v in value)
        if len(out) != m:
            raise ValueError(f"{what} has {len(out)} entries for {m} branches")
        return out
    return (float(value),) * m


def compact_per_branch(values):
    """A per-branch sequence as one number when every branch has the same value (old cards round-trip)."""
    if not isinstance(values, (tuple, list, np.ndarray)):
        return float(values)
    v = [float(x) for x in values]
    return v[0] if v and all(x == v[0] for x in v) else v


@dataclass(frozen=True)
class StrengthParams:
    sigma_0: float
    rate_0: float
    k: float

    def strength(self, rate):
        """Uniaxial strength at equivalent strain rate ``rate`` (scalar or array, 1/s)."""
        import numpy as np

        return self.sigma_0 * (np.asarray(rate, dtype=float) / self.rate_0) ** self.k


@dataclass(frozen=True)
class MaterialCard:
    law: str
    elastic: ElasticParams
    prony: PronyParams | None = None
    norton: NortonParams | None = None
    strength: StrengthParams | None = None
    extra: dict[str, Any] = field(default_factory=dict)
    source: str = field(default="card", compare=False)
    branches: BranchesParams | None = None
    temperature: TemperatureParams | None = None

    def __post_init__(self):
        _validate(self)

    # -- conversions -------------------------------------------------------------------------------
    @classmethod
    def from_dict(cls, data: dict, source: str = "card") -> "MaterialCard":
        if not isinstance(data, dict):
            raise CardError(f"{source}: expected a table of keys, got {type(data).__name__}")
        law = data.get("law")
        if law is None:
            raise CardError(f"{source}: key 'law' is missing; expected one of {', '.join(LAWS)}")
        if law not in LAWS:
            raise CardError(f"{source}: law = {law!r}: expected one of {', '.join(LAWS)}")
        for key, value in data.items():
            if key != "law" and key not in _LAW_TABLES and not isinstance(value, dict):
                raise CardError(f"{source}: top-level key {key!r} = {value!r}: expected only 'law' and "
                                "tables (extra information belongs in a table such as [provenance])")
        for table in _LAW_TABLES:
            if table in data and not isinstance(data[table], dict):
                raise CardError(f"{source}: {table} = {data[table]!r}: expected a table [{table}]")
        used = _USES[law]
        for table in _OPTIONAL_TABLES:
            if table in data and table not in used:
                raise CardError(f"{source}: table [{table}] is given but law = {law!r} does not use it "
                                f"(remove it or choose a law that includes {table})")
            if table in used and table not in data:
                raise CardError(f"{source}: table [{table}] is missing; law = {law!r} needs it")
        if "elastic" not in data:
            raise CardError(f"{source}: table [elastic] is missing (youngs_modulus, poisson)")

        el = _take(data["elastic"], "elastic", source, required=("youngs_modulus", "poisson"))
        elastic = ElasticParams(_number(el, "elastic.youngs_modulus", source),
                                _number(el, "elastic.poisson", source))
        prony = None
        if "prony" in data:
            pr = _take(data["prony"], "prony", source, required=("shear_weights", "times"),
                       optional=("bulk_weights", "bulk_times"))
            if ("bulk_weights" in pr) != ("bulk_times" in pr):
                missing = "bulk_times" if "bulk_weights" in pr else "bulk_weights"
                raise CardError(f"{source}: prony.{missing} is missing; bulk_weights and bulk_times "
                                "come together")
            prony = PronyParams(
                _numbers(pr, "prony.shear_weights", source), _numbers(pr, "prony.times", source),
                _numbers(pr, "prony.bulk_weights", source) if "bulk_weights" in pr else None,
                _numbers(pr, "prony.bulk_times", source) if "bulk_times" in pr else None)
        norton = None
        if "norton" in data:
            no = _take(data["norton"], "norton", source, required=("A", "n"), optional=("hardening",))
            norton = NortonParams(_number(no, "norton.A", source), _number(no, "norton.n", source),
                                  _number(no, "norton.hardening", source) if "hardening" in no else 0.0)
        branches = None
        if "branches" in data:
            br = _take(data["branches"], "branches", source, required=("weights", "rates", "n"),
                       optional=("hardening",))
            branches = BranchesParams(
                _numbers(br, "branches.weights", source), _numbers(br, "branches.rates", source),
                _number_or_numbers(br, "branches.n", source),
                _number_or_numbers(br, "branches.hardening", source) if "hardening" in br else 0.0)
        strength = None
        if "strength" in data:
            st = _take(data["strength"], "strength", source, required=("sigma_0", "rate_0", "k"))
            strength = StrengthParams(_number(st, "strength.sigma_0", source),
                                      _number(st, "strength.rate_0", source),
                                      _number(st, "strength.k", source))
        temperature = _parse_temperature(data["temperature"], source) if "temperature" in data else None
        extra = {k: v for k, v in data.items() if k != "law" and k not in _LAW_TABLES}
        return cls(law, elastic, prony, norton, strength, extra, source, branches, temperature)

    @staticmethod
    def typed_extra(extra: dict, source: str) -> dict:
        """The fit's tables checked against :data:`EXTRA_TABLES` (converted: ranges as lists of floats)."""
        out = {}
        for key, value in extra.items():
            if key == "law" or key in _LAW_TABLES:
                raise CardError(f"{source}: extra entry {key!r}: expected a table whose name is not one of "
                                "the law's tables")
            if key not in EXTRA_TABLES:
                import difflib

                near = difflib.get_close_matches(key, [*EXTRA_TABLES, *_LAW_TABLES], n=1, cutoff=0.75)
                if near:   # a misspelt [validity] would leave the card without its range: refuse it
                    raise CardError(f"{source}: unknown table [{key}] (did you mean [{near[0]}]?); the typed "
                                    f"tables are {', '.join((*_LAW_TABLES, *EXTRA_TABLES))}")
            out[key] = check_table(value, EXTRA_TABLES.get(key, _FREE_TABLE), key, source, CardError)
        return out

    def to_dict(self) -> dict:
        out: dict[str, Any] = {"law": self.law,
                               "elastic": {"youngs_modulus": self.elastic.youngs_modulus,
                                           "poisson": self.elastic.poisson}}
        if self.prony is not None:
            pr = {"shear_weights": list(self.prony.shear_weights), "times": list(self.prony.times)}
            if self.prony.bulk_weights is not None:
                pr["bulk_weights"] = list(self.prony.bulk_weights)
                pr["bulk_times"] = list(self.prony.bulk_times)
            out["prony"] = pr
        if self.norton is not None:
            out["norton"] = {"A": self.norton.A, "n": self.norton.n}
            if self.norton.hardening != 0.0:  # old cards (no hardening) round-trip unchanged
                out["norton"]["hardening"] = self.norton.hardening
        if self.branches is not None:
            b = self.branches
            out["branches"] = {"weights": list(b.weights), "rates": list(b.rates), "n": compact_per_branch(b.n)}
            if any(a != 0.0 for a in b.exponents[1]):
                out["branches"]["hardening"] = compact_per_branch(b.hardening)
        if self.strength is not None:
            out["strength"] = {"sigma_0": self.strength.sigma_0, "rate_0": self.strength.rate_0,
                               "k": self.strength.k}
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
def _take(table: dict, name: str, source: str, required=(), optional=()) -> dict:
    for key in table:
        if key not in required and key not in optional:
            allowed = ", ".join((*required, *optional))
            raise CardError(f"{source}: unknown key {name}.{key} = {table[key]!r}; expected {allowed}")
    for key in required:
        if key not in table:
            raise CardError(f"{source}: key {name}.{key} is missing")
    return table


def _number(table: dict, dotted: str, source: str) -> float:
    value = table[dotted.split(".")[-1]]
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise CardError(f"{source}: {dotted} = {value!r}: expected a number")
    return float(value)


def _numbers(table: dict, dotted: str, source: str) -> tuple[float, ...]:
    value = table[dotted.split(".")[-1]]
    if not isinstance(value, (list, tuple)) or not value or any(
            isinstance(v, bool) or not isinstance(v, (int, float)) for v in value):
        raise CardError(f"{source}: {dotted} = {value!r}: expected a non-empty list of numbers")
    return tuple(float(v) for v in value)


def _number_or_numbers(table: dict, dotted: str, source: str) -> float | tuple[float, ...]:
    value = table[dotted.split(".")[-1]]
    if isinstance(value, (list, tuple)):
        return _numbers(table, dotted, source)
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise CardError(f"{source}: {dotted} = {value!r}: expected a number or a non-empty list of numbers "
                        "(one per weight)")
    return float(value)


def _parse_temperature(table: dict, source: str) -> TemperatureParams:
    te = _take(table, "temperature", source, required=("reference", "law"),
               optional=("activation_energy", "temperatures", "shift", "range"))
    if not isinstance(te["law"], str):
        raise CardError(f"{source}: temperature.law = {te['law']!r}: expected one of "
                        f"{', '.join(_temperature.LAWS)}")
    needs = {"arrhenius": ("activation_energy",), "table": ("temperatures", "shift")}.get(te["law"], ())
    for key in needs:
        if key not in te:
            raise CardError(f"{source}: key temperature.{key} is missing; law = {te['law']!r} needs it")
    rng = _numbers(te, "temperature.range", source) if "range" in te else None
    return TemperatureParams(
        _number(te, "temperature.reference", source), te["law"],
        _number(te, "temperature.activation_energy", source) if "activation_energy" in te else None,
        _numbers(te, "temperature.temperatures", source) if "temperatures" in te else None,
        _numbers(te, "temperature.shift", source) if "shift" in te else None, rng)


def _fail(card: MaterialCard, dotted: str, value, expected: str):
    raise CardError(f"{card.source}: {dotted} = {value!r}: expected {expected}")


def _finite_positive(card, dotted, value, strict=True):
    if not math.isfinite(value) or (value <= 0 if strict else value < 0):
        _fail(card, dotted, value, "a finite number > 0" if strict else "a finite number >= 0")


def _check_series(card, wname, weights, tname, times, per="relaxation time"):
    if len(weights) != len(times):
        raise CardError(f"{card.source}: {wname} has {len(weights)} entries but {tname} has "
                        f"{len(times)}: expected one {per} per weight")
    for i, g in enumerate(weights):
        if not math.isfinite(g) or g < 0:
            _fail(card, f"{wname}[{i}]", g, "a weight >= 0")
    for i, tau in enumerate(times):
        _finite_positive(card, f"{tname}[{i}]", tau)
    if sum(weights) > 1.0 + 1e-12:
        _fail(card, wname, list(weights),
              f"weights with sum <= 1 (the long-term fraction 1 - sum = {1 - sum(weights):.4g} < 0)")


def _validate(card: MaterialCard) -> None:
    if card.law not in LAWS:
        _fail(card, "law", card.law, "one of " + ", ".join(LAWS))
    e = card.elastic
    _finite_positive(card, "elastic.youngs_modulus", e.youngs_modulus)
    if e.youngs_modulus > MAX_MODULUS:
        _fail(card, "elastic.youngs_modulus", e.youngs_modulus, f"a modulus <= {MAX_MODULUS:g} Pa (diamond's is "
              "1.2e12 Pa: a larger one is a unit slip)")
    if not (-1.0 < e.poisson < 0.5):
        _fail(card, "elastic.poisson", e.poisson, "a Poisson ratio with -1 < nu < 0.5")
    used = _USES[card.law]
    for name in _OPTIONAL_TABLES:
        present = getattr(card, name) is not None
        if present and name not in used:
            raise CardError(f"{card.source}: [{name}] is given but law = {card.law!r} does not use it")
        if not present and name in used:
            raise CardError(f"{card.source}: [{name}] is missing; law = {card.law!r} needs it")
    if card.prony is not None:
        p = card.prony
        _check_series(card, "prony.shear_weights", p.shear_weights, "prony.times", p.times)
        if (p.bulk_weights is None) != (p.bulk_times is None):
            raise CardError(f"{card.source}: prony.bulk_weights and prony.bulk_times come together")
        if p.bulk_weights is not None:
            _check_series(card, "prony.bulk_weights", p.bulk_weights, "prony.bulk_times", p.bulk_times)
    if card.norton is not None:
        _finite_positive(card, "norton.A", card.norton.A)
        if not math.isfinite(card.norton.n) or card.norton.n <= 0.0:
            _fail(card, "norton.n", card.norton.n, "a finite stress exponent n > 0")
        _finite_positive(card, "norton.hardening", card.norton.hardening, strict=False)
    if card.branches is not None:
        b = card.branches
        _check_series(card, "branches.weights", b.weights, "branches.rates", b.rates, per="rate")
        for key in ("n", "hardening"):
            value = getattr(b, key)
            if isinstance(value, tuple) and len(value) != len(b.weights):
                raise CardError(f"{card.source}: branches.{key} has {len(value)} entries but branches.weights "
                                f"has {len(b.weights)}: expected one number, or one per weight")
        ns, alphas = b.exponents
        for i, n in enumerate(ns):
            if not math.isfinite(n) or n <= 0.0:
                _fail(card, "branches.n" + (f"[{i}]" if isinstance(b.n, tuple) else ""), n,
                      "a finite exponent n > 0")
        for i, a in enumerate(alphas):
            _finite_positive(card, "branches.hardening" + (f"[{i}]" if isinstance(b.hardening, tuple) else ""),
                             a, strict=False)
    if card.strength is not None:
        _finite_positive(card, "strength.sigma_0", card.strength.sigma_0)
        _finite_positive(card, "strength.rate_0", card.strength.rate_0)
        _finite_positive(card, "strength.k", card.strength.k, strict=False)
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
    if name in ("UniaxialResponse", "uniaxial_response"):
        from . import uniaxial

        return getattr(uniaxial, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


# UniaxialResponse and uniaxial_response come from macro.uniaxial through __getattr__ above
__all__ = ["BranchesParams", "CardError", "ElasticParams", "MaterialCard", "NortonParams", "PronyParams",  # noqa: F822
           "StrengthParams", "TemperatureParams", "UniaxialResponse", "load_card", "uniaxial_response", "LAWS"]
