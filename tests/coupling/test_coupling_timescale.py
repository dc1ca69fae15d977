"""Micro (accelerated) time to real time: the card's response is the same curve on a stretched axis."""

from dataclasses import replace

import numpy as np
import pytest

from icebond.coupling.timescale import to_real_time
from icebond.macro.card import MaterialCard, uniaxial_response


def card():
    return MaterialCard.from_dict(
        {
            "law": "prony-norton",
            "elastic": {"youngs_modulus": 8e7, "poisson": 0.15},
            "prony": {"shear_weights": [0.4, 0.2], "times": [1e-3, 2e-2]},
            "norton": {"A": 1e-19, "n": 2.0},
            "strength": {"sigma_0": 3e6, "rate_0": 2.0, "k": 0.1},
        }
    )


def test_scaled_card_gives_the_same_response_on_the_stretched_time_axis():
    S = 200.0
    c, r = card(), to_real_time(card(), S)
    t = np.linspace(0, 0.05, 400)
    eps = np.minimum(t / 0.01, 1.0) * 5e-3
    a = uniaxial_response(c, t, strain=eps).stress
    b = uniaxial_response(r, S * t, strain=eps).stress
    np.testing.assert_allclose(b, a, rtol=1e-9, atol=1e-9 * np.abs(a).max())
    assert r.strength.strength(2.0 / S) == pytest.approx(c.strength.strength(2.0))
    assert r.extra["provenance"]["time_scale"] == S
    with pytest.raises(ValueError, match="already in real time"):
        to_real_time(r, S)
    with pytest.raises(ValueError, match="expected a positive factor"):
        to_real_time(c, 0.0)


def test_scaled_branches_card_gives_the_same_response():
    """norton-branches: the branch rates are rates (÷ S), so the stretched response is the same curve."""
    S = 200.0
    c = MaterialCard.from_dict(
        {
            "law": "norton-branches",
            "elastic": {"youngs_modulus": 8e7, "poisson": 0.15},
            "branches": {"weights": [0.5, 0.3], "rates": [50.0, 0.5], "n": 0.4, "hardening": 0.4},
        }
    )
    extra = {
        "validity": {"time_s": [1e-4, 0.05], "strain_rate_per_s": [0.1, 8.0], "branch_rates_per_s": [0.01, 1e5]},
        "provenance": {"branch_rate_grid_per_s": [0.01, 0.1, 1.0]},
    }
    r = to_real_time(replace(c, extra=extra), S)
    assert r.branches.rates == (50.0 / S, 0.5 / S)
    v = r.extra["validity"]
    assert v["time_s"] == pytest.approx([0.02, 10.0]) and v["strain_rate_per_s"] == pytest.approx([5e-4, 0.04])
    assert v["branch_rates_per_s"] == pytest.approx([5e-5, 500.0])
    assert r.extra["provenance"]["branch_rate_grid_per_s"] == pytest.approx([5e-5, 5e-4, 5e-3])
    t = np.linspace(0, 0.05, 400)
    eps = np.minimum(t / 0.01, 1.0) * 5e-3
    a = uniaxial_response(c, t, strain=eps).stress
    b = uniaxial_response(r, S * t, strain=eps).stress
    np.testing.assert_allclose(b, a, rtol=1e-9, atol=1e-9 * np.abs(a).max())


def test_fit_tables_follow_the_time_scale():
    S = 200.0
    c = card()
    extra = {
        "uncertainty": {
            "mean": {"A": 1e-19, "log10_A": -19.0, "youngs_modulus": 8e7},
            "std": {"A": 1e-20, "log10_A": 0.3},
            "relaxation_modulus": {"times": [1e-3, 1e-2], "mean_Pa": [1.0, 2.0]},
        },
        "holdout": {"results": {"c": {"time_micro_s": 0.01, "rms_error": 0.05}}},
        "provenance": {"tau_grid_s": [1e-4, 1e-3]},
    }
    r = to_real_time(replace(c, extra=extra), S)
    u = r.extra["uncertainty"]
    assert u["mean"]["A"] == pytest.approx(1e-19 / S) and u["std"]["A"] == pytest.approx(1e-20 / S)
    assert u["mean"]["log10_A"] == pytest.approx(-19.0 - np.log10(S)) and u["std"]["log10_A"] == 0.3
    assert u["mean"]["youngs_modulus"] == 8e7
    assert u["relaxation_modulus"]["times"] == pytest.approx([0.2, 2.0])
    assert u["relaxation_modulus"]["mean_Pa"] == [1.0, 2.0]
    assert r.extra["holdout"]["results"]["c"] == pytest.approx({"time_micro_s": 2.0, "rms_error": 0.05})
    assert r.extra["provenance"]["tau_grid_s"] == pytest.approx([0.02, 0.2])
