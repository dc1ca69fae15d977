"""Fit a material card (law plus strength) to stored micro virtual experiments.

The default law is ``norton-branches`` (the moduli of a dictionary of Norton branches by NNLS, ν from
the confined tests: :mod:`coupling.fit_branches`); ``law="prony-norton"`` fits a Prony series in series
with one strain-hardening Norton dashpot (below).  Loading, hold-out, strength, seeds, errors and the
card's tables are shared.

    result = fit_experiments("runs/pe_experiments")     # reads DIR/experiments.json and the curves
    write_card(result, "card.toml")                      # card.toml + card.json (with the extra tables)
    coupling.report.plot_fit(result, "fit_report")       # PNGs, report.json, report.txt

The procedure, its equations and the meaning of every reported number are in ``coupling/README.md``.
The prony-norton fit in short (all quantities compression-positive, as in the curves):

1. **Viscoelastic + creep part, variable projection.**  The bulk relaxation spectrum is taken equal to
   the shear spectrum (same weights and times, so Poisson's ratio does not relax and the uniaxial
   relaxation modulus is E(t) = E0 (g∞ + Σ g_i e^(-t/τ_i)) exactly).  For fixed nonlinear parameters
   θ = (ν, ε̇_ref, n) the Norton creep strain c(t) = ∫ A |q|^(n-1) q dt follows from the *measured*
   stress difference q, and every measured stress is linear in the moduli E∞, E_i: on the unconfined
   path σ = E(t) * d(ε - c), on the confined path σ_a = E(t) * d(m ε - 2u c), σ_l = E(t) * d(l ε + u c)
   with m, l, u the elastic ratios M/E, λ/E, μ/E of ν.  The moduli come from scipy.optimize.nnls on a
   fixed log-spaced τ grid spanning the data's time range, using the measured strain history (finite
   ramps, servo wobble: the convolution is evaluated, no ideal step is assumed).  The lateral strain of
   the unconfined tests adds ε_r = ν (ε - c) + c/2 (at a low weight, see LATERAL_WEIGHT).
   scipy.optimize.least_squares moves θ, solving the NNLS at every evaluation.  A = ε̇_ref / σ_ref^n
   with σ_ref the geometric mean creep stress, because A and n are nearly collinear in (log A, n) and
   not in (log ε̇_ref, n).  Then the relaxation times are freed as well, starting from merged runs of
   neighbouring active grid terms; the grid and refined spectra are ranked by Akaike's criterion.
2. **Strength** σ_f = σ_0 (rate/rate_0)^k: least_squares on the relative misfit of the peaks of the
   unconfined constant-rate tests, rate_0 the power of ten nearest their geometric mean rate.
3. **Seeds.**  The card holds the fit to all seeds together (each curve weighted equally); every seed is
   also fitted on its own with the same τ grid, and the standard deviation over those fits is the
   parameter uncertainty.
4. **Errors.**  The card is integrated (:mod:`coupling.law`, the update of :mod:`macro.uniaxial`) under
   each experiment's measured control history and compared to the micro curve: fit errors for the
   fitted experiments, prediction errors for the held-out ones.
"""
from __future__ import annotations

import csv
import datetime as _dt
import hashlib
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from scipy.optimize import least_squares, nnls

from icebond.macro.atomic import write_text
from icebond.macro.card import CardError, MaterialCard

from .fit_branches import ALPHA_GRID, N_GRID, fit_branches, poisson_from_confined, rate_grid
from .law import BRANCHES, PathResponse, _integrate, relaxation_modulus, simulate, unit_responses

HEADER = ("time_s", "axial_strain", "lateral_strain", "axial_stress_Pa", "lateral_stress_Pa",
          "broken_bonds")
LEVEL_KEY = {"rate": "strain_rate", "creep": "stress_Pa", "relaxation": "strain"}
HOLDOUT_TARGET = 0.10            # the target for held-out curves (reported, not enforced)
CREEP_TIME_FRACTION = 0.8        # hold-out creep: time to reach 80 % of the micro creep-strain increment
PREDICTION_SUBSTEPS = 8          # backward-Euler dashpot sub-steps per sample interval in predictions
# The lateral strain of unconfined tests is there to give ν, on which their axial stress does not depend.
# It also depends on the creep strain (ε_r = ν(ε - c) + c/2), so at full weight any dilatancy of the
# packing would be read as creep; at 3 % of a stress curve's weight it still sets ν (when no confined
# test does) but leaves the creep parameters to the stress curves (tests/test_coupling_fit.py, dilatancy).
LATERAL_WEIGHT = 0.03
EDGE_SHARE = 0.25        # a note when more of the branch modulus than this sits at an edge of the exponent grid
N_BOUNDS = (0.05, 30.0)          # Norton exponent: the micro bonds creep with m = 0.1, the fits need n < 1
ALPHA_BOUNDS = (0.0, 5.0)        # strain-hardening exponent α in ṗ = A q^n p^(-α)
# The equation-error fit is exact on data the law itself made (its linear model is the integrated law)
# and close on data with noise and seed scatter (a few %); the output-error polish, ~100x dearer, is run
# only when some fitted curve is further than this from the integrated law
POLISH_ABOVE = 0.03


class FitError(ValueError):
    """Bad experiment data or a fit that cannot be made (message: one line naming file, key, value)."""


# -- data ----------------------------------------------------------------------------------------------
@dataclass
class Experiment:
    """One virtual experiment: its metadata and its curve (compression positive)."""
    name: str
    kind: str                 # rate | creep | relaxation
    seed: int
    confined: bool
    level: float              # strain_rate (1/s), stress_Pa or strain
    ramp_time_s: float | None
    curve_path: Path
    time: np.ndarray
    axial_strain: np.ndarray
    lateral_strain: np.ndarray
    axial_stress: np.ndarray
    lateral_stress: np.ndarray
    broken_bonds: np.ndarray
    fit_end: int = 0          # samples [0, fit_end) are fitted/compared (before the peak for rate tests)
    has_peak: bool = False    # a rate test that went past its peak (the peak is a strength)
    holdout: bool = False

    @property
    def control(self) -> str:
        return "stress" if self.kind == "creep" else "strain"

    @property
    def group(self) -> tuple:
        """Experiments repeated over seeds share a group: (kind, confined, level)."""
        return (self.kind, self.confined, self.level)

    @property
    def label(self) -> str:
        return group_label(self.group)

    def part(self, name: str) -> np.ndarray:
        return getattr(self, name)[:self.fit_end]

    @property
    def peak_stress(self) -> float:
        return float(np.max(self.axial_stress[:self.fit_end]))


def level_name(x: float) -> str:
    """0.01 -> '0.01', 2e6 -> '2e6', 1e-5 -> '1e-5' (how the runner names levels)."""
    s = f"{x:g}"
    if "e" in s:
        mant, ex = s.split("e")
        s = f"{mant}e{int(ex)}"
    return s


def group_label(group) -> str:
    kind, confined, level = group
    return f"{'confined ' if confined else ''}{kind} {LEVEL_KEY[kind]}={level:g}"


@dataclass
class ExperimentSet:
    folder: Path
    case: str
    case_sha256: str
    icebond_version: str
    seeds: list[int]
    experiments: list[Experiment]
    sha256: str               # of experiments.json


def load_experiments(folder) -> ExperimentSet:
    """Read and check ``folder/experiments.json`` and every curve it names (FitError on the first problem)."""
    folder = Path(folder)
    index = folder / "experiments.json"
    if not folder.is_dir():
        raise FitError(f"{folder}: experiments folder not found (expected a folder with experiments.json)")
    if not index.is_file():
        raise FitError(f"{index}: file not found (expected the experiment index written by the runner)")
    raw = index.read_bytes()
    try:
        data = json.loads(raw.decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise FitError(f"{index}: not valid JSON: {exc}") from None
    if not isinstance(data, dict):
        raise FitError(f"{index}: expected a JSON object with keys case, case_sha256, icebond_version, "
                       f"seeds, experiments; got {type(data).__name__}")
    for key in ("case", "case_sha256", "icebond_version"):
        if key not in data:
            raise FitError(f"{index}: key '{key}' is missing (expected a string)")
        if not isinstance(data[key], str):
            raise FitError(f"{index}: {key} = {data[key]!r}: expected a string")
    seeds = data.get("seeds")
    if not isinstance(seeds, list) or not seeds or any(not _is_int(s) for s in seeds):
        raise FitError(f"{index}: seeds = {seeds!r}: expected a non-empty list of integers")
    if len(set(seeds)) != len(seeds):
        raise FitError(f"{index}: seeds = {seeds!r}: expected distinct seeds")
    exps = data.get("experiments")
    if not isinstance(exps, list) or not exps:
        raise FitError(f"{index}: experiments = {exps!r}: expected a non-empty list of experiments")
    out, names = [], set()
    for i, e in enumerate(exps):
        out.append(_experiment(index, i, e, seeds, names))
    return ExperimentSet(folder, data["case"], data["case_sha256"], data["icebond_version"],
                         [int(s) for s in seeds], out, hashlib.sha256(raw).hexdigest())


def _is_int(v) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def _is_number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def _experiment(index: Path, i: int, e, seeds, names) -> Experiment:
    where = f"{index}: experiments[{i}]"
    if not isinstance(e, dict):
        raise FitError(f"{where} = {e!r}: expected an object")
    for key in ("name", "kind", "seed", "confined", "curve"):
        if key not in e:
            raise FitError(f"{where}: key '{key}' is missing")
    name = e["name"]
    if not isinstance(name, str) or not name:
        raise FitError(f"{where}.name = {name!r}: expected a non-empty string")
    where = f"{index}: experiment {name!r}"
    if name in names:
        raise FitError(f"{where}: name used twice: expected unique experiment names")
    names.add(name)
    kind = e["kind"]
    if kind not in LEVEL_KEY:
        raise FitError(f"{where}: kind = {kind!r}: expected one of {', '.join(LEVEL_KEY)}")
    if not _is_int(e["seed"]) or e["seed"] not in seeds:
        raise FitError(f"{where}: seed = {e['seed']!r}: expected one of the listed seeds {seeds}")
    if not isinstance(e["confined"], bool):
        raise FitError(f"{where}: confined = {e['confined']!r}: expected true or false")
    key = LEVEL_KEY[kind]
    if key not in e:
        raise FitError(f"{where}: key '{key}' is missing (a {kind} experiment needs it)")
    level = e[key]
    if not _is_number(level) or level <= 0:
        raise FitError(f"{where}: {key} = {level!r}: expected a finite number > 0 (compression positive)")
    ramp = None
    if kind == "relaxation":
        if "ramp_time_s" not in e:
            raise FitError(f"{where}: key 'ramp_time_s' is missing (a relaxation experiment needs it)")
        ramp = e["ramp_time_s"]
        if not _is_number(ramp) or ramp < 0:
            raise FitError(f"{where}: ramp_time_s = {ramp!r}: expected a finite number >= 0")
        ramp = float(ramp)
    if not isinstance(e["curve"], str) or not e["curve"]:
        raise FitError(f"{where}: curve = {e['curve']!r}: expected a path relative to the folder")
    path = index.parent / e["curve"]
    cols = read_curve(path)
    exp = Experiment(name, kind, int(e["seed"]), e["confined"], float(level), ramp, path, *cols)
    _mark_fitted_part(exp)
    return exp


def read_curve(path: Path):
    """The six columns of a curve.csv (header checked, every value finite, time increasing)."""
    if not path.is_file():
        raise FitError(f"{path}: curve file not found")
    with open(path, newline="", encoding="utf-8") as fh:
        rows = list(csv.reader(fh))
    if not rows:
        raise FitError(f"{path}: empty file; expected the header {','.join(HEADER)}")
    header = tuple(c.strip() for c in rows[0])
    if header != HEADER:
        raise FitError(f"{path}: header = {','.join(header)!r}: expected {','.join(HEADER)!r}")
    values = np.empty((len(rows) - 1, len(HEADER)))
    for r, row in enumerate(rows[1:], start=2):
        if len(row) != len(HEADER):
            raise FitError(f"{path}: line {r} has {len(row)} values: expected {len(HEADER)}")
        for c, text in enumerate(row):
            try:
                v = float(text)
            except ValueError:
                raise FitError(f"{path}: line {r}, {HEADER[c]} = {text!r}: expected a number") from None
            if not math.isfinite(v):
                raise FitError(f"{path}: line {r}, {HEADER[c]} = {text!r}: expected a finite number")
            values[r - 2, c] = v
    if values.shape[0] < 3:
        raise FitError(f"{path}: {values.shape[0]} data lines: expected at least 3")
    t = values[:, 0]
    bad = np.nonzero(np.diff(t) <= 0)[0]
    if bad.size:
        k = int(bad[0]) + 1
        raise FitError(f"{path}: line {k + 2}, time_s = {float(t[k])!r} after {float(t[k - 1])!r}: expected "
                       "increasing times")
    if values[:, 3].max() <= 0 or values[:, 1].max() <= 0:
        raise FitError(f"{path}: axial_stress_Pa and axial_strain are never positive: expected compression "
                       "positive (a compression test gives positive numbers)")
    return tuple(values[:, c].copy() for c in range(len(HEADER)))


def _mark_fitted_part(e: Experiment) -> None:
    n = e.time.size
    if e.kind == "rate":
        ip = int(np.argmax(e.axial_stress))
        # past the peak = the stress fell clearly (10 %) after its maximum: a failure, not noise
        e.has_peak = ip < n - 1 and float(e.axial_stress[ip + 1:].min()) < 0.9 * e.axial_stress[ip]
        e.fit_end = ip + 1
    elif e.kind == "creep":
        # a servo that can no longer hold the load (specimen failed): stop at the first sample after
        # the hold was reached where the stress is below 80 % of it; the law has no tertiary creep
        held = np.nonzero(e.axial_stress >= 0.9 * e.level)[0]
        e.fit_end = n
        if held.size:
            lost = np.nonzero(e.axial_stress[held[0]:] < 0.8 * e.level)[0]
            if lost.size:
                e.fit_end = int(held[0] + lost[0])
    else:
        e.fit_end = n
    if e.fit_end < 3:
        raise FitError(f"{e.curve_path}: only {e.fit_end} samples before the peak/failure: expected at "
                       "least 3 to fit")


# -- hold-out selection --------------------------------------------------------------------------------
def select_holdout(experiments: list[Experiment], holdout) -> tuple[list[str], list[str]]:
    """Mark held-out experiments; returns (held-out names, notes on what could not be held out).

    ``holdout=None``: the interior unconfined rate (middle of >= 3 rates) and the middle creep level (of
    >= 3 levels), all seeds.  Otherwise an iterable of experiment names and/or ``"kind:level"`` selectors
    (``"rate:0.1"``, ``"creep:2e6"``, ``"relaxation:0.004"``, ``"confined_rate:0.01"``); empty = none.
    """
    notes: list[str] = []
    chosen: set[str] = set()
    if holdout is None:
        for kind, least in (("rate", 3), ("creep", 3)):
            levels = sorted({e.level for e in experiments if e.kind == kind and not e.confined})
            if len(levels) >= least:
                lev = levels[len(levels) // 2]
                chosen |= {e.name for e in experiments
                           if e.kind == kind and not e.confined and e.level == lev}
            else:
                notes.append(f"no {kind} level held out: {len(levels)} unconfined {kind} level(s), "
                             f"at least {least} needed to keep {least - 1} for the fit")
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
                raise FitError(f"holdout item {item!r}: expected an experiment name or 'kind:level' with "
                               f"kind one of {', '.join(LEVEL_KEY)} (optionally confined_...)")
            hits = {e.name for e in experiments if e.kind == kind and e.confined == confined
                    and math.isclose(e.level, value, rel_tol=1e-9)}
            if not hits:
                raise FitError(f"holdout item {item!r}: no {'confined ' if confined else ''}{kind} "
                               f"experiment with {LEVEL_KEY[kind]} = {value:g}")
            chosen |= hits
    for e in experiments:
        e.holdout = e.name in chosen
    return sorted(chosen), notes


# -- the τ grid ----------------------------------------------------------------------------------------
def tau_grid(experiments: list[Experiment], n_prony: int | None = None, per_decade: int = 2) -> np.ndarray:
    """Relaxation times spanning the data: from the shortest early sample interval (the median of a
    curve's first ten, so that one odd first sample does not add decades) to the longest duration.
    ``n_prony`` terms log-spaced between the two; by default ``per_decade`` terms per decade anchored
    at powers of ten (round times a reader recognises), inside the data's span."""
    lo = min(_resolution(e) for e in experiments)
    hi = max(float(e.time[e.fit_end - 1] - e.time[0]) for e in experiments)
    if n_prony is not None:
        if not _is_int(n_prony) or n_prony < 1:
            raise FitError(f"n_prony = {n_prony!r}: expected an integer >= 1")
        return np.geomspace(lo, hi, n_prony) if n_prony > 1 else np.array([math.sqrt(lo * hi)])
    j0, j1 = math.ceil(per_decade * math.log10(lo) - 1e-9), math.floor(per_decade * math.log10(hi) + 1e-9)
    if j1 < j0:
        return np.array([math.sqrt(lo * hi)])
    return 10.0 ** (np.arange(j0, j1 + 1) / per_decade)


def _resolution(e: Experiment) -> float:
    return float(np.median(np.diff(e.time[:min(e.fit_end, 11)])))


# -- the variable-projection fit -----------------------------------------------------------------------
def elastic_ratios(nu: float):
    """M/E, λ/E, μ/E of an isotropic solid with Poisson's ratio ν."""
    d = (1.0 + nu) * (1.0 - 2.0 * nu)
    return (1.0 - nu) / d, nu / d, 1.0 / (2.0 * (1.0 + nu))


@dataclass
class _Block:
    """One experiment's fitted part, prepared for the linear solve."""
    exp: Experiment
    t: np.ndarray
    eps: np.ndarray
    q: np.ndarray             # stress difference driving the dashpot
    sa: np.ndarray
    sl: np.ndarray
    er: np.ndarray
    R_eps: np.ndarray         # (N, m+1): [ε, R_τ[ε]]
    w_axial: float
    w_lateral: float          # 0: no lateral-strain data (unconfined) / lateral stress weight (confined)
    lat_mask: np.ndarray      # samples whose lateral strain is fitted (unconfined)


@dataclass
class Params:
    """One fitted parameter set (the pooled fit or one seed's)."""
    youngs_modulus: float
    poisson: float
    times: np.ndarray          # the τ grid
    weights: np.ndarray        # g_i on the grid (0 where NNLS dropped the term)
    A: float | None
    n: float | None
    alpha: float | None = None  # Norton strain-hardening exponent (card: norton.hardening)
    sigma_0: float | None = None
    rate_0: float | None = None
    k: float | None = None
    sigma_ref: float = 1.0     # the stress at which the creep rate is parameterised
    cost: float = 0.0
    status: str = ""

    @property
    def law(self) -> str:
        """The card law these parameters make (a Prony series where a term is left, a dashpot with A)."""
        return {(True, True): "prony-norton", (True, False): "prony", (False, True): "norton",
                (False, False): "elastic"}[(bool(np.any(self.weights > 0)), self.A is not None)]

    def card(self, extra: dict | None = None, source: str = "fit") -> MaterialCard:
        keep = self.weights > 0
        data: dict[str, Any] = {"law": self.law,
                                "elastic": {"youngs_modulus": self.youngs_modulus, "poisson": self.poisson}}
        if keep.any():
            w, tau = [float(v) for v in self.weights[keep]], [float(v) for v in self.times[keep]]
            # bulk spectrum = shear spectrum: Poisson's ratio does not relax (see module docstring)
            data["prony"] = {"shear_weights": w, "times": tau, "bulk_weights": w, "bulk_times": tau}
        if self.A is not None:
            data["norton"] = {"A": self.A, "n": self.n}
            if self.alpha:
                data["norton"]["hardening"] = self.alpha
        return finish_card(data, self, extra, source)

    def flat(self) -> dict[str, float]:
        out = {"youngs_modulus": self.youngs_modulus, "poisson": self.poisson}
        if self.A is not None:
            # A alone scatters by orders of magnitude with n; the creep rate at σ_ref does not
            out.update(A=self.A, log10_A=math.log10(self.A), n=self.n,
                       creep_rate_at_sigma_ref=self.A * self.sigma_ref ** self.n,
                       hardening=self.alpha or 0.0)
        if self.sigma_0 is not None:
            out.update(sigma_0=self.sigma_0, k=self.k)
        return out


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


class _VarPro:
    """Equation-error residual of a set of experiments as a function of θ = (ν[, log10 ε̇_ref, n, α]) and,
    in the refinement stage, of the relaxation times."""

    def __init__(self, experiments: list[Experiment], taus: np.ndarray, norton: bool, sigma_ref: float,
                 lateral_range: float = 1.0):
        self.taus = np.asarray(taus, dtype=float)
        self.norton = norton
        self.sigma_ref = sigma_ref
        self.lateral_range = lateral_range
        self.blocks = [self._block(e) for e in experiments]
        self.has_lateral = any(b.w_lateral > 0 for b in self.blocks)

    @staticmethod
    def responses(t, x, taus) -> np.ndarray:
        """[x, R_τ1[x], ...]: the columns multiplying E∞, E_1, ... (E∞ acts on x itself)."""
        R = np.empty((t.size, taus.size + 1))
        R[:, 0] = x
        R[:, 1:] = unit_responses(t, x, taus)
        return R

    def _block(self, e: Experiment) -> _Block:
        t, eps, sa = at_rest(e, "time"), at_rest(e, "axial_strain"), at_rest(e, "axial_stress")
        sl = at_rest(e, "lateral_stress") if e.confined else np.zeros_like(sa)
        er = np.zeros_like(sa) if e.confined else at_rest(e, "lateral_strain")
        sqn = math.sqrt(t.size)
        scale = residual_scale(e, eps, sa)
        w_lat = 0.0
        mask = np.ones(t.size, dtype=bool)
        if e.confined:
            w_lat = 1.0 / (scale * sqn)
        elif np.any(er != 0.0):
            mask, w_lat = lateral_strain_rows(e, sa, er, self.lateral_range)
            w_lat /= math.sqrt(mask.sum())
        return _Block(e, t, eps, sa - sl, sa, sl, er, self.responses(t, eps, self.taus),
                      1.0 / (scale * sqn), w_lat, mask)

    def creep(self, b: _Block, theta) -> np.ndarray:
        if not self.norton:
            return np.zeros_like(b.t)
        # ṗ = A |q|^n p^(-α): the hardening variable H = p^(1+α)/(1+α) grows by ∫ A |q|^n dt, and the
        # creep strain follows p with the sign of the stress
        alpha = theta[3]
        H = np.zeros_like(b.t)
        H[1:] = np.cumsum(10.0 ** theta[1] * _power_integral(b.t, b.q / self.sigma_ref, theta[2]))
        p = H if alpha == 0.0 else ((1.0 + alpha) * H) ** (1.0 / (1.0 + alpha))
        c = np.zeros_like(b.t)
        c[1:] = np.cumsum(np.sign(b.q[1:] + b.q[:-1]) * np.diff(p))
        return c

    def system(self, theta, taus=None):
        """Weighted linear system rows (Φ, y) for the moduli and the lateral-strain residual rows."""
        nu = theta[0]
        m, l, u = elastic_ratios(nu)
        rows, rhs, lat = [], [], []
        for b in self.blocks:
            c = self.creep(b, theta)
            Re = b.R_eps if taus is None else self.responses(b.t, b.eps, taus)
            Rc = self.responses(b.t, c, self.taus if taus is None else taus) if self.norton else 0.0 * Re
            if b.exp.confined:
                rows += [b.w_axial * (m * Re - 2.0 * u * Rc), b.w_lateral * (l * Re + u * Rc)]
                rhs += [b.w_axial * b.sa, b.w_lateral * b.sl]
            else:
                rows.append(b.w_axial * (Re - Rc))
                rhs.append(b.w_axial * b.sa)
                if b.w_lateral > 0:
                    k = b.lat_mask
                    lat.append(b.w_lateral * (nu * (b.eps[k] - c[k]) + 0.5 * c[k] - b.er[k]))
        return np.vstack(rows), np.concatenate(rhs), (np.concatenate(lat) if lat else np.zeros(0))

    def solve_moduli(self, theta, taus=None):
        Phi, y, lat = self.system(theta, taus)
        # ||Φw - y||² = ||Lᵀw - L⁻¹Φᵀy||² + const with ΦᵀΦ = L Lᵀ: the NNLS runs on the small triangle,
        # not on the tall system (tens of thousands of rows when all seeds are pooled).  Columns are
        # scaled to unit norm first; the Gram matrix squares the condition number, so fall back to QR
        # when it is poor (close refined times).
        G0 = Phi.T @ Phi
        norm = np.sqrt(np.diag(G0)).copy()
        norm[norm == 0] = 1.0
        P = Phi / norm
        G = G0 / np.outer(norm, norm)
        try:
            L = np.linalg.cholesky(G)
            ok = np.min(np.diag(L)) > 1e-5 * np.max(np.diag(L))
        except np.linalg.LinAlgError:
            ok = False
        if ok:
            x, _ = nnls(L.T, np.linalg.solve(L, P.T @ y), maxiter=50 * P.shape[1])
        else:
            Q, R = np.linalg.qr(P)
            x, _ = nnls(R, Q.T @ y, maxiter=50 * P.shape[1])
        w = x / norm
        return w, np.concatenate([Phi @ w - y, lat])

    def residual(self, theta, taus=None):
        return self.solve_moduli(theta, taus)[1]


def lateral_strain_rows(e: Experiment, sa, er, lateral_range: float):
    """(fitted samples, weight) of an unconfined test's lateral strain er: near the peak a bonded
    packing may dilate (micro-cracks), which the laws do not describe, so rate tests fit it only while
    the stress sa is below ``lateral_range`` x its peak; the weight is LATERAL_WEIGHT / the largest
    fitted |er| (per row; the callers divide by their own sqrt of the row count)."""
    mask = sa <= lateral_range * float(np.max(sa)) if e.kind == "rate" else np.ones(sa.size, dtype=bool)
    return mask, LATERAL_WEIGHT / max(float(np.max(np.abs(er[mask]))), 1e-300)


def _power_integral(t, x, n):
    """∫ |x|^n dt over each sample interval, x linear in between (exact; the trapezoid rule is not near
    x = 0 when n < 1, where |x|^n has an infinite slope, and the first interval of every test starts
    there)."""
    dt = np.diff(t)
    a, b = np.abs(x[:-1]), np.abs(x[1:])
    cross = x[:-1] * x[1:] < 0
    # a sign change inside the interval: the two pieces run from 0 up to |a| and to |b|
    with np.errstate(divide="ignore", invalid="ignore"):
        same = np.where(np.abs(b - a) > 1e-9 * np.maximum(a, b),
                        (b ** (n + 1.0) - a ** (n + 1.0)) / ((n + 1.0) * (b - a)), 0.5 * (a ** n + b ** n))
        split = (a ** (n + 1.0) + b ** (n + 1.0)) / ((n + 1.0) * (a + b))
    return dt * np.where(cross, split, same)


def residual_scale(e: Experiment, eps, sa) -> float:
    """Stress scale of an experiment's equation-error rows: its peak stress, or for creep tests
    E_glassy ε_final, so that the residual reads as a strain error relative to the final strain (the
    metric the creep fit is judged by): δσ ≈ E_glassy δε, E_glassy ≈ σ_hold/ε_hold."""
    if e.kind == "creep":
        k_hold = int(np.argmax(sa >= 0.95 * e.level)) if np.any(sa >= 0.95 * e.level) else 0
        e_glassy = max(float(sa[k_hold]) / max(float(eps[k_hold]), 1e-300), 1e-300)
        return e_glassy * max(abs(float(np.median(eps[-5:]))), 1e-300)
    return max(float(np.max(np.abs(sa))), 1e-300)


def from_rest(t, *columns):
    """(samples added, t, columns...) with the state at rest (t = 0, every value 0) in front when the
    times start later: the micro runs start from rest at t = 0 and write their first sample one
    interval in, which read alone would be a jump from rest (the glassy response) instead of the ramp
    it was.  The added sample (0 or 1) is not a measurement: predictions drop it again."""
    if t[0] > 0:
        return (1, np.concatenate([[0.0], t]), *(np.concatenate([[0.0], c]) for c in columns))
    return (0, t, *columns)


def at_rest(e: Experiment, name: str) -> np.ndarray:
    """The fitted part of a column, with the state at rest in front (:func:`from_rest`)."""
    return from_rest(e.part("time"), e.part(name))[2]


def _initial_nu(experiments: list[Experiment]) -> float:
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


def _initial_norton(creep: list[Experiment], sigma_ref: float):
    """(log10 ε̇_ref, n) from the late creep rates (slope of the last 30 % of each hold) vs stress."""
    pts = []
    for e in creep:
        t, eps, s = e.part("time"), e.part("axial_strain"), e.part("axial_stress")
        k = int(0.7 * t.size)
        if t.size - k >= 2:
            slope = np.polyfit(t[k:], eps[k:], 1)[0]
            if slope > 0:
                pts.append((math.log10(float(np.mean(s[k:]))), math.log10(slope)))
    if not pts:
        return -6.0, 3.0
    x, y = np.array(pts).T
    if np.ptp(x) > 1e-6:
        n, a = np.polyfit(x, y, 1)
        n = float(np.clip(n, N_BOUNDS[0], 10.0))
    else:
        n = 3.0
    a = float(np.mean(y - n * x))
    return a + n * math.log10(sigma_ref), n


_LS = dict(method="trf", x_scale="jac", ftol=1e-10, xtol=1e-10, gtol=1e-10, diff_step=1e-7, tr_solver="lsmr")


def _candidate_spectra(w: np.ndarray, taus: np.ndarray) -> list[np.ndarray]:
    """Starting times for the refinement, from the grid NNLS moduli ``w`` (on ``taus``).

    Neighbouring active grid terms usually stand for one time between them: (i) runs of neighbours
    split at interior minima of the weights, each merged into one term at the weighted log-mean time;
    (ii) whole runs merged.  (Freeing every active grid time as well was tried: it rarely wins the
    ranking and costs ten times more.)
    """
    idx = np.nonzero(w > 0)[0]
    if idx.size == 0:
        return []
    runs = np.split(idx, np.nonzero(np.diff(idx) > 1)[0] + 1)
    split = []
    for run in runs:
        cut = [k for k in range(1, run.size - 1) if w[run[k]] < w[run[k - 1]] and w[run[k]] <= w[run[k + 1]]]
        split += np.split(run, cut) if cut else [run]

    def merged(groups):
        return np.array([math.exp(np.sum(w[g] * np.log(taus[g])) / np.sum(w[g])) for g in groups])
    out = []
    for cand in (merged(split), merged(runs)):
        if not any(c.size == cand.size and np.allclose(c, cand, rtol=1e-12) for c in out):
            out.append(cand)
    return out


def fit_viscoelastic(experiments: list[Experiment], taus: np.ndarray, norton: bool,
                     sigma_ref: float, refine: bool = True, lateral_range: float = 1.0,
                     polish_output: bool = True) -> Params:
    """Step 1 of the procedure on one set of experiments (one seed or all).

    Stage a: NNLS moduli on the fixed grid ``taus`` inside least_squares over θ.  Stage b (``refine``):
    the relaxation times are freed too, from the starts of :func:`_candidate_spectra`; the grid fit and
    the refined ones are ranked by N ln(cost) + 2 (free parameters) (Akaike), so a discrete spectrum
    between grid points is found exactly with its own number of terms, and a broad spectrum keeps as
    many terms as the data support.
    """
    vp = _VarPro(experiments, taus, norton, sigma_ref, lateral_range)
    nu0 = _initial_nu(experiments) if vp.has_lateral else 0.25
    if norton:
        x0, n0 = _initial_norton([e for e in experiments if e.kind == "creep"], sigma_ref)
        # a few starts: the late creep rate also holds delayed viscoelastic creep, so it overestimates
        # hardening lowers the rate at p = 1 below the observed one by α log10(p), p ~ 1e-3: go down far
        starts = [(nu0, x0 + dx, nn, al) for dx in (0.5, 0.0, -0.5, -1.0, -1.5, -2.0, -3.0)
                  for nn in sorted({n0, 0.1, 0.3, 1.0, 3.0}) for al in (0.0, 0.5, 1.5)]
        lo, hi = [-0.9, -15.0, N_BOUNDS[0], ALPHA_BOUNDS[0]], [0.499, 3.0, N_BOUNDS[1], ALPHA_BOUNDS[1]]
    else:
        starts, lo, hi = [(nu0,)], [-0.9], [0.499]
    costs = [float(np.sum(vp.residual(np.array(s)) ** 2)) for s in starts]
    th0 = np.array(starts[int(np.argmin(costs))])
    sol = least_squares(vp.residual, th0, bounds=(lo, hi), max_nfev=400, **_LS)
    theta = sol.x
    w, res = vp.solve_moduli(theta)
    nth, nres = theta.size, res.size

    def score(cost, k):
        return nres * math.log(max(cost, 1e-300)) + 2.0 * k
    cost = float(np.sum(res ** 2))
    best = (score(cost, nth + int(np.sum(w[1:] > 0))), theta, taus.copy(), w, cost,
            f"grid: {sol.message} ({sol.nfev} evaluations)")
    if refine:
        step = math.log10(taus[-1] / taus[0]) / (taus.size - 1) if taus.size > 1 else 1.0
        tlo, thi = math.log10(taus[0]) - max(step, 0.5), math.log10(taus[-1]) + max(step, 0.5)
        for tau_c in _candidate_spectra(w[1:], taus):
            def r(x):
                return vp.residual(x[:nth], 10.0 ** x[nth:])
            x0 = np.concatenate([theta, np.log10(tau_c)])
            ref = least_squares(r, x0, bounds=(lo + [tlo] * tau_c.size, hi + [thi] * tau_c.size),
                                max_nfev=200, **_LS)
            tr = 10.0 ** ref.x[nth:]
            w_r, res_r = vp.solve_moduli(ref.x[:nth], tr)
            c_r = float(np.sum(res_r ** 2))
            keep = w_r[1:] > 0
            sc = score(c_r, nth + 2 * int(np.sum(keep)))
            if sc < best[0]:
                order = np.argsort(tr[keep])
                best = (sc, ref.x[:nth], tr[keep][order], np.concatenate([w_r[:1], w_r[1:][keep][order]]),
                        c_r, f"grid: {sol.message}; times refined from {tau_c.size} terms: {ref.message} "
                             f"({ref.nfev} evaluations)")
    _, theta, times, w, cost, status = best
    w, e0 = nnls_moduli(w, "relaxation")
    A = n = alpha = None
    if norton:
        n, alpha = float(theta[2]), _off_below(float(theta[3]))
        A = 10.0 ** float(theta[1]) / sigma_ref ** n
    p = Params(e0, float(theta[0]), times, w[1:] / e0, A, n, alpha, sigma_ref=sigma_ref, cost=cost,
               status=status)
    return polish(experiments, p, lateral_range) if polish_output else p


@dataclass
class _OutputRows:
    """One experiment's share of the output-error residual."""
    experiment: Experiment
    t: np.ndarray              # times, the state at rest in front where the curve starts later
    control: np.ndarray        # the measured control history on those times
    skip: int                  # 1 where the prepended rest state is not a sample
    measured: np.ndarray       # axial stress (strain control) or axial strain (stress control)
    weight: float              # 1 / the experiment's error scale
    lateral: np.ndarray | None  # confined: lateral stress; unconfined: lateral strain (NaN: not fitted)
    lateral_weight: float
    per_sample: float          # 1 / sqrt(samples): the rows' norm is the RMS


class _OutputError:
    """Residual of the integrated law against the curves: the rows of :func:`experiment_error` (so the
    sum of squares is the sum of the squared reported errors), the lateral stress of confined tests
    on the same scale, and the lateral strain of unconfined ones at LATERAL_WEIGHT."""

    def __init__(self, experiments: list[Experiment], lateral_range: float = 1.0):
        self.items: list[_OutputRows] = []
        for e in experiments:
            skip, t, ctrl = from_rest(e.part("time"), e.part("axial_strain" if e.control == "strain"
                                                             else "axial_stress"))
            sa, ea = e.part("axial_stress"), e.part("axial_strain")
            ref = float(np.max(np.abs(sa))) if e.control == "strain" else abs(float(np.median(ea[-5:])))
            lat, w_lat = None, 0.0
            if e.confined:
                lat, w_lat = e.part("lateral_stress"), 1.0 / float(np.max(np.abs(sa)))
            elif np.any(e.lateral_strain != 0):
                er = e.part("lateral_strain")
                mask, w_lat = lateral_strain_rows(e, sa, er, lateral_range)
                lat = np.where(mask, er, np.nan)
            self.items.append(_OutputRows(e, t, ctrl, skip,
                                          ea if e.control == "stress" else sa, 1.0 / max(ref, 1e-300),
                                          lat, w_lat, 1.0 / math.sqrt(sa.size)))

    def axial_rows(self):
        """(start, stop) of each experiment's axial rows in the residual (their norm is its error)."""
        k = 0
        for it in self.items:
            yield k, k + it.measured.size
            k += it.measured.size * (2 if it.lateral is not None else 1)

    def __call__(self, arrays) -> np.ndarray:
        out = []
        for it in self.items:
            e = it.experiment
            r = _integrate(it.t, it.control, e.control == "stress", e.confined, *arrays, PREDICTION_SUBSTEPS)
            pred = r[0 if e.control == "stress" else 1, it.skip:]
            out.append((pred - it.measured) * (it.weight * it.per_sample))
            if it.lateral is not None:
                pl = r[3, it.skip:] if e.confined else -r[2, it.skip:]
                out.append(np.nan_to_num((pl - it.lateral) * (it.lateral_weight * it.per_sample)))
        return np.concatenate(out)


def polish(experiments: list[Experiment], p: Params, lateral_range: float = 1.0) -> Params:
    """Stage c: move every parameter of ``p`` (moduli, relaxation times, ν, creep rate, n, α) by least
    squares on the output error of the integrated law, keep the result if it lowers that error.

    The equation error of stages a-b drives the dashpot with the *measured* stress; with n < 1 that
    misplaces creep near zero stress, where the law's own stress differs most from the micro one, so
    the parameters it gives are a start, not the answer (measured on the full micro set in
    coupling/README.md, "Output-error polish")."""
    oe = _OutputError(experiments, lateral_range)
    active = np.nonzero(p.weights > 0)[0]
    taus = p.times[active]
    m = taus.size
    e_arms = p.youngs_modulus * p.weights[active]
    e_inf = p.youngs_modulus * (1.0 - p.weights.sum())
    floor = math.log10(p.youngs_modulus) - 8.0           # a modulus this small is a term switched off
    norton = p.A is not None
    x0 = [max(math.log10(max(e_inf, 1e-300)), floor), *np.maximum(np.log10(e_arms), floor),
          *np.log10(taus), p.poisson]
    lo = [floor] * (1 + m) + [math.log10(taus.min()) - 2.0] * m + [-0.9]
    hi = [math.log10(p.youngs_modulus) + 3.0] * (1 + m) + [math.log10(taus.max()) + 2.0] * m + [0.499]
    if norton:
        x0 += [math.log10(p.A * p.sigma_ref ** p.n), p.n, p.alpha]
        lo += [-15.0, N_BOUNDS[0], ALPHA_BOUNDS[0]]
        hi += [3.0, N_BOUNDS[1], ALPHA_BOUNDS[1]]
    x0 = np.clip(np.array(x0, dtype=float), lo, hi)

    def unpack(x):
        moduli = 10.0 ** x[:1 + m]
        moduli[x[:1 + m] <= floor + 1e-9] = 0.0
        e0 = float(moduli.sum())
        w, tau, nu = moduli[1:] / e0, 10.0 ** x[1 + m:1 + 2 * m], float(x[1 + 2 * m])
        A = n = alpha = None
        if norton:
            n, alpha = float(x[-2]), _off_below(float(x[-1]))
            A = 10.0 ** float(x[-3]) / p.sigma_ref ** n
        return e0, w, tau, nu, A, n, alpha

    def arrays(x):
        e0, w, tau, nu, A, n, alpha = unpack(x)
        g0, k0 = e0 / (2.0 * (1.0 + nu)), e0 / (3.0 * (1.0 - 2.0 * nu))
        return (2.0 * g0, w, tau, k0, w, tau, A or 0.0, n or 1.0, alpha or 0.0)

    def residual(x):
        return oe(arrays(x))
    r0 = residual(x0)
    start = float(np.sum(r0 ** 2))
    worst = max(float(np.sqrt(np.sum(r0[i:j] ** 2))) for i, j in oe.axial_rows())
    if worst < POLISH_ABOVE:
        return p
    sol = least_squares(residual, x0, bounds=(lo, hi), max_nfev=40 * x0.size, method="trf",
                        x_scale="jac", ftol=1e-7, xtol=1e-7, gtol=1e-8, diff_step=1e-6)
    if not sol.cost * 2.0 < start:
        return p
    e0, w, tau, nu, A, n, alpha = unpack(sol.x)
    tau, w = _merged_terms(tau, w)
    return Params(e0, nu, tau, w, A, n, alpha, sigma_ref=p.sigma_ref,
                  cost=float(2.0 * sol.cost),
                  status=f"{p.status}; output-error polish: {sol.message} ({sol.nfev} evaluations, "
                         f"squared error {start:.4g} -> {2.0 * sol.cost:.4g})")


def _merged_terms(tau, w, rtol: float = 0.01):
    """Sorted Prony terms without the switched-off ones; terms the optimiser drove to within 1 % of one
    time (often onto a bound; no data tell them apart) are one term at their weighted log-mean time."""
    order = np.argsort(tau)
    groups: list[list[int]] = []
    for i in order:
        if w[i] <= 1e-9:
            continue
        if groups and tau[i] <= tau[groups[-1][0]] * (1.0 + rtol):
            groups[-1].append(i)
        else:
            groups.append([i])
    out_w = np.array([w[g].sum() for g in groups])
    out_t = np.array([math.exp(np.sum(w[g] * np.log(tau[g])) / w[g].sum()) for g in groups])
    return out_t, out_w


def nnls_moduli(w: np.ndarray, what: str):
    """NNLS moduli without round-off terms (~1e-15 E0 instead of 0; such terms are not on the card) and
    their sum E0; a FitError when nothing positive is left."""
    w = np.where(w < 1e-9 * w.sum(), 0.0, w)
    e0 = float(w.sum())
    if not e0 > 0:
        raise FitError(f"no positive {what} modulus fits the data (all NNLS moduli are zero): check the "
                       "sign convention (compression positive) and the curves")
    return w, e0


def _off_below(alpha: float, tiny: float = 1e-8) -> float:
    """The optimiser keeps bounded parameters strictly inside: α ~ 1e-10 is its bound 0 (no hardening)."""
    return 0.0 if alpha < tiny else alpha


def fit_strength(experiments: list[Experiment], rate_0: float):
    """(σ_0, k, note) from the peaks of the unconfined rate tests that went past their peak."""
    pts = [(e.level, e.peak_stress) for e in experiments
           if e.kind == "rate" and not e.confined and e.has_peak]
    if not pts:
        return None, None, "no unconfined rate test went past its peak: no strength"
    r, s = np.array(pts, dtype=float).T
    x = np.log(r / rate_0)
    if np.ptp(x) < 1e-9:
        return float(np.exp(np.mean(np.log(s)))), 0.0, "one strain rate only: k = 0 (not determined)"
    k0, ls0 = np.polyfit(x, np.log(s), 1)
    sol = least_squares(lambda p: np.exp(p[0] + p[1] * x) / s - 1.0, [ls0, max(k0, 0.0)],
                        bounds=([-np.inf, 0.0], [np.inf, 5.0]), method="trf",
                        ftol=1e-14, xtol=1e-14, gtol=1e-14)
    note = "k at its bound 0 (peaks do not rise with the rate)" if sol.x[1] <= 1e-12 else ""
    return float(np.exp(sol.x[0])), float(sol.x[1]), note


# -- predictions and errors ----------------------------------------------------------------------------
def predict(card: MaterialCard, e: Experiment, end: int | None = None,
            substeps: int = PREDICTION_SUBSTEPS) -> PathResponse:
    """The card's response to the experiment's measured control history (first ``end`` samples),
    integrated from rest at t = 0 when the curve starts later (see :func:`from_rest`)."""
    end = e.fit_end if end is None else end
    name = "axial_strain" if e.control == "strain" else "axial_stress"
    skip, t, ctrl = from_rest(e.time[:end], getattr(e, name)[:end])
    r = simulate(card, t, confined=e.confined, substeps=substeps,
                 **{"strain" if e.control == "strain" else "stress": ctrl})
    return PathResponse(*(getattr(r, f)[skip:] for f in PathResponse.__dataclass_fields__))


def experiment_error(e: Experiment, pred: PathResponse) -> float:
    """Stress RMS / peak (rate, relaxation) or strain RMS / final strain (creep) over the fitted part."""
    k = pred.time.size
    if e.control == "strain":
        ref = float(np.max(np.abs(e.axial_stress[:k])))
        return float(np.sqrt(np.mean((pred.axial_stress - e.axial_stress[:k]) ** 2)) / ref)
    ref = abs(float(np.median(e.axial_strain[max(0, k - 5):k])))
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
    s_tail = float(np.mean(sig[int(0.9 * sig.size):]))
    extra = t[-1] + np.geomspace(max(dur, 1e-300) * 1e-2, 100.0 * max(dur, 1e-300), 200)
    skip, tt, ss = from_rest(np.concatenate([t, extra]), np.concatenate([sig, np.full(extra.size, s_tail)]))
    r = simulate(card, tt, stress=ss, confined=e.confined, substeps=PREDICTION_SUBSTEPS)
    t_law = _first_crossing(tt[skip + k0:], r.axial_strain[skip + k0:], target)
    if t_micro is not None:
        out["time_micro_s"] = t_micro - float(t[k0])
    if t_law is not None:
        out["time_law_s"] = t_law - float(t[k0])
    if t_micro is not None and t_law is not None and t_micro > t[k0]:
        out["time_error"] = (t_law - t_micro) / (t_micro - float(t[k0]))
    else:
        out["time_error_note"] = "not reached by the law within 100x the hold" if t_law is None else \
            "the micro curve does not reach the target strain after the hold starts"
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


# -- the result ----------------------------------------------------------------------------------------
@dataclass
class FitResult:
    """Everything the fit produced: the card (pooled fit with its extra tables), the per-seed fits,
    the errors and what the plots need."""
    card: MaterialCard
    params: Params                              # pooled fit (= the card's numbers)
    seed_params: dict[int, Params]              # each seed fitted alone
    uncertainty: dict
    fit_errors: dict[str, float]                # fitted experiments: relative RMS (see experiment_error)
    holdout: dict
    validity: dict
    provenance: dict
    experiments: list[Experiment]
    predictions: dict[str, PathResponse]        # the card's response to each experiment's control
    tau_grid: np.ndarray
    diagnostics: dict = field(default_factory=dict)
    folder: Path = Path(".")

    @property
    def seed_cards(self) -> dict[int, MaterialCard]:
        return {s: p.card(source=f"fit seed {s}") for s, p in self.seed_params.items()}


LAWS = ("prony-norton", BRANCHES)


def fit_experiments(folder, holdout=None, n_prony: int | None = None, *, times=None,
                    per_decade: int = 2, refine: bool | None = None,
                    lateral_range: float = 1.0, law: str = BRANCHES) -> FitResult:
    """Fit the law to the experiments in ``folder`` (see the module docstring and coupling/README.md).

    ``law``: "norton-branches" (default, :mod:`coupling.fit_branches`; ``n_prony``, ``times``,
    ``per_decade`` and ``refine`` are then not used) or "prony-norton".

    ``holdout``: see :func:`select_holdout` (None = one interior rate and one creep level).
    ``n_prony``: number of log-spaced relaxation times (None: ``per_decade`` per decade at round times).
    ``times``: an explicit τ grid instead (e.g. one that contains known times).
    ``refine``: free the relaxation times after the grid fit (default: yes, unless ``times`` is given).
    ``lateral_range``: fit the lateral strain of rate tests only while the stress is below this
    fraction of the peak (1 = the whole pre-peak part; lower it when the packing dilates before failure,
    see the lateral-strain errors in the diagnostics).
    """
    if not (_is_number(lateral_range) and 0.0 < lateral_range <= 1.0):
        raise FitError(f"lateral_range = {lateral_range!r}: expected a fraction of the peak in (0, 1]")
    if law not in LAWS:
        raise FitError(f"law = {law!r}: expected one of {', '.join(LAWS)}")
    if refine is None:
        refine = times is None
    data = load_experiments(folder)
    held, notes = select_holdout(data.experiments, holdout)
    fitted = [e for e in data.experiments if not e.holdout]
    if not any(e.control == "strain" for e in fitted):
        raise FitError(f"{data.folder}: no rate or relaxation experiment left to fit (after the hold-out "
                       f"{held}): the relaxation modulus needs a strain-controlled test")
    if not any(e.confined for e in fitted) and not any(
            not e.confined and np.any(e.lateral_strain != 0) for e in fitted):
        raise FitError(f"{data.folder}: lateral_strain is 0 in every unconfined test and there is no "
                       "confined test: Poisson's ratio cannot be determined")
    if times is not None:
        taus = np.asarray(times, dtype=float)
        if taus.ndim != 1 or taus.size == 0 or not np.all(np.isfinite(taus)) or np.any(taus <= 0):
            raise FitError(f"times = {times!r}: expected a non-empty list of relaxation times > 0")
        taus = np.sort(taus)
    else:
        taus = tau_grid(fitted, n_prony, per_decade)
    creep = [e for e in fitted if e.kind == "creep"]
    norton = bool(creep)
    sigma_ref = float(np.exp(np.mean(np.log([e.level for e in creep])))) if creep else 1.0
    rates = [e.level for e in fitted if e.kind == "rate" and not e.confined]
    rate_0 = 10.0 ** round(math.log10(float(np.exp(np.mean(np.log(rates)))))) if rates else 1.0

    branches = law == BRANCHES
    grid = rate_grid(fitted) if branches else None
    responses: dict = {}     # the branches' unit responses, shared by the pooled and the per-seed fits

    def fit_set(exps):
        if branches:
            p = fit_branches(exps, grid, lateral_range, responses)
        else:
            p = fit_viscoelastic(exps, taus, norton, sigma_ref, refine, lateral_range)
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
        if len(exps) == len(fitted):   # a single seed: its fit is the pooled one
            seed_params[s], seed_notes[s] = pooled, strength_note
            continue
        try:
            seed_params[s], seed_notes[s] = fit_set(exps)
        except FitError as exc:  # one seed short of data must not sink the pooled fit; it is reported
            seed_notes[s] = f"not fitted: {exc}"
    card0 = pooled.card(source="fit")
    predictions = {e.name: predict(card0, e) for e in data.experiments}
    fit_errors = {e.name: experiment_error(e, predictions[e.name]) for e in fitted}
    hold = _holdout_table(card0, data.experiments, held, notes, predictions)
    unc = _uncertainty(pooled, seed_params, taus)
    validity = _validity(fitted, taus)
    if branches:
        validity.pop("relaxation_times_s")
        validity["branch_rates_per_s"] = [float(grid[0]), float(grid[-1])]
    prov = _provenance(data, taus, held, norton, sigma_ref, law, grid)
    if branches:
        diag = _branch_diagnostics(pooled, fitted, strength_note, seed_notes, seed_params, lateral_range)
    else:
        diag = _diagnostics(pooled, fitted, taus, norton, sigma_ref, strength_note, seed_notes, seed_params,
                            lateral_range)
    diag["lateral_strain_error"] = {e.name: lateral_error(e, predictions[e.name]) for e in data.experiments
                                    if not e.confined and np.any(e.lateral_strain != 0)}
    extra = {"uncertainty": unc,
             "fit_error": {"metric": "RMS of stress before the peak / peak stress (rate, relaxation); "
                                     "RMS of strain / final strain (creep)",
                           "max": max(fit_errors.values()),
                           "experiments": fit_errors},
             "holdout": hold, "validity": validity, "provenance": prov}
    card = pooled.card(_plain(extra), source="fit")
    return FitResult(card, pooled, seed_params, unc, fit_errors, hold, validity, prov, data.experiments,
                     predictions, taus, diag, data.folder)


def _holdout_table(card, experiments, held, notes, predictions) -> dict:
    out: dict[str, Any] = {"experiments": list(held), "target_rms": HOLDOUT_TARGET}
    if notes:
        out["notes"] = notes
    results = {}
    for e in experiments:
        if not e.holdout:
            continue
        r: dict[str, Any] = {"kind": e.kind, "confined": e.confined, "rms_error": experiment_error(
            e, predictions[e.name])}
        if e.kind == "rate" and not e.confined and e.has_peak and card.strength is not None:
            pred = float(card.strength.strength(e.level))
            r.update(peak_micro_Pa=e.peak_stress, strength_law_Pa=pred,
                     strength_error=(pred - e.peak_stress) / e.peak_stress)
        if e.kind == "creep":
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


def _uncertainty(pooled: Params, seeds: dict[int, Params], grid: np.ndarray) -> dict:
    ps = list(seeds.values())
    out: dict[str, Any] = {"method": "standard deviation (ddof = 1) over the fits of each seed alone; the "
                                     "card holds the fit to all seeds together",
                           "seeds": sorted(seeds)}
    if len(ps) < 2:
        out["note"] = "fewer than two seeds fitted: no seed-to-seed scatter"
        return out
    flat = [p.flat() for p in ps]
    keys = [k for k in pooled.flat() if all(k in f for f in flat)]
    out["std"] = {k: _std([f[k] for f in flat]) for k in keys}
    out["mean"] = {k: float(np.mean([f[k] for f in flat])) for k in keys}
    # the seeds' spectra may sit on different (refined) times: compare them through E(t) on the grid
    Et = np.array([relaxation_modulus(p.card(), grid) for p in ps])
    out["relaxation_modulus"] = {"times": grid, "mean_Pa": Et.mean(axis=0), "std_Pa": Et.std(axis=0, ddof=1)}
    if pooled.law != BRANCHES and all(
            p.times.shape == ps[0].times.shape and np.array_equal(p.times, ps[0].times) for p in ps):
        # the same times for every seed (a fixed grid, no refinement): the weights compare one by one
        W = np.array([p.weights for p in ps])
        out["prony"] = {"times": ps[0].times, "shear_weights_mean": W.mean(axis=0),
                        "shear_weights_std": W.std(axis=0, ddof=1)}
    return out


def _validity(fitted: list[Experiment], taus) -> dict:
    def rng(vals):
        return [float(min(vals)), float(max(vals))]
    out: dict[str, Any] = {
        "stress_Pa": [0.0, float(max(np.max(np.abs(e.part("axial_stress"))) for e in fitted))],
        "strain": [0.0, float(max(np.max(np.abs(e.part("axial_strain"))) for e in fitted))],
        "time_s": [float(min(_resolution(e) for e in fitted)),
                   float(max(e.time[e.fit_end - 1] - e.time[0] for e in fitted))],
        "relaxation_times_s": rng(taus),
        "confined_tests": any(e.confined for e in fitted)}
    rates = [e.level for e in fitted if e.kind == "rate"]
    if rates:
        out["strain_rate_per_s"] = rng(rates)
    creep = [e.level for e in fitted if e.kind == "creep"]
    if creep:
        out["creep_stress_Pa"] = rng(creep)
    relax = [e.level for e in fitted if e.kind == "relaxation"]
    if relax:
        out["relaxation_strain"] = rng(relax)
    return out


def _provenance(data: ExperimentSet, taus, held, norton, sigma_ref, law="prony-norton", grid=None) -> dict:
    try:
        from importlib.metadata import version

        fit_version = version("icebond")
    except Exception:  # not installed (running from a checkout): say so rather than guess
        fit_version = "unknown"
    out = {"case": data.case, "case_sha256": data.case_sha256, "seeds": data.seeds,
           "icebond_version": data.icebond_version, "fit_icebond_version": fit_version,
           "date": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
           "experiments_folder": str(data.folder.resolve()), "experiments_sha256": data.sha256,
           "n_experiments": len(data.experiments),
           "method": "variable projection: NNLS moduli on a fixed tau grid inside least_squares over "
                     "(nu, log10 creep rate at sigma_ref, n, alpha); bulk spectrum = shear spectrum; "
                     "output-error polish of every parameter; strength from unconfined peaks; card = fit "
                     "to all seeds together",
           "tau_grid_s": taus}
    if law == BRANCHES:
        out["method"] = ("NNLS branch moduli over a dictionary (grid of branch rates x grid of (n, alpha)) on "
                         "the unconfined curves, then nu by least_squares on the confined curves and the "
                         "lateral strain; strength from unconfined peaks; card = fit to all seeds together")
        out["branch_exponent_grid"] = {"n": list(N_GRID), "alpha": list(ALPHA_GRID)}
        out.pop("tau_grid_s")
        out["branch_rate_grid_per_s"] = grid
    elif norton:
        out["norton_sigma_ref_Pa"] = sigma_ref
    return out


def _seed_and_bound_notes(out: dict, notes: list, pooled, seed_params, seed_notes) -> None:
    """The diagnostics both laws share: ν at a bound (pooled or any seed), the notes, the seeds' status."""
    for p in ([pooled] + list(seed_params.values())):
        if not -0.9 + 1e-6 < p.poisson < 0.499 - 1e-6:
            notes.append(f"Poisson's ratio {p.poisson:.4g} is at a bound of (-0.9, 0.499)")
            break
    if notes:
        out["notes"] = notes
    out["seed_notes"] = {str(s): n for s, n in seed_notes.items() if n}
    out["seed_status"] = {str(s): p.status for s, p in seed_params.items()}


def _branch_diagnostics(pooled, fitted, strength_note, seed_notes, seed_params, lateral_range) -> dict:
    """Optimiser status, modulus at the edge of the exponent grid, and ν from each source alone: the
    unconfined lateral strain (ε_r = ν ε exactly for this law) and the confined curves."""
    out: dict[str, Any] = {"optimizer": pooled.status, "cost": pooled.cost}
    if strength_note:
        out["strength_note"] = strength_note
    notes = []
    w = pooled.weights / max(pooled.weights.sum(), 1e-300)
    for name, vals, grid in (("n", pooled.n, N_GRID), ("α", pooled.alpha, ALPHA_GRID)):
        for edge in (grid[0], grid[-1]):
            share = float(w[vals == edge].sum())
            if share > EDGE_SHARE and edge != 0.0:
                notes.append(f"{share:.0%} of the branch modulus has {name} = {edge:g}, the edge of the "
                             f"dictionary's grid {grid}")
    num = den = 0.0
    for e in fitted:
        if not e.confined and np.any(e.lateral_strain != 0):
            ea, er = e.part("axial_strain"), e.part("lateral_strain")
            num += float(ea @ er)
            den += float(ea @ ea)
    if den > 0:
        out["poisson_from_lateral_strain"] = num / den
        if num / den >= 0.5:
            notes.append(f"the unconfined lateral strain alone gives Poisson's ratio {num / den:.3g} >= 0.5: the "
                         "packing dilates (its particles rearrange), which the law (lateral strain = nu x axial "
                         "strain) does not model; nu comes from the confined tests")
    _seed_and_bound_notes(out, notes, pooled, seed_params, seed_notes)
    nu_c = poisson_from_confined(fitted, pooled, lateral_range)
    if nu_c is not None:
        out["poisson_from_confined_tests"] = nu_c
    return out


def _diagnostics(pooled, fitted, taus, norton, sigma_ref, strength_note, seed_notes, seed_params,
                 lateral_range) -> dict:
    """Consistency checks that are not parameters: ν from each source alone, optimiser messages."""
    out: dict[str, Any] = {"optimizer": pooled.status, "cost": pooled.cost}
    if strength_note:
        out["strength_note"] = strength_note
    notes = []
    if norton:
        if pooled.n <= N_BOUNDS[0] * (1 + 1e-6) or pooled.n >= N_BOUNDS[1] * (1 - 1e-6):
            notes.append(f"Norton n = {pooled.n:.4g} is at a bound of [{N_BOUNDS[0]:g}, {N_BOUNDS[1]:g}]: the "
                         "stress dependence of creep is not identified by these experiments")
        if pooled.alpha >= ALPHA_BOUNDS[1] * (1 - 1e-6):
            notes.append(f"the hardening exponent α = {pooled.alpha:.4g} is at its bound {ALPHA_BOUNDS[1]:g}")
        creep_exps = [e for e in fitted if e.kind == "creep"]
        hold = max(float(e.time[e.fit_end - 1] - e.time[0]) for e in creep_exps)
        final = min(abs(float(e.axial_strain[e.fit_end - 1])) for e in creep_exps)
        a1 = 1.0 + pooled.alpha
        dashpot = (a1 * pooled.A * min(e.level for e in creep_exps) ** pooled.n * hold) ** (1.0 / a1)
        if dashpot < 1e-3 * final:
            notes.append(f"the Norton dashpot adds {dashpot:.3g} strain over the longest hold ({hold:.3g} s) at "
                         "the lowest creep stress, < 0.1 % of the creep strain: the creep seen is viscoelastic "
                         "(longer holds are needed to identify steady creep)")
    _seed_and_bound_notes(out, notes, pooled, seed_params, seed_notes)
    theta = [pooled.poisson]
    if norton:
        theta += [math.log10(pooled.A * sigma_ref ** pooled.n), pooled.n, pooled.alpha]
    vp = _VarPro(fitted, taus, norton, sigma_ref, lateral_range)
    # ν from the lateral strain alone: closed-form LS of ε_r - c/2 = ν (ε - c) given the fitted creep
    num = den = 0.0
    for b in vp.blocks:
        if not b.exp.confined and b.w_lateral > 0:
            k = b.lat_mask
            c = vp.creep(b, theta)[k]
            x = (b.eps[k] - c) * b.w_lateral
            num += float(x @ ((b.er[k] - 0.5 * c) * b.w_lateral))
            den += float(x @ x)
    if den > 0:
        out["poisson_from_lateral_strain"] = num / den
    conf = [b for b in vp.blocks if b.exp.confined]
    if conf:
        # ν from the confined tests alone, the moduli E∞, E_i of the pooled fit held fixed
        E = pooled.youngs_modulus * np.concatenate([[1.0 - pooled.weights.sum()], pooled.weights])
        sub = _VarPro([b.exp for b in conf], pooled.times, norton, sigma_ref)

        def r(nu):
            th = np.array([nu[0], *theta[1:]])
            Phi, y, _ = sub.system(th)
            return Phi @ E - y
        sol = least_squares(r, [pooled.poisson], bounds=([-0.9], [0.499]), xtol=1e-14, ftol=1e-14)
        out["poisson_from_confined_tests"] = float(sol.x[0])
    return out


# -- output --------------------------------------------------------------------------------------------
def _plain(obj):
    """Plain Python (TOML/JSON-writable) copy: numpy scalars and arrays become floats and lists."""
    if isinstance(obj, dict):
        return {str(k): _plain(v) for k, v in obj.items() if v is not None}
    if isinstance(obj, (list, tuple, np.ndarray)):
        return [_plain(v) for v in (obj.tolist() if isinstance(obj, np.ndarray) else obj)]
    if isinstance(obj, (bool, np.bool_)):
        return bool(obj)
    if isinstance(obj, (int, np.integer)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        return float(obj)
    return obj


def write_card(result: FitResult, path) -> list[Path]:
    """Write the card as TOML at ``path`` and as JSON at ``path.with_suffix('.json')`` (atomically)."""
    path = Path(path)
    if path.suffix.lower() == ".json":
        raise FitError(f"{path}: expected a .toml path for the card (the JSON copy goes next to it)")
    out = [result.card.write_toml(path), result.card.write_json(path.with_suffix(".json"))]
    return [Path(p) for p in out]


def write_json(path, data) -> Path:
    return write_text(Path(path), json.dumps(_plain(data), indent=2) + "\n")


__all__ = ["FitError", "FitResult", "Experiment", "Params", "fit_experiments", "write_card",
           "load_experiments", "select_holdout", "tau_grid", "predict", "experiment_error",
           "creep_time_check"]
