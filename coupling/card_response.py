"""The card's law along the two stress paths of the virtual experiments, in the curves' sign convention.

The integrator is macro's (:mod:`macro.uniaxial`, numba kernels in :mod:`macro.uniaxial_kernels`): one
1D integration of a card for macro and coupling.  This module gives it the experiments' convention and
the building blocks of the fit:

* :func:`simulate`: the **unconfined** (uniaxial stress: lateral stress 0, lateral strain free) or
  **confined** (uniaxial strain, "oedometric": lateral strain 0, the wall carries a lateral stress)
  path, strain- or stress-controlled in the axial direction; fast enough to sit inside a fit.  The law
  and its update are in the docstring of :mod:`macro.uniaxial`.
* :func:`unit_responses`: the response R_τ[x](t) = ∫ e^(-(t-t')/τ) dx(t') of one Maxwell branch to a
  sampled history x, with the same exact recursion (x linear between samples, material at rest before
  the first sample): the columns of the prony-norton fit's linear part.
* :func:`branch_responses`: the elastic strain of unit Norton branches under a strain history: the
  columns of the norton-branches dictionary.
* :func:`relaxation_modulus`: E(t) of a card.

Sign convention (the one of the experiment curves): axial strain and all stresses positive in
compression, lateral strain positive for radial expansion.  Every law of the card is odd in the load
(linear viscoelasticity, Norton with |q|^(n-1) q), so a compression history is integrated as if it were
a tension history; only the lateral strain changes sign (compression makes the specimen bulge).  On the
unconfined path :func:`simulate` therefore gives ``macro.uniaxial.uniaxial_response``'s numbers with the
lateral strain negated.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from icebond.macro import uniaxial_kernels as kernels
from icebond.macro.laws import card_law
from icebond.macro.uniaxial import control_history, integrate_path

BRANCHES = "norton-branches"


@dataclass(frozen=True)
class PathResponse:
    """Response along one path, compression-positive, lateral strain positive for expansion."""

    time: np.ndarray
    axial_strain: np.ndarray
    axial_stress: np.ndarray
    lateral_strain: np.ndarray
    lateral_stress: np.ndarray
    creep_strain: np.ndarray  # axial Norton creep strain


def simulate(card, times, strain=None, stress=None, confined: bool = False, substeps: int = 1) -> PathResponse:
    """Integrate the card's law for an axial strain *or* stress history on one path.

    ``times`` non-decreasing; the control value is linear between samples; the material is at rest
    before ``times[0]`` (a non-zero first value is a jump, answered with the glassy moduli).
    ``substeps`` splits every interval into equal steps (the backward-Euler dashpot is first order in
    the step).
    """
    t, ctrl, substeps = control_history("simulate", times, strain, stress, substeps)
    out = integrate_path(card, t, ctrl, stress is not None, bool(confined), substeps)
    # the kernels work in the tension-positive frame of the law; lateral strain flips to "expansion +"
    return PathResponse(t.copy(), out[0], out[1], -out[2], out[3], out[4])


def branch_responses(t, x, rates, n, alpha, substeps: int = 1) -> np.ndarray:
    """S[k, i]: elastic strain of a unit branch i (rate a_i, exponents n_i, α_i: scalars or one per rate)
    under the strain history x (linear between samples, at rest before t[0]): ṡ = ẋ - a_i |s|^n_i
    p^(-α_i) sign(s), ṗ = a_i |s|^n_i p^(-α_i).  A branch's stress is E_i S[:, i], so the stress of the
    law is linear in the moduli (the fit's NNLS)."""
    rates = np.ascontiguousarray(rates, dtype=float)
    n = np.ascontiguousarray(np.broadcast_to(np.asarray(n, dtype=float), rates.shape))
    alpha = np.ascontiguousarray(np.broadcast_to(np.asarray(alpha, dtype=float), rates.shape))
    return kernels.branch_responses(
        np.ascontiguousarray(t, dtype=float), np.ascontiguousarray(x, dtype=float), rates, n, alpha, int(substeps)
    )


def unit_responses(t, x, taus) -> np.ndarray:
    """R[k, i] = ∫_0^{t_k} e^(-(t_k - t')/τ_i) dx(t') for x linear between samples (shape (N, m))."""
    return kernels.unit_responses(
        np.ascontiguousarray(t, dtype=float),
        np.ascontiguousarray(x, dtype=float),
        np.ascontiguousarray(taus, dtype=float),
    )


def relaxation_modulus(card, t, strain: float = 0.01) -> np.ndarray:
    """Uniaxial relaxation modulus E(t) of the card: its law's closed form where it has one (the Prony
    family: valid when the bulk spectrum is the shear spectrum, as in the cards the fit writes;
    otherwise use :func:`simulate` with a strain step), else (norton-branches, nonlinear; a plug-in law)
    its σ(t)/ε after a jump to ``strain``, integrated (64 steps per sample interval)."""
    t = np.asarray(t, dtype=float)
    closed = card_law(card.law).relaxation_modulus
    if closed is not None:
        return closed(card, t)
    tt = np.concatenate([[0.0], t])
    r = simulate(card, tt, strain=np.full(tt.size, strain), substeps=64)
    return r.axial_stress[1:] / strain
