"""The card's law along the two stress paths of the virtual experiments, fast enough to sit inside a fit.

Two paths, each strain- or stress-controlled in the axial direction:

* **unconfined** (uniaxial stress): lateral stress 0, the lateral strain is free;
* **confined** (uniaxial strain, "oedometric"): lateral strain 0, the wall carries a lateral stress.

The state is axisymmetric, so the law needs only scalars: with axial/lateral stress σ_a, σ_l and strain
ε_a, ε_r, the mean stress p = (σ_a + 2σ_l)/3, the stress difference q = σ_a - σ_l, the volume strain
θ = ε_a + 2ε_r and the axial strain deviator e = ε_a - θ/3.  The card's law then reads

    p = K(t) * dθ                       bulk channel (elastic unless the card has bulk weights)
    2q/3 = 2G(t) * d(e - c)             shear channel, G(t) = G0 (g∞ + Σ g_i e^(-t/τ_i))
    ċ = A |q|^n p^(-α) sign(q)          axial Norton creep strain (J2 flow: radial creep -c/2),
                                        p = ∫|ċ| dt, α = the card's norton.hardening (0: plain Norton)

(``*`` = Stieltjes convolution).  The update is the one of :mod:`macro.uniaxial` and the 3D laws: the
exact Prony recursion for strain linear within a step, backward Euler for the dashpot on the hardening
variable H = p^(1+α)/(1+α) (exact under constant stress), one monotone scalar equation per step.  So on the unconfined path :func:`simulate` and
``macro.uniaxial.uniaxial_response`` give the same numbers to round-off (a test checks it); this module
adds the confined path and runs ~1000x faster (numba), which the fit and the synthetic generator need.

Sign convention (the one of the experiment curves): axial strain and all stresses positive in
compression, lateral strain positive for radial expansion.  Every law of the card is odd in the load
(linear viscoelasticity, Norton with |q|^(n-1) q), so a compression history is integrated as if it were
a tension history; only the lateral strain changes sign (compression makes the specimen bulge).

:func:`unit_responses` is the building block of the linear part of the fit: the response
R_τ[x](t) = ∫ e^(-(t-t')/τ) dx(t') of one Maxwell branch to a sampled history x, with the same exact
recursion (x linear between samples, material at rest before the first sample).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit


BRANCHES = "norton-branches"


@dataclass(frozen=True)
class PathResponse:
    """Response along one path, compression-positive, lateral strain positive for expansion."""
    time: np.ndarray
    axial_strain: np.ndarray
    axial_stress: np.ndarray
    lateral_strain: np.ndarray
    lateral_stress: np.ndarray
    creep_strain: np.ndarray     # axial Norton creep strain


def law_arrays(card):
    """The card's parameters as the flat arrays the kernel takes (2G0, shear weights/times, K0, ...)."""
    el, pr = card.elastic, card.prony
    gw = np.asarray(pr.shear_weights if pr else (), dtype=float)
    gt = np.asarray(pr.times if pr else (), dtype=float)
    bw = np.asarray(pr.bulk_weights if pr is not None and pr.bulk_weights is not None else (), dtype=float)
    bt = np.asarray(pr.bulk_times if pr is not None and pr.bulk_times is not None else (), dtype=float)
    no = card.norton
    A, n, alpha = (no.A, no.n, no.hardening) if no is not None else (0.0, 1.0, 0.0)
    return (2.0 * el.shear_modulus, gw, gt, el.bulk_modulus, bw, bt, float(A), float(n), float(alpha))


def simulate(card, times, strain=None, stress=None, confined: bool = False,
             substeps: int = 1) -> PathResponse:
    """Integrate the card's law for an axial strain *or* stress history on one path.

    ``times`` increasing; the control value is linear between samples; the material is at rest before
    ``times[0]`` (a non-zero first value is a jump, answered with the glassy moduli).  ``substeps``
    splits every interval into equal steps (the backward-Euler dashpot is first order in the step).
    """
    t = np.ascontiguousarray(times, dtype=float)
    if t.ndim != 1 or t.size == 0 or not np.all(np.isfinite(t)) or np.any(np.diff(t) < 0):
        raise ValueError("simulate: times must be a finite, non-decreasing, non-empty 1D array")
    if (strain is None) == (stress is None):
        raise ValueError("simulate: give exactly one of strain= or stress=")
    ctrl = np.ascontiguousarray(strain if strain is not None else stress, dtype=float)
    if ctrl.shape != t.shape or not np.all(np.isfinite(ctrl)):
        raise ValueError("simulate: the control history must be finite and shaped like times")
    if int(substeps) < 1:
        raise ValueError("simulate: substeps must be >= 1")
    if card.law == BRANCHES:
        out = _integrate_branches(t, ctrl, stress is not None, bool(confined), *branch_arrays(card),
                                  int(substeps))
    else:
        out = _integrate(t, ctrl, stress is not None, bool(confined), *law_arrays(card), int(substeps))
    # kernel works in the tension-positive frame of the law; lateral strain flips to "expansion +"
    return PathResponse(t.copy(), out[0], out[1], -out[2], out[3], out[4])


def branch_arrays(card):
    """A norton-branches card as the kernel's arrays: (E_inf, E_i, a_i, n_i, α_i, ν)."""
    br, el = card.branches, card.elastic
    w = np.asarray(br.weights, dtype=float)
    n, alpha = br.exponents
    return (el.youngs_modulus * (1.0 - w.sum()), el.youngs_modulus * w, np.asarray(br.rates, dtype=float),
            np.asarray(n, dtype=float), np.asarray(alpha, dtype=float), float(el.poisson))


def branch_responses(t, x, rates, n, alpha, substeps: int = 1) -> np.ndarray:
    """S[k, i]: elastic strain of a unit branch i (rate a_i, exponents n_i, α_i: scalars or one per rate)
    under the strain history x (linear between samples, at rest before t[0]): ṡ = ẋ - a_i |s|^n_i
    p^(-α_i) sign(s), ṗ = a_i |s|^n_i p^(-α_i).  A branch's stress is E_i S[:, i], so the stress of the
    law is linear in the moduli (the fit's NNLS)."""
    rates = np.ascontiguousarray(rates, dtype=float)
    n = np.ascontiguousarray(np.broadcast_to(np.asarray(n, dtype=float), rates.shape))
    alpha = np.ascontiguousarray(np.broadcast_to(np.asarray(alpha, dtype=float), rates.shape))
    return _branch_responses(np.ascontiguousarray(t, dtype=float), np.ascontiguousarray(x, dtype=float),
                             rates, n, alpha, int(substeps))


def unit_responses(t, x, taus) -> np.ndarray:
    """R[k, i] = ∫_0^{t_k} e^(-(t_k - t')/τ_i) dx(t') for x linear between samples (shape (N, m))."""
    return _unit_responses(np.ascontiguousarray(t, dtype=float), np.ascontiguousarray(x, dtype=float),
                           np.ascontiguousarray(taus, dtype=float))


def relaxation_modulus(card, t, strain: float = 0.01) -> np.ndarray:
    """Uniaxial relaxation modulus E(t) of the card (closed form, valid when the bulk spectrum is the
    shear spectrum, as in the cards the fit writes; otherwise use :func:`simulate` with a strain step).
    A norton-branches card is nonlinear: its σ(t)/ε after a jump to ``strain``, integrated (64 steps
    per sample interval)."""
    t = np.asarray(t, dtype=float)
    if card.law == BRANCHES:
        tt = np.concatenate([[0.0], t])
        r = simulate(card, tt, strain=np.full(tt.size, strain), substeps=64)
        return r.axial_stress[1:] / strain
    pr = card.prony
    if pr is None:
        return np.full_like(t, card.elastic.youngs_modulus)
    g = np.asarray(pr.shear_weights)
    tau = np.asarray(pr.times)
    return card.elastic.youngs_modulus * (1.0 - g.sum() + (g[:, None] * np.exp(-t[None, :] / tau[:, None]))
                                          .sum(axis=0))


# -- kernels -----------------------------------------------------------------------------------------
@njit(cache=True)
def _coefficients(dt, taus, beta, gamma):
    for i in range(taus.size):
        x = dt / taus[i]
        beta[i] = math.exp(-x)
        gamma[i] = -math.expm1(-x) / x if x > 0.0 else 1.0


@njit(cache=True)
def _unit_responses(t, x, taus):
    m = taus.size
    out = np.empty((t.size, m))
    beta = np.empty(m)
    gamma = np.empty(m)
    h = np.empty(m)
    for i in range(m):
        h[i] = x[0]          # jump from rest at t[0]
        out[0, i] = h[i]
    for k in range(1, t.size):
        _coefficients(t[k] - t[k - 1], taus, beta, gamma)
        dx = x[k] - x[k - 1]
        for i in range(m):
            h[i] = beta[i] * h[i] + gamma[i] * dx
            out[k, i] = h[i]
    return out


@njit(cache=True)
def _creep_increment(y, d, n, alpha, p, h):
    """Δp, dΔp/dy and ΔH of one step at stress magnitude y (backward Euler on H = p^(1+α)/(1+α)).

    H_new = H + ΔH, ΔH = d y^n, p_new = ((1+α) H_new)^(1/(1+α)); written as p (1 + ΔH / H)^(1/(1+α)) - p
    so that a small increment on a large p keeps its digits.  α = 0: Δp = d y^n exactly (plain Norton).
    The callers carry H next to p (H += ΔH) rather than recompute it from p with a power every step."""
    if y <= 0.0 or d == 0.0:
        return 0.0, 0.0, 0.0
    r = d * y ** n
    if alpha == 0.0:
        return r, n * r / y, r
    if h > 0.0:
        dp = p * math.expm1(math.log1p(r / h) / (1.0 + alpha))
    else:
        dp = ((1.0 + alpha) * r) ** (1.0 / (1.0 + alpha))
    return dp, n * r / y * (p + dp) ** (-alpha), r


@njit(cache=True)
def _solve(a, d, b, n, alpha, p, h):
    """Root x of a x + sign(x) Δp(|x|) = b (a > 0): the step's stress-like unknown with the dashpot.

    The left side is increasing in |x| and has the sign of x, so |x| lies in [0, |b|/a]; Newton from
    the top of that bracket, with bisection whenever a step leaves it (n < 1: not convex, infinite
    slope at 0)."""
    if d == 0.0 or b == 0.0:
        return b / a
    yb = abs(b)
    lo = 0.0
    hi = yb / a
    # where the dashpot alone takes all of b (Δp(y) = |b|), g = a y > 0: a second upper bound, much
    # tighter where the dashpot dominates (fast branches), so Newton starts next to the root (as
    # macro.laws.base.j2_return); ΔH = H(p + |b|) - H(p) formed without cancellation
    a1 = 1.0 + alpha
    if alpha == 0.0:
        dh = yb
    elif p > 0.0:
        dh = p ** a1 / a1 * math.expm1(a1 * math.log1p(yb / p))
    else:
        dh = yb ** a1 / a1
    top = (dh / d) ** (1.0 / n)
    if 0.0 < top < hi:
        hi = top
    y = hi
    for _ in range(300):
        dp, ddp, _ = _creep_increment(y, d, n, alpha, p, h)
        g = a * y + dp - yb
        if g > 0.0:
            hi = y
        else:
            lo = y
        y_new = y - g / (a + ddp)
        if not lo < y_new < hi:
            y_new = 0.5 * (lo + hi)
        if abs(y_new - y) <= 1e-15 * y or hi - lo <= 1e-15 * hi:
            y = y_new
            break
        y = y_new
    return y if b > 0 else -y


@njit(cache=True)
def _advance_dashpot(q, d, n, alpha, c, p, h):
    """Commit the step's creep at the stress difference q: axial creep strain c, p and H."""
    dp, _, dh = _creep_increment(abs(q), d, n, alpha, p, h)
    return (c + dp if q > 0 else c - dp), p + dp, h + dh


@njit(cache=True)
def _channel(m0, w, taus, beta, gamma, h, strain_old):
    """Algorithmic modulus and offset of one relaxing channel: stress = k * strain_new + off."""
    winf = 1.0
    kk = 0.0
    off = 0.0
    for i in range(w.size):
        winf -= w[i]
        kk += w[i] * gamma[i]
        off += beta[i] * h[i] - w[i] * gamma[i] * strain_old
    return m0 * (winf + kk), m0 * off


@njit(cache=True)
def _integrate(t, ctrl, stress_control, confined, gm, gw, gt, km, bw, bt, A, n, alpha, substeps):
    out = np.zeros((5, t.size))           # axial strain, axial stress, radial strain, lateral stress, c
    hs = np.zeros(gw.size)
    hb = np.zeros(bw.size)
    bs = np.empty(gw.size)
    cs = np.empty(gw.size)
    bb = np.empty(bw.size)
    cb = np.empty(bw.size)
    es = 0.0      # shear-channel strain (viscoelastic axial deviator) at the end of the last step
    th = 0.0      # volume strain
    c = 0.0       # axial creep strain
    p = 0.0       # accumulated equivalent creep strain (= ∫|ċ| dt on these axial paths)
    hv = 0.0      # hardening variable H = p^(1+α)/(1+α)
    t_prev = t[0]
    c_prev = 0.0
    eps = 0.0
    sa = 0.0
    sl = 0.0
    for k in range(t.size):
        dt = (t[k] - t_prev) / substeps
        for j in range(1, substeps + 1):
            val = c_prev + (ctrl[k] - c_prev) * j / substeps
            _coefficients(dt, gt, bs, cs)
            _coefficients(dt, bt, bb, cb)
            ks, os_ = _channel(gm, gw, gt, bs, cs, hs, es)      # 2q/3 = ks * e_ve + os_
            kb, ob = _channel(km, bw, bt, bb, cb, hb, th)       # p = kb * θ + ob
            d = dt * A
            if not confined:
                if stress_control:
                    sig = val
                else:
                    sig = _solve(2.0 / (3.0 * ks) + 1.0 / (9.0 * kb), d,
                                 val + os_ / ks + ob / (3.0 * kb) - c, n, alpha, p, hv)
                q = sig
                c, p, hv = _advance_dashpot(q, d, n, alpha, c, p, hv)
                e_new = (2.0 * sig / 3.0 - os_) / ks
                th_new = (sig / 3.0 - ob) / kb
                eps = e_new + c + th_new / 3.0
                sa = sig
                sl = 0.0
            else:
                if stress_control:
                    sig = val
                    q = _solve(2.0 / (3.0 * ks) + 4.0 / (9.0 * kb), d,
                               2.0 * (sig - ob) / (3.0 * kb) - c + os_ / ks, n, alpha, p, hv)
                    eps = (sig - ob - 2.0 * q / 3.0) / kb
                else:
                    eps = val
                    q = _solve(2.0 / (3.0 * ks), d, 2.0 * eps / 3.0 - c + os_ / ks, n, alpha, p, hv)
                c, p, hv = _advance_dashpot(q, d, n, alpha, c, p, hv)
                th_new = eps
                e_new = 2.0 * eps / 3.0 - c
                pm = kb * th_new + ob                           # mean stress
                sa = pm + 2.0 * q / 3.0
                sl = pm - q / 3.0
            for i in range(gw.size):
                hs[i] = bs[i] * hs[i] + gw[i] * cs[i] * (e_new - es)
            for i in range(bw.size):
                hb[i] = bb[i] * hb[i] + bw[i] * cb[i] * (th_new - th)
            es = e_new
            th = th_new
        t_prev = t[k]
        c_prev = ctrl[k]
        out[0, k] = eps
        out[1, k] = sa
        # radial strain: θ/3 minus half the total axial deviator (viscoelastic + creep); 0 when confined
        out[2, k] = 0.0 if confined else th / 3.0 - (es + c) / 2.0
        out[3, k] = sl
        out[4, k] = c
    return out


# -- norton-branches ----------------------------------------------------------------------------------
@njit(cache=True)
def _branch_step(s, de, dt, a, n, alpha, p, h):
    """One backward-Euler step of a unit branch (creep p, hardening variable h): trial s + de, creep
    along it (H form).  Returns the new s, Δp, ds/d(trial) = 1/(1 + dΔp/dx) (1 where it does not
    creep) and ΔH."""
    st = s + de
    d = dt * a
    x = _solve(1.0, d, abs(st), n, alpha, p, h)
    dp, ddp, dh = _creep_increment(x, d, n, alpha, p, h)
    return (x if st >= 0.0 else -x), dp, 1.0 / (1.0 + ddp), dh


@njit(cache=True)
def _branch_responses(t, x, rates, n, alpha, substeps):
    m = rates.size
    out = np.zeros((t.size, m))
    s = np.zeros(m)
    p = np.zeros(m)
    h = np.zeros(m)
    for i in range(m):
        s[i] = x[0]                    # jump from rest: elastic
        out[0, i] = s[i]
    for k in range(1, t.size):
        dt = (t[k] - t[k - 1]) / substeps
        de = (x[k] - x[k - 1]) / substeps
        for _ in range(substeps):
            for i in range(m):
                s[i], dp, _, dh = _branch_step(s[i], de, dt, rates[i], n[i], alpha[i], p[i], h[i])
                p[i] += dp
                h[i] += dh
        for i in range(m):
            out[k, i] = s[i]
    return out


@njit(cache=True)
def _branches_at(y_old, de, dt, rates, n, alpha, p, h, y_new, dp, slope, dh):
    """Every branch's step for the same (norm-scaled) strain increment de, into y_new, dp, slope, dh."""
    for i in range(rates.size):
        y_new[i], dp[i], slope[i], dh[i] = _branch_step(y_old[i], de, dt, rates[i], n[i], alpha[i], p[i],
                                                        h[i])


@njit(cache=True)
def _integrate_branches(t, ctrl, stress_control, confined, einf, E, rates, n, alpha, nu, substeps):
    """Both paths.  The branches' creep flows along their elastic strain with the elastic ν, so on
    either path every branch keeps the path's shape: unconfined s_i = y_i diag(1, -ν, -ν) (norm |y_i|);
    confined s_i = x_i diag(1, 0, 0), norm sqrt(m) |x_i| with m = M/E, so y_i = sqrt(m) x_i follows the
    unconfined scalar law driven by sqrt(m) ε."""
    out = np.zeros((5, t.size))
    mm = (1.0 - nu) / ((1.0 + nu) * (1.0 - 2.0 * nu))
    ll = nu / ((1.0 + nu) * (1.0 - 2.0 * nu))
    g = math.sqrt(mm) if confined else 1.0             # branch norm per unit axial strain
    ka = mm if confined else 1.0                         # axial modulus per unit E
    kl = ll if confined else 0.0                         # lateral modulus per unit E
    m = rates.size
    y = np.zeros(m)
    p = np.zeros(m)
    h = np.zeros(m)
    yn = np.empty(m)
    dpn = np.empty(m)
    slope = np.empty(m)
    dhn = np.empty(m)
    esum = E.sum()
    eps = 0.0
    t_prev = t[0]
    c_prev = 0.0
    for k in range(t.size):
        dt = (t[k] - t_prev) / substeps
        for j in range(1, substeps + 1):
            val = c_prev + (ctrl[k] - c_prev) * j / substeps
            if not stress_control:
                eps_new = val
                _branches_at(y, g * (eps_new - eps), dt, rates, n, alpha, p, h, yn, dpn, slope, dhn)
            else:
                # σ_a(ε) = ka E_inf ε + (ka/g) Σ E_i y_i(ε) is increasing in ε: Newton in a bracket;
                # the branches are committed at the last point evaluated (within 1e-15 of the root)
                lo = -1.0
                hi = 1.0
                eps_new = eps
                for _ in range(200):
                    _branches_at(y, g * (eps_new - eps), dt, rates, n, alpha, p, h, yn, dpn, slope, dhn)
                    f = ka * einf * eps_new - val
                    df = ka * einf
                    for i in range(m):
                        f += ka / g * E[i] * yn[i]
                        df += ka * E[i] * slope[i]      # dy_i/dε = g slope_i
                    if f > 0.0:
                        hi = eps_new
                    else:
                        lo = eps_new
                    new = eps_new - f / df
                    if not lo < new < hi:
                        new = 0.5 * (lo + hi)
                    if abs(new - eps_new) <= 1e-15 * max(abs(new), 1e-300) or hi - lo <= 1e-16:
                        break
                    eps_new = new
            for i in range(m):
                y[i] = yn[i]
                p[i] += dpn[i]
                h[i] += dhn[i]
            eps = eps_new
        t_prev = t[k]
        c_prev = ctrl[k]
        bs = 0.0
        for i in range(m):
            bs += E[i] * y[i]
        out[0, k] = eps
        out[1, k] = ka * einf * eps + ka / g * bs
        out[2, k] = 0.0 if confined else -nu * eps
        out[3, k] = kl * einf * eps + kl / g * bs
        out[4, k] = eps - (bs / g / esum if esum > 0.0 else eps)
    return out
