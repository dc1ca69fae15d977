"""Fit the card's ``norton-branches`` law: an equilibrium spring in parallel with Maxwell branches whose
dashpots are strain-hardening Norton dashpots, each branch with its own exponents (see coupling/README.md).

    σ = E∞ ε + Σ_i E_i s_i,   ṡ_i = ε̇ - a_i |s_i|^n_i p_i^(-α_i) sign(s_i),   ṗ_i = a_i |s_i|^n_i p_i^(-α_i)

(uniaxial stress; every branch creeps along its own elastic strain with the elastic ν, so on the confined
path a branch sees sqrt(m) ε, m = M/E, and the lateral strain of the unconfined path is -ν ε).  A unit
branch's strain s_i[ε](t) depends on the strain history only, so every measured stress is linear in the
moduli: the branches form a *dictionary* — every rate of a log-spaced grid with every (n, α) of a small
grid — and NNLS picks the moduli of all of them at once, as it picks Prony weights.  The micro packing
needs that freedom: its rate curves follow the ice bonds (n ~ 0.1, switching from relaxed to carrying
within a factor of a few in rate), its low-stress creep the particle skeleton (hardening), and one (n, α)
for all branches cannot do both.

Two stages, each test determining what it can: the unconfined axial stress does not depend on ν, so the
moduli come from the unconfined tests alone; ν then comes from the confined tests (axial and lateral
stress) and the unconfined lateral strain with those moduli fixed.  Fitting the confined curves into the
moduli as well lets them bend the spectrum: the micro packing's confined response (axial stiffening
~1.1x, lateral/axial stress ~0.05) is not that of any isotropic ν (coupling/README.md, "Measured").
The branches are driven by the measured strain, the control of the rate, relaxation and confined tests:
there this equation error *is* the output error; only the creep tests (stress control) differ.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.optimize import least_squares, nnls

from icebond.macro.card import MaterialCard, compact_per_branch

from ..card_response import BRANCHES, branch_responses
from ..data import Experiment, at_rest, resolution
from .common import (
    LawFit,
    finish_card,
    initial_nu,
    lateral_strain_rows,
    nnls_moduli,
    register_law_fit,
    residual_scale,
    seed_and_bound_notes,
    seed_spectra,
    spectrum_axes,
)

VARPRO_SUBSTEPS = 2  # branch sub-steps per sample interval in the equation-error stage
N_GRID = (0.1, 0.2, 0.4, 0.7, 1.0)  # the dictionary's exponents: n = 0.1 is the bonds' m, n = 1 with
ALPHA_GRID = (0.0, 0.4, 1.0, 2.0)  # α = 0 a linear Maxwell (Prony) term; α hardens the skeleton's creep
KEEP_ABOVE = 1e-3  # a branch whose response stays below this x the strain in every curve
# relaxes within the first sample: its modulus is not identified
EDGE_SHARE = 0.25  # a note when more of the branch modulus than this sits at an edge of the exponent grid


@dataclass
class BranchParams:
    """One fitted norton-branches parameter set (the pooled fit or one seed's): per branch a rate, a
    weight and exponents (n_i, α_i)."""

    youngs_modulus: float
    poisson: float
    rates: np.ndarray  # a_i, 1/s
    weights: np.ndarray  # E_i / E
    n: np.ndarray  # n_i
    alpha: np.ndarray  # α_i
    sigma_0: float | None = None
    rate_0: float | None = None
    k: float | None = None
    cost: float = 0.0
    status: str = ""
    law = BRANCHES

    @property
    def times(self) -> np.ndarray:
        """1/a_i: a branch's time at unit strain and p = 1 (the x axis of the spectrum plots)."""
        return 1.0 / self.rates

    def card(self, extra: dict | None = None, source: str = "fit") -> MaterialCard:
        keep = self.weights > 0
        br: dict[str, Any] = {
            "weights": [float(v) for v in self.weights[keep]],
            "rates": [float(v) for v in self.rates[keep]],
            "n": compact_per_branch(self.n[keep]),
        }
        alpha = compact_per_branch(self.alpha[keep])
        if np.any(self.alpha[keep] != 0):
            br["hardening"] = alpha
        return finish_card(
            {
                "law": BRANCHES,
                "branches": br,
                "elastic": {"youngs_modulus": self.youngs_modulus, "poisson": self.poisson},
            },
            self,
            extra,
            source,
        )

    def flat(self) -> dict[str, float]:
        """The scalar summary the seeds are compared by; n and α are modulus-weighted means over the
        branches (the dictionary's individual branches move between grid points from seed to seed)."""
        w = self.weights / self.weights.sum() if self.weights.sum() > 0 else self.weights
        out = {
            "youngs_modulus": self.youngs_modulus,
            "poisson": self.poisson,
            "n": float(w @ self.n),
            "hardening": float(w @ self.alpha),
            "equilibrium_fraction": float(1.0 - self.weights.sum()),
        }
        if self.sigma_0 is not None:
            out.update(sigma_0=self.sigma_0, k=self.k)
        return out


def rate_grid(experiments, per_decade: int = 2) -> np.ndarray:
    """Branch rates from 0.01 / (longest fitted duration) to 100 / (shortest early sample interval),
    ``per_decade`` per decade at round values: with n < 1 and hardening a branch acts over a wide band
    of rates around a_i, so the grid reaches two decades beyond the data on either side."""
    lo = 1e-2 / max(float(e.time[e.fit_end - 1]) for e in experiments)
    hi = 1e2 / min(resolution(e) for e in experiments)
    j0, j1 = math.floor(per_decade * math.log10(lo)), math.ceil(per_decade * math.log10(hi))
    return 10.0 ** (np.arange(j0, j1 + 1) / per_decade)


def dictionary(rates, n_grid=None, alpha_grid=None):
    """Every (rate, n, α) of the grids (default N_GRID, ALPHA_GRID) as three flat arrays (the NNLS columns)."""
    combos = [
        (a, n, al)
        for n in (N_GRID if n_grid is None else n_grid)
        for al in (ALPHA_GRID if alpha_grid is None else alpha_grid)
        for a in rates
    ]
    return tuple(np.array(c, dtype=float) for c in zip(*combos))


class _BranchVarPro:
    """The rows of every fitted curve.  Unit responses to the measured strain are memoised in ``cache``
    (by experiment name, times and dictionary): the pooled fit and the per-seed fits use the same curves."""

    def __init__(self, experiments, rates, n, alpha, lateral_range: float = 1.0, cache=None):
        self.rates, self.n, self.alpha = rates, n, alpha
        self.cache = {} if cache is None else cache
        self.blocks = []
        for e in experiments:
            t, eps, sa = at_rest(e, "time"), at_rest(e, "axial_strain"), at_rest(e, "axial_stress")
            sqn = math.sqrt(t.size)
            scale = residual_scale(e, eps, sa)
            lat = w_lat = None
            if e.confined:
                lat, w_lat = at_rest(e, "lateral_stress"), 1.0 / (scale * sqn)
            elif np.any(e.lateral_strain != 0):
                er = at_rest(e, "lateral_strain")
                mask, w_lat = lateral_strain_rows(e, sa, er, lateral_range)
                lat = np.where(mask, er, np.nan)
                w_lat /= math.sqrt(mask.sum())
            self.blocks.append((e, t, eps, sa, 1.0 / (scale * sqn), lat, w_lat))

    def unconfined(self):
        return [b for b in self.blocks if not b[0].confined]

    def confined(self):
        return [b for b in self.blocks if b[0].confined]

    def responses(self, block) -> np.ndarray:
        """Unit responses of every dictionary column to an unconfined curve's measured strain."""
        e, t, eps = block[:3]
        # the times too: a curve pooled in reduced time (coupling.fit.temperature) keeps its name as its
        # shift factor changes
        key = (e.name, t.tobytes(), self.rates.tobytes(), self.n.tobytes(), self.alpha.tobytes())
        if key not in self.cache:
            self.cache[key] = branch_responses(t, eps, self.rates, self.n, self.alpha, VARPRO_SUBSTEPS)
        return self.cache[key]

    def keep(self) -> np.ndarray:
        keep = np.zeros(self.rates.size, dtype=bool)
        for b in self.unconfined():
            keep |= np.max(np.abs(self.responses(b)), axis=0) >= KEEP_ABOVE * max(float(np.max(np.abs(b[2]))), 1e-300)
        return keep

    def confined_rows(self, nu, cols, blocks=None):
        """(Φ, y) of the confined curves for the columns ``cols`` (axial and lateral stress rows)."""
        d = (1.0 + nu) * (1.0 - 2.0 * nu)
        m, l = (1.0 - nu) / d, nu / d
        g = math.sqrt(m)
        rows, rhs = [], []
        for e, t, eps, sa, w, lat, w_lat in self.confined() if blocks is None else blocks:
            Sc = branch_responses(t, g * eps, self.rates[cols], self.n[cols], self.alpha[cols], VARPRO_SUBSTEPS)
            rows += [w * np.column_stack([m * eps, g * Sc]), w_lat * np.column_stack([l * eps, l / g * Sc])]
            rhs += [w * sa, w_lat * lat]
        return np.vstack(rows), np.concatenate(rhs)

    def unconfined_rows(self, cols):
        rows, rhs = [], []
        for b in self.unconfined():
            rows.append(b[4] * np.column_stack([b[2], self.responses(b)[:, cols]]))
            rhs.append(b[4] * b[3])
        return np.vstack(rows), np.concatenate(rhs)

    def lateral_residual(self, nu):
        """Unconfined lateral strain rows: ε_r = ν ε exactly for this law, whatever the moduli."""
        out = [
            np.nan_to_num(w_lat * (nu * eps - lat))
            for e, t, eps, sa, w, lat, w_lat in self.unconfined()
            if lat is not None
        ]
        return np.concatenate(out) if out else np.zeros(0)


NEGLIGIBLE_COLUMN = 1e-10  # a column whose norm is below this x the largest one's gets no modulus


def _nnls(Phi, y):
    """NNLS with the columns scaled to unit norm. Columns of negligible norm are left out: scaled up,
    a column of 1e-46 (a dictionary branch that barely responds over the curves; the confined-only path
    keeps every column) took a round-off coefficient that came back as a modulus of 1e39 Pa (scipy
    1.17's nnls; earlier versions left it at zero)."""
    norm = np.linalg.norm(Phi, axis=0)
    live = norm > NEGLIGIBLE_COLUMN * norm.max() if norm.size else norm > 0
    x = np.zeros(Phi.shape[1])
    if live.any():
        x[live] = nnls(Phi[:, live] / norm[live], y, maxiter=50 * int(live.sum()))[0] / norm[live]
    return x


def _fit_nu(vp, x0, w, cols, confined_only: bool = False):
    """ν by least squares over the confined rows (and the unconfined lateral strain) with the moduli fixed."""

    def res(v):
        parts = []
        if vp.confined():
            Phi, y = vp.confined_rows(float(v[0]), cols)
            parts.append(Phi @ w - y)
        if not confined_only:
            parts.append(vp.lateral_residual(float(v[0])))
        return np.concatenate(parts)

    sol = least_squares(res, [x0], bounds=([-0.9], [0.499]), method="trf", xtol=1e-10, ftol=1e-10)
    return float(sol.x[0]), float(np.sum(sol.fun**2))


def _active(w, cols):
    """(E∞ and the non-zero branch moduli, their sum E0, their dictionary columns) of an NNLS solution
    [E∞, E_cols...], round-off moduli dropped."""
    w, e0 = nnls_moduli(w, "branch")
    used = w[1:] > 0
    return np.concatenate([w[:1], w[1:][used]]), e0, cols[used]


def fit_branches(experiments, rates=None, lateral_range: float = 1.0, cache=None) -> BranchParams:
    """NNLS over the dictionary (every grid rate with every (n, α) of N_GRID x ALPHA_GRID) on the
    unconfined curves, then ν by least squares on the confined curves and the lateral strain.  Without
    unconfined curves the moduli and ν are fitted together on the confined ones (variable projection).
    Columns whose response stays below KEEP_ABOVE of the strain in every curve are left out."""
    rates = rate_grid(experiments) if rates is None else np.asarray(rates, dtype=float)
    a, n, alpha = dictionary(rates)
    vp = _BranchVarPro(experiments, a, n, alpha, lateral_range, cache)
    nu0 = initial_nu(experiments)
    if vp.unconfined():
        cols = np.nonzero(vp.keep())[0]
        Phi, y = vp.unconfined_rows(cols)
        w = _nnls(Phi, y)
        cost = float(np.sum((Phi @ w - y) ** 2))
        w, e0, cols = _active(w, cols)
        nu, cost_nu = _fit_nu(vp, nu0, w, cols)
        status = (
            f"NNLS over {a.size} dictionary branches ({rates.size} rates x n in {N_GRID} x alpha in "
            f"{ALPHA_GRID}) on the unconfined curves: {cols.size} active; nu by least squares on the "
            "confined curves and the lateral strain"
        )
        cost += cost_nu
    else:
        cols = np.arange(a.size)

        def solve(v):
            Phi, y = vp.confined_rows(v, cols)
            w = _nnls(Phi, y)
            return w, Phi @ w - y

        sol = least_squares(
            lambda v: solve(float(v[0]))[1], [nu0], bounds=([-0.9], [0.499]), method="trf", xtol=1e-10, ftol=1e-10
        )
        nu = float(sol.x[0])
        w, r = solve(nu)
        cost = float(np.sum(r**2))
        w, e0, cols = _active(w, cols)
        status = "no unconfined curve: moduli (NNLS over the dictionary) and nu fitted together on the confined ones"
    return BranchParams(e0, nu, a[cols], w[1:] / e0, n[cols], alpha[cols], cost=cost, status=status)


def poisson_from_confined(experiments, p: BranchParams, lateral_range: float = 1.0) -> float | None:
    """ν from the confined curves alone, the moduli fixed (a diagnostic: compare with the lateral strain)."""
    a, n, alpha = p.rates, p.n, p.alpha
    vp = _BranchVarPro(experiments, a, n, alpha, lateral_range)
    if not vp.confined():
        return None
    w = np.concatenate([[p.youngs_modulus * (1.0 - p.weights.sum())], p.youngs_modulus * p.weights])
    return _fit_nu(vp, p.poisson, w, np.arange(a.size), confined_only=True)[0]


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
                notes.append(
                    f"{share:.0%} of the branch modulus has {name} = {edge:g}, the edge of the dictionary's grid {grid}"
                )
    num = den = 0.0
    for e in fitted:
        if not e.confined and np.any(e.lateral_strain != 0):
            ea, er = e.part("axial_strain"), e.part("lateral_strain")
            num += float(ea @ er)
            den += float(ea @ ea)
    if den > 0:
        out["poisson_from_lateral_strain"] = num / den
        if num / den >= 0.5:
            notes.append(
                f"the unconfined lateral strain alone gives Poisson's ratio {num / den:.3g} >= 0.5: the "
                "packing dilates (its particles rearrange), which the law (lateral strain = nu x axial "
                "strain) does not model; nu comes from the confined tests"
            )
    seed_and_bound_notes(out, notes, pooled, seed_params, seed_notes)
    nu_c = poisson_from_confined(fitted, pooled, lateral_range)
    if nu_c is not None:
        out["poisson_from_confined_tests"] = nu_c
    return out


class BranchesFit(LawFit):
    """The ``norton-branches`` law behind :class:`coupling.fit.common.LawFit`: the dictionary on the rate
    grid of the fitted experiments; the unit responses are computed once for the pooled fit and the
    per-seed fits (they use the same curves)."""

    law = BRANCHES

    def __init__(self, fitted: list[Experiment], taus: np.ndarray, *, refine: bool = True, lateral_range: float = 1.0):
        super().__init__(fitted, taus, refine=refine, lateral_range=lateral_range)
        self.grid = rate_grid(fitted)
        self.responses: dict = {}

    def fit(self, experiments: list[Experiment]) -> BranchParams:
        return fit_branches(experiments, self.grid, self.lateral_range, self.responses)

    def validity(self, out: dict) -> dict:
        out.pop("relaxation_times_s")
        out["branch_rates_per_s"] = [float(self.grid[0]), float(self.grid[-1])]
        return out

    def provenance(self) -> dict:
        return {
            "method": "NNLS branch moduli over a dictionary (grid of branch rates x grid of (n, alpha)) on "
            "the unconfined curves, then nu by least_squares on the confined curves and the "
            "lateral strain; strength from unconfined peaks; card = fit to all seeds together",
            "branch_exponent_grid": {"n": list(N_GRID), "alpha": list(ALPHA_GRID)},
            "branch_rate_grid_per_s": self.grid,
        }

    def diagnostics(self, pooled, fitted, strength_note, seed_notes, seed_params) -> dict:
        return _branch_diagnostics(pooled, fitted, strength_note, seed_notes, seed_params, self.lateral_range)

    @staticmethod
    def spectrum_panel(ax, result) -> None:
        """The branch moduli against 1/a_i, one colour per exponent n (the dictionary's branches share rates)."""
        p = result.params
        seed_spectra(ax, result, color="0.6")
        keep = p.weights > 0
        for j, n in enumerate(np.unique(p.n[keep])):
            sel = keep & (p.n == n)
            ax.vlines(p.times[sel], 0, p.weights[sel], color=f"C{j}", lw=2)
            ax.plot(p.times[sel], p.weights[sel], "s", color=f"C{j}", label=f"card, n = {n:g}")
        spectrum_axes(ax, result, "branch time 1/a_i / s (at unit strain, p = 1)")

    @staticmethod
    def summary_lines(card) -> list[str]:
        lines = ["  branches (n, alpha, rate a_i / (1/s): weight)"]
        ns, alphas = card.branches.exponents
        for n, al, a, g in sorted(zip(ns, alphas, card.branches.rates, card.branches.weights)):
            lines.append(f"    n = {n:<5g} alpha = {al:<5g} a = {a:<10.4g} {g:.4g}")
        return lines


register_law_fit(BranchesFit)
