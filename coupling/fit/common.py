"""What the fits of both laws share: the rows' weights and scales, ν's start, the NNLS moduli, the τ grid,
the strength, the card of a parameter set, and the small interface every law's fit implements.

:class:`LawFit` is that interface: :mod:`coupling.fit` picks one implementation by the card's law name
(:data:`LAW_FITS`: :class:`coupling.fit.prony_norton.PronyNortonFit`,
:class:`coupling.fit.branches.BranchesFit`, and a plug-in's, :func:`register_law_fit`) and from then on
asks it, never the law name, for what differs between the laws: the fit of one set of experiments, the
law's entries of ``[validity]``, ``[provenance]`` and ``[uncertainty]``, the diagnostics, and its panel
and lines in the fit's report.  Everything else of a fit (loading, hold-out,
strength, seeds, errors, the card's tables) is the same for every law.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.optimize import least_squares

from icebond.macro.card import CardError, MaterialCard

from ..data import Experiment, FitError, is_int, resolution
from ..kinds import KINDS, RATE

PREDICTION_SUBSTEPS = 8  # backward-Euler dashpot sub-steps per sample interval in predictions
# The lateral strain of unconfined tests is there to give ν, on which their axial stress does not depend.
# It also depends on the creep strain (ε_r = ν(ε - c) + c/2), so at full weight any dilatancy of the
# packing would be read as creep; at 3 % of a stress curve's weight it still sets ν (when no confined
# test does) but leaves the creep parameters to the stress curves (tests/coupling/test_coupling_fit.py, dilatancy).
LATERAL_WEIGHT = 0.03


class LawFit:
    """One law's fit behind the interface :func:`coupling.fit.fit_experiments` uses.

    Built once per fit from the fitted experiments (``fitted``: all seeds, without the held-out ones),
    the τ grid ``taus`` (the E(t) grid of the uncertainty for every law) and the options; then
    :meth:`fit` is called for the pooled set and for every seed alone.  The parameter sets it returns
    have ``card()``, ``flat()``, ``weights``, ``times``, ``youngs_modulus``, ``poisson``, ``status``,
    ``cost`` and the strength fields ``sigma_0``, ``rate_0``, ``k`` (filled in by the caller)."""

    law: str = ""

    def __init__(self, fitted: list[Experiment], taus: np.ndarray, *, refine: bool = True, lateral_range: float = 1.0):
        self.taus = taus
        self.refine = refine
        self.lateral_range = lateral_range

    def fit(self, experiments: list[Experiment]):
        """The parameter set of one set of experiments (the pooled set or one seed's)."""
        raise NotImplementedError

    def validity(self, out: dict) -> dict:
        """The card's [validity] table with this law's entries (``out``: the shared ranges)."""
        return out

    def provenance(self) -> dict:
        """This law's entries of [provenance]: ``method`` first, then its grids."""
        raise NotImplementedError

    def uncertainty(self, seed_params: list) -> dict:
        """This law's extra entries of [uncertainty] from the per-seed fits (two or more)."""
        return {}

    def diagnostics(
        self, pooled, fitted: list[Experiment], strength_note: str, seed_notes: dict, seed_params: dict
    ) -> dict:
        """Consistency checks that are not parameters (report.json ``diagnostics``)."""
        raise NotImplementedError

    @staticmethod
    def spectrum_panel(ax, result) -> None:
        """The report's panel of the fitted spectrum (spectrum.png, left): here the parameter sets'
        ``weights`` against their ``times``, the card's and every seed's."""
        p = result.params
        seed_spectra(ax, result)
        keep = p.weights > 0
        ax.vlines(p.times[keep], 0, p.weights[keep], color="k", lw=2)
        ax.plot(p.times[keep], p.weights[keep], "ks", label="card (all seeds)")
        spectrum_axes(ax, result, "relaxation time τ_i / s")

    @staticmethod
    def summary_lines(card) -> list[str]:
        """The law's own lines of report.txt below the parameter table (its tables' lists)."""
        return []


def seed_spectra(ax, result, **style) -> None:
    """Every seed's own fit on a spectrum panel: its weights against its times (points)."""
    for s, sp in sorted(result.seed_params.items()):
        keep = sp.weights > 0
        ax.plot(sp.times[keep], sp.weights[keep], "o", ms=4, alpha=0.6, label=f"seed {s}", **style)


def spectrum_axes(ax, result, xlabel: str) -> None:
    ax.set_xscale("log")
    ax.set_xlabel(xlabel)
    ax.set_ylabel("weight g_i")
    ax.set_title(f"spectrum: g_inf = {1 - result.params.weights.sum():.3f}", fontsize=10)


# -- the fits by card law name (a plug-in registers its own: register_law_fit) ----------------------
LAW_FITS: dict[str, type[LawFit]] = {}


def register_law_fit(fit: type[LawFit]) -> type[LawFit]:
    """Add the fit of a card law (``fit.law``: a registered card law, :mod:`icebond.macro.laws.registry`)."""
    from icebond.macro.laws import law_names

    if not (isinstance(fit, type) and issubclass(fit, LawFit)):
        raise TypeError(f"register_law_fit: expected a LawFit subclass, got {fit!r}")
    if fit.law not in law_names():
        raise ValueError(
            f"register_law_fit: {fit.__name__}.law = {fit.law!r} is not a registered card law (register_card_law first)"
        )
    if fit.law in LAW_FITS and LAW_FITS[fit.law] is not fit:
        raise ValueError(f"a fit of law {fit.law!r} is already registered ({LAW_FITS[fit.law].__name__})")
    LAW_FITS[fit.law] = fit
    return fit


def law_fit_names() -> tuple[str, ...]:
    """The laws that can be fitted (the package's own fits and the plug-ins of installed distributions
    loaded: each registers when its module is imported)."""
    from icebond.macro.laws import law_names

    from . import branches, prony_norton  # noqa: F401

    law_names()
    return tuple(LAW_FITS)


def law_fit(name: str) -> type[LawFit]:
    if name not in LAW_FITS:
        law_fit_names()
    try:
        return LAW_FITS[name]
    except (KeyError, TypeError):
        raise FitError(f"law = {name!r}: expected one of {', '.join(LAW_FITS)}") from None


def tau_grid(experiments: list[Experiment], n_prony: int | None = None, per_decade: int = 2) -> np.ndarray:
    """Relaxation times spanning the data: from the shortest early sample interval (the median of a
    curve's first ten, so that one odd first sample does not add decades) to the longest duration.
    ``n_prony`` terms log-spaced between the two; by default ``per_decade`` terms per decade anchored
    at powers of ten (round times a reader recognises), inside the data's span."""
    lo = min(resolution(e) for e in experiments)
    hi = max(float(e.time[e.fit_end - 1] - e.time[0]) for e in experiments)
    if n_prony is not None:
        if not is_int(n_prony) or n_prony < 1:
            raise FitError(f"n_prony = {n_prony!r}: expected an integer >= 1")
        return np.geomspace(lo, hi, n_prony) if n_prony > 1 else np.array([math.sqrt(lo * hi)])
    j0, j1 = math.ceil(per_decade * math.log10(lo) - 1e-9), math.floor(per_decade * math.log10(hi) + 1e-9)
    if j1 < j0:
        return np.array([math.sqrt(lo * hi)])
    return 10.0 ** (np.arange(j0, j1 + 1) / per_decade)


def elastic_ratios(nu: float):
    """M/E, λ/E, μ/E of an isotropic solid with Poisson's ratio ν."""
    d = (1.0 + nu) * (1.0 - 2.0 * nu)
    return (1.0 - nu) / d, nu / d, 1.0 / (2.0 * (1.0 + nu))


def lateral_strain_rows(e: Experiment, sa, er, lateral_range: float):
    """(fitted samples, weight) of an unconfined test's lateral strain er: near the peak a bonded
    packing may dilate (micro-cracks), which the laws do not describe, so rate tests fit it only while
    the stress sa is below ``lateral_range`` x its peak; the weight is LATERAL_WEIGHT / the largest
    fitted |er| (per row; the callers divide by their own sqrt of the row count)."""
    mask = sa <= lateral_range * float(np.max(sa)) if KINDS[e.kind].lateral_below_peak else np.ones(sa.size, dtype=bool)
    return mask, LATERAL_WEIGHT / max(float(np.max(np.abs(er[mask]))), 1e-300)


def residual_scale(e: Experiment, eps, sa) -> float:
    """Stress scale of an experiment's equation-error rows: its peak stress, or for creep tests
    E_glassy ε_final (coupling.kinds: each kind's residual_scale)."""
    return KINDS[e.kind].residual_scale(e.level, eps, sa)


def initial_nu(experiments: list[Experiment]) -> float:
    """ν from the first third of the unconfined curves (creep still small): LS slope of ε_r vs ε."""
    num = den = 0.0
    for e in experiments:
        if e.confined:
            continue
        k = max(3, e.fit_end // 3)
        er, ea = e.lateral_strain[:k], e.axial_strain[:k]
        num += float(er @ ea)
        den += float(ea @ ea)
    nu = num / den if den > 0 and num != 0 else 0.25
    return float(np.clip(nu, 0.0, 0.45))


def nnls_moduli(w: np.ndarray, what: str):
    """NNLS moduli without round-off terms (~1e-15 E0 instead of 0; such terms are not on the card) and
    their sum E0; a FitError when nothing positive is left."""
    w = np.where(w < 1e-9 * w.sum(), 0.0, w)
    e0 = float(w.sum())
    if not e0 > 0:
        raise FitError(
            f"no positive {what} modulus fits the data (all NNLS moduli are zero): check the "
            "sign convention (compression positive) and the curves"
        )
    return w, e0


def finish_card(data: dict, p, extra: dict | None, source: str) -> MaterialCard:
    """The card of a fitted parameter set ``p`` from its law tables ``data``: strength and extra tables
    added, validated (a FitError if the fitted numbers do not make a valid card)."""
    if p.sigma_0 is not None:
        data["strength"] = {"sigma_0": p.sigma_0, "rate_0": p.rate_0, "k": p.k}
    data.update(extra or {})
    try:
        return MaterialCard.from_dict(data, source=source)
    except CardError as exc:
        raise FitError(f"the fitted parameters do not make a valid card: {exc}") from None


def fit_strength(experiments: list[Experiment], rate_0: float):
    """(σ_0, k, note) from the peaks of the unconfined rate tests that went past their peak."""
    pts = [(e.level, e.peak_stress) for e in experiments if e.kind == RATE.name and not e.confined and e.has_peak]
    if not pts:
        return None, None, "no unconfined rate test went past its peak: no strength"
    r, s = np.array(pts, dtype=float).T
    x = np.log(r / rate_0)
    if np.ptp(x) < 1e-9:
        return float(np.exp(np.mean(np.log(s)))), 0.0, "one strain rate only: k = 0 (not determined)"
    k0, ls0 = np.polyfit(x, np.log(s), 1)
    sol = least_squares(
        lambda p: np.exp(p[0] + p[1] * x) / s - 1.0,
        [ls0, max(k0, 0.0)],
        bounds=([-np.inf, 0.0], [np.inf, 5.0]),
        method="trf",
        ftol=1e-14,
        xtol=1e-14,
        gtol=1e-14,
    )
    note = "k at its bound 0 (peaks do not rise with the rate)" if sol.x[1] <= 1e-12 else ""
    return float(np.exp(sol.x[0])), float(sol.x[1]), note


def seed_and_bound_notes(out: dict, notes: list, pooled, seed_params, seed_notes) -> None:
    """The diagnostics both laws share: ν at a bound (pooled or any seed), the notes, the seeds' status."""
    for p in [pooled] + list(seed_params.values()):
        if not -0.9 + 1e-6 < p.poisson < 0.499 - 1e-6:
            notes.append(f"Poisson's ratio {p.poisson:.4g} is at a bound of (-0.9, 0.499)")
            break
    if notes:
        out["notes"] = notes
    out["seed_notes"] = {str(s): n for s, n in seed_notes.items() if n}
    out["seed_status"] = {str(s): p.status for s, p in seed_params.items()}


def plain(obj):
    """Plain Python (TOML/JSON-writable) copy: numpy scalars and arrays become floats and lists."""
    if isinstance(obj, dict):
        return {str(k): plain(v) for k, v in obj.items() if v is not None}
    if isinstance(obj, (list, tuple, np.ndarray)):
        return [plain(v) for v in (obj.tolist() if isinstance(obj, np.ndarray) else obj)]
    if isinstance(obj, (bool, np.bool_)):
        return bool(obj)
    if isinstance(obj, (int, np.integer)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        return float(obj)
    return obj
