"""The ``prony-norton`` fit: a Prony series in series with one strain-hardening Norton dashpot.

    law_fit = PronyNortonFit(fitted, taus, refine=True)    # chosen by coupling.fit for law="prony-norton"
    params = law_fit.fit(experiments)                       # one set: all seeds, or one seed alone

The procedure in short (all quantities compression-positive, as in the curves):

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
2. **Output-error polish** (:func:`polish`): every parameter moved by least squares on the error of
   the integrated law, only where some fitted curve is further than POLISH_ABOVE from it.

Strength, seeds, errors and the card's tables are shared by both laws (:mod:`coupling.fit`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.optimize import least_squares, nnls

from icebond.macro.card import MaterialCard
from icebond.macro.uniaxial_kernels import integrate

from ..card_response import unit_responses
from ..data import Experiment, at_rest, from_rest
from ..kinds import CREEP
from .common import (
    PREDICTION_SUBSTEPS,
    LawFit,
    elastic_ratios,
    finish_card,
    initial_nu,
    lateral_strain_rows,
    nnls_moduli,
    register_law_fit,
    residual_scale,
    seed_and_bound_notes,
)

N_BOUNDS = (0.05, 30.0)  # Norton exponent: the micro bonds creep with m = 0.1, the fits need n < 1
ALPHA_BOUNDS = (0.0, 5.0)  # strain-hardening exponent α in ṗ = A q^n p^(-α)
# The equation-error fit is exact on data the law itself made (its linear model is the integrated law)
# and close on data with noise and seed scatter (a few %); the output-error polish, ~100x dearer, is run
# only when some fitted curve is further than this from the integrated law
POLISH_ABOVE = 0.03


@dataclass
class _Block:
    """One experiment's fitted part, prepared for the linear solve."""

    exp: Experiment
    t: np.ndarray
    eps: np.ndarray
    q: np.ndarray  # stress difference driving the dashpot
    sa: np.ndarray
    sl: np.ndarray
    er: np.ndarray
    R_eps: np.ndarray  # (N, m+1): [ε, R_τ[ε]]
    w_axial: float
    w_lateral: float  # 0: no lateral-strain data (unconfined) / lateral stress weight (confined)
    lat_mask: np.ndarray  # samples whose lateral strain is fitted (unconfined)


@dataclass
class Params:
    """One fitted parameter set (the pooled fit or one seed's)."""

    youngs_modulus: float
    poisson: float
    times: np.ndarray  # the τ grid
    weights: np.ndarray  # g_i on the grid (0 where NNLS dropped the term)
    A: float | None
    n: float | None
    alpha: float | None = None  # Norton strain-hardening exponent (card: norton.hardening)
    sigma_0: float | None = None
    rate_0: float | None = None
    k: float | None = None
    sigma_ref: float = 1.0  # the stress at which the creep rate is parameterised
    cost: float = 0.0
    status: str = ""

    @property
    def law(self) -> str:
        """The card law these parameters make (a Prony series where a term is left, a dashpot with A)."""
        return {
            (True, True): "prony-norton",
            (True, False): "prony",
            (False, True): "norton",
            (False, False): "elastic",
        }[(bool(np.any(self.weights > 0)), self.A is not None)]

    def card(self, extra: dict | None = None, source: str = "fit") -> MaterialCard:
        keep = self.weights > 0
        data: dict[str, Any] = {
            "law": self.law,
            "elastic": {"youngs_modulus": self.youngs_modulus, "poisson": self.poisson},
        }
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
            out.update(
                A=self.A,
                log10_A=math.log10(self.A),
                n=self.n,
                creep_rate_at_sigma_ref=self.A * self.sigma_ref**self.n,
                hardening=self.alpha or 0.0,
            )
        if self.sigma_0 is not None:
            out.update(sigma_0=self.sigma_0, k=self.k)
        return out


class _VarPro:
    """Equation-error residual of a set of experiments as a function of θ = (ν[, log10 ε̇_ref, n, α]) and,
    in the refinement stage, of the relaxation times."""

    def __init__(
        self,
        experiments: list[Experiment],
        taus: np.ndarray,
        norton: bool,
        sigma_ref: float,
        lateral_range: float = 1.0,
    ):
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
        return _Block(
            e, t, eps, sa - sl, sa, sl, er, self.responses(t, eps, self.taus), 1.0 / (scale * sqn), w_lat, mask
        )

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


def _power_integral(t, x, n):
    """∫ |x|^n dt over each sample interval, x linear in between (exact; the trapezoid rule is not near
    x = 0 when n < 1, where |x|^n has an infinite slope, and the first interval of every test starts
    there)."""
    dt = np.diff(t)
    a, b = np.abs(x[:-1]), np.abs(x[1:])
    cross = x[:-1] * x[1:] < 0
    # a sign change inside the interval: the two pieces run from 0 up to |a| and to |b|
    with np.errstate(divide="ignore", invalid="ignore"):
        same = np.where(
            np.abs(b - a) > 1e-9 * np.maximum(a, b),
            (b ** (n + 1.0) - a ** (n + 1.0)) / ((n + 1.0) * (b - a)),
            0.5 * (a**n + b**n),
        )
        split = (a ** (n + 1.0) + b ** (n + 1.0)) / ((n + 1.0) * (a + b))
    return dt * np.where(cross, split, same)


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


def fit_viscoelastic(
    experiments: list[Experiment],
    taus: np.ndarray,
    norton: bool,
    sigma_ref: float,
    refine: bool = True,
    lateral_range: float = 1.0,
    polish_output: bool = True,
) -> Params:
    """Step 1 of the procedure on one set of experiments (one seed or all).

    Stage a: NNLS moduli on the fixed grid ``taus`` inside least_squares over θ.  Stage b (``refine``):
    the relaxation times are freed too, from the starts of :func:`_candidate_spectra`; the grid fit and
    the refined ones are ranked by N ln(cost) + 2 (free parameters) (Akaike), so a discrete spectrum
    between grid points is found exactly with its own number of terms, and a broad spectrum keeps as
    many terms as the data support.
    """
    vp = _VarPro(experiments, taus, norton, sigma_ref, lateral_range)
    nu0 = initial_nu(experiments) if vp.has_lateral else 0.25
    if norton:
        x0, n0 = _initial_norton([e for e in experiments if e.kind == CREEP.name], sigma_ref)
        # a few starts: the late creep rate also holds delayed viscoelastic creep, so it overestimates
        # hardening lowers the rate at p = 1 below the observed one by α log10(p), p ~ 1e-3: go down far
        starts = [
            (nu0, x0 + dx, nn, al)
            for dx in (0.5, 0.0, -0.5, -1.0, -1.5, -2.0, -3.0)
            for nn in sorted({n0, 0.1, 0.3, 1.0, 3.0})
            for al in (0.0, 0.5, 1.5)
        ]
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

    cost = float(np.sum(res**2))
    best = (
        score(cost, nth + int(np.sum(w[1:] > 0))),
        theta,
        taus.copy(),
        w,
        cost,
        f"grid: {sol.message} ({sol.nfev} evaluations)",
    )
    if refine:
        step = math.log10(taus[-1] / taus[0]) / (taus.size - 1) if taus.size > 1 else 1.0
        tlo, thi = math.log10(taus[0]) - max(step, 0.5), math.log10(taus[-1]) + max(step, 0.5)
        for tau_c in _candidate_spectra(w[1:], taus):

            def r(x):
                return vp.residual(x[:nth], 10.0 ** x[nth:])

            x0 = np.concatenate([theta, np.log10(tau_c)])
            ref = least_squares(r, x0, bounds=(lo + [tlo] * tau_c.size, hi + [thi] * tau_c.size), max_nfev=200, **_LS)
            tr = 10.0 ** ref.x[nth:]
            w_r, res_r = vp.solve_moduli(ref.x[:nth], tr)
            c_r = float(np.sum(res_r**2))
            keep = w_r[1:] > 0
            sc = score(c_r, nth + 2 * int(np.sum(keep)))
            if sc < best[0]:
                order = np.argsort(tr[keep])
                best = (
                    sc,
                    ref.x[:nth],
                    tr[keep][order],
                    np.concatenate([w_r[:1], w_r[1:][keep][order]]),
                    c_r,
                    f"grid: {sol.message}; times refined from {tau_c.size} terms: {ref.message} "
                    f"({ref.nfev} evaluations)",
                )
    _, theta, times, w, cost, status = best
    w, e0 = nnls_moduli(w, "relaxation")
    A = n = alpha = None
    if norton:
        n, alpha = float(theta[2]), _off_below(float(theta[3]))
        A = 10.0 ** float(theta[1]) / sigma_ref**n
    p = Params(e0, float(theta[0]), times, w[1:] / e0, A, n, alpha, sigma_ref=sigma_ref, cost=cost, status=status)
    return polish(experiments, p, lateral_range) if polish_output else p


@dataclass
class _OutputRows:
    """One experiment's share of the output-error residual."""

    experiment: Experiment
    t: np.ndarray  # times, the state at rest in front where the curve starts later
    control: np.ndarray  # the measured control history on those times
    skip: int  # 1 where the prepended rest state is not a sample
    measured: np.ndarray  # axial stress (strain control) or axial strain (stress control)
    weight: float  # 1 / the experiment's error scale
    lateral: np.ndarray | None  # confined: lateral stress; unconfined: lateral strain (NaN: not fitted)
    lateral_weight: float
    per_sample: float  # 1 / sqrt(samples): the rows' norm is the RMS


class _OutputError:
    """Residual of the integrated law against the curves: the rows of :func:`experiment_error` (so the
    sum of squares is the sum of the squared reported errors), the lateral stress of confined tests
    on the same scale, and the lateral strain of unconfined ones at LATERAL_WEIGHT."""

    def __init__(self, experiments: list[Experiment], lateral_range: float = 1.0):
        self.items: list[_OutputRows] = []
        for e in experiments:
            skip, t, ctrl = from_rest(
                e.part("time"), e.part("axial_strain" if e.control == "strain" else "axial_stress")
            )
            sa, ea = e.part("axial_stress"), e.part("axial_strain")
            ref = float(np.max(np.abs(sa))) if e.control == "strain" else abs(float(np.median(ea[-5:])))
            lat, w_lat = None, 0.0
            if e.confined:
                lat, w_lat = e.part("lateral_stress"), 1.0 / float(np.max(np.abs(sa)))
            elif np.any(e.lateral_strain != 0):
                er = e.part("lateral_strain")
                mask, w_lat = lateral_strain_rows(e, sa, er, lateral_range)
                lat = np.where(mask, er, np.nan)
            self.items.append(
                _OutputRows(
                    e,
                    t,
                    ctrl,
                    skip,
                    ea if e.control == "stress" else sa,
                    1.0 / max(ref, 1e-300),
                    lat,
                    w_lat,
                    1.0 / math.sqrt(sa.size),
                )
            )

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
            r = integrate(it.t, it.control, e.control == "stress", e.confined, *arrays, PREDICTION_SUBSTEPS)
            pred = r[0 if e.control == "stress" else 1, it.skip :]
            out.append((pred - it.measured) * (it.weight * it.per_sample))
            if it.lateral is not None:
                pl = r[3, it.skip :] if e.confined else -r[2, it.skip :]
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
    floor = math.log10(p.youngs_modulus) - 8.0  # a modulus this small is a term switched off
    norton = p.A is not None
    x0 = [max(math.log10(max(e_inf, 1e-300)), floor), *np.maximum(np.log10(e_arms), floor), *np.log10(taus), p.poisson]
    # no Prony arm left active (the variable projection switched them all off): no time to bound
    t_lo, t_hi = (math.log10(taus.min()) - 2.0, math.log10(taus.max()) + 2.0) if m else (0.0, 0.0)
    lo = [floor] * (1 + m) + [t_lo] * m + [-0.9]
    hi = [math.log10(p.youngs_modulus) + 3.0] * (1 + m) + [t_hi] * m + [0.499]
    if norton:
        x0 += [math.log10(p.A * p.sigma_ref**p.n), p.n, p.alpha]
        lo += [-15.0, N_BOUNDS[0], ALPHA_BOUNDS[0]]
        hi += [3.0, N_BOUNDS[1], ALPHA_BOUNDS[1]]
    x0 = np.clip(np.array(x0, dtype=float), lo, hi)

    def unpack(x):
        moduli = 10.0 ** x[: 1 + m]
        moduli[x[: 1 + m] <= floor + 1e-9] = 0.0
        e0 = float(moduli.sum())
        w, tau, nu = moduli[1:] / e0, 10.0 ** x[1 + m : 1 + 2 * m], float(x[1 + 2 * m])
        A = n = alpha = None
        if norton:
            n, alpha = float(x[-2]), _off_below(float(x[-1]))
            A = 10.0 ** float(x[-3]) / p.sigma_ref**n
        return e0, w, tau, nu, A, n, alpha

    def arrays(x):
        e0, w, tau, nu, A, n, alpha = unpack(x)
        g0, k0 = e0 / (2.0 * (1.0 + nu)), e0 / (3.0 * (1.0 - 2.0 * nu))
        return (2.0 * g0, w, tau, k0, w, tau, A or 0.0, n or 1.0, alpha or 0.0)

    def residual(x):
        return oe(arrays(x))

    r0 = residual(x0)
    start = float(np.sum(r0**2))
    worst = max(float(np.sqrt(np.sum(r0[i:j] ** 2))) for i, j in oe.axial_rows())
    if worst < POLISH_ABOVE:
        return p
    sol = least_squares(
        residual,
        x0,
        bounds=(lo, hi),
        max_nfev=40 * x0.size,
        method="trf",
        x_scale="jac",
        ftol=1e-7,
        xtol=1e-7,
        gtol=1e-8,
        diff_step=1e-6,
    )
    if not sol.cost * 2.0 < start:
        return p
    e0, w, tau, nu, A, n, alpha = unpack(sol.x)
    tau, w = _merged_terms(tau, w)
    return Params(
        e0,
        nu,
        tau,
        w,
        A,
        n,
        alpha,
        sigma_ref=p.sigma_ref,
        cost=float(2.0 * sol.cost),
        status=f"{p.status}; output-error polish: {sol.message} ({sol.nfev} evaluations, "
        f"squared error {start:.4g} -> {2.0 * sol.cost:.4g})",
    )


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


def _off_below(alpha: float, tiny: float = 1e-8) -> float:
    """The optimiser keeps bounded parameters strictly inside: α ~ 1e-10 is its bound 0 (no hardening)."""
    return 0.0 if alpha < tiny else alpha


def _diagnostics(
    pooled, fitted, taus, norton, sigma_ref, strength_note, seed_notes, seed_params, lateral_range
) -> dict:
    """Consistency checks that are not parameters: ν from each source alone, optimiser messages."""
    out: dict[str, Any] = {"optimizer": pooled.status, "cost": pooled.cost}
    if strength_note:
        out["strength_note"] = strength_note
    notes = []
    if norton:
        if pooled.n <= N_BOUNDS[0] * (1 + 1e-6) or pooled.n >= N_BOUNDS[1] * (1 - 1e-6):
            notes.append(
                f"Norton n = {pooled.n:.4g} is at a bound of [{N_BOUNDS[0]:g}, {N_BOUNDS[1]:g}]: the "
                "stress dependence of creep is not identified by these experiments"
            )
        if pooled.alpha >= ALPHA_BOUNDS[1] * (1 - 1e-6):
            notes.append(f"the hardening exponent α = {pooled.alpha:.4g} is at its bound {ALPHA_BOUNDS[1]:g}")
        creep_exps = [e for e in fitted if e.kind == CREEP.name]
        hold = max(float(e.time[e.fit_end - 1] - e.time[0]) for e in creep_exps)
        final = min(abs(float(e.axial_strain[e.fit_end - 1])) for e in creep_exps)
        a1 = 1.0 + pooled.alpha
        dashpot = (a1 * pooled.A * min(e.level for e in creep_exps) ** pooled.n * hold) ** (1.0 / a1)
        if dashpot < 1e-3 * final:
            notes.append(
                f"the Norton dashpot adds {dashpot:.3g} strain over the longest hold ({hold:.3g} s) at "
                "the lowest creep stress, < 0.1 % of the creep strain: the creep seen is viscoelastic "
                "(longer holds are needed to identify steady creep)"
            )
    seed_and_bound_notes(out, notes, pooled, seed_params, seed_notes)
    theta = [pooled.poisson]
    if norton:
        theta += [math.log10(pooled.A * sigma_ref**pooled.n), pooled.n, pooled.alpha]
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


class PronyNortonFit(LawFit):
    """The ``prony-norton`` law behind :class:`coupling.fit.common.LawFit`: the τ grid ``taus`` (refined
    when ``refine``), a Norton dashpot when the fitted experiments hold creep tests, its creep rate
    parameterised at σ_ref = the geometric mean creep stress."""

    law = "prony-norton"

    def __init__(self, fitted: list[Experiment], taus: np.ndarray, *, refine: bool = True, lateral_range: float = 1.0):
        super().__init__(fitted, taus, refine=refine, lateral_range=lateral_range)
        creep = [e for e in fitted if e.kind == CREEP.name]
        self.norton = bool(creep)
        self.sigma_ref = float(np.exp(np.mean(np.log([e.level for e in creep])))) if creep else 1.0

    def fit(self, experiments: list[Experiment]) -> Params:
        return fit_viscoelastic(experiments, self.taus, self.norton, self.sigma_ref, self.refine, self.lateral_range)

    def provenance(self) -> dict:
        out = {
            "method": "variable projection: NNLS moduli on a fixed tau grid inside least_squares over "
            "(nu, log10 creep rate at sigma_ref, n, alpha); bulk spectrum = shear spectrum; "
            "output-error polish of every parameter; strength from unconfined peaks; card = fit "
            "to all seeds together",
            "tau_grid_s": self.taus,
        }
        if self.norton:
            out["norton_sigma_ref_Pa"] = self.sigma_ref
        return out

    def uncertainty(self, seed_params: list) -> dict:
        ps = seed_params
        if not all(p.times.shape == ps[0].times.shape and np.array_equal(p.times, ps[0].times) for p in ps):
            return {}
        # the same times for every seed (a fixed grid, no refinement): the weights compare one by one
        W = np.array([p.weights for p in ps])
        return {
            "prony": {
                "times": ps[0].times,
                "shear_weights_mean": W.mean(axis=0),
                "shear_weights_std": W.std(axis=0, ddof=1),
            }
        }

    def diagnostics(self, pooled, fitted, strength_note, seed_notes, seed_params) -> dict:
        return _diagnostics(
            pooled,
            fitted,
            self.taus,
            self.norton,
            self.sigma_ref,
            strength_note,
            seed_notes,
            seed_params,
            self.lateral_range,
        )

    @staticmethod
    def summary_lines(card) -> list[str]:
        if card.prony is None:
            return []
        return [
            "  prony times / s       " + " ".join(f"{t:.4g}" for t in card.prony.times),
            "  prony weights         " + " ".join(f"{g:.4g}" for g in card.prony.shear_weights),
        ]


register_law_fit(PronyNortonFit)
