"""The macro examples at smoke size, with their numbers checked against the closed forms they quote and,
where no closed form exists (the shaft wall part-way through its stress redistribution), an independent model."""
import importlib.util
from pathlib import Path

import pytest

from icebond.macro.card import MaterialCard
from icebond.macro.shaft import ShaftModel, run_shaft

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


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
    ref = run_shaft(MaterialCard.from_dict(ex.CARD), ShaftModel(ex.A_IN, ex.B_OUT, s["pressure_Pa"], 86400.0,
                    axisymmetric_height=0.25, radial_elements=12, creep_increment=2.5e-5))
    assert s["hoop_inner_end_Pa"] == pytest.approx(ref.profile["sigma_theta_Pa"][0], rel=0.016)
    # after one day the wall still creeps faster than the steady rate (delayed elasticity, primary creep)
    assert s["rate_end_fem_m_per_s"] > s["rate_steady_closed_form_m_per_s"]
    assert s["domke_thickness_m"] == pytest.approx(3.5 * (0.29 * 1.8e6 / 4.6e6 + 2.3 * (1.8e6 / 4.6e6) ** 2),
                                                   rel=0.02)
    assert s["lame_clapeyron_thickness_m"] > s["domke_thickness_m"]
    for name in ("convergence.csv", "profile.csv", "fields.pvd", "convergence.png", "card.toml"):
        assert (tmp_path / name).exists()


def test_silo_example(tmp_path):
    s = _run("21_silo", tmp_path)
    assert s["janssen_max_deviation_t0"] < 0.12 and abs(s["janssen_mean_deviation_t0"]) < 0.04
    assert s["wall_pressure_mid_t0_Pa"] == pytest.approx(s["janssen_mid_Pa"], rel=0.1)
    assert s["wall_pressure_mid_end_Pa"] > s["wall_pressure_mid_t0_Pa"]   # creep raises wall pressure
    assert s["settlement_end_m"] > 1.1 * s["settlement_t0_m"]
    for name in ("wall_pressure.csv", "settlement.csv", "wall_pressure.png", "fields.pvd"):
        assert (tmp_path / name).exists()
