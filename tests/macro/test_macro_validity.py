"""macro/validity.py: a run outside the card's [validity] stops before it starts, in one line, unless
extrapolation is allowed; then the warning reaches validity.json, design.json and the VTK field data,
and stresses or strains that leave the range during the run are reported with their time."""

from __future__ import annotations

import json
import math
import xml.etree.ElementTree as ET

import pytest
from cards import NORTON_CARD  # tests/cards.py

from icebond.macro.card import MaterialCard
from icebond.macro.cli import main
from icebond.macro.shaft import ShaftModel, lame_inner_von_mises, run_shaft
from icebond.macro.validity import ValidityError

CARD = (
    NORTON_CARD
    + """[validity]
time_s = [0.01, 3600.0]
stress_Pa = [0.0, 4.0e6]
strain = [0.0, 0.02]
"""
)
SHAFT = ["shaft", "--inner-radius", "1", "--outer-radius", "2", "--pressure", "1e6", "--radial-elements", "4"]


@pytest.fixture
def card(tmp_path):
    p = tmp_path / "card.toml"
    p.write_text(CARD)
    return p


def test_lame_stress_of_the_request_is_the_closed_form():
    # a = 1, b = 2, p = 1 MPa: sigma_theta(a) = -2 p b^2/(b^2 - a^2) = -8/3 MPa, sigma_z = nu sigma_theta,
    # von Mises of (0, s, nu s) = |s| sqrt(1 - nu + nu^2) = 8/3 * sqrt(0.79) MPa
    c = MaterialCard.from_dict(
        {"law": "norton", "elastic": {"youngs_modulus": 3e8, "poisson": 0.3}, "norton": {"A": 1e-26, "n": 3.0}}
    )
    assert lame_inner_von_mises(c, ShaftModel(1.0, 2.0, 1e6, 1.0)) == pytest.approx(
        8e6 / 3 * math.sqrt(0.79), rel=1e-14
    )


def test_a_duration_beyond_the_fitted_times_is_refused_before_the_run(tmp_path, card, capsys):
    out = tmp_path / "shaft"
    rc = main(SHAFT + ["--card", str(card), "--duration", "8.64e5", "--out", str(out)])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and not out.exists()
    assert (
        "outside the card's validity: duration 8.64e+05 s exceeds the card's time_s range (up to 3600 s, 240 x)"
        in err[0]
        and "--allow-extrapolation" in err[0]
    )


def test_a_pressure_beyond_the_fitted_stresses_is_refused(tmp_path, card, capsys):
    rc = main(
        SHAFT[:5]
        + [
            "--pressure",
            "2e6",
            "--radial-elements",
            "4",
            "--card",
            str(card),
            "--duration",
            "100",
            "--out",
            str(tmp_path / "s"),
        ]
    )
    err = capsys.readouterr().err
    assert rc == 2 and "initial von Mises stress 4.74e+06 Pa exceeds the card's stress_Pa range" in err


def test_allowed_extrapolation_runs_and_every_output_says_so(tmp_path, card, capsys):
    out = tmp_path / "shaft"
    rc = main(SHAFT + ["--card", str(card), "--duration", "8.64e5", "--out", str(out), "--allow-extrapolation"])
    assert rc == 0
    v = json.loads((out / "validity.json").read_text())
    assert v["extrapolation_allowed"] and not v["within_validity"]
    assert v["warnings"][0].startswith("extrapolated: duration 8.64e+05 s exceeds")
    # the wall creeps beyond the fitted strain (2 %) during those ten days: reported with its time
    assert any(
        "equivalent strain reached" in w and "beyond the card's strain range (up to 0.02)" in w for w in v["warnings"]
    )
    assert v["max_equivalent_strain"] > 0.02
    assert json.loads((out / "design.json").read_text())["validity"] == v
    import pyvista as pv

    last = [d.get("file") for d in ET.parse(out / "fields.pvd").getroot().iter("DataSet")][-1]
    meta = json.loads(str(pv.read(out / last).field_data["validity"][0]))
    assert meta["warnings"] == v["warnings"]
    assert "warning: extrapolated: duration" in capsys.readouterr().err


def test_a_request_inside_runs_without_warnings(tmp_path, card):
    res = run_shaft(
        MaterialCard.from_dict(
            {
                "law": "norton",
                "elastic": {"youngs_modulus": 3e8, "poisson": 0.3},
                "norton": {"A": 1e-26, "n": 3.0},
                "validity": {"time_s": [0.01, 3600.0], "stress_Pa": [0.0, 4e6], "strain": [0.0, 0.02]},
            }
        ),
        ShaftModel(1.0, 2.0, 1e6, 100.0, radial_elements=4, angular_elements=4),
    )
    assert res.validity["within_validity"] and res.validity["warnings"] == []
    assert 0 < res.validity["max_equivalent_strain"] < 0.02 and 0 < res.validity["max_von_mises_Pa"] < 4e6


def test_a_card_without_validity_runs_with_one_warning():
    res = run_shaft(
        MaterialCard.from_dict(
            {"law": "norton", "elastic": {"youngs_modulus": 3e8, "poisson": 0.3}, "norton": {"A": 1e-26, "n": 3.0}}
        ),
        ShaftModel(1.0, 2.0, 1e6, 100.0, radial_elements=4, angular_elements=4),
    )
    assert res.validity["warnings"] == ["the card has no [validity] table: the range its law was fitted on is unknown"]


def test_python_api_refuses_alike():
    c = MaterialCard.from_dict(
        {
            "law": "norton",
            "elastic": {"youngs_modulus": 3e8, "poisson": 0.3},
            "norton": {"A": 1e-26, "n": 3.0},
            "validity": {"time_s": [0.01, 10.0]},
        }
    )
    with pytest.raises(ValidityError, match="duration 100 s exceeds the card's time_s range"):
        run_shaft(c, ShaftModel(1.0, 2.0, 1e6, 100.0, radial_elements=4, angular_elements=4))


def test_a_macro_run_shows_its_progress_on_a_terminal_and_stays_quiet_in_a_log(monkeypatch):
    import io
    import sys

    class Terminal(io.StringIO):
        def isatty(self):
            return True

    card = MaterialCard.from_dict(
        {"law": "norton", "elastic": {"youngs_modulus": 3e8, "poisson": 0.3}, "norton": {"A": 1e-26, "n": 3.0}}
    )
    model = ShaftModel(1.0, 2.0, 1e6, 1000.0, radial_elements=4, angular_elements=4)
    for stream, shown in ((Terminal(), True), (io.StringIO(), False)):
        monkeypatch.setattr(sys, "stderr", stream)
        run_shaft(card, model, progress=True)
        assert ("100.0/100 % of the duration" in stream.getvalue()) is shown
