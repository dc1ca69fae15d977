"""A temperature-dependent card from experiment sets at several temperatures: time–temperature
superposition (a thermorheologically simple material: at temperature T every rate of the card is
multiplied by one shift factor a_T, i.e. the law runs in reduced time ξ = a_T t).

    result = fit_temperatures("runs/expT")     # DIR/temperatures.json and every DIR/T<K>K/ it lists
    write_card(result, "card.toml")              # the card with [temperature] and [temperature_fit]
    coupling.report.temperature.plot_temperature_fit(result, "card_report")

The master-curve fit (the reference T_b is the temperature nearest the case's bond reference; a = 1 there):

1. **Initial shifts** from the data alone (:func:`initial_shifts`): the constant-rate curves of
   neighbouring temperatures overlapped in ln(stress at a fixed strain) vs ln(strain rate), the shift
   being the horizontal offset of lines of a common slope; where the rate tests cannot give it, the 1-D
   shift fits against a card fitted at T_b alone; either within :data:`START_MAX_DECADES` of a = 1.
2. **Joint fit** (:func:`master_curve`): ONE card (:func:`coupling.fit.fit_law`) on the pooled
   experiments of all temperatures in reduced time (:func:`coupling.data.in_reduced_time`: times x a_i,
   strain rates / a_i), so that it covers the union of the temperatures' reduced-rate windows; the
   shifts minimise that card's own fit cost, the card refitted at every trial shift (sweeps of 1-D bounded Brent
   over each ln a_i, the others fixed, at most :data:`SHIFT_MOVE_DECADES` from the start; a shift
   left at that limit gets a note) until every shift changes by less than 1 %
   (:data:`SHIFT_CONVERGED`), at most :data:`MAX_ITERATIONS` sweeps.  The card is then the full fit
   (:func:`coupling.fit.fit_experiment_set`, seeds and tables) on the pooled data at the final shifts,
   with no rate/creep hold-out inside it: the held-out temperature (step 4) is this card's test.
3. **Temperature law**: ``arrhenius`` (ln a = -Q/R (1/T - 1/T_b), Q by least squares on the ln a_i)
   unless its worst per-temperature mean RMS exceeds that of the fitted shifts themselves by more than
   :data:`ARRHENIUS_TOLERANCE`; then ``table`` (the shifts, ln a linear in 1/T between them).
4. **Hold-out**: the middle temperature is predicted by a card from steps 1–3 on the other temperatures
   only (Arrhenius through them when two remain).

The micro bond's own creep factor (recorded from the runs) is reported beside the fitted shifts, never
used by the fit.  Equations, thresholds and the physics: ``coupling/README.md`` ("Temperature").
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy.optimize import minimize_scalar

from icebond.macro.card import MaterialCard
from icebond.macro.temperature import R_GAS  # the value the card's [temperature] law states

from ..card_response import BRANCHES, PathResponse
from ..data import Experiment, ExperimentSet, FitError, in_reduced_time, load_experiments
from ..experiments.temperature_set import TemperatureSet, folder_name, load_temperature_set
from ..kinds import RATE
from ..timescale import shift_rates
from ..validation import HOLDOUT_TARGET, experiment_error, predict
from . import FitResult, fit_experiment_set, fit_law
from .common import PREDICTION_SUBSTEPS, plain

# Arrhenius is kept while it costs at most one percentage point of relative RMS at every temperature
# over the best shift there: a tenth of the hold-out target, and below the seed-to-seed scatter of the
# micro curves (0.6-6 % RMS at the interior rate, README), so a smaller difference is not resolved
ARRHENIUS_TOLERANCE = 0.01
SHIFT_GRID_STEP = math.log(10.0) / 2  # the coarse search: half a decade in a
SHIFT_SEARCH_DECADES = 3.0  # either side of the start, widened while the best is at an edge
SHIFT_MAX_DECADES = 6.0  # ... up to this: ice's shifts over tens of K are below 1e3
SHIFT_XTOL = 1e-3  # in ln a: 0.1 % in a
# the alternation stops when no shift moved by more than 1 % (0.01 in ln a): a tenth of the shifts'
# agreement with the bond's factor that the micro model shows (0.4 %) would need ~10x the Brent work,
# and 1 % in a moves a curve by 1 % in time, far less than the hold-out's 10 % target
SHIFT_CONVERGED = 0.01
MAX_ITERATIONS = 4  # sweeps; measured: 2-3 on the synthetic and the micro sets (README)
# the first sweep's bracket: ± 40 % in a around the start (the rate-curve start is within 10-30 % on the
# synthetic and micro sets); re-centred and doubled while the best lies at its edge
START_BRACKET = 0.35
# how far the joint fit may take a shift from its start: a data-driven start 10-30 % off needs far less;
# a best shift still falling beyond a decade means no shift makes the curves coincide (the note), and a
# fixed-step walk out to the old 6 decades cost ~40 Brent searches of pooled card fits (measured 57 s on
# the stiff-middle test set)
SHIFT_MOVE_DECADES = 1.0
# a start is only taken from the rate curves within this of a = 1: ice's shifts over tens of K are below
# 1e3, and an offset beyond is the common-slope lines extrapolated far outside the rate tests (measured
# a = 1e-3 and 2.7e5 on a set whose middle temperature is stiffer: no shift fits there)
START_MAX_DECADES = 3.0
# after the first sweep each shift moves little (the others' change only its neighbourhood): a bracket of
# 10 % in a either side of the last value
REFINE_BRACKET = 0.1
PROFILE_XTOL = 3e-3  # in ln a: 0.3 % in a, a third of SHIFT_CONVERGED
# the rate-curve start: stress levels at these fractions of the largest strain every rate test reaches
# before its peak, each line's offset weighted by its slope squared (a horizontal offset's precision)
START_STRAIN_FRACTIONS = (0.25, 0.5, 0.75, 1.0)
# below this d ln(stress)/d ln(rate) a percent of stress scatter moves ln a by more than 0.2: the rate
# curves are too flat (e.g. peaks at a strength plateau) to give a start
START_MIN_SLOPE = 0.05


@dataclass
class ShiftFit:
    """The shift factor of one temperature relative to the reference, and the errors it leaves."""

    temperature: float
    ln_a: float
    errors: dict[str, float]  # experiment -> relative RMS with this shift
    evaluations: int = 0
    note: str | None = None  # set when no shift matches (the best lies at the searched range's edge)

    @property
    def a(self) -> float:
        return math.exp(self.ln_a)

    @property
    def mean_rms(self) -> float:
        return float(np.mean(list(self.errors.values())))


def shift_errors(
    card: MaterialCard, experiments: list[Experiment], ln_a: float, substeps: int = PREDICTION_SUBSTEPS
) -> dict[str, float]:
    """Relative RMS error of every experiment against the card with its rates x exp(ln_a)."""
    c = shift_rates(card, math.exp(ln_a))
    return {e.name: experiment_error(e, predict(c, e, substeps=substeps)) for e in experiments}


def fit_shift(card: MaterialCard, experiments: list[Experiment], temperature: float, start: float = 0.0) -> ShiftFit:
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
        if lo < best < hi or max(-lo, hi) * SHIFT_GRID_STEP >= SHIFT_MAX_DECADES * math.log(10.0) - 1e-9:
            break
        if best == lo:
            lo -= half
        else:
            hi += half
    x0 = start + best * SHIFT_GRID_STEP
    if not lo < best < hi:
        # the error still falls towards the edge: no shift makes the base card match this temperature
        # (superposition fails there); reported, and the hold-out shows what it costs
        note = (
            f"the best shift lies at the edge of the searched range (a = {math.exp(x0):.3g}): no shift "
            "factor makes the base card match these experiments (not thermorheologically simple)"
        )
        return ShiftFit(temperature, x0, shift_errors(card, experiments, x0), len(seen), note)
    res = minimize_scalar(
        cost, bounds=(x0 - SHIFT_GRID_STEP, x0 + SHIFT_GRID_STEP), method="bounded", options={"xatol": SHIFT_XTOL}
    )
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

    law: str  # arrhenius | table
    reference: float
    temperatures: list[float]
    ln_a_fitted: list[float]  # the shift fits (0 at the reference)
    activation_energy: float  # the least-squares Q (reported for both laws)
    reason: str
    rms_arrhenius: list[float] = field(default_factory=list)  # mean RMS per temperature under Arrhenius
    rms_fitted: list[float] = field(default_factory=list)  # ... under the fitted shift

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


def choose_law(
    card: MaterialCard, data: dict[float, list[Experiment]], shifts: dict[float, ShiftFit], reference: float
) -> TemperatureLaw:
    """Arrhenius through the fitted shifts, or the table of them (the rule: module docstring)."""
    temps = sorted(shifts)
    ln_a = [shifts[T].ln_a for T in temps]
    others = [T for T in temps if T != reference]
    Q = arrhenius_energy(others, [shifts[T].ln_a for T in others], reference)
    fitted = [shifts[T].mean_rms for T in temps]
    if len(others) == 1:  # two temperatures: the line through them is the table (between and outside)
        return TemperatureLaw(
            "arrhenius",
            reference,
            temps,
            ln_a,
            Q,
            "two temperatures: Arrhenius through both is their table",
            fitted,
            fitted,
        )
    arr = [
        shifts[T].mean_rms
        if T == reference
        else float(np.mean(list(shift_errors(card, data[T], float(arrhenius_ln_a(T, Q, reference))).values())))
        for T in temps
    ]
    excess = max(a - f for a, f in zip(arr, fitted))
    if not Q >= 0:
        law, reason = (
            "table",
            (
                f"the least-squares activation energy Q = {Q:.4g} J/mol is negative (rates "
                "fall as it warms): no Arrhenius law"
            ),
        )
    elif excess <= ARRHENIUS_TOLERANCE:
        law, reason = (
            "arrhenius",
            (
                f"Arrhenius' worst per-temperature mean RMS exceeds the fitted shifts' by "
                f"{excess:.4g} <= {ARRHENIUS_TOLERANCE}"
            ),
        )
    else:
        law, reason = (
            "table",
            (
                f"Arrhenius' worst per-temperature mean RMS exceeds the fitted shifts' by "
                f"{excess:.4g} > {ARRHENIUS_TOLERANCE}: the shifts do not follow one "
                "activation energy"
            ),
        )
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


# -- the master curve ----------------------------------------------------------------------------------
def pooled_set(
    sets: dict[float, ExperimentSet], ln_a: dict[float, float], reference: float, folder: Path
) -> ExperimentSet:
    """Every temperature's experiments in reduced time at the reference (names + '_T<K>K'), as one set.
    Case and its digest are the reference temperature's; the set's digest is that of the folders'
    experiments.json digests in temperature order."""
    temps = sorted(sets)
    exps = [
        in_reduced_time(e, math.exp(ln_a[T]), f"{e.name}_{folder_name(T)}") for T in temps for e in sets[T].experiments
    ]
    ref = sets[reference]
    digest = hashlib.sha256("".join(sets[T].sha256 for T in temps).encode()).hexdigest()
    seeds = sorted(set().union(*(sets[T].seeds for T in temps)))
    return ExperimentSet(folder, ref.case, ref.case_sha256, ref.icebond_version, seeds, exps, digest)


def _rate_points(e: Experiment, strain: float) -> float:
    """ln of the stress of a rate test at ``strain`` (within its fitted part)."""
    eps = np.maximum.accumulate(e.part("axial_strain"))  # np.interp needs non-decreasing abscissae
    return math.log(float(np.interp(strain, eps, e.part("axial_stress"))))


def rate_curve_offset(cold: list[Experiment], warm: list[Experiment]) -> float | None:
    """ln a_warm - ln a_cold from two temperatures' unconfined constant-rate tests, no card needed.

    Under superposition the stress at a strain ε of a test at rate ε̇ and shift a is the reference's at
    ε̇ / a: ln σ(ε) vs ln ε̇ of the two temperatures are one curve, offset horizontally by ln a_warm -
    ln a_cold.  At each strain of START_STRAIN_FRACTIONS x the largest one every test reaches before its
    peak, lines of one common slope s (separate intercepts c) give the offset (c_cold - c_warm) / s; the
    offsets are averaged with weights s² (a horizontal offset's precision).  None when the tests cannot
    give it: fewer than two distinct rates, or every slope below START_MIN_SLOPE."""
    tests = [[e for e in g if e.kind == RATE.name and not e.confined] for g in (cold, warm)]
    if not all(tests) or len({math.log(e.level) for g in tests for e in g}) < 2:
        return None
    top = min(float(np.max(e.part("axial_strain"))) for g in tests for e in g)
    num = den = 0.0
    for f in START_STRAIN_FRACTIONS:
        xs = [np.log([e.level for e in g]) for g in tests]
        ys = [np.array([_rate_points(e, f * top) for e in g]) for g in tests]
        sxx = sum(float(np.sum((x - x.mean()) ** 2)) for x in xs)
        if sxx <= 0:
            return None
        slope = sum(float(np.sum((x - x.mean()) * (y - y.mean()))) for x, y in zip(xs, ys)) / sxx
        if slope < START_MIN_SLOPE:
            continue
        c = [float(y.mean() - slope * x.mean()) for x, y in zip(xs, ys)]
        num += slope * (c[0] - c[1])  # s² x the offset (c_cold - c_warm) / s
        den += slope**2
    return num / den if den > 0 else None


def initial_shifts(
    data: dict[float, list[Experiment]], reference: float, law: str, fit_kw: dict
) -> tuple[dict[float, float], str]:
    """The data-driven start of the alternation: (ln a per temperature, how it was found).

    The rate curves of neighbouring temperatures (:func:`rate_curve_offset`), chained from the
    reference; where a pair of neighbours cannot give it, the 1-D shift fits (:func:`fit_shifts`) against
    a card fitted at the reference alone."""
    temps = sorted(data)
    steps = [rate_curve_offset(data[a], data[b]) for a, b in zip(temps, temps[1:])]
    bound = START_MAX_DECADES * math.log(10.0)
    if all(d is not None for d in steps):
        cum = np.concatenate([[0.0], np.cumsum(steps)])
        ln_a = {T: float(v - cum[temps.index(reference)]) for T, v in zip(temps, cum)}
        if max(abs(v) for v in ln_a.values()) <= bound:
            return ln_a, (
                "rate curves: ln(stress at fixed strains) vs ln(strain rate) of neighbouring "
                "temperatures overlapped (common-slope lines)"
            )
        why = f"the rate curves give a shift beyond {START_MAX_DECADES:g} decades"
    else:
        why = "the rate curves of a pair of neighbouring temperatures give no offset"
    card = fit_law(data[reference], law=law, where=f"{reference:g} K", **fit_kw).card()
    shifts = fit_shifts(card, data, reference)
    return (
        {T: float(np.clip(s.ln_a, -bound, bound)) for T, s in shifts.items()},
        f"1-D shift fits against a card fitted at the reference alone, within {START_MAX_DECADES:g} decades ({why})",
    )


@dataclass
class MasterCurve:
    """The joint fit's outcome: the law fitted on the pooled reduced-time data, and the shifts."""

    card: MaterialCard  # the law at the final shifts (no strength or tables)
    ln_a: dict[float, float]  # the final shifts (0 at the reference)
    reference: float
    iterations: int  # sweeps over the shifts
    converged: bool
    initial: dict[float, float]  # ln a of the start
    initial_method: str
    history: list[dict[float, float]]  # ln a after every sweep
    evaluations: dict[float, int]  # pooled card fits spent on each temperature's shift
    at_limit: list[float] = field(default_factory=list)  # shifts that ended SHIFT_MOVE_DECADES from the start

    def note(self, T: float) -> str | None:
        """Why the shift of ``T`` is not a fit, or None."""
        if T not in self.at_limit:
            return None
        return (
            f"the best shift lies at the edge of the searched range (a = {math.exp(self.ln_a[T]):.3g}, "
            f"{SHIFT_MOVE_DECADES:g} decade(s) from the start {math.exp(self.initial[T]):.3g}): no shift "
            "factor makes these experiments coincide with the others' (not thermorheologically simple)"
        )


def master_curve(
    sets: dict[float, ExperimentSet], reference: float, law: str, fit_kw: dict, folder: Path
) -> MasterCurve:
    """The shifts and the one card fitted jointly on the pooled reduced-time data (module docstring).

    Sweeps over the temperatures (nearest the reference first): each ln a_i by bounded Brent on the
    pooled card's own fit cost with the card refitted at every trial (the other shifts fixed), within
    ± START_BRACKET of its start on the first sweep (re-centred and doubled while the best lies at an
    edge, never beyond SHIFT_MOVE_DECADES of the start), ± REFINE_BRACKET later; until no shift changes
    by more than SHIFT_CONVERGED, at most MAX_ITERATIONS sweeps.  Refitting the card at each trial is
    what makes it joint: a card fitted once at given shifts absorbs their error (the curves of each
    temperature pull the card onto themselves where they are alone), so 1-D shift fits against it
    barely move (README).  The fit's own cost, not the output error (the mean experiment_error of
    the refitted card's predictions), was kept on measurement (README): on exact synthetic data the
    output error of the refitted card is flat to 1e-4 over ± 4 % in a and its minimum sits where the
    card's small bias puts it (3.3 % off on the narrow-span set, 0.8 % with the fit's cost), and on the
    quick micro set it moved the shifts by < 3 % and the hold-out from 18.7 to 19.4 %."""
    data = {T: s.experiments for T, s in sets.items()}
    ln_a, method = initial_shifts(data, reference, law, fit_kw)
    start, history = dict(ln_a), []
    evaluations = {T: 0 for T in sets}
    cache: dict = {}  # unit responses: the temperatures not being moved keep theirs
    others = sorted((T for T in sets if T != reference), key=lambda T: (abs(T - reference), T))

    def cost(T: float, x: float) -> float:
        evaluations[T] += 1
        pooled = pooled_set(sets, {**ln_a, T: x}, reference, folder)
        out = fit_law(pooled.experiments, law=law, where=str(folder), cache=cache, **fit_kw).cost
        tag = folder_name(T)
        for k in [k for k in cache if k[0].endswith(tag)]:  # this temperature's curves move on
            del cache[k]
        return out

    reach = SHIFT_MOVE_DECADES * math.log(10.0)
    at_limit: set[float] = set()
    converged, it = False, 0
    while it < MAX_ITERATIONS and not converged:
        it += 1
        before = dict(ln_a)
        for T in others:
            half = START_BRACKET if it == 1 else REFINE_BRACKET
            centre = ln_a[T]
            while True:
                lo, hi = max(centre - half, start[T] - reach), min(centre + half, start[T] + reach)
                res = minimize_scalar(
                    lambda x: cost(T, x), bounds=(lo, hi), method="bounded", options={"xatol": PROFILE_XTOL}
                )
                x = float(res.x)
                edge = lo if x - lo < hi - x else hi
                if abs(x - edge) >= 2 * PROFILE_XTOL or abs(edge - start[T]) >= reach - PROFILE_XTOL:
                    break
                # the cost still falls beyond the bracket: re-centred there and doubled, so that the
                # cap is reached in a few searches rather than walked to in steps of the first bracket
                centre, half = x, 2 * half
            ln_a[T] = x
            if abs(abs(x - start[T]) - reach) < 2 * PROFILE_XTOL:
                at_limit.add(T)
            else:
                at_limit.discard(T)
        history.append(dict(ln_a))
        # one shift alone has no other coordinate to move it again: one sweep is its minimum
        converged = len(others) == 1 or max(abs(ln_a[T] - before[T]) for T in others) < SHIFT_CONVERGED
    card = fit_law(
        pooled_set(sets, ln_a, reference, folder).experiments, law=law, where=str(folder), cache=cache, **fit_kw
    ).card()
    return MasterCurve(
        card, dict(ln_a), reference, it, converged, start, method, history, evaluations, sorted(at_limit)
    )


def rate_window_gaps(sets: dict[float, ExperimentSet], ln_a: dict[float, float]) -> list[str]:
    """A note for every pair of neighbouring temperatures whose reduced-rate windows (their rate tests'
    strain rates / a) do not overlap: no rate of one is a rate of the other in reduced time, so their
    relative shift is set by the creep and relaxation tests and by how the card joins the windows,
    not by curves that must coincide."""
    notes = []
    temps = sorted(sets)
    for lo_T, hi_T in zip(temps, temps[1:]):
        win = [
            np.log10([e.level for e in sets[T].experiments if e.kind == RATE.name]) - ln_a[T] / math.log(10.0)
            for T in (lo_T, hi_T)
        ]
        if not all(w.size for w in win):
            continue
        overlap = min(w.max() for w in win) - max(w.min() for w in win)
        if overlap <= 0:
            spacing = abs(ln_a[hi_T] - ln_a[lo_T]) / math.log(10.0)
            span = min(w.max() - w.min() for w in win)
            notes.append(
                f"{lo_T:g} K and {hi_T:g} K: the reduced-rate windows do not overlap ({-overlap:.2g} "
                f"decades apart: rates over {span:.2g} decades, shifts {spacing:.2g} decades apart): "
                "their relative shift is not determined by rate curves that must coincide; a plan "
                "whose rates span more than the shifts' spacing determines it"
            )
    return notes


def reduced_rate_span(pooled: ExperimentSet) -> list[float]:
    """[slowest, fastest] reduced strain rate (1/s at the reference) of the pooled constant-rate tests."""
    rates = [e.level for e in pooled.experiments if e.kind == RATE.name]
    return [float(min(rates)), float(max(rates))] if rates else []


@dataclass
class TemperatureFitResult:
    """The temperature-dependent card and everything its report needs."""

    card: MaterialCard  # the master-curve card with [temperature] and [temperature_fit]
    base: FitResult  # the full fit on the pooled reduced-time data at the reference
    temperature_set: TemperatureSet
    law: TemperatureLaw
    shifts: dict[float, ShiftFit]  # the final shifts, errors against the card (evaluations: card fits)
    master: MasterCurve
    card_errors: dict[float, dict[str, float]]  # per temperature: experiment -> RMS under the card's law
    holdout: dict
    holdout_experiments: list[Experiment]
    holdout_predictions: dict[str, PathResponse]
    bond_creep_factors: list  # A(T)/A(T_bond_ref) of the micro bond, or None
    table: dict  # [temperature_fit]

    @property
    def reference(self) -> float:
        return self.law.reference


def fit_temperatures(folder, law: str = BRANCHES, **fit_kw) -> TemperatureFitResult:
    """Fit the temperature-dependent card to DIR (see the module docstring); ``law`` and ``fit_kw`` (the
    options of :func:`coupling.fit.fit_experiments` but ``holdout``) go to every card fit."""
    if "holdout" in fit_kw:
        raise FitError(
            f"holdout = {fit_kw['holdout']!r}: the temperature fit holds out the middle temperature "
            "and no experiment within its pooled fit (expected no holdout option)"
        )
    ts = load_temperature_set(folder)
    temps = ts.temperatures
    sets = {T: load_experiments(f) for T, f in zip(temps, ts.folders)}
    data = {T: s.experiments for T, s in sets.items()}
    Tb = temps[ts.nearest(ts.reference)]
    master = master_curve(sets, Tb, law, fit_kw, ts.folder)
    pooled = pooled_set(sets, master.ln_a, Tb, ts.folder)
    base = fit_experiment_set(pooled, [], law=law, **fit_kw)
    shifts = {
        T: ShiftFit(T, x, shift_errors(base.card, data[T], x), master.evaluations[T], master.note(T))
        for T, x in master.ln_a.items()
    }
    tlaw = choose_law(base.card, data, shifts, Tb)
    card_errors = {
        T: (
            shifts[T].errors
            if tlaw.law == "table" or T == Tb
            else shift_errors(base.card, data[T], float(tlaw.ln_a(T)))
        )
        for T in temps
    }
    hold, h_exps, h_pred = _holdout(ts, sets, shifts, law, fit_kw)
    factors = _bond_creep_factors(ts)
    table = _fit_table(
        ts,
        tlaw,
        shifts,
        master,
        reduced_rate_span(pooled),
        rate_window_gaps(sets, master.ln_a),
        card_errors,
        factors,
        hold,
    )
    d = base.card.to_dict()
    d["holdout"] = {
        "experiments": [],
        "target_rms": HOLDOUT_TARGET,
        "notes": [
            "no experiment held out within the pooled master-curve fit: its test is the "
            "held-out temperature, [temperature_fit.holdout]"
        ],
    }
    d["temperature"] = tlaw.table()
    d["temperature_fit"] = plain(table)
    card = MaterialCard.from_dict(d, source="fit")
    return TemperatureFitResult(card, base, ts, tlaw, shifts, master, card_errors, hold, h_exps, h_pred, factors, table)


def _holdout(ts: TemperatureSet, sets, shifts, law: str, fit_kw):
    """The middle temperature predicted by a master-curve card built from the others alone."""
    temps = ts.temperatures
    im = len(temps) // 2
    Tm = temps[im]
    others = [i for i in range(len(temps)) if i != im]
    Th = temps[ts.nearest(ts.reference, among=others)]
    rest = {temps[i]: sets[temps[i]] for i in others}
    h = master_curve(rest, Th, law, fit_kw, ts.folder)
    h_shifts = {
        T: ShiftFit(T, x, shift_errors(h.card, rest[T].experiments, x), h.evaluations[T]) for T, x in h.ln_a.items()
    }
    h_law = choose_law(h.card, {T: s.experiments for T, s in rest.items()}, h_shifts, Th)
    ln_a = float(h_law.ln_a(Tm))
    card = shift_rates(h.card, math.exp(ln_a))
    exps = sets[Tm].experiments
    preds = {e.name: predict(card, e) for e in exps}
    errors = {e.name: experiment_error(e, preds[e.name]) for e in exps}
    worst = max(errors.values())
    # the main fit's own shift of Tm, on the hold-out card's reference, for comparison
    fitted = shifts[Tm].ln_a - shifts[Th].ln_a
    out = {
        "temperature_K": Tm,
        "fitted_from_K": [temps[i] for i in others],
        "base_temperature_K": Th,
        "iterations": h.iterations,
        "converged": h.converged,
        "law": h_law.law,
        "activation_energy_J_per_mol": h_law.activation_energy,
        "law_reason": h_law.reason,
        "shift_predicted": math.exp(ln_a),
        "shift_fitted_same_reference": math.exp(fitted),
        "target_rms": HOLDOUT_TARGET,
        "max_rms": worst,
        "mean_rms": float(np.mean(list(errors.values()))),
        "within_target": bool(worst <= HOLDOUT_TARGET),
        "experiments": errors,
    }
    gaps = rate_window_gaps(rest, h.ln_a)
    if gaps:
        out["notes"] = gaps
    return out, exps, preds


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
            raise FitError(
                f"{folder}: the runs' creep_temperature_factor differ ({sorted(found)}): expected "
                f"one temperature, {T:g} K, for every run of the folder"
            )
        out.append(found.pop() if found else (float(listed) if isinstance(listed, (int, float)) else None))
    return out


def _fit_table(ts, tlaw: TemperatureLaw, shifts, master: MasterCurve, span, gaps, card_errors, factors, hold) -> dict:
    temps = tlaw.temperatures
    Tb = tlaw.reference
    out = {
        "method": "master-curve",
        "method_description": "time-temperature superposition: one card fitted on the pooled experiments of "
        "all temperatures in reduced time (times x a, strain rates / a), refitted at "
        "every trial shift; the shifts minimise its fit cost (1-D Brent sweeps from "
        "shifts estimated from the data); Arrhenius by least squares on ln a, or the "
        "table of the shifts",
        "metric": "mean over a temperature's experiments of the relative RMS error (stress / peak, creep "
        "strain / final strain; coupling.validation.experiment_error)",
        "temperatures_K": temps,
        "base_temperature_K": Tb,
        "case_reference_temperature_K": ts.reference,
        "iterations": master.iterations,
        "converged": master.converged,
        "max_iterations": MAX_ITERATIONS,
        "shift_tolerance_ln": SHIFT_CONVERGED,
        "shift_initial": [math.exp(master.initial[T]) for T in temps],
        "shift_initial_method": master.initial_method,
        "shift_history": [[math.exp(h[T]) for T in temps] for h in master.history],
        "shift_fitted": [shifts[T].a for T in temps],
        "rms_mean_fitted_shift": [shifts[T].mean_rms for T in temps],
        "rms_mean_card": [float(np.mean(list(card_errors[T].values()))) for T in temps],
        "rms_max_card": [max(card_errors[T].values()) for T in temps],
        "law": tlaw.law,
        "law_reason": tlaw.reason,
        "arrhenius_tolerance": ARRHENIUS_TOLERANCE,
        "activation_energy_apparent_J_per_mol": tlaw.activation_energy,
        "shift_arrhenius": [float(math.exp(arrhenius_ln_a(T, tlaw.activation_energy, Tb))) for T in temps],
    }
    if span:
        out["reduced_strain_rate_per_s"] = span
        out["reduced_rate_decades"] = math.log10(span[1] / span[0])
    if not master.converged:
        out.setdefault("notes", []).append(
            f"the shifts still changed by more than {SHIFT_CONVERGED} in ln a after {MAX_ITERATIONS} iterations"
        )
    if tlaw.rms_arrhenius:
        out["rms_mean_arrhenius"] = tlaw.rms_arrhenius
    notes = [f"{T:g} K: {shifts[T].note}" for T in temps if shifts[T].note] + gaps
    if notes:
        out.setdefault("notes", []).extend(notes)
    if all(f is not None for f in factors):
        fb = factors[temps.index(Tb)]
        bond_shift = [f / fb for f in factors]
        others = [T for T in temps if T != Tb]
        out["bond_creep_factor"] = factors
        out["bond_shift"] = bond_shift  # the bond's factor relative to the card's reference
        out["bond_activation_energy_apparent_J_per_mol"] = arrhenius_energy(
            others, [math.log(bond_shift[temps.index(T)]) for T in others], Tb
        )
        out["bond_comparison"] = (
            "quasi-static DEM with only the bond creep depending on T is exactly "
            "thermorheologically simple with a = the bond's creep factor; inertia and "
            "temperature-dependent bond strengths break that"
        )
    out["holdout"] = hold
    return out


__all__ = [
    "ARRHENIUS_TOLERANCE",
    "MAX_ITERATIONS",
    "R_GAS",
    "SHIFT_CONVERGED",
    "MasterCurve",
    "ShiftFit",
    "TemperatureFitResult",
    "TemperatureLaw",
    "arrhenius_energy",
    "arrhenius_ln_a",
    "choose_law",
    "fit_shift",
    "fit_shifts",
    "fit_temperatures",
    "initial_shifts",
    "master_curve",
    "pooled_set",
    "rate_curve_offset",
    "rate_window_gaps",
    "reduced_rate_span",
    "shift_errors",
    "table_ln_a",
]
