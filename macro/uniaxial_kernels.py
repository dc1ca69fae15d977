"""Numba kernels of the 1D integrator (:mod:`macro.uniaxial`): plain functions over arrays, no cards.

Both axial paths of an axisymmetric specimen, in the law's tension-positive frame:
``confined=False`` is uniaxial stress (lateral stress 0), ``confined=True`` uniaxial strain (lateral
strain 0); the axial value (strain or stress, ``stress_control``) is linear between samples and the
material is at rest before the first one.

* :func:`integrate`: the laws elastic / prony / norton / prony-norton, packed by
  :func:`macro.uniaxial.law_arrays`: exact Prony recursion of each relaxing channel (shear, bulk) for
  strain linear within a step, backward Euler for the strain-hardening Norton dashpot on the hardening
  variable H = p^(1+α)/(1+α) (exact under constant stress), one monotone scalar equation per step
  solved by :func:`_solve` (Newton in a bracket, bisection when a step leaves it);
* :func:`integrate_branches`: norton-branches, packed by :func:`macro.uniaxial.branch_arrays`: every
  branch creeps along its elastic strain with the elastic ν, so on either path it is one scalar branch
  (:func:`_branch_step`, the same H update);
* :func:`unit_responses`, :func:`branch_responses`: the responses of unit Maxwell branches (Prony) and
  unit Norton branches to a sampled strain history, the columns of the linear part of the coupling fit.

Every function the kernels call lives in this file: numba's cache checks a function against its own
file only, so a kernel calling an edited kernel elsewhere could keep stale machine code.  The slow
NumPy twin of the unconfined path is ``tests/reference/uniaxial_reference.py``.

Each returns ``out`` with rows (axial strain, axial stress, radial strain, lateral stress, axial creep
strain) at the samples; norton-branches' creep strain is that of the branch ensemble,
ε - Σ E_i s_i / Σ E_i.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True)
def _coefficients(dt, taus, beta, gamma):
    for i in range(taus.size):
        x = dt / taus[i]
        beta[i] = math.exp(-x)
        gamma[i] = -math.expm1(-x) / x if x > 0.0 else 1.0


@njit(cache=True)
def _jump_from_rest(t, x, m):
    """The (samples, m) responses with their first row, and the m unit states, at x[0]: the history
    jumps from rest at t[0], answered elastically."""
    out = np.empty((t.size, m))
    state = np.empty(m)
    for i in range(m):
        state[i] = x[0]
        out[0, i] = state[i]
    return out, state


@njit(cache=True)
def unit_responses(t, x, taus):
    m = taus.size
    out, h = _jump_from_rest(t, x, m)
    beta = np.empty(m)
    gamma = np.empty(m)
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
    r = d * y**n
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
        dh = p**a1 / a1 * math.expm1(a1 * math.log1p(yb / p))
    else:
        dh = yb**a1 / a1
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
        # converged before the bracket is asked: at the root the step can be below half an ulp, and
        # y_new == y sits on the bracket's edge, which would send a converged root into bisection
        if abs(y_new - y) <= 1e-15 * y:
            y = y_new
            break
        if not lo < y_new < hi:
            y_new = 0.5 * (lo + hi)
        if hi - lo <= 1e-15 * hi:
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
def integrate(t, ctrl, stress_control, confined, gm, gw, gt, km, bw, bt, A, n, alpha, substeps):
    out = np.zeros((5, t.size))  # axial strain, axial stress, radial strain, lateral stress, c
    hs = np.zeros(gw.size)
    hb = np.zeros(bw.size)
    bs = np.empty(gw.size)
    cs = np.empty(gw.size)
    bb = np.empty(bw.size)
    cb = np.empty(bw.size)
    es = 0.0  # shear-channel strain (viscoelastic axial deviator) at the end of the last step
    th = 0.0  # volume strain
    c = 0.0  # axial creep strain
    p = 0.0  # accumulated equivalent creep strain (= ∫|ċ| dt on these axial paths)
    hv = 0.0  # hardening variable H = p^(1+α)/(1+α)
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
            ks, os_ = _channel(gm, gw, gt, bs, cs, hs, es)  # 2q/3 = ks * e_ve + os_
            kb, ob = _channel(km, bw, bt, bb, cb, hb, th)  # p = kb * θ + ob
            d = dt * A
            if not confined:
                if stress_control:
                    sig = val
                else:
                    sig = _solve(
                        2.0 / (3.0 * ks) + 1.0 / (9.0 * kb), d, val + os_ / ks + ob / (3.0 * kb) - c, n, alpha, p, hv
                    )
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
                    q = _solve(
                        2.0 / (3.0 * ks) + 4.0 / (9.0 * kb),
                        d,
                        2.0 * (sig - ob) / (3.0 * kb) - c + os_ / ks,
                        n,
                        alpha,
                        p,
                        hv,
                    )
                    eps = (sig - ob - 2.0 * q / 3.0) / kb
                else:
                    eps = val
                    q = _solve(2.0 / (3.0 * ks), d, 2.0 * eps / 3.0 - c + os_ / ks, n, alpha, p, hv)
                c, p, hv = _advance_dashpot(q, d, n, alpha, c, p, hv)
                th_new = eps
                e_new = 2.0 * eps / 3.0 - c
                pm = kb * th_new + ob  # mean stress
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
def branch_responses(t, x, rates, n, alpha, substeps):
    m = rates.size
    out, s = _jump_from_rest(t, x, m)
    p = np.zeros(m)
    h = np.zeros(m)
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
        y_new[i], dp[i], slope[i], dh[i] = _branch_step(y_old[i], de, dt, rates[i], n[i], alpha[i], p[i], h[i])


@njit(cache=True)
def _strain_at_stress(val, eps, bound, g, ka, einf, E, y, dt, rates, n, alpha, p, h, yn, dpn, slope, dhn):
    """The axial strain of the step to the axial stress ``val`` (from the strain ``eps``) inside
    (-bound, bound): Newton from ``eps``, bisection whenever a step leaves the shrinking bracket.  The
    branches' step at the returned strain is left in yn, dpn, slope, dhn (the last point evaluated)."""
    lo = -bound
    hi = bound
    eps_new = eps
    for _ in range(200):
        _branches_at(y, g * (eps_new - eps), dt, rates, n, alpha, p, h, yn, dpn, slope, dhn)
        f = ka * einf * eps_new - val
        df = ka * einf
        for i in range(rates.size):
            f += ka / g * E[i] * yn[i]
            df += ka * E[i] * slope[i]  # dy_i/dε = g slope_i
        if f > 0.0:
            hi = eps_new
        else:
            lo = eps_new
        new = eps_new - f / df
        if abs(new - eps_new) <= 1e-15 * max(abs(new), 1e-300):
            break  # (before the bracket: see _solve)
        if not lo < new < hi:
            new = 0.5 * (lo + hi)
        if hi - lo <= 1e-16:
            break
        eps_new = new
    return eps_new


@njit(cache=True)
def integrate_branches(t, ctrl, stress_control, confined, einf, E, rates, n, alpha, nu, substeps):
    """Both paths.  The branches' creep flows along their elastic strain with the elastic ν, so on
    either path every branch keeps the path's shape: unconfined s_i = y_i diag(1, -ν, -ν) (norm |y_i|);
    confined s_i = x_i diag(1, 0, 0), norm sqrt(m) |x_i| with m = M/E, so y_i = sqrt(m) x_i follows the
    unconfined scalar law driven by sqrt(m) ε."""
    out = np.zeros((5, t.size))
    mm = (1.0 - nu) / ((1.0 + nu) * (1.0 - 2.0 * nu))
    ll = nu / ((1.0 + nu) * (1.0 - 2.0 * nu))
    g = math.sqrt(mm) if confined else 1.0  # branch norm per unit axial strain
    ka = mm if confined else 1.0  # axial modulus per unit E
    kl = ll if confined else 0.0  # lateral modulus per unit E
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
                # σ_a(ε) = ka E_inf ε + (ka/g) Σ E_i y_i(ε) is increasing in ε: Newton in the bracket
                # |ε| < 1, widened (x16) while the root is at its edge; the branches are committed at
                # the last point evaluated (within 1e-15 of the root)
                bound = 1.0
                eps_new = _strain_at_stress(
                    val, eps, bound, g, ka, einf, E, y, dt, rates, n, alpha, p, h, yn, dpn, slope, dhn
                )
                while abs(eps_new) >= (1.0 - 1e-12) * bound and bound < 1e300:
                    bound *= 16.0
                    eps_new = _strain_at_stress(
                        val, eps, bound, g, ka, einf, E, y, dt, rates, n, alpha, p, h, yn, dpn, slope, dhn
                    )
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
