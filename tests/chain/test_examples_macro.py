"""The macro examples at smoke size, with their numbers checked against the closed forms they quote and,
where no closed form exists (the shaft wall part-way through its stress redistribution), an independent model."""

import importlib.util
from pathlib import Path

import pytest

from icebond.macro.card import MaterialCard
from icebond.macro.shaft import ShaftModel, run_shaft

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"


def _example(name):
    spec = importlib.util.spec_from_file_location(name, EXAMPLES / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _run(name, out):
    return _example(name).main(["--out", str(out), "--smoke"])


def test_shaft_wall_example(tmp_path):
    s = _run("20_shaft_wall", tmp_path)
    # glassy response at t = 0 is Lamé with the instantaneous moduli (P2 on 6 x 6 elements: 1.5 %)
    assert s["convergence_t0_m"] == pytest.approx(s["convergence_lame_glassy_m"], rel=0.015)
    assert s["convergence_end_m"] > 1.3 * s["convergence_t0_m"]
    # the hoop stress at the inner wall relaxes from Lamé's -2 p b^2/(b^2 - a^2) = -5.07 MPa toward the
    # steady creep field's -3.55 MPa (compression negative: creep unloads the inner wall), and after one day
    # it is where an independent model puts it: the axisymmetric ring (another formulation and mesh,
    # 12 P2 elements through the wall, creep increment 4x finer: converged to 0.04 %, first order in the
    # increment) gives -4.3447 MPa; the smoke mesh's 6 x 6 chords already put its t = 0 hoop stress 0.96 %
    # above Lamé and its creep increment adds 0.13 %: measured 1.27 % above the reference, asserted 1.6 %
    assert s["hoop_inner_lame_Pa"] < s["hoop_inner_end_Pa"] < s["hoop_inner_steady_Pa"]
    ex = _example("20_shaft_wall")
    ref = run_shaft(
        MaterialCard.from_dict(ex.CARD),
        ShaftModel(
            ex.A_IN,
            ex.B_OUT,
            s["pressure_Pa"],
            86400.0,
            axisymmetric_height=0.25,
            radial_elements=12,
            creep_increment=2.5e-5,
        ),
    )
    assert s["hoop_inner_end_Pa"] == pytest.approx(ref.profile["sigma_theta_Pa"][0], rel=0.016)
    # after one day the wall still creeps faster than the steady rate (delayed elasticity, primary creep)
    assert s["rate_end_fem_m_per_s"] > s["rate_steady_closed_form_m_per_s"]
    assert s["domke_thickness_m"] == pytest.approx(3.5 * (0.29 * 1.8e6 / 4.6e6 + 2.3 * (1.8e6 / 4.6e6) ** 2), rel=0.02)
    assert s["lame_clapeyron_thickness_m"] > s["domke_thickness_m"]
    for name in ("convergence.csv", "profile.csv", "fields.pvd", "convergence.png", "card.toml"):
        assert (tmp_path / name).exists()


def test_silo_example(tmp_path):
    s = _run("21_silo", tmp_path)
    assert s["janssen_max_deviation_t0"] < 0.12 and abs(s["janssen_mean_deviation_t0"]) < 0.04
    assert s["wall_pressure_mid_t0_Pa"] == pytest.approx(s["janssen_mid_Pa"], rel=0.1)
    assert s["wall_pressure_mid_end_Pa"] > s["wall_pressure_mid_t0_Pa"]  # creep raises wall pressure
    assert s["settlement_end_m"] > 1.1 * s["settlement_t0_m"]
    for name in ("wall_pressure.csv", "settlement.csv", "wall_pressure.png", "fields.pvd"):
        assert (tmp_path / name).exists()


def test_frozen_wall_temperature_example(tmp_path):
    """Example 22 at smoke size (6 x 6 P2, one day).  Checked against what does not need the example:
    the glassy response does not depend on temperature (t = 0 equal bit for bit); at -10 °C, the card's
    reference, a_T = 1 exactly, so the uniform run is example 20's card without [temperature] bit for
    bit; the graded wall's stationary inner-wall rate is 0.69 of the uniform one (1-D quadrature,
    tests/reference/radial_creep_reference.py), so it converges less (measured 29.96 against 32.68 mm) and its
    end rate is the smaller (ratio 0.648; both walls still above their stationary rates after one day:
    the Prony arm of tau = 1 day, measured 1.70x and 1.60x); the stationary inner hoop stress of the graded
    wall, -5.449 MPa, lies beyond Lamé's -5.07 MPa, and the FEM moves there (measured -5.462 MPa, the
    6 x 6 chords put it ~1 % high, see the shaft example) while the uniform wall relaxes toward -3.55 MPa."""
    import json

    from radial_creep_reference import log_profile, stationary_tube

    from icebond.macro import closed_forms as cf

    s = _run("22_frozen_wall_temperature", tmp_path)
    ex = _example("22_frozen_wall_temperature")
    assert s["shift_factors"]["-25C"] == pytest.approx(0.19059, rel=1e-4)  # e^-1.65762, by hand
    assert s["convergence_t0_graded_m"] == s["convergence_t0_uniform_m"]
    plain = MaterialCard.from_dict({k: v for k, v in ex.CARD.items() if k != "temperature"})
    model = ShaftModel(
        ex.shaft_wall.A_IN,
        ex.shaft_wall.B_OUT,
        s["pressure_Pa"],
        86400.0,
        radial_elements=6,
        angular_elements=6,
        allowable_convergence=0.05,
        design_rate=1e-5,
        creep_increment=1e-4,
    )
    ref = run_shaft(plain, model, tmp_path / "plain")  # with out: the same VTK frames, so the same steps
    assert ref.steps == s["steps_uniform"] and ref.convergence[-1] == s["convergence_end_uniform_m"]
    a, b, p = ex.shaft_wall.A_IN, ex.shaft_wall.B_OUT, s["pressure_Pa"]
    A, n = ex.CARD["norton"]["A"], ex.CARD["norton"]["n"]
    T = log_profile(a, b, ex.T_INNER, ex.T_OUTER)
    shift = MaterialCard.from_dict(ex.CARD).temperature.shift_factor
    rate_graded, stresses = stationary_tube(a, b, p, n, lambda r: A * shift(T(r)))
    rate_uniform = cf.norton_tube_convergence_rate(a, b, p, A, n)
    assert rate_graded / rate_uniform == pytest.approx(0.69, abs=0.005)
    assert s["convergence_end_graded_m"] < s["convergence_end_uniform_m"]
    assert s["rate_end_graded_m_per_s"] < s["rate_end_uniform_m_per_s"]
    assert s["rate_end_uniform_m_per_s"] > rate_uniform and s["rate_end_graded_m_per_s"] > rate_graded
    hoop_stationary = float(stresses(a)[1][0])
    lame = cf.lame_external(a, b, p, a)[1]
    assert hoop_stationary < lame < s["hoop_inner_end_uniform_Pa"] < cf.norton_tube_stresses(a, b, p, n, a)[1]
    assert s["hoop_inner_end_graded_Pa"] == pytest.approx(hoop_stationary, rel=0.016)
    assert (s["temperature_inner_graded_K"], s["temperature_outer_graded_K"]) == pytest.approx((248.15, 273.15))
    d = json.loads((tmp_path / "graded" / "design.json").read_text())
    assert d["design"]["temperature"]["design_formulas_shift_factor"] == pytest.approx(6.84994, rel=1e-5)
    for name in ("convergence_temperature.png", "graded/temperature.csv", "graded/fields.pvd", "card.toml"):
        assert (tmp_path / name).stat().st_size > 0
