"""coupling.fit on experiments that no integrator of the code wrote: closed-form Prony-series responses.

The other recovery tests fit data made by coupling.synthetic, i.e. by the same 1D integrator the fit
and its predictions use, so an error shared by that integrator and the fit would cancel.  Here every
curve is the convolution of a piecewise-linear strain history with the relaxation modulus, evaluated
by hand from the chosen parameters (bulk spectrum = shear spectrum, so ν does not relax and every
modulus has the same normalised spectrum):

    E(t) = E0 (g_inf + sum g_i exp(-t/tau_i)),   g_inf = 1 - sum g_i
    constant rate r from rest:  sigma(t) = r [E_inf t + sum E_i tau_i (1 - exp(-t/tau_i))]
    ramp to eps0 over t_r, held: sigma(t) = (eps0/t_r) [E_inf min(t, t_r)
                                            + sum E_i tau_i (exp(-max(t - t_r, 0)/tau_i) - exp(-t/tau_i))]
    unconfined lateral strain nu * eps (expansion positive); confined (uniaxial strain): the same
    convolutions with M0 = E0 (1-nu)/((1+nu)(1-2nu)) (axial) and lambda0 = E0 nu/((1+nu)(1-2nu)) (lateral)

and every rate test ends at the strength sigma_0 (rate/rate_0)^k (found by root finding on the closed
form), followed by a softening branch so that it goes past its peak like a DEM curve.
"""

import hashlib
import json
import math

import numpy as np
import pytest
from scipy.optimize import brentq

from icebond.coupling.fit import HEADER, fit_experiments

E0, NU = 3.0e8, 0.3
G, TAU = np.array([0.25, 0.15, 0.2]), np.array([4e-4, 7e-3, 0.3])  # between the default grid's points
SIGMA_0, RATE_0, K = 3.0e6, 0.1, 0.1
RATES, RELAX, RAMP, HOLD = [0.01, 0.1, 1.0], 0.004, 1e-3, 1.0
G_INF = 1.0 - G.sum()
M_RATIO = (1 - NU) / ((1 + NU) * (1 - 2 * NU))
L_RATIO = NU / ((1 + NU) * (1 - 2 * NU))


def relaxation_modulus(t):
    return E0 * (G_INF + np.exp(-np.asarray(t, float)[:, None] / TAU) @ G)


def rate_stress(t, rate, modulus=E0):
    t = np.asarray(t, float)
    return rate * modulus * (G_INF * t + (TAU * (1 - np.exp(-t[:, None] / TAU))) @ G)


def ramp_hold_stress(t, eps0, t_r):
    t = np.asarray(t, float)
    late = np.maximum(t - t_r, 0.0)[:, None]
    return (
        eps0 / t_r * E0 * (G_INF * np.minimum(t, t_r) + (TAU * (np.exp(-late / TAU) - np.exp(-t[:, None] / TAU))) @ G)
    )


def failure_time(rate):
    strength = SIGMA_0 * (rate / RATE_0) ** K
    return brentq(lambda t: rate_stress([t], rate)[0] - strength, 1e-9, 10.0 / rate, xtol=1e-15, rtol=1e-15)


def curve(t, eps, lat, sa, sl, broken):
    rows = [",".join(HEADER)]
    rows += [
        ",".join(repr(float(v)) for v in row[:5]) + f",{int(row[5])}"
        for row in np.column_stack([t, eps, lat, sa, sl, broken])
    ]
    return "\n".join(rows) + "\n"


def write_closed_form_experiments(folder, points=150):
    experiments, files = [], {}
    for rate in RATES:
        tf = failure_time(rate)
        n_pre = points - 20
        t = np.linspace(0.0, tf, n_pre)
        eps = rate * t
        sa = rate_stress(t, rate)
        de = np.linspace(0.0, 0.3 * eps[-1], 21)[1:]  # softening past the peak (not fitted)
        t_all = np.concatenate([t, tf + de / rate])
        eps_all = np.concatenate([eps, eps[-1] + de])
        sa_all = np.concatenate([sa, sa[-1] * np.exp(-de / (0.1 * eps[-1]))])
        lat_all = NU * eps_all
        broken = np.concatenate([np.zeros(n_pre), np.arange(1, 21) * 50])
        name = f"rate_{rate:g}_seed0"
        files[name] = curve(t_all, eps_all, lat_all, sa_all, np.zeros_like(t_all), broken)
        experiments.append({"name": name, "kind": "rate", "seed": 0, "strain_rate": rate, "confined": False})
    # confined rate test at 0.1 1/s up to the unconfined failure strain
    rate = 0.1
    t = np.linspace(0.0, failure_time(rate), points)
    files["confined_rate_0.1_seed0"] = curve(
        t,
        rate * t,
        np.zeros_like(t),
        rate_stress(t, rate, E0 * M_RATIO),
        rate_stress(t, rate, E0 * L_RATIO),
        np.zeros_like(t),
    )
    experiments.append(
        {"name": "confined_rate_0.1_seed0", "kind": "rate", "seed": 0, "strain_rate": rate, "confined": True}
    )
    # relaxation: uniform samples over the ramp (its end is a sample), log-spaced over the hold
    n_ramp = points // 10
    t = np.concatenate(
        [np.linspace(0.0, RAMP, n_ramp), RAMP + np.geomspace(RAMP / (n_ramp - 1), HOLD - RAMP, points - n_ramp)]
    )
    eps = RELAX * np.minimum(t / RAMP, 1.0)
    files["relax_0.004_seed0"] = curve(
        t, eps, NU * eps, ramp_hold_stress(t, RELAX, RAMP), np.zeros_like(t), np.zeros_like(t)
    )
    experiments.append(
        {
            "name": "relax_0.004_seed0",
            "kind": "relaxation",
            "seed": 0,
            "strain": RELAX,
            "ramp_time_s": RAMP,
            "confined": False,
        }
    )
    for e in experiments:
        e["curve"] = f"{e['name']}/curve.csv"
        (folder / e["name"]).mkdir()
        (folder / e["curve"]).write_text(files[e["name"]])
    (folder / "experiments.json").write_text(
        json.dumps(
            {
                "case": "closed-form Prony series (tests/coupling/test_coupling_fit_closed_form.py)",
                "case_sha256": hashlib.sha256(b"closed form").hexdigest(),
                "icebond_version": "test",
                "seeds": [0],
                "experiments": experiments,
            }
        )
    )


@pytest.fixture(scope="module")
def fitted(tmp_path_factory):
    folder = tmp_path_factory.mktemp("closed_form")
    write_closed_form_experiments(folder)
    return fit_experiments(folder, law="prony-norton", holdout=["rate:0.1"])


def test_closed_form_data_give_back_the_prony_series(fitted):
    """Without creep tests the fit is a Prony series.  The closed-form stress is the exact convolution
    of the piecewise-linear strain history, which is what the fit's linear model (exact recursion per
    sample interval) evaluates, so only round-off and the optimiser's stopping point remain: measured
    E(t) within 5e-14 of the closed form over the data's time range, E0 and ν within 5e-15, the three
    relaxation times and weights within 5e-13 (the refinement lands on them between the grid points),
    sigma_0 and k within 1e-15.  Asserted 1e-9 throughout: 2000x the measured, and any error of the
    fit's model (a missed term, a first-order time discretisation, a wrong ramp) is orders larger."""
    from icebond.coupling.card_response import relaxation_modulus as card_relaxation_modulus

    r = fitted
    c = r.card
    assert c.law == "prony" and c.norton is None
    lo, hi = r.validity["time_s"]
    t = np.geomspace(lo, hi, 400)
    assert np.max(np.abs(card_relaxation_modulus(c, t) / relaxation_modulus(t) - 1)) < 1e-9
    assert abs(c.elastic.youngs_modulus / E0 - 1) < 1e-9 and abs(c.elastic.poisson / NU - 1) < 1e-9
    assert len(c.prony.times) == 3
    np.testing.assert_allclose(c.prony.times, TAU, rtol=1e-9)
    np.testing.assert_allclose(c.prony.shear_weights, G, rtol=1e-9)
    s = c.strength
    assert s.rate_0 == RATE_0 and abs(s.sigma_0 / SIGMA_0 - 1) < 1e-9 and abs(s.k / K - 1) < 1e-9


def test_the_fitted_card_predicts_the_held_out_closed_form_curve(fitted):
    """The 0.1 1/s curve was left out; the card's prediction (coupling's integrator of the card, exact
    for piecewise-linear strain) matches the closed form within 1e-9 of its peak (measured 5e-15), as
    do the fitted curves (fit errors measured <= 8e-15) and the strength (measured 8e-16)."""
    h = fitted.holdout
    assert h["experiments"] == ["rate_0.1_seed0"]
    assert h["max_rms"] < 1e-9 and abs(h["results"]["rate_0.1_seed0"]["strength_error"]) < 1e-9
    pred = fitted.predictions["rate_0.1_seed0"]
    exact = rate_stress(pred.time, 0.1)
    assert np.max(np.abs(pred.axial_stress - exact)) < 1e-9 * exact.max()
    assert math.isclose(pred.time[-1], failure_time(0.1), rel_tol=1e-12)
    assert max(fitted.fit_errors.values()) < 1e-9
