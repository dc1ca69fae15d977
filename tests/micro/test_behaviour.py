"""Behaviour classes of constructed stress-strain curves, numbers from the construction, thresholds.

All curves use E = 100 MPa and (mostly) a peak of 1 MPa, so the elastic strain of the peak is
peak/E = 0.01: the sharp-failure limit is SHARP_SPAN * 0.01 = 0.005 and the knee limit
KNEE_RATIO * 0.01 = 0.005. Piecewise-linear curves hold their vertices exactly; between vertices the
grid step is STEP, so a crossing between vertices is found to within one STEP (TOL allows for
round-off when the crossing falls on a grid point).
"""

import json
import math

import numpy as np
import pytest

from icebond.micro.behaviour import (
    BEHAVIOURS,
    CLASS_DISTANCE_FLOOR,
    FAILURE_DROP,
    KNEE_RATIO,
    PLATEAU_DROP,
    SHARP_SPAN,
    class_distance,
    classify,
)

E = 1e8
PEAK = 1e6
EPS_EL = PEAK / E  # 0.01
STEP = 1e-5
TOL = 1.01 * STEP
KEYS = {
    "behaviour",
    "failed",
    "peak_stress_Pa",
    "peak_strain",
    "breakage_stress_Pa",
    "breakage_strain",
    "post_peak_drop",
    "failure_strain_span",
    "yield_knee",
    "plastic_strain_at_peak",
    "elastic_strain_at_peak",
    "last_to_peak",
    "dilatant",
    "volumetric_strain",
    "rule",
}


def piecewise(*vertices):
    """Strain/stress through (strain, stress) vertices, linear between, vertices included exactly."""
    eps, sig = [vertices[0][0]], [vertices[0][1]]
    for (e0, s0), (e1, s1) in zip(vertices[:-1], vertices[1:]):
        n = max(2, math.ceil((e1 - e0) / STEP) + 1)
        t = np.linspace(0.0, 1.0, n)[1:]
        eps.extend(e0 + t * (e1 - e0))
        sig.extend(s0 + t * (s1 - s0))
    return np.array(eps), np.array(sig)


def crossing(e0, s0, e1, s1, level):
    """Strain where the segment (e0, s0)-(e1, s1) passes the stress level."""
    return e0 + (s0 - level) / (s0 - s1) * (e1 - e0)


def brittle_curve(drop_to=0.1 * PEAK, drop_over=0.001, end=0.015):
    return piecewise((0, 0), (EPS_EL, PEAK), (EPS_EL + drop_over, drop_to), (end, drop_to))


def test_constants_and_names():
    assert BEHAVIOURS == ("brittle", "brittle_after_yield", "ductile_hardening", "softening_dilatant")
    assert (FAILURE_DROP, KNEE_RATIO, SHARP_SPAN, PLATEAU_DROP) == (0.2, 0.5, 0.5, 0.05)


def test_brittle():
    r = classify(*brittle_curve())
    assert set(r) == KEYS
    json.dumps(r)
    assert r["behaviour"] == "brittle"
    assert r["failed"] is True and r["yield_knee"] is False
    assert r["peak_stress_Pa"] == PEAK and r["peak_strain"] == pytest.approx(EPS_EL, abs=1e-15)
    assert r["breakage_stress_Pa"] == PEAK and r["breakage_strain"] == r["peak_strain"]
    assert r["post_peak_drop"] == pytest.approx(0.9)
    assert r["plastic_strain_at_peak"] == pytest.approx(0.0, abs=1e-12)
    span = crossing(EPS_EL, PEAK, EPS_EL + 0.001, 0.1 * PEAK, 0.8 * PEAK) - EPS_EL  # 2.22e-4
    assert span - 1e-12 <= r["failure_strain_span"] <= span + TOL
    assert r["dilatant"] is None and r["volumetric_strain"] is None
    assert isinstance(r["rule"], str) and "sharp" in r["rule"]


def test_brittle_after_yield():
    # linear to 0.8 MPa, bilinear hardening to the peak at 0.018, sharp drop
    eps_pk = 0.018
    eps, sig = piecewise((0, 0), (0.008, 0.8 * PEAK), (eps_pk, PEAK), (eps_pk + 0.001, 0.2 * PEAK), (0.025, 0.2 * PEAK))
    r = classify(eps, sig)
    assert r["behaviour"] == "brittle_after_yield"
    assert r["yield_knee"] is True
    assert r["plastic_strain_at_peak"] == pytest.approx(eps_pk - EPS_EL, abs=1e-12)  # 0.008
    assert r["post_peak_drop"] == pytest.approx(0.8)
    span = crossing(eps_pk, PEAK, eps_pk + 0.001, 0.2 * PEAK, 0.8 * PEAK) - eps_pk  # 2.5e-4
    assert span - 1e-12 <= r["failure_strain_span"] <= span + TOL


@pytest.mark.parametrize("excess, label", [(0.0049, "brittle"), (0.0051, "brittle_after_yield")])
def test_knee_threshold(excess, label):
    # peak lies `excess` beyond the elastic line; the limit is KNEE_RATIO * peak/E = 0.005
    eps_pk = EPS_EL + excess
    eps, sig = piecewise((0, 0), (0.008, 0.8 * PEAK), (eps_pk, PEAK), (eps_pk + 0.001, 0.1 * PEAK))
    r = classify(eps, sig)
    assert r["plastic_strain_at_peak"] == pytest.approx(excess, abs=1e-12)
    assert r["behaviour"] == label


def test_seating_offset_is_not_a_knee():
    # a toe up to 0.05 MPa at 0.0065, then the elastic line sigma = E (eps - 0.006) to the peak:
    # eps_peak - peak/E = 0.006 > 0.005 would be a knee if the seating offset were not removed
    eps0 = 0.006
    eps, sig = piecewise(
        (0, 0), (eps0 + 0.0005, 0.05 * PEAK), (eps0 + EPS_EL, PEAK), (eps0 + EPS_EL + 0.001, 0.1 * PEAK)
    )
    r = classify(eps, sig)
    assert r["peak_strain"] == pytest.approx(eps0 + EPS_EL)
    assert r["plastic_strain_at_peak"] == pytest.approx(0.0, abs=1e-12)
    assert r["yield_knee"] is False and r["behaviour"] == "brittle"


def test_ductile_hardening_saturating():
    s0, e0, h = PEAK, 0.005, 2e6
    eps = np.linspace(0.0, 0.1, 2001)
    sig = s0 * (1 - np.exp(-eps / e0)) + h * eps
    r = classify(eps, sig)
    assert r["behaviour"] == "ductile_hardening"
    assert r["failed"] is False and r["breakage_stress_Pa"] is None and r["breakage_strain"] is None
    assert r["failure_strain_span"] is None
    assert r["peak_strain"] == 0.1
    assert r["peak_stress_Pa"] == pytest.approx(s0 * (1 - math.exp(-20)) + h * 0.1)
    assert r["post_peak_drop"] == 0.0
    # the elastic line is at least as stiff as the secant to the peak and at most the initial
    # tangent s0/e0 + h, so the peak lies far beyond it: a clear knee
    E_tangent = s0 / e0 + h
    assert r["plastic_strain_at_peak"] > 0.1 - r["peak_stress_Pa"] / E_tangent - 0.01
    assert r["yield_knee"] is True


@pytest.mark.parametrize("drop, label", [(0.04, "ductile_hardening"), (0.06, "softening_dilatant")])
def test_plateau_threshold(drop, label):
    eps, sig = piecewise((0, 0), (EPS_EL, PEAK), (0.05, (1 - drop) * PEAK))
    r = classify(eps, sig)
    assert r["failed"] is False
    assert r["post_peak_drop"] == pytest.approx(drop)
    assert r["behaviour"] == label


def test_flat_plateau_is_ductile():
    r = classify(*piecewise((0, 0), (EPS_EL, PEAK), (0.05, PEAK)))
    assert r["behaviour"] == "ductile_hardening" and r["peak_strain"] == pytest.approx(EPS_EL)


def test_softening_gradual_failure():
    # peak at 0.01, then a slow linear decay to 0.3 MPa at 0.05 (four times the peak strain)
    eps, sig = piecewise((0, 0), (EPS_EL, PEAK), (0.05, 0.3 * PEAK))
    r = classify(eps, sig)
    assert r["behaviour"] == "softening_dilatant"
    assert r["failed"] is True and r["breakage_stress_Pa"] == PEAK
    assert r["post_peak_drop"] == pytest.approx(0.7)
    span = crossing(EPS_EL, PEAK, 0.05, 0.3 * PEAK, 0.8 * PEAK) - EPS_EL  # 0.0114
    assert span - 1e-12 <= r["failure_strain_span"] <= span + TOL
    assert r["plastic_strain_at_peak"] == pytest.approx(0.0, abs=1e-12)
    assert "gradual" in r["rule"]


def test_slight_softening():
    eps, sig = piecewise((0, 0), (EPS_EL, PEAK), (0.04, 0.9 * PEAK))
    r = classify(eps, sig)
    assert r["behaviour"] == "softening_dilatant"
    assert r["failed"] is False and r["failure_strain_span"] is None
    assert r["post_peak_drop"] == pytest.approx(0.1)


@pytest.mark.parametrize("final, failed, label", [(0.81, False, "softening_dilatant"), (0.79, True, "brittle")])
def test_failure_threshold(final, failed, label):
    r = classify(*brittle_curve(drop_to=final * PEAK))
    assert r["failed"] is failed
    assert r["post_peak_drop"] == pytest.approx(1 - final)
    assert r["behaviour"] == label


@pytest.mark.parametrize("drop_over, label", [(0.0225, "brittle"), (0.0275, "softening_dilatant")])
def test_sharp_span_threshold(drop_over, label):
    # linear drop to zero over `drop_over`: the 20 % loss takes 0.2 * drop_over = 0.0045 / 0.0055,
    # against SHARP_SPAN * peak/E = 0.005
    eps, sig = piecewise((0, 0), (EPS_EL, PEAK), (EPS_EL + drop_over, 0.0))
    r = classify(eps, sig)
    assert 0.2 * drop_over - 1e-12 <= r["failure_strain_span"] <= 0.2 * drop_over + TOL
    assert r["behaviour"] == label


@pytest.mark.parametrize("nu, dilatant", [(0.3, False), (0.7, True)])
def test_dilatancy_sign_at_failure_point(nu, dilatant):
    eps, sig = brittle_curve()
    r = classify(eps, sig, lateral_strain=nu * eps)
    eps_fail = r["peak_strain"] + r["failure_strain_span"]
    assert r["volumetric_strain"] == pytest.approx((2 * nu - 1) * eps_fail)
    assert r["dilatant"] is dilatant
    assert r["behaviour"] == "brittle"  # the sign does not change the class


def test_dilatancy_at_last_point_and_nan_ignored():
    eps, sig = piecewise((0, 0), (EPS_EL, PEAK), (0.05, PEAK))
    lat = 0.7 * eps
    r = classify(eps, sig, lateral_strain=lat)
    assert r["volumetric_strain"] == pytest.approx(0.4 * eps[-1])
    lat[-3:] = np.nan
    lat[:10] = np.nan
    r = classify(eps, sig, lateral_strain=lat)
    assert r["volumetric_strain"] == pytest.approx(0.4 * eps[-4]) and r["dilatant"] is True
    r = classify(eps, sig, lateral_strain=np.full_like(eps, np.nan))
    assert r["volumetric_strain"] is None and r["dilatant"] is None


def test_lateral_after_failure_point_not_used():
    eps, sig = brittle_curve()
    lat = 0.3 * eps  # contractant up to failure ...
    ipk = int(np.argmax(sig))
    i_fail = ipk + int(np.flatnonzero(sig[ipk:] < 0.8 * PEAK)[0])
    lat[i_fail:] = np.nan
    lat[i_fail + 1 :] = 1.0  # ... hugely dilatant afterwards: must be ignored
    r = classify(eps, sig, lateral_strain=lat)
    assert r["volumetric_strain"] == pytest.approx(-0.4 * eps[i_fail - 1])
    assert r["dilatant"] is False


def test_youngs_modulus_given():
    eps, sig = brittle_curve()
    r = classify(eps, sig, youngs_modulus=E)
    assert r["plastic_strain_at_peak"] == pytest.approx(0.0, abs=1e-12)
    # twice the true modulus: sigma/E' = eps/2, eps0 = mean(eps/2) over the 10-50 % window ~ 0.0015,
    # so the plastic strain is 0.01 - (0.0015 + 0.005) = 0.0035 against a knee limit of 0.5 * 0.005
    r = classify(eps, sig, youngs_modulus=2 * E)
    assert r["plastic_strain_at_peak"] == pytest.approx(0.0035, abs=STEP)
    assert r["yield_knee"] is True  # 0.0035 >= 0.5 * 0.005


def test_fallback_fit_with_few_points():
    # only one point in the 10-50 % window: the fit uses all points up to the peak
    r = classify([0.0, 0.005, 0.01, 0.0105], [0.0, 0.5e6, 1e6, 0.1e6])
    assert r["behaviour"] == "brittle"
    assert r["plastic_strain_at_peak"] == pytest.approx(0.0, abs=1e-15)
    r = classify([0.0, 0.01, 0.011], [0.0, 1e6, 0.0])
    assert r["behaviour"] == "brittle" and r["failure_strain_span"] == pytest.approx(0.001)


@pytest.mark.parametrize(
    "strain, stress, kwargs, arg",
    [
        ([0.0, 0.01], [0.0, 1e6], {}, "strain"),  # fewer than 3 points
        ([0.0, 0.01, 0.02], [0.0, 1e6], {}, "stress"),  # length mismatch
        ([0.0, 0.01, 0.02], [0.0, np.nan, 1e6], {}, "stress"),  # NaN stress
        ([0.0, np.nan, 0.02], [0.0, 0.5e6, 1e6], {}, "strain"),  # NaN strain
        ([0.0, 0.01, 0.02], [0.0, -1e6, -2e6], {}, "stress"),  # non-positive peak
        ([0.0, 0.01, 0.02], [1e6, 0.5e6, 0.0], {}, "stress"),  # peak first: no elastic line
        ([[0.0, 0.01, 0.02]], [[0.0, 1e6, 0.5e6]], {}, "strain"),  # 2-D
        ([0.0, 0.01, 0.02], [0.0, 1e6, 0.5e6], {"lateral_strain": [0.0, 0.1]}, "lateral_strain"),
        ([0.0, 0.01, 0.02], [0.0, 1e6, 0.5e6], {"youngs_modulus": -1.0}, "youngs_modulus"),
        ([0.0, 0.01, 0.02], [0.0, 1e6, 0.5e6], {"youngs_modulus": "x"}, "youngs_modulus"),
    ],
)
def test_invalid_input(strain, stress, kwargs, arg):
    with pytest.raises(ValueError, match=arg):
        classify(np.array(strain), np.array(stress), **kwargs)


def test_class_distance_grades_a_sharp_failure_by_how_gradual_it_is():
    """A brittle curve wanted softening: the slower its 20 % drop, the nearer (down to the floor at the
    sharp limit); past the limit it is softening, distance 0; in its own class 0."""
    d = []
    for drop_over in (0.0005, 0.005, 0.015, 0.022):  # the 20 % drop within 0.22 x drop_over of the peak
        r = classify(*brittle_curve(drop_over=drop_over, end=0.05))
        assert r["behaviour"] == "brittle" and class_distance(r, "brittle") == 0.0
        d.append(class_distance(r, "softening_dilatant"))
    assert 1.0 >= d[0] > d[1] > d[2] > d[3] >= CLASS_DISTANCE_FLOOR
    assert d[3] < 0.05 + CLASS_DISTANCE_FLOOR  # just inside the sharp limit: nearly softening
    soft = classify(*brittle_curve(drop_over=0.03, end=0.05))
    assert soft["behaviour"] == "softening_dilatant" and class_distance(soft, ["softening_dilatant"]) == 0.0
    assert class_distance(soft, ("brittle", "softening_dilatant")) == 0.0


def test_class_distance_of_an_unfailed_curve_to_failure_and_to_its_plateau():
    """A curve that keeps 90 % of its peak is softening (below the 95 % plateau): the nearer to the
    plateau the nearer to hardening; to brittle it lacks the whole failure, so farther than a curve that
    lost 15 %; a curve not classified is at distance 1."""

    def held(keep):
        return classify(*piecewise((0, 0), (EPS_EL, PEAK), (0.03, keep * PEAK)))

    near, far = held(0.94), held(0.85)
    assert near["behaviour"] == far["behaviour"] == "softening_dilatant"
    assert 0 < class_distance(near, "ductile_hardening") < class_distance(far, "ductile_hardening") <= 1.0
    assert class_distance(near, "brittle") > class_distance(far, "brittle") > 0
    assert class_distance({"behaviour": None}, "brittle") == 1.0
