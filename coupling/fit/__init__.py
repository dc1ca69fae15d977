"""Fit a material card (law plus strength) to stored micro virtual experiments: the orchestration.

    result = fit_experiments("runs/pe_experiments")     # reads DIR/experiments.json and the curves
    write_card(result, "card.toml")                      # card.toml + card.json (with the extra tables)
    coupling.report.plot_fit(result, "fit_report")       # PNGs, report.json, report.txt

The law's fit is chosen once, by name, from :data:`LAW_FITS` (the interface is
:class:`coupling.fit.common.LawFit`): ``norton-branches`` (the default: the moduli of a dictionary of
Norton branches by NNLS, ν from the confined tests, :mod:`coupling.fit.branches`) or ``prony-norton``
(a Prony series in series with one strain-hardening Norton dashpot, :mod:`coupling.fit.prony_norton`).
Everything else is the same for both laws:

1. **Data** (:mod:`coupling.data`): the folder is read and checked; the hold-out is selected
   (:func:`coupling.validation.select_holdout`).
2. **Law**: ``LawFit.fit`` on all seeds together (the card) and on every seed alone.
3. **Strength** σ_f = σ_0 (rate/rate_0)^k (:func:`coupling.fit.common.fit_strength`): least_squares on
   the relative misfit of the peaks of the unconfined constant-rate tests, rate_0 the power of ten
   nearest their geometric mean rate.
4. **Seeds.**  The card holds the fit to all seeds together (each curve weighted equally); the standard
   deviation over the per-seed fits is the parameter uncertainty.
5. **Errors** (:mod:`coupling.validation`).  The card is integrated (:mod:`coupling.card_response`, i.e. macro's 1D
   integrator :mod:`macro.uniaxial`) under each experiment's measured control history and compared to
   the micro curve: fit errors for the fitted experiments, prediction errors for the held-out ones.

The procedure, its equations and the meaning of every reported number are in ``coupling/README.md``.
The names of the modules above that callers used from here stay importable from here.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from icebond.common.atomic import write_json as _write_json
from icebond.macro.card import MaterialCard

from ..card_response import BRANCHES, PathResponse
from ..data import (
    HEADER,
    LEVEL_KEY,
    Experiment,
    ExperimentSet,
    FitError,
    group_label,
    is_number,
    level_name,
    load_experiments,
    read_curve,
)
from ..kinds import RATE
from ..validation import (
    CREEP_TIME_FRACTION,
    HOLDOUT_TARGET,
    creep_time_check,
    experiment_error,
    holdout_table,
    lateral_error,
    predict,
    provenance,
    select_holdout,
    uncertainty,
    validity_ranges,
)
from .branches import BranchesFit, BranchParams
from .common import (
    LATERAL_WEIGHT,
    LAW_FITS,
    PREDICTION_SUBSTEPS,
    LawFit,
    elastic_ratios,
    fit_strength,
    law_fit,
    law_fit_names,
    plain,
    register_law_fit,
    tau_grid,
)
from .prony_norton import Params


def __getattr__(name):
    if name == "LAWS":  # the laws that can be fitted, plug-ins included (law_fit_names)
        return law_fit_names()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


@dataclass
class FitResult:
    """Everything the fit produced: the card (pooled fit with its extra tables), the per-seed fits,
    the errors and what the plots need."""

    card: MaterialCard
    params: Params | BranchParams  # pooled fit (= the card's numbers)
    seed_params: dict[int, Params | BranchParams]  # each seed fitted alone
    uncertainty: dict
    fit_errors: dict[str, float]  # fitted experiments: relative RMS (see experiment_error)
    holdout: dict
    validity: dict
    provenance: dict
    experiments: list[Experiment]
    predictions: dict[str, PathResponse]  # the card's response to each experiment's control
    tau_grid: np.ndarray
    diagnostics: dict = field(default_factory=dict)
    folder: Path = Path(".")
    fit_law: str = BRANCHES  # the name of the law fit (LAW_FITS) that made it

    @property
    def seed_cards(self) -> dict[int, MaterialCard]:
        return {s: p.card(source=f"fit seed {s}") for s, p in self.seed_params.items()}


def fit_experiments(
    folder,
    holdout=None,
    n_prony: int | None = None,
    *,
    times=None,
    per_decade: int = 2,
    refine: bool | None = None,
    lateral_range: float = 1.0,
    law: str = BRANCHES,
) -> FitResult:
    """Fit the law to the experiments in ``folder`` (see the module docstring and coupling/README.md).

    ``law``: a name of LAW_FITS (plug-ins: :func:`coupling.fit.common.register_law_fit`): "norton-branches" (default, :mod:`coupling.fit.branches`;
    ``n_prony``, ``times``, ``per_decade`` and ``refine`` are then not used) or "prony-norton"
    (:mod:`coupling.fit.prony_norton`).

    ``holdout``: see :func:`select_holdout` (None = one interior rate and one creep level).
    ``n_prony``: number of log-spaced relaxation times (None: ``per_decade`` per decade at round times).
    ``times``: an explicit τ grid instead (e.g. one that contains known times).
    ``refine``: free the relaxation times after the grid fit (default: yes, unless ``times`` is given).
    ``lateral_range``: fit the lateral strain of rate tests only while the stress is below this
    fraction of the peak (1 = the whole pre-peak part; lower it when the packing dilates before failure,
    see the lateral-strain errors in the diagnostics).
    """
    return fit_experiment_set(
        load_experiments(folder),
        holdout,
        n_prony,
        times=times,
        per_decade=per_decade,
        refine=refine,
        lateral_range=lateral_range,
        law=law,
    )


def fit_experiment_set(
    data: ExperimentSet,
    holdout=None,
    n_prony: int | None = None,
    *,
    times=None,
    per_decade: int = 2,
    refine: bool | None = None,
    lateral_range: float = 1.0,
    law: str = BRANCHES,
) -> FitResult:
    """:func:`fit_experiments` on experiments already loaded (e.g. the pooled reduced-time experiments
    of a temperature set, :mod:`coupling.fit.temperature`)."""
    held, notes = select_holdout(data.experiments, holdout)
    fitted = [e for e in data.experiments if not e.holdout]
    law_fit, taus = _law_fit(
        fitted, data.folder, n_prony, times, per_decade, refine, lateral_range, law, f" (after the hold-out {held})"
    )
    rates = [e.level for e in fitted if e.kind == RATE.name and not e.confined]
    rate_0 = 10.0 ** round(math.log10(float(np.exp(np.mean(np.log(rates)))))) if rates else 1.0

    def fit_set(exps):
        p = law_fit.fit(exps)
        s0, k, note = fit_strength(exps, rate_0)
        if s0 is not None:
            p.sigma_0, p.rate_0, p.k = s0, rate_0, k
        return p, note

    pooled, strength_note = fit_set(fitted)
    seed_params, seed_notes = {}, {}
    for s in data.seeds:
        exps = [e for e in fitted if e.seed == s]
        if not exps:
            continue
        if len(exps) == len(fitted):  # a single seed: its fit is the pooled one
            seed_params[s], seed_notes[s] = pooled, strength_note
            continue
        try:
            seed_params[s], seed_notes[s] = fit_set(exps)
        except FitError as exc:  # one seed short of data must not sink the pooled fit; it is reported
            seed_notes[s] = f"not fitted: {exc}"
    card0 = pooled.card(source="fit")
    predictions = {e.name: predict(card0, e) for e in data.experiments}
    fit_errors = {e.name: experiment_error(e, predictions[e.name]) for e in fitted}
    hold = holdout_table(card0, data.experiments, held, notes, predictions)
    validity = law_fit.validity(validity_ranges(fitted, taus))
    unc = uncertainty(pooled, seed_params, taus, law_fit, validity["time_s"])
    prov = provenance(data, law_fit)
    diag = law_fit.diagnostics(pooled, fitted, strength_note, seed_notes, seed_params)
    diag["lateral_strain_error"] = {
        e.name: lateral_error(e, predictions[e.name])
        for e in data.experiments
        if not e.confined and np.any(e.lateral_strain != 0)
    }
    extra = {
        "uncertainty": unc,
        "fit_error": {
            "metric": "RMS of stress before the peak / peak stress (rate, relaxation); "
            "RMS of strain / final strain (creep)",
            "max": max(fit_errors.values()),
            "experiments": fit_errors,
        },
        "holdout": hold,
        "validity": validity,
        "provenance": prov,
    }
    card = pooled.card(plain(extra), source="fit")
    return FitResult(
        card,
        pooled,
        seed_params,
        unc,
        fit_errors,
        hold,
        validity,
        prov,
        data.experiments,
        predictions,
        taus,
        diag,
        data.folder,
        law,
    )


def fit_law(
    experiments: list[Experiment],
    n_prony: int | None = None,
    *,
    times=None,
    per_decade: int = 2,
    refine: bool | None = None,
    lateral_range: float = 1.0,
    law: str = BRANCHES,
    where: str = "experiments",
    cache: dict | None = None,
) -> Params | BranchParams:
    """The law's parameter set alone (no strength, seeds, hold-out or error tables; ``.card()``, ``.cost``)
    fitted to all ``experiments`` together, as the card's pooled fit does: for loops that refit it many
    times (the temperature fit's shift search). Options as :func:`fit_experiments`; ``cache``: a dict
    kept by the caller between calls for the law's per-curve work (norton-branches: the unit responses,
    by curve name and times)."""
    law_fit, _ = _law_fit(experiments, Path(where), n_prony, times, per_decade, refine, lateral_range, law, "")
    if cache is not None and isinstance(law_fit, BranchesFit):
        law_fit.responses = cache
    return law_fit.fit(experiments)


def _law_fit(fitted, folder: Path, n_prony, times, per_decade, refine, lateral_range, law, after: str):
    """The options and the fitted experiments checked, and the law's fit built on them (with its τ grid)."""
    if not (is_number(lateral_range) and 0.0 < lateral_range <= 1.0):
        raise FitError(f"lateral_range = {lateral_range!r}: expected a fraction of the peak in (0, 1]")
    fit_class = law_fit(law)
    if refine is None:
        refine = times is None
    if not any(e.control == "strain" for e in fitted):
        raise FitError(
            f"{folder}: no rate or relaxation experiment left to fit{after}: the relaxation "
            "modulus needs a strain-controlled test"
        )
    if not any(e.confined for e in fitted) and not any(
        not e.confined and np.any(e.lateral_strain != 0) for e in fitted
    ):
        raise FitError(
            f"{folder}: lateral_strain is 0 in every unconfined test and there is no "
            "confined test: Poisson's ratio cannot be determined"
        )
    if times is not None:
        taus = np.asarray(times, dtype=float)
        if taus.ndim != 1 or taus.size == 0 or not np.all(np.isfinite(taus)) or np.any(taus <= 0):
            raise FitError(f"times = {times!r}: expected a non-empty list of relaxation times > 0")
        taus = np.sort(taus)
    else:
        taus = tau_grid(fitted, n_prony, per_decade)
    return fit_class(fitted, taus, refine=refine, lateral_range=lateral_range), taus


def write_card(result: FitResult, path) -> list[Path]:
    """Write the card as TOML at ``path`` and as JSON at ``path.with_suffix('.json')`` (atomically)."""
    path = Path(path)
    if path.suffix.lower() == ".json":
        raise FitError(f"{path}: expected a .toml path for the card (the JSON copy goes next to it)")
    out = [result.card.write_toml(path), result.card.write_json(path.with_suffix(".json"))]
    return [Path(p) for p in out]


def write_json(path, data) -> Path:
    """``data`` as indented JSON (numpy values as plain numbers), written atomically."""
    return _write_json(path, plain(data))


# LAWS comes from the module __getattr__ above
__all__ = [
    "FitError",
    "FitResult",
    "Experiment",
    "ExperimentSet",
    "Params",
    "BranchParams",
    "LawFit",
    "LAW_FITS",
    "LAWS",  # noqa: F822 (module __getattr__)
    "law_fit",
    "law_fit_names",
    "register_law_fit",
    "fit_experiment_set",
    "fit_experiments",
    "fit_law",
    "write_card",
    "write_json",
    "load_experiments",
    "read_curve",
    "select_holdout",
    "tau_grid",
    "predict",
    "experiment_error",
    "lateral_error",
    "creep_time_check",
    "fit_strength",
    "elastic_ratios",
    "group_label",
    "level_name",
    "HEADER",
    "LEVEL_KEY",
    "HOLDOUT_TARGET",
    "CREEP_TIME_FRACTION",
    "PREDICTION_SUBSTEPS",
    "LATERAL_WEIGHT",
]
