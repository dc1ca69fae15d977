"""A card law from one file outside the package (tests/toy_card_law.py: a Maxwell solid) is read from a
card, integrated along both uniaxial paths, fitted by the icebond command (found through an
``icebond.card_laws`` entry point), reported, and run in the FE shaft; and the generic 1D driver of
point laws agrees with every built-in law's own kernel."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import toy_card_law  # noqa: F401  (registers the law "maxwell", its table and its fit)

from icebond.coupling.synthetic import write_synthetic_experiments
from icebond.macro.card import CardError, MaterialCard, load_card
from icebond.macro.laws import registry
from icebond.macro.shaft import ShaftModel, run_shaft
from icebond.macro.temperature import scale_rates
from icebond.macro.uniaxial import control_history, integrate_path, integrate_point_law, uniaxial_response

TESTS = Path(__file__).resolve().parents[1]
E, NU, ETA = 1.0e8, 0.3, 1.0e7
TOY = {
    "law": "maxwell",
    "elastic": {"youngs_modulus": E, "poisson": NU},
    "maxwell": {"viscosity": ETA},
    "strength": {"sigma_0": 1.0e6, "rate_0": 0.1, "k": 0.3},
}


def test_a_plugin_card_loads_round_trips_and_refuses_bad_tables():
    card = MaterialCard.from_dict(TOY)
    assert card.maxwell.viscosity == ETA and card.prony is None
    assert MaterialCard.from_dict(card.to_dict()) == card
    assert list(card.to_dict()) == ["law", "elastic", "maxwell", "strength"]
    bad = [
        ({**TOY, "maxwell": {"viscosity": -1.0}}, "maxwell.viscosity = -1.0: expected a finite number > 0"),
        ({**TOY, "maxwell": {"viscosity": "1e7"}}, "maxwell.viscosity = '1e7': expected a number"),
        ({**TOY, "maxwell": {"viscocity": 1e7}}, "unknown key maxwell.viscocity"),
        ({k: v for k, v in TOY.items() if k != "maxwell"}, "table [maxwell] is missing; law = 'maxwell' needs it"),
        (
            {
                "law": "prony",
                "elastic": TOY["elastic"],
                "prony": {"shear_weights": [0.5], "times": [1.0]},
                "maxwell": {"viscosity": ETA},
            },
            "table [maxwell] is given but law = 'prony' does not use it",
        ),
        (
            {**TOY, "law": "maxwel"},
            "law = 'maxwel': expected one of elastic, prony, norton, prony-norton, norton-branches, maxwell",
        ),
    ]
    for data, msg in bad:
        with pytest.raises(CardError, match=msg.replace("[", r"\[").replace("]", r"\]")):
            MaterialCard.from_dict(data, source="toy.toml")
    # a name is registered once
    with pytest.raises(ValueError, match="already registered"):
        registry.register_card_law(registry.CardLaw("maxwell", ("maxwell",), toy_card_law.Maxwell.from_card))


def test_the_plugin_creeps_as_its_closed_form_and_its_rates_scale():
    card = MaterialCard.from_dict(TOY)
    t = np.linspace(0.0, 2.0, 41)
    sigma = 5.0e5
    r = uniaxial_response(card, t, stress=np.full(t.size, sigma))
    # backward Euler is exact for a linear dashpot at constant stress: ε = σ/E + σ t / (3η) to round-off
    np.testing.assert_allclose(r.strain, sigma / E + sigma * t / (3.0 * ETA), rtol=1e-13, atol=0)
    np.testing.assert_allclose(r.lateral_strain, -NU * sigma / E - 0.5 * sigma * t / (3.0 * ETA), rtol=1e-13)
    # in reduced time ξ = a t the viscosity is η / a: the card creeps a times faster
    fast = scale_rates(card, 4.0)
    assert fast.maxwell.viscosity == ETA / 4.0 and fast.strength.rate_0 == 0.4
    r4 = uniaxial_response(fast, t / 4.0, stress=np.full(t.size, sigma))
    np.testing.assert_allclose(r4.strain, r.strain, rtol=1e-13)


CARDS = {
    "prony-norton": {
        "law": "prony-norton",
        "elastic": {"youngs_modulus": 3.0e8, "poisson": 0.3},
        "prony": {
            "shear_weights": [0.25, 0.15],
            "times": [4e-4, 7e-3],
            "bulk_weights": [0.25, 0.15],
            "bulk_times": [4e-4, 7e-3],
        },
        "norton": {"A": 5e-22, "n": 3.0, "hardening": 0.3},
    },
    "norton-branches": {
        "law": "norton-branches",
        "elastic": {"youngs_modulus": 1.4e8, "poisson": 0.1},
        "branches": {"weights": [0.5, 0.3], "rates": [10.0, 0.3], "n": [0.4, 1.2], "hardening": 0.4},
    },
    "maxwell": {**TOY, "maxwell": {"viscosity": 1.0e5}},
}


@pytest.mark.parametrize("law", sorted(CARDS))
@pytest.mark.parametrize("stress_control", [False, True])
@pytest.mark.parametrize("confined", [False, True])
def test_the_point_law_driven_along_a_path_matches_each_laws_own_kernel(law, stress_control, confined):
    """integrate_point_law (a law without a kernel) against the numba kernels and the toy's recursion: the
    same backward-Euler steps, so they agree to the Newton tolerances (1e-12 of E ε here)."""
    card = MaterialCard.from_dict(CARDS[law])
    t = np.linspace(0.0, 0.05, 51)
    ctrl = np.full(t.size, 1.0e6) if stress_control else np.minimum(0.2 * t, 5e-3)
    tt, cc, n = control_history("test", t, None if stress_control else ctrl, ctrl if stress_control else None, 4)
    own, driven = (
        integrate_path(card, tt, cc, stress_control, confined, n),
        integrate_point_law(card, tt, cc, stress_control, confined, n),
    )
    strain = np.max(np.abs(own[[0, 2, 4]]))
    stress = card.elastic.youngs_modulus * strain
    np.testing.assert_allclose(driven[[0, 2, 4]], own[[0, 2, 4]], rtol=0, atol=1e-11 * strain)
    np.testing.assert_allclose(driven[[1, 3]], own[[1, 3]], rtol=0, atol=1e-11 * stress)


def test_each_tables_rates_are_what_its_scale_rates_scales():
    """CardTable.rates names exactly the numbers scale_rates changes (the time scale and the temperature
    shift act on them), for every table of the cards above, the plug-in's included."""
    from dataclasses import fields

    from icebond.macro.laws import TABLES

    seen = set()
    for data in CARDS.values():
        for name, params in MaterialCard.from_dict(data).tables.items():
            table = TABLES[name]
            scaled = table.scale_rates(params, 4.0)
            changed = {f.name for f in fields(params) if getattr(scaled, f.name) != getattr(params, f.name)}
            assert changed == set(table.rates), name
            seen.add(name)
    assert seen == {"prony", "norton", "branches", "maxwell"}


def _plugin_env(tmp_path: Path) -> dict:
    """PYTHONPATH with tests/ and a distribution whose ``icebond.card_laws`` entry point names the toy
    law's module, as pip would install a plug-in."""
    info = tmp_path / "plugins" / "toy_card_law_plugin-1.0.dist-info"
    info.mkdir(parents=True)
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: toy-card-law-plugin\nVersion: 1.0\n")
    (info / "entry_points.txt").write_text(f"[{registry.ENTRY_POINT_GROUP}]\nmaxwell = toy_card_law\n")
    return dict(os.environ, PYTHONPATH=os.pathsep.join([str(tmp_path / "plugins"), str(TESTS)]))


def test_the_plugin_is_fitted_reported_and_run_by_the_icebond_command(tmp_path):
    true = MaterialCard.from_dict(TOY)
    exp = tmp_path / "exp"
    write_synthetic_experiments(
        exp,
        true,
        [0],
        [0.1, 1.0],
        [3e5, 6e5],
        [0.004],
        points=60,
        confined=[1.0],
        creep_duration_s=2.0,
        relax_duration_s=2.0,
    )
    icebond = Path(sys.executable).parent / "icebond"
    env = _plugin_env(tmp_path)
    out = tmp_path / "fit" / "card.toml"
    r = subprocess.run(
        [str(icebond), "coupling", "fit", str(exp), "--out", str(out), "--law", "maxwell"],
        env=env,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert r.returncode == 0, r.stderr[-3000:]
    card = load_card(out)
    assert card.law == "maxwell"
    # the synthetic curves are the law's own (Richardson-extrapolated over sub-steps), the fit predicts with
    # 8 backward-Euler sub-steps per sample: what is left is that step error, well under 1 %
    assert abs(card.elastic.youngs_modulus / E - 1) < 1e-2
    assert abs(card.maxwell.viscosity / ETA - 1) < 1e-2
    assert abs(card.elastic.poisson / NU - 1) < 1e-2
    report = out.parent / "card_report"
    assert "maxwell viscosity / (Pa s)" in (report / "report.txt").read_text()
    assert (report / "spectrum.png").stat().st_size > 1000
    assert json.loads((report / "report.json").read_text())["card"]["maxwell"] == card.to_dict()["maxwell"]
    # an unknown law is one line, exit 2, naming the choices
    r = subprocess.run(
        [str(icebond), "coupling", "fit", str(exp), "--out", str(tmp_path / "x.toml"), "--law", "kelvin"],
        env=env,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert r.returncode == 2 and "maxwell" in r.stderr and "Traceback" not in r.stderr


def test_the_plugin_in_the_fe_shaft_is_the_norton_law_it_equals():
    """The Maxwell law is Norton's with n = 1, A = 1/(3η): the FE shaft (the toy's point law) gives the
    built-in norton law's convergence, and the design check uses its exact dashpot (registry ``norton``)."""
    toy = MaterialCard.from_dict({k: v for k, v in TOY.items() if k != "strength"})
    norton = MaterialCard.from_dict(
        {"law": "norton", "elastic": TOY["elastic"], "norton": {"A": 1.0 / (3.0 * ETA), "n": 1.0}}
    )
    model = ShaftModel(
        inner_radius=3.0,
        outer_radius=5.0,
        pressure=2e5,
        duration=3.0,
        allowable_convergence=0.2,
        order=1,
        radial_elements=4,
        angular_elements=4,
        vtk_frames=2,
    )
    a, b = run_shaft(toy, model, allow_extrapolation=True), run_shaft(norton, model, allow_extrapolation=True)
    assert a.steps == b.steps and a.convergence[-1] > 2 * a.convergence[0] > 0
    np.testing.assert_allclose(a.convergence, b.convergence, rtol=1e-9)
    for key in ("estimate_convergence_m", "deformation_criterion_thickness_m", "steady_convergence_rate_m_per_s"):
        assert a.design[key] is not None and a.design[key] == pytest.approx(b.design[key], rel=1e-12), key
    assert "equivalent_creep_law" not in a.design
