"""The card's temperature law: the shift factor a_T of a thermorheologically simple material.

At temperature T every rate of the card runs a_T(T) times faster than at ``reference``, i.e. the law
is integrated in reduced time dξ = a_T(T) dt; moduli, weights and exponents do not change::

    [temperature]
    reference = 263.15            # K: the card's rate parameters hold here
    law = "arrhenius"             # a_T = exp(-Q/R (1/T - 1/T_ref)), R = 8.314462618 J/(mol K)
    activation_energy = 7.8e4     # Q, J/mol
    range = [248.15, 273.15]      # K: the temperatures the fit covered (optional)

or ``law = "table"`` with ``temperatures`` (K, strictly increasing, at least two) and ``shift`` (> 0,
one per temperature): ln a_T is linear in 1/T between the table points and the end segments are
extended outside.  The table is read relative to the reference, a_T(T) = s(T)/s(T_ref), so that
a_T(T_ref) = 1 whether or not the table lists the reference with shift 1 (when it does, the division is
by exactly 1).

This module imports no FE code: the card validates with :func:`problems`, the FE side evaluates
:meth:`TemperatureParams.shift_factor` at its quadrature points.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from icebond.common.constants import GAS_CONSTANT as R_GAS  # J/(mol K)

LAWS = ("arrhenius", "table")


@dataclass(frozen=True)
class TemperatureParams:
    reference: float  # K
    law: str = "arrhenius"
    activation_energy: float | None = None  # J/mol, law "arrhenius"
    temperatures: tuple[float, ...] | None = None  # K, law "table"
    shift: tuple[float, ...] | None = None  # law "table"
    range: tuple[float, float] | None = None  # K, validity of the fit

    def shift_factor(self, T):
        """a_T at temperature(s) T (K, scalar or array); a float for a scalar T."""
        T = np.asarray(T, dtype=float)
        if np.any(~np.isfinite(T) | (T <= 0)):
            bad = T[~np.isfinite(T) | (T <= 0)].ravel()[0]
            raise ValueError(f"temperature {float(bad)!r} K: expected an absolute temperature > 0 in K")
        if self.law == "arrhenius":
            a = np.exp(-self.activation_energy / R_GAS * (1.0 / T - 1.0 / self.reference))
        else:
            a = np.exp(self._log_table(T) - self._log_table(np.float64(self.reference)))
        return float(a) if a.ndim == 0 else a

    def _log_table(self, T):
        # ln s linear in x = -1/T (increasing with T); each point uses the segment on whose left end it
        # lies, so a table point gets its own value exactly; outside, the end segments go on
        x = -1.0 / np.asarray(self.temperatures, dtype=float)
        ls = np.log(np.asarray(self.shift, dtype=float))
        xq = -1.0 / T
        i = np.clip(np.searchsorted(x, xq, side="right") - 1, 0, x.size - 2)
        return ls[i] + (xq - x[i]) * (ls[i + 1] - ls[i]) / (x[i + 1] - x[i])


def problems(t: TemperatureParams):
    """The first inconsistency as (key, value, expectation), or None."""
    if t.law not in LAWS:
        return "temperature.law", t.law, "one of " + ", ".join(LAWS)
    if not (math.isfinite(t.reference) and t.reference > 0):
        return "temperature.reference", t.reference, "an absolute temperature > 0 in K"
    if t.law == "arrhenius":
        if t.activation_energy is None:
            return "temperature.activation_energy", None, "an activation energy Q >= 0 in J/mol (law = 'arrhenius')"
        if not (math.isfinite(t.activation_energy) and t.activation_energy >= 0):
            return "temperature.activation_energy", t.activation_energy, "a finite activation energy >= 0 in J/mol"
        for key in ("temperatures", "shift"):
            if getattr(t, key) is not None:
                return f"temperature.{key}", list(getattr(t, key)), "no table with law = 'arrhenius'"
    else:
        if t.activation_energy is not None:
            return "temperature.activation_energy", t.activation_energy, "no activation energy with law = 'table'"
        if t.temperatures is None or t.shift is None:
            missing = "temperatures" if t.temperatures is None else "shift"
            return f"temperature.{missing}", None, "temperatures and shift, one shift per temperature (law = 'table')"
        if len(t.temperatures) < 2:
            return "temperature.temperatures", list(t.temperatures), "at least two temperatures"
        if len(t.shift) != len(t.temperatures):
            return (
                "temperature.shift",
                list(t.shift),
                f"one shift per temperature ({len(t.temperatures)} temperatures)",
            )
        for i, T in enumerate(t.temperatures):
            if not (math.isfinite(T) and T > 0):
                return f"temperature.temperatures[{i}]", T, "an absolute temperature > 0 in K"
        if any(b <= a for a, b in zip(t.temperatures, t.temperatures[1:])):
            return "temperature.temperatures", list(t.temperatures), "strictly increasing temperatures"
        for i, s in enumerate(t.shift):
            if not (math.isfinite(s) and s > 0):
                return f"temperature.shift[{i}]", s, "a finite shift factor > 0"
    if t.range is not None:
        lo_hi = list(t.range)
        if len(lo_hi) != 2 or not all(math.isfinite(v) and v > 0 for v in lo_hi) or not lo_hi[0] < lo_hi[1]:
            return "temperature.range", lo_hi, "two increasing absolute temperatures [low, high] > 0 in K"
    return None


def to_table(t: TemperatureParams) -> dict:
    """The [temperature] table as the card writes it."""
    out = {"reference": t.reference, "law": t.law}
    if t.law == "arrhenius":
        out["activation_energy"] = t.activation_energy
    else:
        out["temperatures"] = list(t.temperatures)
        out["shift"] = list(t.shift)
    if t.range is not None:
        out["range"] = list(t.range)
    return out


def scale_rates(card, a: float):
    """The card with every rate × a (each law table's own rates, :attr:`macro.laws.CardTable.rates`:
    relaxation times / a, Norton A, branch rates; and the strength's rate_0 × a), everything else kept:
    the law in reduced time ξ = a t.  The one implementation of this scaling (coupling's shift factors
    and its micro-to-real time conversion use it too)."""
    from .laws import TABLES

    tables = {name: TABLES[name].scale_rates(p, a) for name, p in card.tables.items()}
    strength = None if card.strength is None else replace(card.strength, rate_0=card.strength.rate_0 * a)
    return replace(card, tables=tables, strength=strength)


def shifted(card, a: float):
    """The card at one shift factor a, without [temperature] (:func:`scale_rates`).  For the formulas
    that know only a uniform law (the shaft's design check); the FE runs shift the time step instead."""
    return replace(scale_rates(card, a), temperature=None)


__all__ = ["LAWS", "R_GAS", "TemperatureParams", "problems", "scale_rates", "shifted", "to_table"]
