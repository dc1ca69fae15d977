"""Slow NumPy twin of the 1D integrator :func:`icebond.macro.uniaxial.uniaxial_response` (numba kernels in
``macro/uniaxial_kernels.py``), for tests only: the card's law under uniaxial stress, integrated with
plain Python floats and NumPy arrays, written without the kernels' shared helpers.

It was ``macro/uniaxial.py`` until the integrators of macro and coupling became one (issue 12); the
comparison is in ``tests/macro/test_uniaxial_reference.py``.  The equations:

Under uniaxial stress σ every card law reduces to two scalar channels plus a dashpot:

* shear channel: the axial deviatoric stress s11 = 2σ/3 relaxes with G(t) = G0 (g∞ + Σ g_i e^(-t/τ_i))
  acting on the axial deviatoric viscoelastic strain e11;
* bulk channel: the mean stress σ/3 acts on the volume strain θ with K(t) (elastic unless the card
  has bulk weights);
* Norton dashpot (norton, prony-norton): axial creep rate A |σ|^n p^(-α) sign σ with p = ∫|ė_cr| dt.

The axial strain is ε = e11 + e_cr + θ/3.  Each channel is updated with the exact recursion for strain
that is linear within a step and the dashpot with backward Euler on H = p^(1+α)/(1+α):
H_new = H_old + Δt A |σ_new|^n, p_new = ((1+α) H_new)^(1/(1+α)).  Under strain control the scalar
equation for σ is solved by Newton in the bracket [0, creep-free σ] with bisection.

norton-branches (:func:`_branches_response`): σ = E_inf ε + Σ E_i s_i; a step updates every branch from
its trial s_old + Δε by |s| + Δp(|s|) = |s_trial| (branch i's own a_i, n_i, α_i).  Under stress control
E_inf ε + Σ E_i s_i(ε) = σ is solved for ε by Newton from the glassy value in a bracket found by
doubling steps, with bisection.  creep_strain = ε - Σ E_i s_i / Σ E_i, lateral_strain = -ν ε.
"""

from __future__ import annotations

import math

import numpy as np

from icebond.macro.uniaxial import UniaxialResponse


class _Channel:
    """One relaxing modulus M(t) = M0 (m∞ + Σ m_i e^(-t/τ_i)) acting on one strain measure."""

    def __init__(self, modulus: float, weights, times):
        self.m0 = modulus
        self.w = np.asarray(weights if weights is not None else (), dtype=float)
        self.tau = np.asarray(times if times is not None else (), dtype=float)
        self.winf = 1.0 - self.w.sum()
        self.h = np.zeros_like(self.w)
        self.strain = 0.0

    def coefficients(self, dt: float):
        x = dt / self.tau
        beta = np.exp(-x)
        gamma = np.where(x > 0, -np.expm1(-x) / np.where(x > 0, x, 1.0), 1.0)
        return beta, gamma

    def split(self, dt: float):
        """Stress = stiffness * new_strain + offset for this step."""
        beta, gamma = self.coefficients(dt)
        stiffness = self.m0 * (self.winf + np.sum(self.w * gamma))
        offset = self.m0 * np.sum(beta * self.h - self.w * gamma * self.strain)
        return stiffness, offset

    def commit(self, dt: float, new_strain: float):
        beta, gamma = self.coefficients(dt)
        self.h = beta * self.h + self.w * gamma * (new_strain - self.strain)
        self.strain = new_strain


def reference_response(card, times, strain=None, stress=None, substeps: int = 1) -> UniaxialResponse:
    """Integrate the card's law for a uniaxial strain *or* stress history.

    ``times`` are increasing sample times; ``strain`` (or ``stress``) gives the axial value at each and
    is linear in between.  The material is at rest and unstrained before ``times[0]``: a non-zero first
    value is applied as a jump (glassy response).  ``substeps`` splits each interval into equal
    backward-Euler steps (the Norton dashpot is first-order accurate in the step; Prony is exact for
    strain-controlled loading and second-order for stress control).
    """
    t = np.asarray(times, dtype=float)  # arguments as macro.uniaxial.uniaxial_response checks them
    control = np.asarray(strain if strain is not None else stress, dtype=float)
    substeps = int(substeps)
    if card.law == "norton-branches":
        return _branches_response(card, t, control, stress is not None, substeps)

    el = card.elastic
    pr = card.prony
    shear = _Channel(2.0 * el.shear_modulus, pr.shear_weights if pr else None, pr.times if pr else None)
    bulk = _Channel(el.bulk_modulus, pr.bulk_weights if pr else None, pr.bulk_times if pr else None)
    nt = card.norton
    A, n, alpha = (nt.A, nt.n, nt.hardening) if nt is not None else (0.0, 1.0, 0.0)
    e_cr = p = 0.0

    out = np.zeros((4, t.size))  # strain, stress, creep, lateral
    t_prev, c_prev = t[0], 0.0
    for k in range(t.size):
        for j in range(1, substeps + 1):
            frac = j / substeps
            dt = (t[k] - t_prev) / substeps
            c = c_prev + frac * (control[k] - c_prev)
            ks, os_ = shear.split(dt)  # s11 = ks * e11 + os_  (ks = 2 G_alg)
            kb, ob = bulk.split(dt)  # p = kb * θ + ob
            if stress is not None:
                sig = c
            else:
                sig = _solve_stress(c, ks, os_, kb, ob, e_cr, dt * A, n, p, alpha)
            e11 = (2.0 * sig / 3.0 - os_) / ks
            theta = (sig / 3.0 - ob) / kb
            dp = _hardening_increment(dt * A * abs(sig) ** n, p, alpha)[0]
            e_cr, p = e_cr + math.copysign(dp, sig), p + dp
            shear.commit(dt, e11)
            bulk.commit(dt, theta)
        c_prev, t_prev = control[k], t[k]
        eps = e11 + e_cr + theta / 3.0
        out[:, k] = (eps, sig, e_cr, theta / 3.0 - (e11 + e_cr) / 2.0)
    return UniaxialResponse(t.copy(), out[0], out[1], out[2], out[3])


def _hardening_increment(dH: float, p_old: float, alpha: float):
    """Δp and p_new^(-α) for H = p^(1+α)/(1+α) advanced by ΔH (the scalar twin of
    macro.laws.base.hardening_increment: the same formula, cancellation-free when ΔH << H_old)."""
    if alpha == 0.0:
        return dH, 1.0
    a1 = 1.0 + alpha
    h_old = p_old**a1 / a1
    if h_old > 0.0 and dH < h_old:
        dp = p_old * math.expm1(math.log1p(dH / h_old) / a1)
    else:
        dp = (a1 * (h_old + dH)) ** (1.0 / a1) - p_old
    p_new = p_old + dp
    return dp, (p_new**-alpha if p_new > 0.0 else math.inf)


def _solve_stress(eps, ks, os_, kb, ob, e_cr, dtA, n, p_old, alpha):
    """Solve ε = (2σ/3 - os)/ks + (σ/3 - ob)/(3 kb) + e_cr + sign(σ) Δp(|σ|) for σ, where
    Δp(|σ|) = ((1+α)(H_old + Δt A |σ|^n))^(1/(1+α)) - p_old is the backward-Euler dashpot increment.

    The right side is strictly increasing in σ and the dashpot term has the sign of σ, so the root lies
    between 0 and the creep-free solution; Newton inside that shrinking bracket (bisection when a step
    leaves it, which happens for n < 1 where the dashpot term is concave and infinitely steep at σ = 0)
    converges from the creep-free start.
    """
    a = 2.0 / (3.0 * ks) + 1.0 / (9.0 * kb)
    b = -os_ / ks - ob / (3.0 * kb) + e_cr - eps
    sig = -b / a
    if dtA == 0.0 or sig == 0.0:
        return sig
    lo, hi = min(0.0, sig), max(0.0, sig)
    tol = 1e-14 * abs(sig)
    for _ in range(200):
        dp, soft = _hardening_increment(dtA * abs(sig) ** n, p_old, alpha)
        f = a * sig + b + math.copysign(dp, sig)
        if f > 0:
            hi = sig
        else:
            lo = sig
        new = sig - f / (a + dtA * n * abs(sig) ** (n - 1.0) * soft)
        if abs(new - sig) <= tol:
            return new
        if not lo < new < hi:
            new = 0.5 * (lo + hi)
        if hi - lo <= tol:
            return new
        sig = new
    raise RuntimeError(
        f"reference_response: the stress update did not converge (strain {eps!r}, "
        f"A dt = {dtA:.3g}, n = {n:g}, hardening = {alpha:g})"
    )


# -- norton-branches ---------------------------------------------------------------------------------
def _branch_return(x_t: float, dta: float, n: float, p_old: float, alpha: float):
    """Solve x + Δp(x) = x_t for x in [0, x_t] (Δp: backward Euler on H = p^(1+α)/(1+α) with
    ΔH = Δt a x^n); returns x, dx/dx_t = 1/(1 + Δt a n x^(n-1) p_new^(-α)) and Δp.  Newton from the
    upper bound x_t, bisection whenever a step leaves the shrinking bracket (n < 1: concave, infinitely
    steep at 0).  At Δt a = 0, or x_t = 0 (below the smallest normal number: a relative tolerance would
    underflow), the step is elastic (dx = 1)."""
    if dta == 0.0 or x_t < np.finfo(float).tiny:
        return x_t, 1.0, 0.0
    lo, hi, x = 0.0, x_t, x_t
    tol = 1e-15 * x_t
    for _ in range(300):
        dp, soft = _hardening_increment(dta * x**n, p_old, alpha)
        g = x + dp - x_t
        if g > 0:
            hi = x
        else:
            lo = x
        new = x - g / (1.0 + dta * n * x ** (n - 1.0) * soft)
        if not lo < new < hi:  # x stays > 0: the root is, since g(0) = -x_t
            new = 0.5 * (lo + hi)
        if abs(new - x) <= tol or hi - lo <= tol:
            x = new
            break
        x = new
    else:
        raise RuntimeError(
            f"reference_response: branch return did not converge (a dt = {dta:.3g}, n = {n:g}, hardening = {alpha:g})"
        )
    dp, soft = _hardening_increment(dta * x**n, p_old, alpha)
    return x, 1.0 / (1.0 + dta * n * x ** (n - 1.0) * soft) if x > 0 else 0.0, dp


def _branches_step(eps, eps_old, s_old, p_old, dt, rates, n, alpha):
    """Branch elastic strains, d s_i/d ε and Δp_i after a step to axial strain eps (rates, n, alpha:
    one a_i, n_i, α_i per branch)."""
    s, ds, dp = np.empty_like(s_old), np.empty_like(s_old), np.empty_like(s_old)
    for i, (a, n_i, alpha_i) in enumerate(zip(rates, n, alpha)):
        s_t = s_old[i] + (eps - eps_old)
        x, dx, dp[i] = _branch_return(abs(float(s_t)), dt * a, n_i, p_old[i], alpha_i)
        s[i], ds[i] = math.copysign(x, s_t), dx
    return s, ds, dp


def _branches_response(card, t, control, stress_control: bool, substeps: int) -> UniaxialResponse:
    b = card.branches
    E = card.elastic.youngs_modulus
    e_i = E * np.asarray(b.weights, dtype=float)
    e_inf, e_sum = E - e_i.sum(), e_i.sum()
    rates, (n, alpha) = np.asarray(b.rates, dtype=float), b.exponents
    s, p = np.zeros(e_i.size), np.zeros(e_i.size)
    eps_old = 0.0
    out = np.zeros((4, t.size))
    t_prev, c_prev = t[0], 0.0
    for k in range(t.size):
        for j in range(1, substeps + 1):
            dt = (t[k] - t_prev) / substeps
            c = c_prev + j / substeps * (control[k] - c_prev)
            if stress_control:
                eps = _solve_branches_strain(c, eps_old, s, p, dt, e_inf, e_i, rates, n, alpha)
            else:
                eps = c
            s, _, dp = _branches_step(eps, eps_old, s, p, dt, rates, n, alpha)
            p, eps_old = p + dp, eps
        c_prev, t_prev = control[k], t[k]
        sig = e_inf * eps_old + float(e_i @ s)
        creep = eps_old - float(e_i @ s) / e_sum if e_sum > 0 else 0.0
        out[:, k] = (eps_old, c if stress_control else sig, creep, -card.elastic.poisson * eps_old)
    return UniaxialResponse(t.copy(), out[0], out[1], out[2], out[3])


def _solve_branches_strain(sigma, eps_old, s_old, p_old, dt, e_inf, e_i, rates, n, alpha):
    """ε with F(ε) = E_inf ε + Σ E_i s_i(ε) - σ = 0.  F is continuous and strictly increasing
    (d s_i/dε = dx_i in (0, 1]) and unbounded, so the root is unique: Newton from the elastic (glassy)
    solution, first widening a bracket by doubling steps, then kept inside it by bisection."""

    def f(eps):
        s, ds, _ = _branches_step(eps, eps_old, s_old, p_old, dt, rates, n, alpha)
        return e_inf * eps + float(e_i @ s) - sigma, e_inf + float(e_i @ ds)

    E = e_inf + e_i.sum()
    x = eps_old + (sigma - e_inf * eps_old - float(e_i @ s_old)) / E  # no creep in the step
    fx, dfx = f(x)
    if fx == 0.0:
        return x
    scale = max(abs(x), abs(eps_old), abs(sigma) / E, np.finfo(float).tiny)
    h = max(abs(x - eps_old), scale * 1e-3)
    direction = 1.0 if fx < 0 else -1.0
    while True:  # widen until F changes sign
        y = x + direction * h
        fy, dfy = f(y)
        if (fy > 0) == (direction > 0):
            break
        x, fx, dfx = y, fy, dfy  # the bracket's near end moves along
        h *= 2.0
        if h > 1e30 * scale:
            raise RuntimeError(f"reference_response: no strain found for stress {sigma!r}")
    lo, hi = (x, y) if direction > 0 else (y, x)
    tol = 1e-15 * scale
    for _ in range(300):
        new = x - fx / dfx if dfx > 0 else math.nan
        if not lo < new < hi:
            new = 0.5 * (lo + hi)
        if abs(new - x) <= tol or hi - lo <= tol:
            return new
        x = new
        fx, dfx = f(x)
        if fx == 0.0:
            return x
        if fx > 0:
            hi = x
        else:
            lo = x
    raise RuntimeError(
        f"reference_response: the strain update did not converge (stress {sigma!r}, "
        f"n = {_exponent_text(n)}, hardening = {_exponent_text(alpha)})"
    )


def _exponent_text(values) -> str:
    """Per-branch exponents as the card writes them: one number when the branches agree."""
    if len(set(values)) == 1:
        return f"{values[0]:g}"
    return "[" + ", ".join(f"{v:g}" for v in values) + "]"
