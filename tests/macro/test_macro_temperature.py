"""Temperature: the card's [temperature] law, fields on the mesh, reduced time in the laws, the shaft.

Closed forms and independent integrations: the Arrhenius shift against hand-computed numbers and its
own defining property (ln a_T linear in 1/T, through the reference), steady conduction in a thick
cylinder against T(r) = T_a + (T_b - T_a) ln(r/a)/ln(b/a), a uniform temperature against the card whose
rates were multiplied by a_T by hand, and Norton creep in a temperature gradient against the stationary
radial solution of tests/reference/radial_creep_reference.py (a 1-D quadrature, no FEM).
"""

import csv
import dataclasses
import json

import numpy as np
import pytest
import skfem
from cards import NORTON_CARD  # tests/cards.py
from radial_creep_reference import log_profile, stationary_tube

from icebond.macro import closed_forms as cf
from icebond.macro import meshes, thermal
from icebond.macro.card import CardError, MaterialCard, load_card
from icebond.macro.cli import main
from icebond.macro.discretisation import Discretisation
from icebond.macro.laws import init_history, law_from_card
from icebond.macro.loads import Dirichlet, LoadSet, Pressure
from icebond.macro.output import element_average
from icebond.macro.shaft import ShaftModel, build, inner_wall_convergence
from icebond.macro.solver import Controls, Output, Problem, TimeStepping
from icebond.macro.temperature import R_GAS, TemperatureParams

T_REF, T_COLD, T_WARM = 263.15, 248.15, 273.15
ARRHENIUS = """[temperature]
reference = 263.15
law = "arrhenius"
activation_energy = 7.8e4
range = [248.15, 273.15]
"""
TABLE = """[temperature]
reference = 263.15
law = "table"
temperatures = [248.15, 263.15, 273.15]
shift = [0.19, 1.0, 6.9]
"""
PRONY_NORTON = {
    "law": "prony-norton",
    "elastic": {"youngs_modulus": 8.0e8, "poisson": 0.3},
    "prony": {"shear_weights": [0.25, 0.15], "times": [3600.0, 86400.0], "bulk_weights": [0.1], "bulk_times": [7200.0]},
    "norton": {"A": 5.0e-28, "n": 3.0},
    "strength": {"sigma_0": 8.0e6, "rate_0": 1.0e-3, "k": 0.12},
}
ARRHENIUS_TABLE = {"reference": T_REF, "law": "arrhenius", "activation_energy": 7.8e4, "range": [T_COLD, T_WARM]}


# -- the card's table --------------------------------------------------------------------------------
def test_temperature_table_round_trips_toml_and_json(tmp_path):
    for extra in (ARRHENIUS, TABLE):
        (tmp_path / "c.toml").write_text(NORTON_CARD + extra)
        card = load_card(tmp_path / "c.toml")
        assert isinstance(card.temperature, TemperatureParams)
        for name, writer in (("a.toml", card.write_toml), ("a.json", card.write_json)):
            writer(tmp_path / name)
            assert load_card(tmp_path / name) == card
        import tomllib

        assert card.to_dict()["temperature"] == tomllib.loads(extra)["temperature"]
        assert "temperature" not in card.extra


def test_card_without_temperature_is_written_without_it():
    card = MaterialCard.from_dict({"law": "elastic", "elastic": {"youngs_modulus": 1e8, "poisson": 0.3}})
    assert card.temperature is None and "temperature" not in card.to_dict()


@pytest.mark.parametrize(
    "change, fragment",
    [
        ({"law": "wlf"}, "temperature.law = 'wlf': expected one of arrhenius, table"),
        ({"law": 3}, "temperature.law = 3: expected one of arrhenius, table"),
        ({"reference": -5.0}, "temperature.reference = -5.0: expected an absolute temperature > 0 in K"),
        ({"reference": "cold"}, "temperature.reference = 'cold': expected a number"),
        ({"activation_energy": None}, "key temperature.activation_energy is missing; law = 'arrhenius' needs it"),
        ({"activation_energy": -1.0}, "temperature.activation_energy = -1.0: expected a finite activation energy >= 0"),
        ({"range": [273.15, 248.15]}, "temperature.range = [273.15, 248.15]: expected two increasing absolute"),
        ({"range": [250.0]}, "temperature.range = [250.0]: expected two increasing"),
        ({"range": [0.0, 250.0]}, "temperature.range = [0.0, 250.0]: expected two increasing absolute"),
        ({"reference_K": 263.15}, "unknown key temperature.reference_K = 263.15"),
        (
            {"temperatures": [250.0, 260.0]},
            "temperature.temperatures = [250.0, 260.0]: expected no table with law = 'arrhenius'",
        ),
    ],
)
def test_bad_arrhenius_table_one_line(change, fragment):
    table = dict(ARRHENIUS_TABLE)
    for k, v in change.items():
        table.pop(k) if v is None else table.__setitem__(k, v)
    with pytest.raises(CardError) as exc:
        MaterialCard.from_dict({**PRONY_NORTON, "temperature": table}, source="c.toml")
    msg = str(exc.value)
    assert msg.startswith("c.toml: ") and fragment in msg and "\n" not in msg


@pytest.mark.parametrize(
    "change, fragment",
    [
        (
            {"temperatures": [248.15, 248.15, 273.15]},
            "temperature.temperatures = [248.15, 248.15, 273.15]: expected strictly increasing",
        ),
        ({"temperatures": [273.15, 263.15, 248.15]}, "expected strictly increasing temperatures"),
        (
            {"temperatures": [-1.0, 263.15, 273.15]},
            "temperature.temperatures[0] = -1.0: expected an absolute temperature > 0",
        ),
        ({"temperatures": [263.15], "shift": [1.0]}, "temperature.temperatures = [263.15]: expected at least two"),
        ({"shift": [0.19, 0.0, 6.9]}, "temperature.shift[1] = 0.0: expected a finite shift factor > 0"),
        (
            {"shift": [0.19, 1.0]},
            "temperature.shift = [0.19, 1.0]: expected one shift per temperature (3 temperatures)",
        ),
        ({"shift": None}, "key temperature.shift is missing; law = 'table' needs it"),
        (
            {"activation_energy": 6e4},
            "temperature.activation_energy = 60000.0: expected no activation energy with law = 'table'",
        ),
    ],
)
def test_bad_shift_table_one_line(change, fragment):
    table = {"reference": T_REF, "law": "table", "temperatures": [T_COLD, T_REF, T_WARM], "shift": [0.19, 1.0, 6.9]}
    for k, v in change.items():
        table.pop(k) if v is None else table.__setitem__(k, v)
    with pytest.raises(CardError) as exc:
        MaterialCard.from_dict({**PRONY_NORTON, "temperature": table}, source="c.toml")
    assert fragment in str(exc.value) and "\n" not in str(exc.value)


def test_to_real_time_keeps_the_temperature_law():
    """coupling.timescale rescales the rates by S; a_T is a ratio of rates and the temperatures carry no
    time, so [temperature] must come through unchanged (dataclasses.replace keeps it)."""
    from icebond.coupling.timescale import to_real_time

    card = MaterialCard.from_dict({**PRONY_NORTON, "temperature": ARRHENIUS_TABLE})
    real = to_real_time(card, 200.0)
    assert real.temperature == card.temperature and real.norton.A == card.norton.A / 200.0
    assert MaterialCard.from_dict(real.to_dict()).temperature == card.temperature


# -- the shift factor --------------------------------------------------------------------------------
def test_arrhenius_shift_against_hand_numbers_and_its_defining_property():
    """Q = 6.0e4 J/mol (ice below -10 C, Cuffey & Paterson 2010) from -10 C to -25 C: by hand
    Q/R (1/248.15 - 1/263.15) = 7216.3 K x 2.29706e-4 1/K = 1.65762, a = e^-1.65762 = 0.19059 (the issue's
    table value 0.19).  ln a_T is linear in 1/T through (1/T_ref, 0): the ratio of two shifts does not
    depend on the reference."""
    law = TemperatureParams(T_REF, "arrhenius", 6.0e4)
    assert law.shift_factor(T_REF) == 1.0  # exactly: exp(-0.0)
    assert law.shift_factor(T_COLD) == pytest.approx(0.19059, rel=2e-5)
    other = TemperatureParams(T_WARM, "arrhenius", 6.0e4)
    assert law.shift_factor(T_COLD) / law.shift_factor(258.0) == pytest.approx(
        other.shift_factor(T_COLD) / other.shift_factor(258.0), rel=1e-13
    )
    assert R_GAS == 8.314462618
    T = np.array([230.0, 250.0, 270.0, 290.0])
    y = np.log(law.shift_factor(T))
    slope = np.diff(y) / np.diff(1 / T)
    assert np.allclose(slope, -6.0e4 / R_GAS, rtol=1e-12)
    assert TemperatureParams(T_REF, "arrhenius", 0.0).shift_factor(200.0) == 1.0  # Q = 0: no dependence


def test_table_interpolates_ln_shift_linearly_in_inverse_temperature():
    """A table sampled from an Arrhenius law reproduces that law everywhere, inside and (end segments
    extended) outside; a point halfway in 1/T gets the geometric mean; the table is read relative to the
    reference."""
    arr = TemperatureParams(T_REF, "arrhenius", 7.8e4)
    pts = (240.0, T_REF, 280.0)
    table = TemperatureParams(T_REF, "table", temperatures=pts, shift=tuple(arr.shift_factor(pts)))
    T = np.linspace(220.0, 300.0, 17)
    assert np.allclose(table.shift_factor(T), arr.shift_factor(T), rtol=1e-12)
    two = TemperatureParams(250.0, "table", temperatures=(250.0, 270.0), shift=(1.0, 9.0))
    assert two.shift_factor(1 / (0.5 / 250.0 + 0.5 / 270.0)) == pytest.approx(3.0, rel=1e-13)
    assert two.shift_factor(250.0) == 1.0 and two.shift_factor(270.0) == pytest.approx(9.0, rel=1e-14)
    # the same table whose shifts are all doubled means the same law
    doubled = TemperatureParams(250.0, "table", temperatures=(250.0, 270.0), shift=(2.0, 18.0))
    assert np.allclose(doubled.shift_factor(T), two.shift_factor(T), rtol=1e-14)
    with pytest.raises(ValueError, match="temperature -3.0 K: expected an absolute temperature > 0"):
        two.shift_factor([260.0, -3.0])


# -- laws with one reduced time step per point ------------------------------------------------------
def _laws():
    branches = {
        "law": "norton-branches",
        "elastic": {"youngs_modulus": 1.4e8, "poisson": 0.1},
        "branches": {"weights": [0.5, 0.3], "rates": [10.0, 0.3], "n": [0.4, 1.0], "hardening": [0.4, 0.0]},
    }
    hard = dict(PRONY_NORTON, norton={"A": 2e-12, "n": 0.4, "hardening": 0.5})
    return [
        law_from_card(MaterialCard.from_dict(c))
        for c in (
            PRONY_NORTON,
            hard,
            {k: v for k, v in PRONY_NORTON.items() if k != "norton"} | {"law": "prony"},
            {"law": "norton", "elastic": PRONY_NORTON["elastic"], "norton": {"A": 1e-20, "n": 3.0}},
            {"law": "elastic", "elastic": PRONY_NORTON["elastic"]},
            branches,
        )
    ]


def _state(law, pts, rng):
    eps = 1e-3 * rng.standard_normal((6, *pts))
    hist = init_history(law, pts)
    # a loaded, partly crept history, so every term of the update is active
    warm = law.update(0.5 * eps, hist, 10.0).history
    return eps, warm


@pytest.mark.parametrize("law", _laws(), ids=lambda law: law.name)
def test_a_field_of_time_steps_is_each_point_with_its_own_step(law):
    """update(eps, history, dt) with dt an array of the point shape: equal entries give the scalar
    result bit for bit (the same arithmetic), and different entries give at each point what that point
    gets alone with its own scalar step (to 1e-13: numpy may sum the per-point series in another order)."""
    rng = np.random.default_rng(3)
    pts = (3, 2)
    eps, hist = _state(law, pts, rng)
    scalar = law.update(eps, hist, 40.0)
    same = law.update(eps, hist, np.full(pts, 40.0))
    assert np.array_equal(same.stress, scalar.stress) and np.array_equal(same.tangent, scalar.tangent)
    for k in scalar.history:
        assert np.array_equal(same.history[k], scalar.history[k]), k
    dt = np.array([[0.5, 3.0], [40.0, 400.0], [4000.0, 1e-3]])
    field = law.update(eps, hist, dt)
    for i in range(pts[0]):
        for j in range(pts[1]):
            one = law.update(
                eps[:, i : i + 1, j : j + 1],
                {k: v[..., i : i + 1, j : j + 1] for k, v in hist.items()},
                float(dt[i, j]),
            )
            scale = np.abs(one.stress).max()
            assert np.allclose(field.stress[:, i, j], one.stress[:, 0, 0], rtol=0, atol=1e-13 * scale)
            assert np.allclose(
                field.tangent[:, :, i, j], one.tangent[:, :, 0, 0], rtol=1e-13, atol=1e-13 * np.abs(one.tangent).max()
            )
            assert np.allclose(field.creep_increment[i, j], one.creep_increment[0, 0], rtol=1e-13, atol=0)


# -- fields on the mesh ------------------------------------------------------------------------------
A_IN, B_OUT = 3.5, 6.5


def _conduction_error(disc, bounds):
    T = thermal.solve_conduction(disc, thermal.SteadyConduction(bounds))
    basis = skfem.Basis(disc.mesh, disc.scalar_element, intorder=disc.intorder)
    x = basis.doflocs
    r = np.hypot(x[0], x[1]) if disc.formulation != "axisymmetric" else x[0]
    return np.abs(T - log_profile(A_IN, B_OUT, T_COLD, T_WARM)(r)).max() / (T_WARM - T_COLD)


def test_steady_conduction_axisymmetric_against_the_log_profile():
    """Exact geometry (r = x): P2 nodal errors 9.5e-5, 2.2e-5, 4.1e-6 of the span on 4, 8, 16 elements
    (falling 4.3x and 5.3x per halving).  Asserted: < 1e-4 of the span from 8 elements on, and falling
    at least 4x per halving; P1 (measured 1.5e-4 at 8) within 3e-4 and second order."""
    errs = {}
    for order in (1, 2):
        for n in (4, 8, 16):
            disc = Discretisation(meshes.rectangle(A_IN, B_OUT, 0.0, 0.5, n, 1), "axisymmetric", order)
            errs[order, n] = _conduction_error(disc, {"left": T_COLD, "right": T_WARM})
    assert errs[2, 8] < 1e-4 and errs[2, 16] < 1e-4
    assert errs[2, 4] / errs[2, 8] > 4 and errs[2, 8] / errs[2, 16] > 4
    assert errs[1, 8] < 3e-4 and errs[1, 4] / errs[1, 8] > 2.5 and errs[1, 8] / errs[1, 16] > 2.5


def test_steady_conduction_plane_quarter_annulus_error_is_the_chord_geometry():
    """The straight-sided quarter annulus puts the P2 mid-side nodes of the curved faces on chords, a
    sagitta s = a (1 - cos(Δθ/2)) inside the circle, where the face temperature is imposed; the exact
    field there differs by s T'(a) = s (T_b - T_a)/(a ln(b/a)).  That is the whole error: measured
    1.947e-3 of the span on 16 x 16 against the estimate 1.946e-3, and 7.80e-3 / 7.78e-3 on 8 x 8.
    Asserted: within 2 % of the sagitta estimate, so second order in Δθ; P1 (nodes on the circle) 2.1e-5."""
    for n in (8, 16):
        disc = Discretisation(meshes.quarter_annulus(A_IN, B_OUT, n, n), "plane-strain", 2)
        err = _conduction_error(disc, {"inner": T_COLD, "outer": T_WARM})
        estimate = (1 - np.cos(np.pi / 4 / n)) / np.log(B_OUT / A_IN)
        assert err == pytest.approx(estimate, rel=0.02)
    disc = Discretisation(meshes.quarter_annulus(A_IN, B_OUT, 16, 16), "plane-strain", 1)
    assert _conduction_error(disc, {"inner": T_COLD, "outer": T_WARM}) < 5e-5


def test_point_temperature_uniform_callable_and_errors():
    card = MaterialCard.from_dict({**PRONY_NORTON, "temperature": ARRHENIUS_TABLE}, source="t.toml")
    disc = Discretisation(meshes.rectangle(1.0, 2.0, 0.0, 1.0, 2, 2), "axisymmetric", 2)
    uni = thermal.point_temperature(card, disc, T_COLD)
    assert uni.kelvin == T_COLD and uni.shift == card.temperature.shift_factor(T_COLD)  # stays a number
    f = thermal.point_temperature(card, disc, lambda x: 250.0 + 10.0 * x[0])
    assert f.kelvin.shape == disc.point_shape
    assert np.allclose(f.kelvin, 250.0 + 10.0 * disc.x[0], rtol=0, atol=1e-12)
    assert np.array_equal(f.shift, card.temperature.shift_factor(f.kelvin))
    assert thermal.point_temperature(card, disc, None) is None
    plain = MaterialCard.from_dict(PRONY_NORTON, source="plain.toml")
    with pytest.raises(
        ValueError, match=r"^plain.toml: a temperature field is given but the card has no \[temperature\]"
    ):
        thermal.point_temperature(plain, disc, T_COLD)
    with pytest.raises(ValueError, match="temperature boundary 'inner': expected one of the mesh's boundaries"):
        thermal.point_temperature(card, disc, thermal.SteadyConduction({"inner": 250.0}))
    with pytest.raises(ValueError, match="temperature field: -1.0 K at a quadrature point"):
        thermal.point_temperature(card, disc, lambda x: -1.0 + 0 * x[0])


# -- uniform temperature = the card at the shifted rates --------------------------------------------
def _by_hand(card_dict, a):
    """The card without [temperature] at shift a, built here from the card's own dataclasses."""
    c = MaterialCard.from_dict(card_dict)
    return dataclasses.replace(
        c,
        tables={
            "prony": dataclasses.replace(
                c.prony, times=tuple(t / a for t in c.prony.times), bulk_times=tuple(t / a for t in c.prony.bulk_times)
            ),
            "norton": dataclasses.replace(c.norton, A=c.norton.A * a),
        },
        strength=dataclasses.replace(c.strength, rate_0=c.strength.rate_0 * a),
    )


def _shaft_history(card, model):
    problem, inner = build(card, model)
    conv = inner_wall_convergence(problem, inner)
    hist = []
    st = TimeStepping(
        problem,
        Controls(model.duration, creep_increment=model.creep_increment),
        [Output(lambda _, s: hist.append((s.t, conv(s.u))))],
    ).run()
    return np.array(hist), problem.fields(st)


def test_uniform_temperature_is_the_card_at_shifted_rates():
    """A prony-norton card with strength and [temperature] at uniform T (a_T = 0.1159 at -25 C, 3.688 at
    0 C) against the same card without [temperature] whose relaxation times were divided and whose A and
    rate_0 were multiplied by a_T by hand.  Both runs take the same steps (same count), and the convergence
    history agrees to 1e-13 relative (measured 2.9e-15): not bit for bit, because the temperature run
    forms (dt a_T)/tau and (dt a_T) A where the other forms dt/(tau/a_T) and dt (A a_T), one rounding
    apart.  The utilisation agrees to 1e-10 (measured 1.3e-12): it reads the strain rate of the last step,
    a difference of two strains that agree to ~1e-14 but differ from each other by only ~1e-3 of
    themselves.  At the reference temperature a_T = exp(-0.0) = 1 exactly and the run is the card
    without [temperature] bit for bit."""
    model = ShaftModel(3.5, 6.5, 1.8e6, 3 * 86400.0, radial_elements=4, angular_elements=4, creep_increment=4e-4)
    with_t = {**PRONY_NORTON, "temperature": ARRHENIUS_TABLE}
    card = MaterialCard.from_dict(with_t)
    for T in (T_COLD, T_WARM):
        a = card.temperature.shift_factor(T)
        h1, f1 = _shaft_history(card, dataclasses.replace(model, temperature=T))
        h2, f2 = _shaft_history(_by_hand(PRONY_NORTON, a), model)
        assert h1.shape == h2.shape and h1.shape[0] > 10
        assert np.allclose(h1, h2, rtol=1e-13, atol=0)
        assert np.allclose(f1["utilisation"], f2["utilisation"], rtol=1e-10, atol=0)
        assert np.all(f1["temperature"] == T)
    h_ref, f_ref = _shaft_history(card, dataclasses.replace(model, temperature=T_REF))
    h_none, f_none = _shaft_history(MaterialCard.from_dict(PRONY_NORTON), model)
    assert np.array_equal(h_ref, h_none) and np.array_equal(f_ref["utilisation"], f_none["utilisation"])
    # and the temperature matters: colder creeps less
    h_cold = _shaft_history(card, dataclasses.replace(model, temperature=T_COLD))[0]
    assert h_cold[-1, 1] < h_ref[-1, 1]


# -- a temperature gradient against the 1-D stationary solution -------------------------------------
def test_norton_tube_in_a_temperature_gradient_against_the_stationary_radial_solution():
    """Thick tube a = 1, b = 2 m, p = 1 MPa, Norton n = 3, Arrhenius Q = 78 kJ/mol, -25 C inside, 0 C
    outside by steady conduction on the mesh (axisymmetric ring, u_z = 0: plane strain): A(r) varies 32x
    through the wall.  After 40 redistribution times of the coldest point the FEM is compared with the
    stationary solution (tests/reference/radial_creep_reference.py: 1-D quadrature, no FEM; for a uniform A it is
    the Odqvist field, checked here).  Measured: 8 P2 elements stresses 1.00 % of p, inner-wall rate
    0.18 %; 16 P2: 0.147 % and 0.013 % — discretisation error (6.8x and 14x per halving; the uniform
    tube of test_macro_tube gives 0.26 % at 8), the rest of the transient is below it.  Asserted with
    about 1.5x margin: 8: < 1.5 %, < 0.3 %; 16: < 0.25 %, < 0.03 %; both falling >= 4x."""
    E, nu, p, a, b, n, A = 3.0e8, 0.3, 1.0e6, 1.0, 2.0, 3.0, 1.0e-26
    card = MaterialCard.from_dict(
        {
            "law": "norton",
            "elastic": {"youngs_modulus": E, "poisson": nu},
            "norton": {"A": A, "n": n},
            "temperature": ARRHENIUS_TABLE,
        }
    )
    shift = card.temperature.shift_factor
    T_of_r = log_profile(a, b, T_COLD, T_WARM)
    rate_ref, stresses = stationary_tube(a, b, p, n, lambda r: A * shift(T_of_r(r)))
    assert stationary_tube(a, b, p, n, lambda r: A)[0] == pytest.approx(
        cf.norton_tube_convergence_rate(a, b, p, A, n), rel=1e-12
    )
    assert shift(T_WARM) / shift(T_COLD) > 30
    t_r = 1.0 / (E * A * shift(T_COLD) * p ** (n - 1))
    errors = []
    for nr in (8, 16):
        disc = Discretisation(meshes.rectangle(a, b, 0.0, 0.5 / nr, nr, 1), "axisymmetric", 2)
        temp = thermal.point_temperature(card, disc, thermal.SteadyConduction({"left": T_COLD, "right": T_WARM}))
        loads = LoadSet(disc, [Dirichlet("bottom", ("z",)), Dirichlet("top", ("z",))], [Pressure("right", p)])
        prob = Problem(disc, law_from_card(card), loads, temperature=temp)
        inner = disc.basis.get_dofs(disc.mesh.boundaries["left"]).all("u^1")
        hist = []
        st = TimeStepping(
            prob,
            Controls(40 * t_r, dt_initial=1e-3 * t_r, creep_increment=2e-3),
            [Output(lambda _, s: hist.append((s.t, -s.u[inner].mean())))],
        ).run()
        (t0, u0), (t1, u1) = hist[-2:]
        sr, sth, sz = stresses(disc.x[0])
        e_s = max(
            np.abs(element_average(disc, st.stress[k]) - element_average(disc, ex)).max() / p
            for k, ex in ((0, sr), (2, sth), (1, sz))
        )
        errors.append((e_s, abs((u1 - u0) / (t1 - t0) / rate_ref - 1)))
    assert errors[0][0] < 0.015 and errors[0][1] < 3e-3
    assert errors[1][0] < 2.5e-3 and errors[1][1] < 3e-4
    assert errors[0][0] > 4 * errors[1][0] and errors[0][1] > 4 * errors[1][1]


# -- the shaft command -------------------------------------------------------------------------------
SHAFT = [
    "--inner-radius",
    "1",
    "--outer-radius",
    "2",
    "--pressure",
    "1e6",
    "--duration",
    "1e4",
    "--radial-elements",
    "4",
]


@pytest.fixture
def tcard(tmp_path):
    p = tmp_path / "tcard.toml"
    p.write_text(NORTON_CARD + ARRHENIUS)
    return p


def _rows(path):
    with open(path) as fh:
        return list(csv.reader(fh))


def test_shaft_with_a_temperature_profile_writes_it_everywhere(tmp_path, tcard):
    out = tmp_path / "warm"
    assert (
        main(
            [
                "shaft",
                "--card",
                str(tcard),
                *SHAFT,
                "--temperature-inner",
                "248.15",
                "--temperature-outer",
                "273.15",
                "--out",
                str(out),
            ]
        )
        == 0
    )
    rows = _rows(out / "temperature.csv")
    assert rows[0] == ["r_m", "temperature_K"]
    r, T = np.array(rows[1:], dtype=float).T
    # the chords of 16 angular elements: 1.2e-3 of the span (see the plane conduction test)
    assert np.abs(T - log_profile(1.0, 2.0, T_COLD, T_WARM)(r)).max() < 2e-3 * 25.0
    assert _rows(out / "profile.csv")[0] == ["r_m", "sigma_r_Pa", "sigma_theta_Pa", "sigma_z_Pa", "eq_creep_strain"]
    d = json.loads((out / "design.json").read_text())
    t = d["design"]["temperature"]
    assert (t["min_K"], t["max_K"]) == (T_COLD, T_WARM) and t["field"] == "steady radial conduction"
    card = load_card(tcard)
    assert t["shift_factor_max"] == pytest.approx(card.temperature.shift_factor(T_WARM), rel=1e-12)
    assert d["model"]["temperature_inner"] == T_COLD and d["card"]["temperature"]["law"] == "arrhenius"
    import pyvista as pv

    files = sorted(out.glob("fields_*.vtu"))
    grid = pv.read(files[-1])
    assert grid.point_data["temperature"].min() == pytest.approx(T_COLD, abs=0.1)
    assert grid.point_data["temperature"].max() == pytest.approx(T_WARM, abs=0.1)
    # A(r) lies between its values at the two faces everywhere, so the wall creeps more than uniformly
    # at -25 C and less than uniformly at 0 C (stationary creep: |C| grows with A at every radius, see
    # radial_creep_reference.py; the elastic part is the same in all three)
    ends = []
    for T in ("248.15", "273.15"):
        assert main(["shaft", "--card", str(tcard), *SHAFT, "--temperature", T, "--out", str(tmp_path / T)]) == 0
        ends.append(np.array(_rows(tmp_path / T / "convergence.csv")[1:], dtype=float)[-1, 1])
    c_grad = np.array(_rows(out / "convergence.csv")[1:], dtype=float)[-1, 1]
    assert ends[0] < c_grad < ends[1]


def test_shaft_without_temperature_writes_what_it_wrote_before(tmp_path, tcard):
    out = tmp_path / "plain"
    assert main(["shaft", "--card", str(tcard), *SHAFT, "--out", str(out)]) == 0
    assert not (out / "temperature.csv").exists()
    d = json.loads((out / "design.json").read_text())
    assert "temperature" not in d["design"] and not [k for k in d["model"] if k.startswith("temperature")]


@pytest.mark.parametrize(
    "argv, fragment",
    [
        (["--temperature-inner", "250"], "--temperature-inner = 250.0: expected --temperature-outer as well"),
        (["--temperature-outer", "250"], "--temperature-outer = 250.0: expected --temperature-inner as well"),
        (
            ["--temperature", "260", "--temperature-inner", "250", "--temperature-outer", "270"],
            "--temperature = 260.0: expected either a uniform --temperature or --temperature-inner",
        ),
        (["--temperature", "-3"], "shaft temperature = -3.0: expected an absolute temperature > 0 in K"),
        (["--temperature", "300"], "shaft temperature = 300.0: expected a frozen wall's temperature, <= 273.15 K"),
        (
            ["--temperature-inner", "230", "--temperature-outer", "270"],
            "temperature 230 K is below the card's temperature range",
        ),
    ],
)
def test_shaft_temperature_errors_one_line(tmp_path, tcard, capsys, argv, fragment):
    rc = main(["shaft", "--card", str(tcard), *SHAFT, *argv, "--out", str(tmp_path / "x")])
    err = capsys.readouterr().err.strip().splitlines()[-1]
    assert rc == 2 and fragment in err, err
    assert not (tmp_path / "x" / "convergence.csv").exists()


def test_shaft_temperature_with_a_card_without_a_temperature_law_is_refused(tmp_path, capsys):
    plain = tmp_path / "plain.toml"
    plain.write_text(NORTON_CARD)
    rc = main(["shaft", "--card", str(plain), *SHAFT, "--temperature", "263.15", "--out", str(tmp_path / "x")])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and f"{plain}: a temperature field is given but the card has no [temperature]" in err
    assert "\n" not in err


def test_shaft_outside_the_temperature_range_runs_when_allowed_and_says_so(tmp_path, tcard):
    out = tmp_path / "cold"
    assert (
        main(
            ["shaft", "--card", str(tcard), *SHAFT, "--temperature", "240", "--allow-extrapolation", "--out", str(out)]
        )
        == 0
    )
    v = json.loads((out / "validity.json").read_text())
    assert not v["within_validity"]
    assert any("temperature 240 K is below the card's temperature range" in w for w in v["warnings"])


# -- model files -------------------------------------------------------------------------------------
CUSTOM = """model = "custom"
[custom]
formulation = "axisymmetric"
order = 2
duration = 2.0e4
mesh = {{ generator = "rectangle", x = [1.0, 2.0], y = [0.0, 0.25], n = [6, 1] }}
dirichlet = [ {{ boundary = "bottom", components = ["z"] }}, {{ boundary = "top", components = ["z"] }} ]
pressure = [ {{ boundary = "right", value = 1.0e6 }} ]
{temperature}
"""


def _custom(tmp_path, card_path, temperature, name):
    from icebond.macro.model import load_model, run_model

    (tmp_path / f"{name}.toml").write_text(CUSTOM.format(temperature=temperature))
    kind, model = load_model(tmp_path / f"{name}.toml")
    return run_model(kind, model, load_card(card_path))[1]


def test_custom_model_temperature_uniform_and_conduction(tmp_path, tcard):
    """custom.temperature: at the reference the run is the one without a temperature bit for bit; the
    conduction table gives the ring the log profile and creeps between the uniform end temperatures."""
    plain = _custom(tmp_path, tcard, "", "plain")
    ref = _custom(tmp_path, tcard, "temperature = 263.15", "ref")
    assert np.array_equal(ref.u, plain.u)
    grad = _custom(tmp_path, tcard, "temperature = { left = 248.15, right = 273.15 }", "grad")
    ends = [_custom(tmp_path, tcard, f"temperature = {T}", f"u{T}").u.min() for T in (248.15, 273.15)]
    assert ends[1] < grad.u.min() < ends[0]  # u_r < 0: inward; warmer creeps more


@pytest.mark.parametrize(
    "temperature, fragment",
    [
        ("temperature = -4.0", "custom.temperature = -4.0: expected an absolute temperature > 0 in K, or a table"),
        ('temperature = "cold"', "custom.temperature = 'cold': expected an absolute temperature"),
        ("temperature = { left = 0.0 }", "custom.temperature.left = 0.0: expected an absolute temperature > 0"),
        ("temperature = { inner = 250.0 }", "temperature boundary 'inner': expected one of the mesh's boundaries"),
    ],
)
def test_custom_model_temperature_errors_one_line(tmp_path, tcard, capsys, temperature, fragment):
    (tmp_path / "m.toml").write_text(CUSTOM.format(temperature=temperature))
    rc = main(["run", str(tmp_path / "m.toml"), "--card", str(tcard), "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err.strip().splitlines()[-1]
    assert rc == 2 and fragment in err, err
