"""Material card: round trips, extra tables carried along, one-line errors naming key and value."""

import json

import pytest

from icebond.macro.card import CardError, MaterialCard, load_card

CARD = """law = "prony-norton"
[elastic]
youngs_modulus = 3.0e8
poisson = 0.3
[prony]
shear_weights = [0.3, 0.2]
times = [0.05, 2.0]
[norton]
A = 1.0e-20
n = 3.0
[strength]
sigma_0 = 5.0e6
rate_0 = 1.0e-3
k = 0.1
[provenance]
micro_case = "agglomerate-default"
seed = 7
[fit]
rms_error = 0.031
"""


def test_load_round_trip_toml_and_json(tmp_path):
    (tmp_path / "c.toml").write_text(CARD)
    card = load_card(tmp_path / "c.toml")
    assert card.law == "prony-norton"
    assert card.prony.shear_infinity == pytest.approx(0.5)
    assert card.elastic.shear_modulus == pytest.approx(3e8 / 2.6)
    assert card.extra["provenance"]["seed"] == 7
    assert card.strength.strength(1e-3) == pytest.approx(5e6)
    assert card.strength.strength(1e-5) == pytest.approx(5e6 * 0.01**0.1)
    for name, writer in (("a.toml", card.write_toml), ("a.json", card.write_json)):
        writer(tmp_path / name)
        again = load_card(tmp_path / name)
        assert again == card
        assert again.extra == card.extra
    assert json.loads((tmp_path / "a.json").read_text())["fit"]["rms_error"] == 0.031
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]  # no temp files left


def test_python_construction_matches_dict():
    from icebond.macro.card import ElasticParams, NortonParams

    card = MaterialCard("norton", ElasticParams(1e8, 0.25), tables={"norton": NortonParams(2e-18, 2.0)})
    assert MaterialCard.from_dict(card.to_dict()) == card


def test_hardening_and_exponent_below_one_round_trip(tmp_path):
    """n < 1 with strain hardening (what the micro fits need) loads, survives TOML and JSON, and
    reaches the laws."""
    from icebond.macro.laws import law_from_card

    text = CARD.replace("n = 3.0", "n = 0.4\nhardening = 0.5")
    (tmp_path / "h.toml").write_text(text)
    card = load_card(tmp_path / "h.toml")
    assert (card.norton.n, card.norton.hardening) == (0.4, 0.5)
    for name, writer in (("a.toml", card.write_toml), ("a.json", card.write_json)):
        writer(tmp_path / name)
        assert load_card(tmp_path / name) == card
    assert card.to_dict()["norton"] == {"A": 1.0e-20, "n": 0.4, "hardening": 0.5}
    assert law_from_card(card).hardening == 0.5


def test_card_without_hardening_round_trips_unchanged(tmp_path):
    """An old card (no hardening key) means α = 0 and is written back without the key."""
    import tomllib

    (tmp_path / "c.toml").write_text(CARD)
    card = load_card(tmp_path / "c.toml")
    assert card.norton.hardening == 0.0
    assert card.to_dict() == tomllib.loads(CARD)
    card.write_toml(tmp_path / "again.toml")
    assert "hardening" not in (tmp_path / "again.toml").read_text()


def _variant(**changes):
    import tomllib

    data = tomllib.loads(CARD)
    for dotted, value in changes.items():
        keys = dotted.split("__")
        d = data
        for k in keys[:-1]:
            d = d[k]
        if value is None:
            del d[keys[-1]]
        else:
            d[keys[-1]] = value
    return data


@pytest.mark.parametrize(
    "changes, fragment",
    [
        ({"law": "kelvin"}, "law = 'kelvin': expected one of elastic, prony, norton, prony-norton"),
        ({"elastic__youngs_modulus": -1.0}, "elastic.youngs_modulus = -1.0: expected a finite number > 0"),
        ({"elastic__poisson": 0.5}, "elastic.poisson = 0.5: expected a Poisson ratio"),
        ({"elastic__poisson": None}, "key elastic.poisson is missing"),
        ({"elastic__youngs": 1.0}, "unknown key elastic.youngs = 1.0"),
        ({"prony__shear_weights": [0.7, 0.5]}, "prony.shear_weights = [0.7, 0.5]: expected weights with sum <= 1"),
        ({"prony__times": [0.05]}, "prony.shear_weights has 2 entries but prony.times has 1"),
        ({"prony__times": [0.05, -2.0]}, "prony.times[1] = -2.0: expected a finite number > 0"),
        ({"prony__bulk_weights": [0.1]}, "prony.bulk_times is missing"),
        ({"prony__shear_weights": "0.3"}, "prony.shear_weights = '0.3': expected a non-empty list of numbers"),
        ({"norton__n": 0.0}, "norton.n = 0.0: expected a finite stress exponent n > 0"),
        ({"norton__n": -0.4}, "norton.n = -0.4: expected a finite stress exponent n > 0"),
        ({"norton__n": float("nan")}, "norton.n = nan: expected a finite stress exponent n > 0"),
        ({"norton__hardening": -0.1}, "norton.hardening = -0.1: expected a finite number >= 0"),
        ({"norton__hardening": float("inf")}, "norton.hardening = inf: expected a finite number >= 0"),
        ({"norton__hardening": "0.4"}, "norton.hardening = '0.4': expected a number"),
        ({"norton__alpha": 0.4}, "unknown key norton.alpha = 0.4; expected A, n, hardening"),
        ({"norton__A": "1e-20"}, "norton.A = '1e-20': expected a number"),
        ({"norton": None}, "table [norton] is missing; law = 'prony-norton' needs it"),
        ({"law": "elastic"}, "table [prony] is given but law = 'elastic' does not use it"),
        ({"strength__k": None}, "key strength.k is missing"),
        ({"units": "SI"}, "top-level key 'units' = 'SI': expected only 'law' and tables"),
    ],
)
def test_bad_cards_give_one_clear_line(tmp_path, changes, fragment):
    with pytest.raises(CardError) as err:
        MaterialCard.from_dict(_variant(**changes), source="c.toml")
    msg = str(err.value)
    assert fragment in msg, msg
    assert "\n" not in msg and msg.startswith("c.toml: ")


def test_unreadable_and_malformed_files(tmp_path):
    with pytest.raises(CardError, match="cannot read the card"):
        load_card(tmp_path / "missing.toml")
    (tmp_path / "bad.toml").write_text("law = \n")
    with pytest.raises(CardError, match="not valid TOML"):
        load_card(tmp_path / "bad.toml")
