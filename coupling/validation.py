"""Validation of a fitted card: hold-out selection, predictions and their errors, uncertainty over the
seeds, the validity range and the provenance (the card's [fit_error], [holdout], [uncertainty],
[validity] and [provenance] tables; meanings in ``coupling/README.md``).

Everything here is the same for every law: the card is integrated (:func:`coupling.card_response.simulate`, i.e.
macro's 1D integrator) under each experiment's measured control history and compared to the curve; the
law's own entries come from its :class:`coupling.fit.common.LawFit`.
"""

from __future__ import annotations

import datetime as _dt
import math
from typing import Any

import numpy as np

from icebond.macro.card import MaterialCard

from .card_response import PathResponse, relaxation_modulus, simulate
from .data import LEVEL_KEY, Experiment, ExperimentSet, FitError, from_rest, resolution
from .fit.common import PREDICTION_SUBSTEPS, LawFit
from .kinds import CREEP, KINDS, RATE

HOLDOUT_TARGET = 0.10  # the target for held-out curves (reported, not enforced)
CREEP_TIME_FRACTION = 0.8  # hold-out creep: time to reach 80 % of the micro creep-strain increment


# -- hold-out selection --------------------------------------------------------------------------------
def select_holdout(experiments: list[Experiment], holdout) -> tuple[list[str], list[str]]:
    """Mark held-out experiments; returns (held-out names, notes on what could not be held out).

    ``holdout=None``: the interior unconfined rate (middle of >= 3 rates) and the middle creep level (of
    >= 3 levels), all seeds; the long holds (``long``) are a family of their own, so the middle of
    their levels is held out too (a test of the card at hours, where their levels differ from the short
    holds').  Otherwise an iterable of experiment names and/or ``"kind:level"`` selectors
    (``"rate:0.1"``, ``"creep:2e6"``, ``"relaxation:0.004"``, ``"confined_rate:0.01"``); empty = none.
    """
    notes: list[str] = []
    chosen: set[str] = set()
    if holdout is None:
        for kind, long, least in ((RATE.name, False, 3), (CREEP.name, False, 3), (CREEP.name, True, 3)):
            family = [e for e in experiments if e.kind == kind and not e.confined and e.long == long]
            if long and not family:
                continue
            levels = sorted({e.level for e in family})
            what = f"long {kind}" if long else kind
            if len(levels) >= least:
                lev = levels[len(levels) // 2]
                chosen |= {e.name for e in family if e.level == lev}
            else:
                notes.append(
                    f"no {what} level held out: {len(levels)} unconfined {what} level(s), "
                    f"at least {least} needed to keep {least - 1} for the fit"
                )
    else:
        if isinstance(holdout, str):
            holdout = [holdout]
        by_name = {e.name: e for e in experiments}
        for item in holdout:
            if not isinstance(item, str):
                raise FitError(f"holdout item {item!r}: expected an experiment name or 'kind:level'")
            if item in by_name:
                chosen.add(item)
                continue
            kind, _, lev = item.partition(":")
            confined = kind.startswith("confined_")
            kind = kind.removeprefix("confined_")
            try:
                value = float(lev)
            except ValueError:
                value = None
            if kind not in LEVEL_KEY or value is None:
                raise FitError(
                    f"holdout item {item!r}: expected an experiment name or 'kind:level' with "
                    f"kind one of {', '.join(LEVEL_KEY)} (optionally confined_...)"
                )
            hits = {
                e.name
                for e in experiments
                if e.kind == kind and e.confined == confined and math.isclose(e.level, value, rel_tol=1e-9)
            }
            if not hits:
                raise FitError(
                    f"holdout item {item!r}: no {'confined ' if confined else ''}{kind} "
                    f"experiment with {LEVEL_KEY[kind]} = {value:g}"
                )
            chosen |= hits
    for e in experiments:
        e.holdout = e.name in chosen
    return sorted(chosen), notes


# -- predictions and errors ----------------------------------------------------------------------------
def predict(
    card: MaterialCard, e: Experiment, end: int | None = None, substeps: int = PREDICTION_SUBSTEPS
) -> PathResponse:
    """The card's response to the experiment's measured control history (first ``end`` samples),
    integrated from rest at t = 0 when the curve starts later (see :func:`from_rest`)."""
    end = e.fit_end if end is None else end
    name = "axial_strain" if e.control == "strain" else "axial_stress"
    skip, t, ctrl = from_rest(e.time[:end], getattr(e, name)[:end])
    r = simulate(
        card, t, confined=e.confined, substeps=substeps, **{"strain" if e.control == "strain" else "stress": ctrl}
    )
    return PathResponse(*(getattr(r, f)[skip:] for f in PathResponse.__dataclass_fields__))


def experiment_error(e: Experiment, pred: PathResponse) -> float:
    """Stress RMS / peak (rate, relaxation) or strain RMS / final strain (creep) over the fitted part."""
    k = pred.time.size
    if e.control == "strain":
        ref = float(np.max(np.abs(e.axial_stress[:k])))
        return float(np.sqrt(np.mean((pred.axial_stress - e.axial_stress[:k]) ** 2)) / ref)
    ref = abs(float(np.median(e.axial_strain[max(0, k - 5) : k])))
    return float(np.sqrt(np.mean((pred.axial_strain - e.axial_strain[:k]) ** 2)) / ref)


def lateral_error(e: Experiment, pred: PathResponse) -> float:
    """Unconfined tests: RMS of the lateral strain / its largest magnitude, over the fitted part."""
    k = pred.time.size
    ref = max(float(np.max(np.abs(e.lateral_strain[:k]))), 1e-300)
    return float(np.sqrt(np.mean((pred.lateral_strain - e.lateral_strain[:k]) ** 2)) / ref)


def creep_time_check(card: MaterialCard, e: Experiment, fraction: float = CREEP_TIME_FRACTION) -> dict:
    """Time from the start of the hold to reach ε* = ε_0 + fraction (ε_end - ε_0), micro vs law.

    ε_0: micro strain when the stress first reaches 95 % of the hold; ε_end: median of the last five
    fitted samples.  The law is driven by the measured stress; past the end of the curve the stress is
    held at the mean of the last 10 % of the curve, up to 100x the hold duration.
    """
    t, eps, sig = e.part("time"), e.part("axial_strain"), e.part("axial_stress")
    k0 = int(np.argmax(sig >= 0.95 * e.level)) if np.any(sig >= 0.95 * e.level) else 0
    e0, e_end = float(eps[k0]), float(np.median(eps[-5:]))
    target = e0 + fraction * (e_end - e0)
    out = {"target_strain": target, "hold_start_s": float(t[k0])}
    t_micro = _first_crossing(t[k0:], eps[k0:], target)
    dur = float(t[-1] - t[k0])
    s_tail = float(np.mean(sig[int(0.9 * sig.size) :]))
    extra = t[-1] + np.geomspace(max(dur, 1e-300) * 1e-2, 100.0 * max(dur, 1e-300), 200)
    skip, tt, ss = from_rest(np.concatenate([t, extra]), np.concatenate([sig, np.full(extra.size, s_tail)]))
    r = simulate(card, tt, stress=ss, confined=e.confined, substeps=PREDICTION_SUBSTEPS)
    t_law = _first_crossing(tt[skip + k0 :], r.axial_strain[skip + k0 :], target)
    if t_micro is not None:
        out["time_micro_s"] = t_micro - float(t[k0])
    if t_law is not None:
        out["time_law_s"] = t_law - float(t[k0])
    if t_micro is not None and t_law is not None and t_micro > t[k0]:
        out["time_error"] = (t_law - t_micro) / (t_micro - float(t[k0]))
    else:
        out["time_error_note"] = (
            "not reached by the law within 100x the hold"
            if t_law is None
            else "the micro curve does not reach the target strain after the hold starts"
        )
    return out


def _first_crossing(t, y, level):
    above = np.nonzero(y >= level)[0]
    if above.size == 0:
        return None
    k = int(above[0])
    if k == 0:
        return float(t[0])
    f = (level - y[k - 1]) / (y[k] - y[k - 1])
    return float(t[k - 1] + f * (t[k] - t[k - 1]))


# -- the card's validation tables ----------------------------------------------------------------------
def holdout_table(card, experiments, held, notes, predictions) -> dict:
    """[holdout]: the held-out experiments predicted by the card (RMS, strength and creep-time errors)."""
    out: dict[str, Any] = {"experiments": list(held), "target_rms": HOLDOUT_TARGET}
    if notes:
        out["notes"] = notes
    results = {}
    for e in experiments:
        if not e.holdout:
            continue
        r: dict[str, Any] = {
            "kind": e.kind,
            "confined": e.confined,
            "rms_error": experiment_error(e, predictions[e.name]),
        }
        if e.kind == RATE.name and not e.confined and e.has_peak and card.strength is not None:
            pred = float(card.strength.strength(e.level))
            r.update(
                peak_micro_Pa=e.peak_stress, strength_law_Pa=pred, strength_error=(pred - e.peak_stress) / e.peak_stress
            )
        if e.kind == CREEP.name:
            r.update(creep_time_check(card, e))
        results[e.name] = r
    if results:
        out["max_rms"] = max(r["rms_error"] for r in results.values())
        out["within_target"] = bool(out["max_rms"] <= HOLDOUT_TARGET)
        times = [abs(r["time_error"]) for r in results.values() if "time_error" in r]
        if times:
            out["max_creep_time_error"] = max(times)
    out["results"] = results
    return out


def _std(values) -> float:
    v = np.asarray(values, dtype=float)
    return float(np.std(v, ddof=1)) if v.size > 1 else 0.0


UNCERTAINTY_QUANTITY = (
    "each seed's experiments fitted alone (the card is the one fit to all seeds together): mean, std and "
    "per_seed are those seed fits' parameters, not a spread around the card. youngs_modulus there is each "
    "fit's glassy modulus E(0+), which includes branches faster than the shortest fitted time; the data of "
    "one seed alone may leave those undetermined, so E(0+) can scatter far more than what the data fix: "
    "read E(t) over the fitted times (relaxation_modulus, youngs_modulus_fitted_times), which the data "
    "constrain - least at the shortest fitted time, which only the first samples of the fastest test reach"
)


def uncertainty(pooled, seeds: dict, grid: np.ndarray, law_fit: LawFit, fitted_times=None) -> dict:
    """[uncertainty]: the per-seed fits (mean, std, each seed's values), E(t) over the seeds against the
    card's on the grid and at the shortest and longest fitted times (``fitted_times``, validity time_s),
    and the law's own entries (:meth:`LawFit.uncertainty`)."""
    ps = list(seeds.values())
    out: dict[str, Any] = {
        "method": "standard deviation (ddof = 1) over the fits of each seed alone; the "
        "card holds the fit to all seeds together",
        "quantity": UNCERTAINTY_QUANTITY,
        "seeds": sorted(seeds),
    }
    if len(ps) < 2:
        out["note"] = "fewer than two seeds fitted: no seed-to-seed scatter"
        return out
    flat = [p.flat() for p in ps]
    keys = [k for k in pooled.flat() if all(k in f for f in flat)]
    out["std"] = {k: _std([f[k] for f in flat]) for k in keys}
    out["mean"] = {k: float(np.mean([f[k] for f in flat])) for k in keys}
    out["per_seed"] = {k: [float(f[k]) for f in flat] for k in keys}
    # the seeds' spectra may sit on different (refined) times: compare them through E(t) on the grid
    card = pooled.card()
    Et = np.array([relaxation_modulus(p.card(), grid) for p in ps])
    out["relaxation_modulus"] = {
        "times": grid,
        "mean_Pa": Et.mean(axis=0),
        "std_Pa": Et.std(axis=0, ddof=1),
        "card_Pa": relaxation_modulus(card, grid),
    }
    if fitted_times is not None:
        t = np.array([float(fitted_times[0]), float(fitted_times[1])])
        Ef = np.array([relaxation_modulus(p.card(), t) for p in ps])
        out["youngs_modulus_fitted_times"] = {
            "times": t,
            "card_Pa": relaxation_modulus(card, t),
            "mean_Pa": Ef.mean(axis=0),
            "std_Pa": Ef.std(axis=0, ddof=1),
            "per_seed_Pa": Ef,
        }
    out.update(law_fit.uncertainty(ps))
    return out


def validity_ranges(fitted: list[Experiment], taus) -> dict:
    """[validity] as every law has it: the ranges of stress, strain, time and levels fitted (the law's
    own entries: :meth:`LawFit.validity`)."""

    def rng(vals):
        return [float(min(vals)), float(max(vals))]

    out: dict[str, Any] = {
        "stress_Pa": [0.0, float(max(np.max(np.abs(e.part("axial_stress"))) for e in fitted))],
        "strain": [0.0, float(max(np.max(np.abs(e.part("axial_strain"))) for e in fitted))],
        "time_s": [
            float(min(resolution(e) for e in fitted)),
            float(max(e.time[e.fit_end - 1] - e.time[0] for e in fitted)),
        ],
        "relaxation_times_s": rng(taus),
        "confined_tests": any(e.confined for e in fitted),
    }
    for kind in KINDS.values():
        levels = [e.level for e in fitted if e.kind == kind.name]
        if levels:
            out[kind.validity_key] = rng(levels)
    return out


def provenance(data: ExperimentSet, law_fit: LawFit) -> dict:
    """[provenance]: the experiments (case, seeds, versions, digests), the date, and the law's method
    and grids (:meth:`LawFit.provenance`)."""
    try:
        from importlib.metadata import version

        fit_version = version("icebond")
    except Exception:  # not installed (running from a checkout): say so rather than guess
        fit_version = "unknown"
    out = {
        "case": data.case,
        "case_sha256": data.case_sha256,
        "seeds": data.seeds,
        "icebond_version": data.icebond_version,
        "fit_icebond_version": fit_version,
        "date": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
        "experiments_folder": str(data.folder.resolve()),
        "experiments_sha256": data.sha256,
        "n_experiments": len(data.experiments),
    }
    if data.temperature_K is not None:  # the card holds at the experiments' temperature
        out["temperature_K"] = data.temperature_K
    out.update(law_fit.provenance())
    return out
