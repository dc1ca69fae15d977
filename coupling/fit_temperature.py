"""A temperature-dependent card from experiment sets at several temperatures: time–temperature
superposition (a thermorheologically simple material: at temperature T every rate of the card is
multiplied by one shift factor a_T, i.e. the law runs in reduced time ξ = a_T t).

    result = fit_temperatures("runs/expT")     # DIR/temperatures.json and every DIR/T<K>K/ it lists
    write_card(result, "card.toml")              # the card with [temperature] and [temperature_fit]
    coupling.report_temperature.plot_temperature_fit(result, "card_report")

1. **Base card**: today's fit (:func:`coupling.fit.fit_experiments`) on the set at the temperature T_b
   nearest the case's bond reference temperature; T_b is the card's [temperature] reference.
2. **Shift factors**: for every other temperature T_i, ln a_i minimises the mean over its experiments
   of the relative RMS error (:func:`coupling.validation.experiment_error`) of the base card with every
   rate multiplied by a_i (:func:`coupling.timescale.shift_rates`): a grid of ln a, then bounded Brent.
3. **Temperature law**: ``arrhenius`` (ln a = -Q/R (1/T - 1/T_b), Q by least squares on the ln a_i)
   unless its worst per-temperature mean RMS exceeds that of the fitted shifts themselves by more than
   :data:`ARRHENIUS_TOLERANCE`; then ``table`` (the shifts, ln a linear in 1/T between them).
4. **Hold-out**: the middle temperature is predicted by a second card built the same way from the other
   temperatures only (Arrhenius through them when two remain).

Equations, the rule's threshold and the physics behind the comparison with the bond's own creep factor:
``coupling/README.md`` ("Temperature").
"""
from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy.optimize import minimize_scalar

from icebond.macro.card import MaterialCard

from .data import Experiment, FitError, load_experiments
from .fit import FitResult, fit_experiments
from .fit_common import PREDICTION_SUBSTEPS, plain
from .law import BRANCHES, PathResponse
from .temperature_set import TemperatureSet, load_temperature_set
from .timescale import shift_rates
from .validation import HOLDOUT_TARGET, experiment_error, predict

R_GAS = 8.314462618          # J/(mol K): the value the card's [temperature] law states
# Arrhenius is kept while it costs at most one percentage point of relative RMS at every temperature
# over the best shift there: a tenth of the hold-out target, and below the seed-to-seed scatter of the
# micro curves (0.6-6 % RMS at the interior rate, README), so a smaller difference is not resolved
ARRHENIUS_TOLERANCE = 0.01
SHIFT_GRID_STEP = math.log(10.0) / 2     # the coarse search: half a decade in a
SHIFT_SEARCH_DECADES = 3.0               # either side of the start, widened while the best is at an edge
SHIFT_MAX_DECADES = 6.0                  # ... up to this: ice's shifts over tens of K are below 1e3
SHIFT_XTOL = 1e-3                        # in ln a: 0.1 % in a


@dataclass
class ShiftFit:
    """The shift factor of one temperature relative to the base card's, and the errors it leaves."""
    temperature: float
    ln_a: float
    errors: dict[str, float]          # experiment -> relative RMS with this shift
    evaluations: int = 0
    note: str | None = None           # set when no shift matches (the best lies at the searched range's edge)

    @property
    def a(self) -> float:
        return math.exp(self.ln_a)

    @property
    def mean_rms(self) -> float:
        return float(np.mean(list(self.errors.values())))


def shift_errors(card: MaterialCard, experiments: list[Experiment], ln_a: float,
                 substeps: int = PREDICTION_SUBSTEPS) -> dict[str, float]:
    """Relative RMS error of every experiment against the card with its rates x exp(ln_a)."""
    c = shift_rates(card, math.exp(ln_a))
    return {e.name: experiment_error(e, predict(c, e, substeps=substeps)) for e in experiments}


def fit_shift(card: MaterialCard, experiments: list[Experiment], temperature: float,
              start: float = 0.0) -> ShiftFit:
    """ln a minimising the mean relative RMS of ``experiments`` against the shifted ``card``.

    A grid of half a decade in a over ``start`` ± 3 decades (widened while the best point sits at an
    edge, up to 6 decades) finds the basin (the error is flat far from it), then bounded Brent within
    one grid step either side to 1e-3 in ln a. The grid integrates with one dashpot sub-step per sample
    (5x cheaper; it changes the errors by ~1e-3 of themselves, far less than between grid points), Brent
    and the reported errors with the predictions' PREDICTION_SUBSTEPS."""
    seen: dict[tuple, float] = {}

    def cost(x: float, substeps: int = PREDICTION_SUBSTEPS) -> float:
        if (x, substeps) not in seen:
            seen[x, substeps] = float(np.mean(list(shift_errors(card, experiments, x, substeps).values())))
        return seen[x, substeps]

    half = round(SHIFT_SEARCH_DECADES * math.log(10.0) / SHIFT_GRID_STEP)
    lo, hi = -half, half
    while True:
        best = min(range(lo, hi + 1), key=lambda k: cost(start + k * SHIFT_GRID_STEP, 1))
        if lo < best < hi or max(-lo, hi) >= 2 * half:
            break
        if best == lo:
            lo -= half
        else:
            hi += half
    x0 = start + best * SHIFT_GRID_STEP
    if not lo < best < hi:
        # the error still falls towards the edge: no shift makes the base card match this temperature
        # (superposition fails there); reported, and the hold-out shows what it costs
        note = (f"the best shift lies at the edge of the searched range (a = {math.exp(x0):.3g}): no shift "
                "factor makes the base card match these experiments (not thermorheologically simple)")
        return ShiftFit(temperature, x0, shift_errors(card, experiments, x0), len(seen), note)
    res = minimize_scalar(cost, bounds=(x0 - SHIFT_GRID_STEP, x0 + SHIFT_GRID_STEP), method="bounded",
                          options={"xatol": SHIFT_XTOL})
    x = float(res.x) if cost(float(res.x)) <= cost(x0) else x0
    return ShiftFit(temperature, x, shift_errors(card, experiments, x), len(seen))


def arrhenius_energy(temperatures, ln_a, reference: float) -> float:
    """Q (J/mol) of ln a = -Q/R (1/T - 1/T_ref) by least squares through ln a(T_ref) = 0."""
    x = 1.0 / np.asarray(temperatures, dtype=float) - 1.0 / reference
    y = np.asarray(ln_a, dtype=float)
    return float(-R_GAS * np.dot(x, y) / np.dot(x, x))


def arrhenius_ln_a(temperature, activation_energy: float, reference: float):
    return -activation_energy / R_GAS * (1.0 / np.asarray(temperature, dtype=float) - 1.0 / reference)


def table_ln_a(temperature, temperatures, ln_a):
    """ln a linear in 1/T between the table's points (end segments extended), as the card reads it."""
    x = -1.0 / np.asarray(temperatures, dtype=float)
    y = np.asarray(ln_a, dtype=float)
    xq = -1.0 / np.asarray(temperature, dtype=float)
    i = np.clip(np.searchsorted(x, xq, side="right") - 1, 0, x.size - 2)
    return y[i] + (xq - x[i]) * (y[i + 1] - y[i]) / (x[i + 1] - x[i])


@dataclass
class TemperatureLaw:
    """ln a(T) of the card: the law, its numbers, and why it was chosen."""
    law: str                         # arrhenius | table
    reference: float
    temperatures: list[float]
    ln_a_fitted: list[float]         # the shift fits (0 at the reference)
    activation_energy: float         # the least-squares Q (reported for both laws)
    reason: str
    rms_arrhenius: list[float] = field(default_factory=list)   # mean RMS per temperature under Arrhenius
    rms_fitted: list[float] = field(default_factory=list)      # ... under the fitted shift

    def ln_a(self, temperature):
        if self.law == "arrhenius":
            return arrhenius_ln_a(temperature, self.activation_energy, self.reference)
        return table_ln_a(temperature, self.temperatures, self.ln_a_fitted)

    def table(self) -> dict:
        """The card's [temperature] table (the keys the macro level reads)."""
        out: dict = {"reference": self.reference, "law": self.law}
        if self.law == "arrhenius":
            out["activation_energy"] = self.activation_energy
        else:
            out["temperatures"] = list(self.temperatures)
            out["shift"] = [math.exp(v) for v in self.ln_a_fitted]
        out["range"] = [min(self.temperatures), max(self.temperatures)]
        return out


def choose_law(card: MaterialCard, data: dict[float, list[Experiment]], shifts: dict[float, ShiftFit],
               reference: float) -> TemperatureLaw:
    """Arrhenius through the fitted shifts, or the table of them (the rule: module docstring)."""
    temps = sorted(shifts)
    ln_a = [shifts[T].ln_a for T in temps]
    others = [T for T in temps if T != reference]
    Q = arrhenius_energy(others, [shifts[T].ln_a for T in others], reference)
    fitted = [shifts[T].mean_rms for T in temps]
    if len(others) == 1:   # two temperatures: the line through them is the table (between and outside)
        return TemperatureLaw("arrhenius", reference, temps, ln_a, Q, "two temperatures: Arrhenius through "
                              "both is their table", fitted, fitted)
    arr = [shifts[T].mean_rms if T == reference else
           float(np.mean(list(shift_errors(card, data[T], float(arrhenius_ln_a(T, Q, reference))).values())))
           for T in temps]
    excess = max(a - f for a, f in zip(arr, fitted))
    if not Q >= 0:
        law, reason = "table", (f"the least-squares activation energy Q = {Q:.4g} J/mol is negative (rates "
                                "fall as it warms): no Arrhenius law")
    elif excess <= ARRHENIUS_TOLERANCE:
        law, reason = "arrhenius", (f"Arrhenius' worst per-temperature mean RMS exceeds the fitted shifts' by "
                                    f"{excess:.4g} <= {ARRHENIUS_TOLERANCE}")
    else:
        law, reason = "table", (f"Arrhenius' worst per-temperature mean RMS exceeds the fitted shifts' by "
                                f"{excess:.4g} > {ARRHENIUS_TOLERANCE}: the shifts do not follow one "
                                "activation energy")
    return TemperatureLaw(law, reference, temps, ln_a, Q, reason, arr, fitted)


def fit_shifts(card: MaterialCard, data: dict[float, list[Experiment]], reference: float) -> dict[float, ShiftFit]:
    """The shift of every temperature against ``card`` (fitted at ``reference``, where ln a = 0),
    nearest temperatures first, each search started on the Arrhenius line of those already found."""
    shifts = {reference: ShiftFit(reference, 0.0, shift_errors(card, data[reference], 0.0))}
    for T in sorted((T for T in data if T != reference), key=lambda T: (abs(T - reference), T)):
        known = [t for t in shifts if t != reference]
        start = 0.0
        if known:
            Q = arrhenius_energy(known, [shifts[t].ln_a for t in known], reference)
            start = float(arrhenius_ln_a(T, Q, reference))
        shifts[T] = fit_shift(card, data[T], T, start)
    return shifts


@dataclass
class TemperatureFitResult:
    """The temperature-dependent card and everything its report needs."""
    card: MaterialCard                        # the base card with [temperature] and [temperature_fit]
    base: FitResult                           # today's fit at the reference temperature
    temperature_set: TemperatureSet
    law: TemperatureLaw
    shifts: dict[float, ShiftFit]
    card_errors: dict[float, dict[str, float]]   # per temperature: experiment -> RMS under the card's law
    holdout: dict
    holdout_experiments: list[Experiment]
    holdout_predictions: dict[str, PathResponse]
    bond_creep_factors: list                 # A(T)/A(T_bond_ref) of the micro bond, or None
    table: dict                              # [temperature_fit]

    @property
    def reference(self) -> float:
        return self.law.reference


def fit_temperatures(folder, law: str = BRANCHES, **fit_kw) -> TemperatureFitResult:
    """Fit the temperature-dependent card to DIR (see the module docstring); ``law`` and ``fit_kw``
    go to :func:`coupling.fit.fit_experiments` for every base card."""
    ts = load_temperature_set(folder)
    temps = ts.temperatures
    data = {T: load_experiments(f).experiments for T, f in zip(temps, ts.folders)}
    ib = ts.nearest(ts.reference)
    Tb = temps[ib]
    base = fit_experiments(ts.folders[ib], law=law, **fit_kw)
    shifts = fit_shifts(base.card, data, Tb)
    tlaw = choose_law(base.card, data, shifts, Tb)
    card_errors = {T: (shifts[T].errors if tlaw.law == "table" or T == Tb else
                       shift_errors(base.card, data[T], float(tlaw.ln_a(T)))) for T in temps}
    hold, h_exps, h_pred = _holdout(ts, data, base, shifts, law, fit_kw)
    factors = _bond_creep_factors(ts)
    table = _fit_table(ts, tlaw, shifts, card_errors, factors, hold)
    d = base.card.to_dict()
    d["temperature"] = tlaw.table()
    d["temperature_fit"] = plain(table)
    card = MaterialCard.from_dict(d, source="fit")
    return TemperatureFitResult(card, base, ts, tlaw, shifts, card_errors, hold, h_exps, h_pred, factors, table)


def _holdout(ts: TemperatureSet, data, base: FitResult, shifts, law: str, fit_kw):
    """The middle temperature predicted by a card built from the others alone."""
    temps = ts.temperatures
    im = len(temps) // 2
    Tm = temps[im]
    others = [i for i in range(len(temps)) if i != im]
    ih = ts.nearest(ts.reference, among=others)
    Th = temps[ih]
    rest = {temps[i]: data[temps[i]] for i in others}
    if Th == temps[ts.nearest(ts.reference)]:
        # the main base temperature is not the held-out one: its card and shifts used nothing of Tm
        h_base, h_shifts = base, {T: shifts[T] for T in rest}
    else:
        h_base = fit_experiments(ts.folders[ih], law=law, **fit_kw)
        h_shifts = fit_shifts(h_base.card, rest, Th)
    h_law = choose_law(h_base.card, rest, h_shifts, Th)
    ln_a = float(h_law.ln_a(Tm))
    card = shift_rates(h_base.card, math.exp(ln_a))
    preds = {e.name: predict(card, e) for e in data[Tm]}
    errors = {e.name: experiment_error(e, preds[e.name]) for e in data[Tm]}
    worst = max(errors.values())
    # the main fit's own shift of Tm, on the hold-out card's reference, for comparison
    fitted = shifts[Tm].ln_a - shifts[Th].ln_a
    out = {"temperature_K": Tm, "fitted_from_K": [temps[i] for i in others], "base_temperature_K": Th,
           "law": h_law.law, "activation_energy_J_per_mol": h_law.activation_energy,
           "law_reason": h_law.reason, "shift_predicted": math.exp(ln_a),
           "shift_fitted_same_reference": math.exp(fitted),
           "target_rms": HOLDOUT_TARGET, "max_rms": worst, "mean_rms": float(np.mean(list(errors.values()))),
           "within_target": bool(worst <= HOLDOUT_TARGET), "experiments": errors}
    return out, data[Tm], preds


def _bond_creep_factors(ts: TemperatureSet) -> list:
    """The micro bond's A(T)/A(T_ref) per temperature, from the runs' summary.json
    (``creep_temperature_factor``), else from temperatures.json, else None (synthetic sets)."""
    out = []
    for T, folder, listed in zip(ts.temperatures, ts.folders, ts.creep_factors):
        index = json.loads((folder / "experiments.json").read_text(encoding="utf-8"))
        found = set()
        for e in index.get("experiments", []):
            s = folder / Path(str(e.get("curve", ""))).parent / "summary.json"
            if s.is_file():
                f = json.loads(s.read_text(encoding="utf-8")).get("creep_temperature_factor")
                if isinstance(f, (int, float)):
                    found.add(float(f))
        if len(found) > 1:
            raise FitError(f"{folder}: the runs' creep_temperature_factor differ ({sorted(found)}): expected "
                           f"one temperature, {T:g} K, for every run of the folder")
        out.append(found.pop() if found else (float(listed) if isinstance(listed, (int, float)) else None))
    return out


def _fit_table(ts, tlaw: TemperatureLaw, shifts, card_errors, factors, hold) -> dict:
    temps = tlaw.temperatures
    Tb = tlaw.reference
    out = {"method": "time-temperature superposition: base card fitted at the temperature nearest the case's "
                     "bond reference; each other temperature's shift factor a (every rate x a) by a 1-D fit "
                     "of ln a; Arrhenius by least squares on ln a, or the table of the shifts",
           "metric": "mean over a temperature's experiments of the relative RMS error (stress / peak, creep "
                     "strain / final strain; coupling.validation.experiment_error)",
           "temperatures_K": temps, "base_temperature_K": Tb, "case_reference_temperature_K": ts.reference,
           "shift_fitted": [shifts[T].a for T in temps],
           "rms_mean_fitted_shift": [shifts[T].mean_rms for T in temps],
           "rms_mean_card": [float(np.mean(list(card_errors[T].values()))) for T in temps],
           "rms_max_card": [max(card_errors[T].values()) for T in temps],
           "law": tlaw.law, "law_reason": tlaw.reason, "arrhenius_tolerance": ARRHENIUS_TOLERANCE,
           "activation_energy_apparent_J_per_mol": tlaw.activation_energy,
           "shift_arrhenius": [float(math.exp(arrhenius_ln_a(T, tlaw.activation_energy, Tb))) for T in temps]}
    if tlaw.rms_arrhenius:
        out["rms_mean_arrhenius"] = tlaw.rms_arrhenius
    notes = [f"{T:g} K: {shifts[T].note}" for T in temps if shifts[T].note]
    if notes:
        out["notes"] = notes
    if all(f is not None for f in factors):
        fb = factors[temps.index(Tb)]
        bond_shift = [f / fb for f in factors]
        others = [T for T in temps if T != Tb]
        out["bond_creep_factor"] = factors
        out["bond_shift"] = bond_shift      # the bond's factor relative to the card's reference
        out["bond_activation_energy_apparent_J_per_mol"] = arrhenius_energy(
            others, [math.log(bond_shift[temps.index(T)]) for T in others], Tb)
        out["bond_comparison"] = ("quasi-static DEM with only the bond creep depending on T is exactly "
                                  "thermorheologically simple with a = the bond's creep factor; inertia and "
                                  "temperature-dependent bond strengths break that")
    out["holdout"] = hold
    return out


__all__ = ["ARRHENIUS_TOLERANCE", "R_GAS", "ShiftFit", "TemperatureFitResult", "TemperatureLaw",
           "arrhenius_energy", "arrhenius_ln_a", "choose_law", "fit_shift", "fit_shifts", "fit_temperatures",
           "shift_errors", "table_ln_a"]
