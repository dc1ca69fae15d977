"""Temperature in the ice bond: the Arrhenius creep factor against the ice-flow literature, closed-form
relaxation at two temperatures, the strength law, and bit-for-bit identity at the reference temperature."""

import json
import math

import numpy as np
import pytest
from test_case import base_dict
from test_compression import small_case

from icebond.micro import system
from icebond.micro.case import CaseError, case_from_dict, case_to_toml
from icebond.micro.cli import main as micro_main
from icebond.micro.laws.creep_bond import creep_bond_forces
from icebond.micro.laws.ice_temperature import creep_factor
from icebond.micro.paper.presets import paper_case
from icebond.micro.state import Bonds

# Cuffey & Paterson (2010), Table 3.4: recommended A (Pa^-3 s^-1) against temperature (C); -10 C: 3.5e-25.
# Independent data: the table is what glaciologists use, our factor is computed from Q alone.
CUFFEY_PATERSON_A = {
    0: 2.4e-24,
    -2: 1.7e-24,
    -5: 9.3e-25,
    -15: 2.1e-25,
    -20: 1.2e-25,
    -25: 6.8e-26,
    -30: 3.7e-26,
    -35: 2.0e-26,
    -40: 1.0e-26,
    -45: 5.3e-27,
    -50: 2.6e-27,
}
A_MINUS_10 = 3.5e-25


def _case_at(temperature, **bond):
    case = paper_case("alpha_alumina", "high", 100)
    for k, v in bond.items():
        setattr(case.bond_material, k, v)
    case.loading.temperature = temperature
    return case.validate()


def _factors(case) -> tuple[float, float]:
    return case.bond_material.temperature_factors(case.temperature)


def default_factor(temperature) -> float:
    """The creep factor a case gets with the default bond temperature keys."""
    return _factors(_case_at(temperature))[0]


def _table_tolerance(*entries) -> float:
    """Relative uncertainty of a ratio of Table 3.4 entries: two significant figures, each uncertain by
    half a unit of its last digit."""
    return sum(0.05 / (a / 10 ** math.floor(math.log10(a))) for a in entries)


@pytest.mark.parametrize("celsius", sorted(CUFFEY_PATERSON_A))
def test_default_creep_factor_reproduces_cuffey_paterson_table(celsius):
    # a wrong regime (Q = 60 kJ/mol above -10 C) would miss 0 C by a factor 2.5
    table = CUFFEY_PATERSON_A[celsius]
    assert default_factor(273.15 + celsius) == pytest.approx(
        table / A_MINUS_10, rel=_table_tolerance(table, A_MINUS_10)
    )


def test_factor_is_exactly_one_at_the_reference_and_continuous_at_the_switch():
    assert default_factor(263.15) == 1.0 and default_factor(None) == 1.0
    # d ln A/dT = Q/(R T^2) = 0.104 (cold) and 0.200 (warm) per K at 263.15 K: 1e-6 K either side moves
    # the factor by 1.0e-7 and 2.0e-7; a jump at the switch would be of order one
    below, above = default_factor(263.15 - 1e-6), default_factor(263.15 + 1e-6)
    assert below == pytest.approx(1.0 - 1.04e-7, abs=1e-9) and above == pytest.approx(1.0 + 2.0e-7, abs=1e-9)
    # moving the reference: the factor is a ratio, so references chain
    q, switch = [6.0e4, 1.15e5], 263.15
    assert creep_factor(273.15, 248.15, q, switch) == pytest.approx(
        creep_factor(273.15, 263.15, q, switch) / creep_factor(248.15, 263.15, q, switch), rel=1e-13
    )


def _held_pair(params, eps0, dt, n):
    """A bond held at strain eps0 for n steps: its normal stress after each step."""
    x = np.array([[0.0, 0.0, 0.0], [1e-3 * (1 + eps0), 0.0, 0.0]])
    b = Bonds.create(np.array([[0.0, 0.0, 0.0], [1e-3, 0.0, 0.0]]), [[0, 1]], 0.5e-3)
    z = np.zeros_like(x)
    out = []
    for _ in range(n):
        creep_bond_forces(
            x,
            z,
            z,
            np.zeros_like(x),
            np.zeros_like(x),
            b.pairs,
            b.L0,
            b.area,
            b.inertia,
            b.radius,
            b.eps_cr,
            b.sigma_n,
            b.ut,
            b.mt,
            b.mb,
            b.n_prev,
            b.broken,
            params.packed(),
            dt,
        )
        out.append(b.sigma_n[0])
    return np.array(out)


@pytest.mark.parametrize("c_cold,c_warm", [(-25, -10), (-10, 0), (-20, -2)])
def test_relaxation_at_two_temperatures_follows_the_closed_form_at_the_tabulated_creep_rates(c_cold, c_warm):
    # held strain: sigma^(1-m) = sigma0^(1-m) - (1-m) E A t, zero at t* = sigma0^(1-m) / ((1-m) E A),
    # with the A the case gives the bonds at each temperature; and the creep rate at the same stress
    # sigma0 (first step), warm over cold, against the ratio of Cuffey & Paterson's tabulated A
    table = {**CUFFEY_PATERSON_A, -10: A_MINUS_10}
    rate = {}
    for c in (c_cold, c_warm):
        params = system.bond_params(_case_at(273.15 + c))
        E, A, m = params.youngs_modulus, params.creep_A, params.creep_m
        eps0 = 2e-4
        sigma0 = E * eps0
        t_star = sigma0 ** (1 - m) / ((1 - m) * E * A)
        dt = t_star / 2000
        sig = _held_pair(params, eps0, dt, 1500)
        t = dt * np.arange(1, 1501)
        exact = np.maximum(sigma0 ** (1 - m) - (1 - m) * E * A * t, 0.0) ** (1 / (1 - m))
        # the update is the exact solution at frozen strain: round-off only
        assert np.max(np.abs(sig - exact)) < 1e-9 * sigma0
        # one step of 1/2000 of t* lowers the rate by ~1e-3 from sigma0's: the same fraction at both
        rate[c] = (sigma0 - sig[0]) / dt
    ratio = table[c_warm] / table[c_cold]
    assert rate[c_warm] / rate[c_cold] == pytest.approx(ratio, rel=_table_tolerance(table[c_warm], table[c_cold]))


def test_single_activation_energy_is_one_arrhenius_regime():
    # Q = 80 kJ/mol on both sides of the switch: ln A linear in 1/T through the reference, so the
    # factors of a colder and a warmer temperature multiply to that of their "sum" in 1/T
    q = 8.0e4
    f = {T: _factors(_case_at(T, activation_energy=q))[0] for T in (253.15, 273.15)}
    x = {T: 1 / T - 1 / 263.15 for T in f}
    t_sum = 1 / (1 / 263.15 + x[253.15] + x[273.15])
    f_sum = _factors(_case_at(t_sum, activation_energy=q))[0]
    assert f[253.15] * f[273.15] == pytest.approx(f_sum, rel=1e-12)
    two = {T: _factors(_case_at(T))[0] for T in (253.15, 273.15, t_sum)}
    assert abs(two[253.15] * two[273.15] / two[t_sum] - 1) > 0.05  # the two-regime default is not


def _stress_at_breakage(params):
    """Stretch a purely elastic bond in small steps: the largest normal stress it carried before breaking."""
    x = np.array([[0.0, 0.0, 0.0], [1e-3, 0.0, 0.0]])
    b = Bonds.create(x.copy(), [[0, 1]], 0.5e-3)
    z = np.zeros_like(x)
    best = 0.0
    for k in range(1, 5000):
        x[1, 0] = 1e-3 * (1 + 1e-6 * k)
        nb = creep_bond_forces(
            x,
            z,
            z,
            np.zeros_like(x),
            np.zeros_like(x),
            b.pairs,
            b.L0,
            b.area,
            b.inertia,
            b.radius,
            b.eps_cr,
            b.sigma_n,
            b.ut,
            b.mt,
            b.mb,
            b.n_prev,
            b.broken,
            params.packed(),
            1e-9,
        )
        if nb:
            return best
        best = b.sigma_n[0]
    raise AssertionError("the bond never broke")


def test_linear_strength_law_makes_a_colder_bond_stronger():
    # E eps steps of 1e-6 strain (E = 1e9 Pa): the stress at breakage is known to 1 kPa
    bond = dict(
        youngs_modulus=1e9,
        creep_A=0.0,
        law="elastic",
        normal_strength=1.0e6,
        shear_strength=1e9,
        yield_strength=math.inf,
        strength_temperature_coefficient=0.02,
    )
    at_ref = _stress_at_breakage(system.bond_params(_case_at(None, **bond)))
    colder = _stress_at_breakage(system.bond_params(_case_at(253.15, **bond)))  # 10 K colder: x 1.2
    warmer = _stress_at_breakage(system.bond_params(_case_at(268.15, **bond)))  # 5 K warmer: x 0.9
    assert at_ref == pytest.approx(1.0e6, abs=1.01e3)
    assert colder == pytest.approx(1.2e6, abs=1.01e3)
    assert warmer == pytest.approx(0.9e6, abs=1.01e3)
    off = dict(bond, strength_temperature_coefficient=0.0)
    assert _stress_at_breakage(system.bond_params(_case_at(253.15, **off))) == at_ref


def test_reference_temperature_is_bit_for_bit_the_run_without_temperature(tmp_path):
    runs = {}
    for name, temp in (("none", None), ("ref", 263.15), ("warm", 273.15)):
        case = small_case(end_strain=0.003, temperature=temp)
        case.output.vtk_frames = 0
        (tmp_path / f"{name}.toml").write_text(case_to_toml(case))
        assert micro_main(["run", str(tmp_path / f"{name}.toml"), "--out", str(tmp_path / name)]) == 0
        runs[name] = (tmp_path / name / "curve.csv").read_text()
    assert runs["ref"] == runs["none"]
    assert runs["warm"] != runs["none"]  # the temperature reaches the bonds
    s = json.loads((tmp_path / "warm" / "summary.json").read_text())
    assert s["temperature_K"] == 273.15
    assert s["creep_temperature_factor"] == pytest.approx(default_factor(273.15), rel=1e-14)
    assert json.loads((tmp_path / "none" / "summary.json").read_text())["temperature_K"] == 263.15


def test_temperature_keys_at_their_defaults_keep_the_digest_of_older_cases():
    # recorded with the version before the temperature keys existed (commit 9112be6): checkpoints and
    # finished campaign runs are matched by this digest and must stay valid
    case = paper_case("alpha_alumina", "high", 100)
    assert case.digest() == "4dba5d7cbee95eb38631dfbce7fcc05c0e1ffd5ae0799cf20f82f38ba038d38d"
    case.loading.temperature = 263.15  # same physics, but stated: another case file, another digest
    assert case.digest() != "4dba5d7cbee95eb38631dfbce7fcc05c0e1ffd5ae0799cf20f82f38ba038d38d"


def test_strength_law_that_would_turn_negative_is_refused():
    d = base_dict()
    d["bond_material"]["strength_temperature_coefficient"] = -0.05
    d["loading"]["temperature"] = 240.0  # 1 - 0.05 (263.15 - 240) < 0
    with pytest.raises(
        CaseError,
        match=r"strength_temperature_coefficient = -0.05: expected a coefficient that "
        r"keeps the strengths positive at \[loading\] temperature = 240.0 K",
    ):
        case_from_dict(d, source="c.toml")
    d["bond_material"]["strength_temperature_coefficient"] = 0.0
    d["loading"]["temperature"] = 290.0  # above the melting point: no ice bond at all
    with pytest.raises(CaseError, match=r"temperature = 290.0: expected a temperature of ice, <= 273.15 K"):
        case_from_dict(d, source="c.toml")
