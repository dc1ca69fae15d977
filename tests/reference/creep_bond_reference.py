"""Plain NumPy twins of icebond.micro.laws.creep_bond's kernels, for the tests (moved out of the library: the kernels are the code)."""

import numpy as np

from icebond.micro.laws.creep_bond import (
    P_A,
    P_E,
    P_EMAX,
    P_EMAX_C,
    P_EXPLICIT,
    P_G,
    P_M,
    P_SIGN_STRAIN,
    P_SMAX,
    P_SY,
    P_SY_C,
    P_TMAX,
    P_TY,
    P_TY_C,
    ROUNDOFF,
    SPREAD_X,
)


def creep_bond_forces_reference(
    x, v, w, f, t, bonds, L0, area, inertia, radius_b, eps_cr, sigma_n, ut, mt, mb, n_prev, broken, params, dt
):
    """Plain NumPy twin of :func:`creep_bond_forces` (vectorised over bonds, for tests)."""
    E, G, A, m = params[P_E], params[P_G], params[P_A], params[P_M]
    live = ~broken
    idx = np.nonzero(live)[0]
    i, j = bonds[idx, 0], bonds[idx, 1]
    b = x[j] - x[i]
    L = np.linalg.norm(b, axis=1)
    n = b / L[:, None]
    p = n_prev[idx]
    l0 = L0[idx]
    phi = 0.5 * dt * np.einsum("ij,ij->i", w[i] + w[j], n)

    def carry(a):
        wv = np.cross(p, n)
        c = np.einsum("ij,ij->i", p, n)
        wa = np.cross(wv, a)
        out = a + wa + np.cross(wv, wa) / (1.0 + c)[:, None]
        flip = c <= -0.999999
        out[flip] = a[flip]
        cs, sn = np.cos(phi)[:, None], np.sin(phi)[:, None]
        out = out * cs + np.cross(n, out) * sn + n * (np.einsum("ij,ij->i", n, out)[:, None] * (1 - cs))
        return out - n * np.einsum("ij,ij->i", out, n)[:, None]

    u = carry(ut[idx])
    g = carry(mb[idx])
    h = 0.5 * L
    vr = v[j] - v[i] - h[:, None] * np.cross(w[i] + w[j], n)
    vn = np.einsum("ij,ij->i", vr, n)
    du = (vr - vn[:, None] * n) * dt
    wr = w[j] - w[i]
    wn = np.einsum("ij,ij->i", wr, n)
    I = inertia[idx]
    torsion = mt[idx] - wn * dt * G * 2 * I / l0
    g = g - (wr - wn[:, None] * n) * (dt * E * I / l0)[:, None]
    eps = (L - l0) / l0
    trial = E * (eps - eps_cr[idx])
    sig = np.clip(trial, -params[P_SY_C], params[P_SY])
    u_trial = u + du
    tau_trial = np.linalg.norm(u_trial, axis=1) * G / l0
    cap = np.where(trial < 0.0, params[P_TY_C], params[P_TY])
    over = tau_trial > cap
    u_trial[over] *= (cap[over] / tau_trial[over])[:, None]
    du = u_trial - u
    explicit = params[P_EXPLICIT] != 0.0
    creep_step = np.zeros_like(sig)
    if explicit:
        creep_step = np.where(sig > 0.0, 1.0, -1.0) * A * dt * np.abs(sig) ** m
        um = np.linalg.norm(u_trial, axis=1)
        tau_c = um * G / l0
        factor = np.ones_like(um)
        moving = um > 0
        factor[moving] = 1.0 - A * dt * tau_c[moving] ** m * l0[moving] / um[moving]
        u = u_trial * factor[:, None]
    elif A > 0:
        s_old = sigma_n[idx]
        d = sig - s_old
        load = np.abs(d) > ROUNDOFF * E * (np.abs(eps) + np.abs(eps_cr[idx]))
        sig = (
            np.array(
                [
                    _creep_step_py(np.array([s0]), np.array([dd if ld else 0.0]), E * A * dt, m)[0]
                    for s0, dd, ld in zip(s_old, d, load)
                ]
            )
            if len(idx)
            else sig
        )
        gl = G / l0
        u = np.array([_creep_step_py(uo * gk, dk * gk, G * A * dt, m) / gk for uo, dk, gk in zip(u, du, gl)]).reshape(
            u.shape
        )
    else:
        u = u + du
    tau = np.linalg.norm(u, axis=1) * G / l0
    ab, rb = area[idx], radius_b[idx]
    sig_n = np.where(eps > 0.0, np.abs(sig), -np.abs(sig)) if params[P_SIGN_STRAIN] != 0.0 else sig
    brk = (
        (sig_n + np.linalg.norm(g, axis=1) * rb / I >= params[P_SMAX])
        | (tau + np.abs(torsion) * rb / (2 * I) >= params[P_TMAX])
        | (eps >= params[P_EMAX])
        | (eps <= -params[P_EMAX_C])
    )
    broken[idx[brk]] = True
    ok = ~brk
    k = idx[ok]
    eps_cr[k] = (eps - sig / E + creep_step)[ok]
    sigma_n[k] = sig[ok]
    ut[k], mb[k], mt[k], n_prev[k] = u[ok], g[ok], torsion[ok], n[ok]
    kt = (G * ab / l0)[:, None]
    F = -(sig * ab)[:, None] * n - kt * u
    M = torsion[:, None] * n + g
    C = -h[:, None] * np.cross(n, -kt * u)
    for q in np.nonzero(ok)[0]:
        f[j[q]] += F[q]
        f[i[q]] -= F[q]
        t[j[q]] += C[q] + M[q]
        t[i[q]] += C[q] - M[q]
    return int(brk.sum())


def _creep_step_py(r_old, d, k_dt, m):
    """NumPy twin of one step's creep of a stress vector (normal: length 1, shear: 3): the split where
    x < SPREAD_X, else the loaded step, its |s| found by bracketing (scipy's brentq) instead of Newton."""
    from scipy.optimize import brentq

    trial = r_old + d
    tm = float(np.linalg.norm(trial))
    if tm == 0.0:
        return trial
    x = k_dt if m == 1.0 else k_dt * tm ** (m - 1.0)
    if x < SPREAD_X:
        return trial * (_relax_py(tm, k_dt, m) / tm)
    om = float(np.linalg.norm(r_old))
    r = r_old * (_relax_py(om, k_dt, m) / om) if om > 0 else r_old
    if not np.any(d):
        return r

    def psi(q):  # (1 - R(q)/q) / y at |s| = q, R the exact relaxation of one step: 1 - R/q by expm1 and
        # log1p, as the step can end in a near-cancellation of r and d psi (|s| << |d|) that magnifies
        # psi's round-off
        y = k_dt * q ** (m - 1.0)
        if m == 1.0:
            return -np.expm1(-y) / y
        inner = -(1.0 - m) * y
        return 1.0 / y if inner <= -1.0 else -np.expm1(np.log1p(inner) / (1.0 - m)) / y

    if m == 1.0:
        return r + d * psi(1.0)

    def H(w):  # log |r + d psi| - log q with q = e^w
        return np.log(max(float(np.linalg.norm(r + d * psi(np.exp(w)))), 1e-300)) - w

    hi = np.log(np.linalg.norm(r) + np.linalg.norm(d))
    lo = hi - 1.0
    while H(lo) <= 0.0:
        lo -= 1.0
    w = brentq(H, lo, hi, xtol=1e-15, rtol=1e-15, maxiter=500)
    return r + d * psi(np.exp(w))


def _relax_py(s, k_dt, m):
    if k_dt == 0.0 or s == 0.0:
        return s
    if m == 1.0:
        return s * np.exp(-k_dt)
    q = s ** (1.0 - m) - (1.0 - m) * k_dt
    return 0.0 if q <= 0.0 else q ** (1.0 / (1.0 - m))
