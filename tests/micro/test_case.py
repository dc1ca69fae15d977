"""Case files: paper cases round-trip through TOML; every kind of bad input is one clear line."""

import pytest
import tomllib

from icebond.micro.case import CaseError, case_from_dict, case_to_toml, load_case
from icebond.micro.paper.presets import paper_case


def base_dict():
    return tomllib.loads(case_to_toml(paper_case("glass", "low", 75, scale=0.6)))


def test_paper_case_values_and_round_trip(tmp_path):
    c = paper_case("alpha_alumina", "low", 75)
    assert c.bond_material.creep_A == 0.3 and c.bond_material.creep_m == 0.16
    assert c.bond_material.normal_strength == 20e6 == c.bond_material.shear_strength
    assert c.bond_material.diameter == 0.75e-3 and c.bonding.lgen_max == 0.01e-3
    assert c.loading.punch_velocity == 4e-3
    assert c.particle_material.density == 3960.0 and c.packing.porosity == 0.44
    p = tmp_path / "c.toml"
    p.write_text(case_to_toml(c))
    c2 = load_case(p)
    assert c2.to_dict() == c.to_dict()
    assert paper_case("sand", "high", 100, scale=0.25).packing.specimen_height == pytest.approx(4e-3)


@pytest.mark.parametrize(
    "table,key,value,needle",
    [
        ("packing", "porosity", 1.2, "[packing] porosity = 1.2: expected a number in (0, 1)"),
        ("packing", "porosity", 0.0, "[packing] porosity = 0.0"),
        ("packing", "specimen_diameter", -0.01, "[packing] specimen_diameter = -0.01: expected a positive number"),
        ("packing", "seed", 1.5, "[packing] seed = 1.5: expected an integer"),
        ("bond_material", "youngs_modulus", "3e8", "[bond_material] youngs_modulus = '3e8': expected a number"),
        ("bond_material", "creep_A", -1.0, "[bond_material] creep_A = -1.0"),
        ("bond_material", "breakage", ["normal", "bending"], "[bond_material] breakage"),
        ("bonding", "lgen_min", 1.0, "[bonding] lgen_min = 1.0: expected at most lgen_max"),
        ("loading", "punch_velocity", 0.0, "[loading] punch_velocity = 0.0: expected a positive number"),
        ("loading", "gravity", [0, 0], "[loading] gravity"),
        ("particle_material", "restitution", 0.0, "[particle_material] restitution = 0.0"),
        ("particle_material", "poisson", 0.5, "[particle_material] poisson = 0.5"),
        ("bonding", "contact_between_bonded", 1, "[bonding] contact_between_bonded = 1: expected true or false"),
        ("loading", "temperature", -5.0, "[loading] temperature = -5.0: expected an absolute temperature > 0 in K"),
        ("loading", "temperature", "263", "[loading] temperature = '263': expected a number"),
        ("bond_material", "activation_energy", [1e4, 2e4, 3e4], "[bond_material] activation_energy = [10000.0, "),
        ("bond_material", "activation_energy", -1.0, "expected an activation energy >= 0 in J/mol"),
        (
            "bond_material",
            "reference_temperature",
            0.0,
            "[bond_material] reference_temperature = 0.0: expected a positive",
        ),
    ],
)
def test_bad_values_name_key_value_and_expectation(table, key, value, needle):
    d = base_dict()
    d[table][key] = value
    with pytest.raises(CaseError) as ei:
        case_from_dict(d, source="c.toml")
    msg = str(ei.value)
    assert needle in msg and "\n" not in msg


def test_unknown_and_missing_keys():
    d = base_dict()
    d["packing"]["porosty"] = 0.4
    with pytest.raises(CaseError, match=r"unknown key 'porosty' \(did you mean 'porosity'\?\)"):
        case_from_dict(d, source="c.toml")
    d = base_dict()
    del d["bond_material"]["creep_m"]
    with pytest.raises(CaseError, match=r"\[bond_material\] creep_m is missing"):
        case_from_dict(d, source="c.toml")
    d = base_dict()
    d["loadng"] = d.pop("loading")
    with pytest.raises(CaseError, match=r"unknown table \[loadng\] \(did you mean \[loading\]\?\)"):
        case_from_dict(d, source="c.toml")
    d = base_dict()
    del d["loading"]["end_strain"]
    with pytest.raises(CaseError, match="end_strain and/or end_time"):
        case_from_dict(d, source="c.toml")


def test_missing_files_and_bad_toml(tmp_path):
    d = base_dict()
    d["packing"]["file"] = "nope.csv"
    with pytest.raises(CaseError, match=r"\[packing\] file = 'nope.csv': expected an existing file"):
        case_from_dict(d, source="c.toml", base_dir=str(tmp_path))
    p = tmp_path / "bad.toml"
    p.write_text("[packing\nx=1")
    with pytest.raises(CaseError, match="not valid TOML"):
        load_case(p)
    with pytest.raises(CaseError, match="no such case file"):
        load_case(tmp_path / "absent.toml")


def test_paper_case_rejects_unknown_configuration():
    with pytest.raises(CaseError, match="material 'ice': expected one of"):
        paper_case("ice")
    with pytest.raises(CaseError, match="scale 2.0"):
        paper_case(scale=2.0)
    # too small to hold a random packing: refused up front, with the smallest scale that works
    with pytest.raises(
        CaseError,
        match=r"scale 0.3: the glass specimen would be 3 mm across, fewer than 3 "
        r"particles of 1.7 mm; expected a scale >= 0.51",
    ):
        paper_case("glass", scale=0.3)
    assert paper_case("sand", scale=0.3).packing.specimen_diameter == pytest.approx(3e-3)
