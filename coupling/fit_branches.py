"""Fit the card's ``norton-branches`` law: an equilibrium spring in parallel with Maxwell branches whose
dashpots are strain-hardening Norton dashpots (the law the micro data need, see coupling/README.md).

    σ = E∞ ε + Σ_i E_i s_i,   ṡ_i = ε̇ - a_i |s_i|^n p_i^(-α) sign(s_i),   ṗ_i = a_i |s_i|^n p_i^(-α)

(uniaxial stress; every branch creeps along its own elastic strain with the elastic ν, so on the confined
path a branch sees sqrt(m) ε, m = M/E, and the lateral strain of the unconfined path is -ν ε).  For
fixed θ = (ν, n, α) and a fixed log-spaced grid of branch rates a_i, a unit branch's strain s_i[ε](t)
depends on the strain history only, so every measured stress is linear in the moduli (E∞, E_i): they come
from NNLS exactly as the Prony weights of :mod:`coupling.fit` do, and least_squares moves ν (variable
projection).  The branches are driven by the measured strain, which is the control of the rate,
relaxation and confined tests: there the equation error *is* the output error; only the creep tests
(stress control) differ.  (n, α) are searched on a grid; least squares in them runs off towards n -> 0
with one branch faster than the sampling and an unbounded modulus.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.optimize import least_squares, nnls

from macro.card import MaterialCard

from .law import BRANCHES, branch_responses

VARPRO_SUBSTEPS = 2          # branch sub-steps per sample interval in the equation-error stage


@dataclass
class BranchParams:
    """One fitted norton-branches parameter set (the pooled fit or one seed's)."""
    youngs_modulus: float
    poisson: float
    rates: np.ndarray          # a_i, 1/s
    weights: np.ndarray        # E_i / E
    n: float
    alpha: float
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
        br: dict[str, Any] = {"weights": [float(v) for v in self.weights[keep]],
                              "rates": [float(v) for v in self.rates[keep]], "n": self.n}
        if self.alpha:
            br["hardening"] = self.alpha
        from .fit import finish_card
        return finish_card({"law": BRANCHES, "branches": br,
                            "elastic": {"youngs_modulus": self.youngs_modulus, "poisson": self.poisson}},
                           self, extra, source)

    def flat(self) -> dict[str, float]:
        out = {"youngs_modulus": self.youngs_modulus, "poisson": self.poisson, "n": self.n,
               "hardening": self.alpha, "equilibrium_fraction": float(1.0 - self.weights.sum())}
        if self.sigma_0 is not None:
            out.update(sigma_0=self.sigma_0, k=self.k)
        return out


def rate_grid(experiments, per_decade: int = 2) -> np.ndarray:
    """Branch rates from 0.01 / (longest fitted duration) to 100 / (shortest early sample interval),
    ``per_decade`` per decade at round values: with n < 1 and hardening a branch acts over a wide band
    of rates around a_i, so the grid reaches two decades beyond the data on either side."""
    from .fit import _resolution
    lo = 1e-2 / max(float(e.time[e.fit_end - 1]) for e in experiments)
    hi = 1e2 / min(_resolution(e) for e in experiments)
    j0, j1 = math.floor(per_decade * math.log10(lo)), math.ceil(per_decade * math.log10(hi))
    return 10.0 ** (np.arange(j0, j1 + 1) / per_decade)


class _BranchVarPro:
    """Equation-error residual as a function of ν for one (n, α), the moduli by NNLS.

    The unit responses of the unconfined curves do not depend on ν: they are computed once per (n, α)
    (:meth:`drive`) and reused by every ν the least squares tries; only the confined curves, whose
    branches see sqrt(M/E) ε, are integrated again."""

    def __init__(self, experiments, rates, lateral_range: float = 1.0):
        from .fit import LATERAL_WEIGHT, at_rest, residual_scale
        self.rates = rates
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
                mask = sa <= lateral_range * float(np.max(sa)) if e.kind == "rate" else np.ones(sa.size, bool)
                lat = np.where(mask, er, np.nan)
                w_lat = LATERAL_WEIGHT / (max(float(np.nanmax(np.abs(lat))), 1e-300) * math.sqrt(mask.sum()))
            self.blocks.append((e, t, eps, sa, 1.0 / (scale * sqn), lat, w_lat))

    def drive(self, n, alpha):
        """(branches kept, their unit responses to each curve's measured strain): a branch is kept when
        its response reaches 1e-3 of the strain in some curve."""
        S = [branch_responses(t, eps, self.rates, n, alpha, VARPRO_SUBSTEPS) for _, t, eps, *_ in self.blocks]
        keep = np.zeros(self.rates.size, dtype=bool)
        for (_, _, eps, *_), Si in zip(self.blocks, S):
            keep |= np.max(np.abs(Si), axis=0) >= 1e-3 * max(float(np.max(np.abs(eps))), 1e-300)
        return keep, [Si[:, keep] for Si in S]

    def system(self, nu, n, alpha, keep, S):
        d = (1.0 + nu) * (1.0 - 2.0 * nu)
        m, l = (1.0 - nu) / d, nu / d
        g = math.sqrt(m)
        rows, rhs, extra = [], [], []
        for (e, t, eps, sa, w, lat, w_lat), Si in zip(self.blocks, S):
            if e.confined:
                Sc = branch_responses(t, g * eps, self.rates[keep], n, alpha, VARPRO_SUBSTEPS)
                rows += [w * np.column_stack([m * eps, g * Sc]), w_lat * np.column_stack([l * eps, l / g * Sc])]
                rhs += [w * sa, w_lat * lat]
            else:
                rows.append(w * np.column_stack([eps, Si]))
                rhs.append(w * sa)
                if lat is not None:
                    extra.append(np.nan_to_num(w_lat * (nu * eps - lat)))
        return np.vstack(rows), np.concatenate(rhs), (np.concatenate(extra) if extra else np.zeros(0))

    def solve_moduli(self, nu, n, alpha, keep, S):
        Phi, y, lat = self.system(nu, n, alpha, keep, S)
        norm = np.linalg.norm(Phi, axis=0)
        norm[norm == 0] = 1.0
        x, _ = nnls(Phi / norm, y, maxiter=50 * Phi.shape[1])
        w = x / norm
        return w, np.concatenate([Phi @ w - y, lat])


N_GRID = (0.2, 0.3, 0.4, 0.6)         # (n, α) searched on a grid: least squares in them runs off to
ALPHA_GRID = (0.2, 0.4, 0.7)          # n -> 0 with one unresolvably fast branch of huge modulus


def fit_branches(experiments, rates=None, lateral_range: float = 1.0) -> BranchParams:
    """Equation error on the rate grid for each (n, α) of the search grid and ν by least squares;
    the best (n, α) wins.  Branches whose unit response stays below 1e-3 of the strain in every curve
    (they relax within the first sample) are left out: their modulus is not identified."""
    from .fit import _initial_nu, _merged_terms, nnls_moduli
    rates = rate_grid(experiments) if rates is None else np.asarray(rates, dtype=float)
    vp = _BranchVarPro(experiments, rates, lateral_range)
    nu0 = _initial_nu(experiments)
    best = None
    for n in N_GRID:
        for alpha in ALPHA_GRID:
            keep, S = vp.drive(n, alpha)
            sol = least_squares(lambda x: vp.solve_moduli(x[0], n, alpha, keep, S)[1], [nu0],
                                bounds=([-0.9], [0.499]), method="trf", xtol=1e-10, ftol=1e-10)
            w, res = vp.solve_moduli(float(sol.x[0]), n, alpha, keep, S)
            cost = float(np.sum(res ** 2))
            if best is None or cost < best[0]:
                best = (cost, float(sol.x[0]), n, alpha, rates[keep], w)
    cost, nu, n, alpha, r_used, w = best
    w, e0 = nnls_moduli(w, "branch")
    a, g = _merged_terms(r_used, w[1:] / e0)
    return BranchParams(e0, nu, a, g, n, alpha, cost=cost,
                        status=f"grid search over n in {N_GRID}, alpha in {ALPHA_GRID}: n = {n}, alpha = {alpha}")
