"""Compile (or load from numba's cache) every kernel of macro: the 1D integrators of the card laws along
a strain and a stress path, and the unit-branch responses the fits use, each with the argument types
their callers pass (macro/uniaxial.py, coupling/card_response.py)."""

from __future__ import annotations

import numpy as np

from icebond.common.numba_cache import kernel_stats

ELASTIC = {"youngs_modulus": 3.0e8, "poisson": 0.3}
CARDS = (
    {"law": "prony-norton", "prony": {"shear_weights": [0.5], "times": [1.0]}, "norton": {"A": 1e-26, "n": 3.0}},
    {"law": "norton-branches", "branches": {"weights": [0.5], "rates": [0.02], "n": 0.4, "hardening": 0.4}},
)


def compile_kernels() -> dict:
    """Integrate each card of CARDS on both paths and call the response kernels; returns
    :func:`kernel_stats` of macro's kernels."""
    from .card import MaterialCard
    from .uniaxial import uniaxial_response
    from .uniaxial_kernels import branch_responses, unit_responses

    t = np.linspace(0.0, 1.0, 4)
    x = 1e-3 * t
    for table in CARDS:
        card = MaterialCard.from_dict({**table, "elastic": ELASTIC})
        uniaxial_response(card, t, strain=x)
        uniaxial_response(card, t, stress=1e5 * (t + 1.0))
    one = np.ones(1)
    unit_responses(t, x, one)
    branch_responses(t, x, 0.02 * one, 0.4 * one, 0.4 * one, 1)
    return kernel_stats("icebond.macro")
