"""What every constitutive law provides, and the pieces the laws share.

A law is a frozen dataclass of its parameters with

* ``name``: the registry name (the card's ``law``);
* ``history_fields()``: name -> per-point component shape of its history variables (``()`` for a
  scalar, ``(6,)`` for a tensor, ``(m, 6)`` for m tensors);
* ``update(eps, history, dt) -> LawUpdate``: the stress and the consistent (algorithmic) tangent for the
  total strain ``eps`` at the end of a step of length ``dt`` (``dt = 0`` is an instantaneous step), and
  the history at the end of the step.  ``dt`` is a number or, under a temperature field, one reduced
  time step a_T(T) Δt per point (an array of the point shape); a number takes the same arithmetic as
  before temperatures existed.  Inputs are never modified, so a Newton iteration can be
  repeated and a rejected step discarded.

All arrays follow :mod:`macro.tensor`: components first, then the point axes ``(nelems, nqp)``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .. import tensor


@dataclass
class LawUpdate:
    stress: np.ndarray  # (6, *pts)
    tangent: np.ndarray  # (6, 6, *pts), d stress / d eps
    history: dict  # new history (same keys and shapes as the input)
    creep_increment: np.ndarray  # (*pts,) equivalent creep strain increment of the step


def init_history(law, point_shape) -> dict:
    point_shape = tuple(np.atleast_1d(point_shape))
    return {k: np.zeros((*shape, *point_shape)) for k, shape in law.history_fields().items()}


def creep_strain(history: dict, point_shape) -> np.ndarray:
    """The creep strain tensor field (zeros for laws without a dashpot)."""
    return history["eps_cr"] if "eps_cr" in history else tensor.zeros(point_shape)


def equivalent_creep_strain(history: dict, point_shape) -> np.ndarray:
    """Accumulated equivalent creep strain ∫ sqrt(2/3 ε̇_cr:ε̇_cr) dt (zeros without a dashpot)."""
    return history["p_cr"] if "p_cr" in history else np.zeros(point_shape)


def relaxation_modulus(card, t) -> np.ndarray:
    """E(t) of a card of the Prony family (its shear spectrum; the cards the fit writes have the bulk
    spectrum equal to it), E constant without [prony]; a Norton dashpot's creep is not in it."""
    pr = card.prony
    if pr is None:
        return np.full_like(t, card.elastic.youngs_modulus)
    g = np.asarray(pr.shear_weights)
    tau = np.asarray(pr.times)
    return card.elastic.youngs_modulus * (1.0 - g.sum() + (g[:, None] * np.exp(-t[None, :] / tau[:, None])).sum(axis=0))


def hardening_increment(dH, p_old, alpha: float):
    """Δp = p_new - p_old and p_new^(-α) for the hardening variable H = p^(1+α)/(1+α) advanced by ΔH.

    p_new = ((1+α)(H_old + ΔH))^(1/(1+α)).  When ΔH << H_old the difference p_new - p_old would cancel,
    so there it is formed as p_old·expm1(log1p(ΔH/H_old)/(1+α)) (the same number, to round-off).
    α = 0 gives Δp = ΔH exactly (plain backward-Euler Norton)."""
    if alpha == 0.0:
        return dH, 1.0
    a1 = 1.0 + alpha
    h_old = p_old**a1 / a1
    with np.errstate(divide="ignore", invalid="ignore"):
        x = dH / h_old  # inf/nan where H_old = 0: direct form
        small = p_old * np.expm1(np.log1p(x) / a1)
        direct = (a1 * (h_old + dH)) ** (1.0 / a1) - p_old
        dp = np.where(x < 1.0, small, direct)
        return dp, (p_old + dp) ** -alpha


def _creep_term(x, p_old, c3, dtA, n, alpha):
    """Δp(q) and 3G dΔp/dq = 3G Δt A n q^(n-1) p_new^(-α) at q = x > 0."""
    xn1 = x ** (n - 1.0)
    dp, soft = hardening_increment(dtA * xn1 * x, p_old, alpha)
    slope = c3 * dtA * n * xn1 * soft
    # 0·∞ only where Δt A q^n underflows to 0 (q ~ 1e-100 Pa for n = 3): the creep term is nil there
    return dp, np.where(np.isnan(slope), 0.0, slope) if alpha else slope


def j2_return(q_trial, shear: float, dtA: float, n: float, p_old=0.0, alpha: float = 0.0):
    """Backward-Euler return of the strain-hardening Norton dashpot ṗ = A q^n p^(-α) for q in [0, q_trial].

    H = p^(1+α)/(1+α) is advanced by backward Euler, H_new = H_old + Δt A q^n (exact at constant
    stress for any step; α = 0: Δp = Δt A q^n), and the radial return q = q_trial - 3G Δp gives

        g(q) = q + 3G [p_new(q) - p_old] - q_trial = 0,   p_new(q) = ((1+α)(H_old + Δt A q^n))^(1/(1+α)).

    g is strictly increasing with g(0) = -q_trial and g(q_trial) >= 0, so the root is unique in
    [0, q_trial].  For n <= 1 g is concave and g'(0) may be infinite, so plain Newton can leave the
    bracket: Newton steps are kept inside the shrinking bracket, bisection otherwise.  The start
    min(q_trial, q_c), q_c the root without the elastic term (3G Δp(q_c) = q_trial, g(q_c) = q_c >= 0),
    is an upper bound, close when creep dominates; for n >= 1, α = 0 (convex g) Newton descends
    monotonically from it without bisection.

    Returns q and dq/dq_trial = 1/g'(q), g'(q) = 1 + 3G Δt A n q^(n-1) p_new^(-α).  At q_trial = 0 the
    consistent value 1/g'(0) is returned where it is finite; where g'(0) is infinite (n < 1, or
    p_old = 0 with n < 1 + α) it would be 0 and make an unloaded body's stiffness singular, so the
    elastic predictor value dq = 1 is returned instead (a predictor, not the consistent tangent, and only
    at exactly zero stress).
    """
    q_trial = np.asarray(q_trial, dtype=float)
    p_old = np.broadcast_to(np.asarray(p_old, dtype=float), q_trial.shape)
    # Δt A and G may be fields (one reduced time step per point, the algorithmic modulus of a Prony
    # solid over it); numbers stay numbers, so that path keeps its arithmetic bit for bit
    dtA, shear = (np.broadcast_to(np.asarray(v, dtype=float), q_trial.shape) if np.ndim(v) else v for v in (dtA, shear))
    c3 = 3.0 * shear
    q, dq = q_trial.copy(), np.ones_like(q_trial)
    if np.all(dtA <= 0.0):
        return q, dq
    # below the smallest normal number (subnormal q_trial) the point counts as unloaded: a relative
    # tolerance would underflow there
    rest = q_trial < np.finfo(float).tiny
    active = ~rest & np.isfinite(q_trial)
    qt, po = q_trial[active], p_old[active]
    dtA_a, c3_a = _at(dtA, active), _at(c3, active)
    if qt.size:
        # ΔH = H(p_old + q_trial/3G) - H(p_old) makes 3G Δp = q_trial (formed without cancellation)
        d, a1 = qt / c3_a, 1.0 + alpha
        if alpha == 0.0:
            dh_c = d
        else:
            with np.errstate(divide="ignore", invalid="ignore"):
                dh_c = np.where(po > 0, po**a1 / a1 * np.expm1(a1 * np.log1p(d / po)), d**a1 / a1)
        q_c = (dh_c / dtA_a) ** (1.0 / n)
        x = np.where(q_c > 0, np.minimum(qt, q_c), qt)  # q_c underflows for tiny q_trial, n < 1
        lo, hi = np.zeros_like(qt), qt.copy()
        tol = 1e-14 * qt
        for _ in range(200):
            dp, slope = _creep_term(x, po, c3_a, dtA_a, n, alpha)
            g = x + c3_a * dp - qt
            above = g > 0
            hi = np.where(above, x, hi)
            lo = np.where(above, lo, x)
            step = g / (1.0 + slope)
            new = x - step
            converged = np.abs(step) <= tol
            if np.all(converged):
                x = new
                break
            outside = ~((new > lo) & (new < hi)) & ~converged
            x = np.where(outside, 0.5 * (lo + hi), new) if outside.any() else new
            if np.all(converged | (hi - lo <= tol)):
                break
        else:
            raise RuntimeError(
                f"Norton return mapping (A dt = {np.max(dtA):.3g}, n = {n:g}, hardening = {alpha:g}) did not "
                f"converge in 200 iterations at {np.count_nonzero(~converged)} points"
            )
        q[active] = x
        dq[active] = 1.0 / (1.0 + _creep_term(x, po, c3_a, dtA_a, n, alpha)[1])
    # q_trial = 0: Δp ~ C q^e near q = 0, so g'(0) = 1 + 3G C [e = 1] (+inf for e < 1, 1 for e > 1)
    if np.any(rest):
        po, a1 = p_old[rest], 1.0 + alpha
        virgin = (po == 0) & (alpha > 0)
        e = np.where(virgin, n / a1, n)
        with np.errstate(divide="ignore"):
            dtA_r = _at(dtA, rest)
            C = np.where(virgin, (a1 * dtA_r) ** (1.0 / a1), dtA_r * po**-alpha)
        slope = np.where(e > 1, 0.0, np.where(e < 1, np.inf, _at(c3, rest) * C))
        dq[rest] = np.where(np.isinf(slope), 1.0, 1.0 / (1.0 + slope))
    return q, dq


def _at(v, mask):
    """v at the masked points when it is a field, else v itself."""
    return v[mask] if np.ndim(v) else v


def j2_stress_and_tangent(bulk, shear, eps, s_trial, pressure_offset, dtA, n, p_old, alpha):
    """Stress and tangent of the radial return for a deviatoric trial stress ``s_trial``
    (Norton dashpot with Δt A = ``dtA``, exponent n, hardening α, history p_old; see :func:`j2_return`).

    σ = p 1 + (q/q_trial) s_trial with p = K tr ε + pressure_offset; the tangent is
    3K J + 2G [ (q/q_trial) P + (dq/dq_trial - q/q_trial) N⊗N ] with N = s_trial/|s_trial|.
    Returns stress, tangent, equivalent creep increment Δp and the creep strain increment tensor.
    """
    s_norm = tensor.norm(s_trial)
    q_trial = tensor.SQRT3_2 * s_norm
    q, dq = j2_return(q_trial, shear, dtA, n, p_old, alpha)
    safe = q_trial > 0
    # at zero trial stress q/q_trial -> dq/dq_trial (its finite limit, or the predictor value 1)
    ratio = np.where(safe, q / np.where(safe, q_trial, 1.0), dq)
    normal = s_trial / np.where(safe, s_norm, 1.0)
    stress = ratio * s_trial
    p = bulk * tensor.trace(eps) + pressure_offset
    stress[:3] += p
    pts = eps.shape[1:]
    tangent = tensor.isotropic_tangent(bulk, shear * ratio, pts)
    tangent += 2.0 * shear * (dq - ratio) * np.einsum("i...,j...->ij...", normal, normal)
    dp = (q_trial - q) / (3.0 * shear)
    deps_cr = tensor.SQRT3_2 * dp * normal
    return stress, tangent, dp, deps_cr
