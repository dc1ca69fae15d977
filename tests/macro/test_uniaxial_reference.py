"""macro.uniaxial (numba kernels, the one 1D integrator of a card) against its slow NumPy twin
tests/reference/uniaxial_reference.py, and coupling.card_response.simulate as the same integrator in the curves' convention."""

import numpy as np
import pytest
from uniaxial_reference import reference_response

from icebond.coupling.card_response import simulate
from icebond.macro.card import MaterialCard
from icebond.macro.uniaxial import uniaxial_response

E = 3.0e8
PRONY = {"shear_weights": [0.3, 0.2], "times": [0.01, 0.3], "bulk_weights": [0.1], "bulk_times": [0.05]}
CARDS = {  # name: (tables, tolerance relative to the largest value)
    "elastic": ({"law": "elastic"}, 1e-13),
    "prony": ({"law": "prony", "prony": PRONY}, 1e-12),
    "norton": ({"law": "norton", "norton": {"A": 1e-20, "n": 3.0}}, 1e-12),
    "prony-norton": ({"law": "prony-norton", "prony": PRONY, "norton": {"A": 1e-20, "n": 3.0}}, 1e-12),
    # n < 1 with strain hardening: the two codes form Δp = p[(1 + ΔH/H)^(1/(1+α)) - 1] with different
    # branches, a few ulps apart per step
    "hardening": ({"law": "prony-norton", "prony": PRONY, "norton": {"A": 1e-7, "n": 0.4, "hardening": 0.5}}, 1e-10),
    "branches": (
        {
            "law": "norton-branches",
            "branches": {"weights": [0.5, 0.3], "rates": [50.0, 0.5], "n": 0.4, "hardening": 0.4},
        },
        1e-10,
    ),
    "branches-own-exponents": (
        {
            "law": "norton-branches",
            "branches": {
                "weights": [0.4, 0.3, 0.1],
                "rates": [10.0, 0.1, 3.0],
                "n": [0.1, 0.4, 1.0],
                "hardening": [0.0, 1.0, 0.4],
            },
        },
        1e-10,
    ),
}


def card(name):
    tables, _ = CARDS[name]
    return MaterialCard.from_dict({"elastic": {"youngs_modulus": E, "poisson": 0.3}, **tables})


def history():
    """A ramp and hold, a repeated time (a zero step) and a jump at the first sample."""
    t = np.concatenate([[0.0, 0.0], np.linspace(1e-3, 0.01, 10), 0.01 + np.geomspace(1e-3, 2, 60)])
    return t, np.where(t > 0, np.minimum(t / 0.01, 1.0), 0.05)


def close(a, b, tol):
    return np.abs(a - b).max() <= tol * np.abs(b).max()


@pytest.mark.parametrize("substeps", [1, 3])
@pytest.mark.parametrize("name", list(CARDS))
def test_kernels_equal_the_numpy_reference(name, substeps):
    c, tol = card(name), CARDS[name][1]
    t, ramp = history()
    for control, x in (("strain", 2e-3 * ramp), ("stress", 6e5 * ramp)):
        m = uniaxial_response(c, t, substeps=substeps, **{control: x})
        ref = reference_response(c, t, substeps=substeps, **{control: x})
        assert np.array_equal(m.time, ref.time)
        for field in ("strain", "stress", "creep_strain", "lateral_strain"):
            a, b = getattr(m, field), getattr(ref, field)
            if np.abs(b).max() == 0:
                assert np.abs(a).max() == 0, (control, field)
            else:
                assert close(a, b, tol), (control, field, np.abs(a - b).max() / np.abs(b).max())
    if name not in ("elastic", "prony"):
        assert ref.creep_strain[-1] > 0.05 * ref.strain[-1]  # the dashpots matter in this history


@pytest.mark.parametrize("name", list(CARDS))
def test_simulate_unconfined_is_uniaxial_response_in_the_curves_convention(name):
    """One integrator: on the unconfined path coupling.card_response.simulate returns uniaxial_response's numbers
    bit for bit, the lateral strain as expansion positive, no lateral stress."""
    c = card(name)
    t, ramp = history()
    for control, x in (("strain", 2e-3 * ramp), ("stress", 6e5 * ramp)):
        m = uniaxial_response(c, t, substeps=2, **{control: x})
        r = simulate(c, t, substeps=2, **{control: x})
        assert np.array_equal(r.axial_strain, m.strain)
        # under stress control uniaxial_response returns the given stress, simulate the law's own (norton-
        # branches: within the strain solve's 1e-15, the others: the sub-step interpolation of the control)
        if control == "strain":
            assert np.array_equal(r.axial_stress, m.stress)
        else:
            assert np.array_equal(m.stress, x) and close(r.axial_stress, x, 1e-13)
        assert np.array_equal(r.creep_strain, m.creep_strain)
        assert np.array_equal(r.lateral_strain, -m.lateral_strain) and not np.any(r.lateral_stress)


def test_both_entry_points_refuse_the_same_bad_arguments():
    c = card("elastic")
    for call, who in ((uniaxial_response, "uniaxial_response"), (simulate, "simulate")):
        with pytest.raises(ValueError, match=f"{who}: give exactly one of strain= or stress="):
            call(c, [0, 1])
        with pytest.raises(ValueError, match=f"{who}: times must be a finite, non-empty, non-decreasing"):
            call(c, [1, 0], strain=[0, 1])
        with pytest.raises(ValueError, match=f"{who}: the stress history must be finite and have the shape"):
            call(c, [0, 1], stress=[0, 1, 2])
        with pytest.raises(ValueError, match=f"{who}: substeps must be >= 1"):
            call(c, [0, 1], strain=[0, 1], substeps=0)
