"""The one 1D integrator of a material card: the law along the two axial paths of a specimen.

Used by macro (``uniaxial_response``: the FEM bar tests, ``macro.design``) and by coupling
(``coupling.card_response.simulate``, the fit's predictions and its synthetic experiments); it knows cards only by
their attributes and imports no other macro module.  The numba kernels are in
:mod:`macro.uniaxial_kernels`; their slow NumPy twin (the unconfined path) is
``tests/reference/uniaxial_reference.py``.

Two paths, each strain- or stress-controlled in the axial direction (the control value linear
between samples, the material at rest before the first one: a non-zero first value is a jump answered
with the glassy moduli):

* **unconfined** (uniaxial stress): lateral stress 0, the lateral strain is free;
* **confined** (uniaxial strain): lateral strain 0, the wall carries a lateral stress.

With axial/lateral stress σ_a, σ_l and strain ε_a, ε_r, the mean stress p = (σ_a + 2σ_l)/3, the stress
difference q = σ_a - σ_l, the volume strain θ = ε_a + 2ε_r and the axial strain deviator e = ε_a - θ/3,
the laws elastic / prony / norton / prony-norton read

    p = K(t) * dθ                       bulk channel (elastic unless the card has bulk weights)
    2q/3 = 2G(t) * d(e - c)             shear channel, G(t) = G0 (g∞ + Σ g_i e^(-t/τ_i))
    ċ = A |q|^n p^(-α) sign(q)          axial Norton creep strain (J2 flow: radial creep -c/2),
                                        p = ∫|ċ| dt, α = the card's norton.hardening (0: plain Norton)

(``*`` = Stieltjes convolution; under uniaxial stress q = σ and the J2 rate ṗ = A q^n p^(-α),
ε̇_cr = 3/2 ṗ s/q gives exactly this axial creep).  Each channel is updated with the exact recursion for
strain linear within a step (Prony relaxation under piecewise-linear strain is exact to round-off), the
dashpot with backward Euler on the hardening variable H = p^(1+α)/(1+α): H_new = H_old + Δt A |q_new|^n
(exact at constant stress for any step; α = 0: Δp = Δt A |q|^n), as the 3D laws do at the quadrature
points (:func:`macro.laws.base.j2_return`) — written independently of those laws on purpose: the FEM
bar tests compare the two.  One monotone scalar equation per step, solved by Newton in its bracket
with bisection whenever a step leaves it (n < 1: not convex, infinite slope at 0).

``norton-branches``: σ = E_inf ε + Σ E_i s_i, every branch creeping along its own elastic strain with
the elastic ν, so on either path it is a scalar branch |s| + Δp(|s|) = |s_trial| (branch i's own a_i,
n_i, α_i from ``BranchesParams.exponents``; the same H update); confined, branch i sees sqrt(m) ε with
m = M/E.  Under stress control the monotone equation σ(ε) = σ is solved for ε by Newton in a bracket
with bisection.  Its creep strain is that of the branch ensemble, ε - Σ E_i s_i / Σ E_i (0 without
branch stiffness), and the unconfined lateral strain is -ν ε exactly.

Sign convention: the law's own, tension positive (``uniaxial_response``); every law of the card is odd
in the load, so ``coupling.card_response.simulate`` integrates a compression history as it is and only flips the
lateral strain to "expansion positive".
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import uniaxial_kernels as kernels


@dataclass(frozen=True)
class UniaxialResponse:
    time: np.ndarray  # s
    strain: np.ndarray  # axial strain
    stress: np.ndarray  # axial stress, Pa (tension positive)
    creep_strain: np.ndarray  # axial Norton creep strain (norton-branches: ε - Σ E_i s_i / Σ E_i)
    lateral_strain: np.ndarray


def law_arrays(card):
    """A card (elastic, prony, norton, prony-norton) as the arrays :func:`kernels.integrate` takes:
    (2G0, shear weights, shear times, K0, bulk weights, bulk times, A, n, α)."""
    el, pr = card.elastic, card.prony
    gw = np.asarray(pr.shear_weights if pr else (), dtype=float)
    gt = np.asarray(pr.times if pr else (), dtype=float)
    bw = np.asarray(pr.bulk_weights if pr is not None and pr.bulk_weights is not None else (), dtype=float)
    bt = np.asarray(pr.bulk_times if pr is not None and pr.bulk_times is not None else (), dtype=float)
    no = card.norton
    A, n, alpha = (no.A, no.n, no.hardening) if no is not None else (0.0, 1.0, 0.0)
    return (2.0 * el.shear_modulus, gw, gt, el.bulk_modulus, bw, bt, float(A), float(n), float(alpha))


def branch_arrays(card):
    """A norton-branches card as the arrays :func:`kernels.integrate_branches` takes: (E_inf, E_i, a_i,
    n_i, α_i, ν)."""
    br, el = card.branches, card.elastic
    w = np.asarray(br.weights, dtype=float)
    n, alpha = br.exponents
    return (
        el.youngs_modulus * (1.0 - w.sum()),
        el.youngs_modulus * w,
        np.asarray(br.rates, dtype=float),
        np.asarray(n, dtype=float),
        np.asarray(alpha, dtype=float),
        float(el.poisson),
    )


def control_history(caller: str, times, strain, stress, substeps):
    """(times, control, substeps) checked and as the kernels take them; ValueError naming ``caller``."""
    t = np.ascontiguousarray(times, dtype=float)
    if t.ndim != 1 or t.size == 0 or not np.all(np.isfinite(t)) or np.any(np.diff(t) < 0):
        raise ValueError(f"{caller}: times must be a finite, non-empty, non-decreasing 1D array")
    if (strain is None) == (stress is None):
        raise ValueError(f"{caller}: give exactly one of strain= or stress=")
    ctrl = np.ascontiguousarray(strain if strain is not None else stress, dtype=float)
    if ctrl.shape != t.shape or not np.all(np.isfinite(ctrl)):
        raise ValueError(
            f"{caller}: the {'strain' if strain is not None else 'stress'} history must be "
            f"finite and have the shape of times {t.shape}"
        )
    if int(substeps) < 1:
        raise ValueError(f"{caller}: substeps must be >= 1")
    return t, ctrl, int(substeps)


def integrate_prony_norton(card, t, ctrl, stress_control: bool, confined: bool, substeps: int) -> np.ndarray:
    """The 1D kernel of the laws elastic, prony, norton and prony-norton (their registry entries')."""
    return kernels.integrate(t, ctrl, stress_control, bool(confined), *law_arrays(card), substeps)


def integrate_branches(card, t, ctrl, stress_control: bool, confined: bool, substeps: int) -> np.ndarray:
    """The 1D kernel of norton-branches (its registry entry's)."""
    return kernels.integrate_branches(t, ctrl, stress_control, bool(confined), *branch_arrays(card), substeps)


POINT_LAW_TOL = 1e-12  # Newton on the free strains of a path: relative to the card's modulus x strain


def integrate_point_law(card, t, ctrl, stress_control: bool, confined: bool, substeps: int) -> np.ndarray:
    """Any card law along a path through its 3D quadrature-point law (the registry's ``point_law``), for
    a law without a 1D kernel of its own: one point, strain (ε_a, ε_r, ε_r, 0, 0, 0) in the law's Voigt
    order, the free strains found by Newton with the law's consistent tangent at every step (unconfined:
    the lateral stress 0; stress control: the axial stress the control value).  Slow (NumPy, one
    point), exact to the Newton tolerance: both built-in kernels agree with it to 1e-11 of E ε on all four paths (test)."""
    from .laws import init_history, law_from_card

    law = law_from_card(card)
    history = init_history(law, (1,))
    modulus = card.elastic.youngs_modulus
    free = ([0] if stress_control else []) + ([] if confined else [1])  # 0: axial, 1: lateral strain
    out = np.zeros((5, t.size))
    strain = [0.0, 0.0]  # axial, lateral
    prev_t, prev_c = t[0], 0.0

    def at(x):
        eps = np.zeros((6, 1))
        eps[0, 0] = x[0]
        eps[1, 0] = eps[2, 0] = x[1]
        return eps

    for k in range(t.size):
        n_sub = 1 if k == 0 else substeps
        for j in range(1, n_sub + 1):
            c = prev_c + (ctrl[k] - prev_c) * j / n_sub
            dt = 0.0 if k == 0 else (t[k] - prev_t) / n_sub
            if not stress_control:
                strain[0] = c
            for _ in range(60):
                upd = law.update(at(strain), history, dt)
                if not free:
                    break
                res = np.array([upd.stress[0, 0] - c if i == 0 else upd.stress[1, 0] for i in free])
                size = max(abs(strain[0]), abs(strain[1]), abs(c) / modulus if stress_control else 0.0)
                if np.max(np.abs(res)) <= POINT_LAW_TOL * modulus * size:
                    break
                # d(σ_a, σ_r)/d(ε_a, ε_r): the lateral strain moves components 1 and 2 together
                jac = np.array(
                    [
                        [
                            upd.tangent[row, 0, 0] if col == 0 else upd.tangent[row, 1, 0] + upd.tangent[row, 2, 0]
                            for col in free
                        ]
                        for row in free
                    ]
                )
                for i, d in zip(free, np.linalg.solve(jac, -res)):
                    strain[i] += d
            else:
                raise RuntimeError(
                    f"integrate_point_law: law {card.law!r}: Newton on the free strains did not "
                    f"converge at t = {prev_t + (t[k] - prev_t) * j / n_sub:g} s"
                )
            history = upd.history
        prev_t, prev_c = t[k], ctrl[k]
        cr = history.get("eps_cr")
        out[:, k] = (strain[0], upd.stress[0, 0], strain[1], upd.stress[1, 0], 0.0 if cr is None else cr[0, 0])
    return out


def integrate_path(card, t, ctrl, stress_control: bool, confined: bool, substeps: int) -> np.ndarray:
    """The card's law on one path for checked arrays (:func:`control_history`): rows axial strain, axial
    stress, radial strain, lateral stress, axial creep strain at the samples (tension positive).  The law's
    own 1D kernel (its registry entry), else its point law driven along the path."""
    from .laws import card_law

    law = card_law(card.law)
    run = law.integrate if law.integrate is not None else integrate_point_law
    return run(card, t, ctrl, bool(stress_control), bool(confined), substeps)


def uniaxial_response(card, times, strain=None, stress=None, substeps: int = 1) -> UniaxialResponse:
    """Integrate the card's law for a uniaxial strain *or* stress history (the unconfined path).

    ``times`` are non-decreasing sample times; ``strain`` (or ``stress``) gives the axial value at each
    and is linear in between.  The material is at rest and unstrained before ``times[0]``: a non-zero
    first value is applied as a jump (glassy response).  ``substeps`` splits each interval into equal
    backward-Euler steps (the Norton dashpot is first-order accurate in the step; Prony is exact for
    strain-controlled loading and second-order for stress control).  Under stress control ``stress``
    is the given history itself.
    """
    t, ctrl, substeps = control_history("uniaxial_response", times, strain, stress, substeps)
    out = integrate_path(card, t, ctrl, stress is not None, False, substeps)
    return UniaxialResponse(t.copy(), out[0], ctrl.copy() if stress is not None else out[1], out[4], out[2])
