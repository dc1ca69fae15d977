"""The malformed-input corpus: every bad file a user can hand icebond (case, batch, material card, macro
model) and bad command-line values stop the command with exit 2 and one line on stderr that names the
file or option, the key and what was expected; no traceback, and no output folder left half-written.
(The pipeline's config files have their own corpus in tests/chain/test_pipeline.py.)

Each entry runs the real command-line entry (`icebond ...` in-process) on a file written here.
"""

from __future__ import annotations

import pytest
from cards import NORTON_CARD  # tests/cards.py

from icebond.coupling.cli import main as icebond

GOOD_CASE = """name = "tiny"
[particle_material]
youngs_modulus = 8.0e8
poisson = 0.36
density = 960.0
sliding_friction = 0.45
rolling_friction = 0.05
restitution = 0.1
[wall_material]
youngs_modulus = 2.1e11
poisson = 0.3
sliding_friction = 0.45
rolling_friction = 0.05
restitution = 0.1
[bond_material]
youngs_modulus = 3.5e8
poisson = 0.31
diameter = 0.001
creep_A = 0.1
creep_m = 0.1
normal_strength = 3.5e6
shear_strength = 3.5e6
[packing]
specimen_diameter = 0.008
specimen_height = 0.01
particle_diameter = 0.0018
porosity = 0.5
[bonding]
lgen_max = 0.0007
[loading]
punch_velocity = 0.032
end_strain = 0.001
[output]
vtk_frames = 0
"""


def case_with(old: str, new: str) -> str:
    assert old in GOOD_CASE, old
    return GOOD_CASE.replace(old, new)


# (id, text of the case file, fragments the one error line must contain)
CASES = [
    ("not_toml", 'name = "x"\n[packing\n', ["not valid TOML"]),
    ("unknown_table", GOOD_CASE + "[colour]\nred = 1\n", ["colour"]),
    ("unknown_key", case_with("porosity = 0.5", "porosity = 0.5\nporosoty = 0.4"), ["porosoty"]),
    ("string_for_number", case_with("density = 960.0", 'density = "heavy"'), ["density", "heavy"]),
    ("negative_density", case_with("density = 960.0", "density = -960.0"), ["density", "-960"]),
    ("poisson_too_large", case_with("poisson = 0.36", "poisson = 0.7"), ["poisson", "0.7"]),
    ("restitution_zero", case_with("restitution = 0.1\n[wall", "restitution = 0.0\n[wall"), ["restitution"]),
    ("nan_modulus", case_with("youngs_modulus = 3.5e8", "youngs_modulus = nan"), ["youngs_modulus", "nan"]),
    ("porosity_one", case_with("porosity = 0.5", "porosity = 1.0"), ["porosity", "1.0"]),
    ("zero_diameter", case_with("particle_diameter = 0.0018", "particle_diameter = 0.0"), ["particle_diameter"]),
    ("bad_shape", case_with("porosity = 0.5", 'porosity = 0.5\nshape = "sphere"'), ["shape", "sphere"]),
    ("bad_bond_law", case_with("creep_m = 0.1", 'creep_m = 0.1\nlaw = "glue"'), ["law", "glue"]),
    ("elastic_with_creep", case_with("creep_m = 0.1", 'creep_m = 0.1\nlaw = "elastic"'), ["creep_A"]),
    (
        "bad_creep_unit",
        case_with("creep_m = 0.1", 'creep_m = 0.1\ncreep_stress_unit = "kPa"'),
        ["creep_stress_unit", "kPa"],
    ),
    ("bad_breakage", case_with("creep_m = 0.1", 'creep_m = 0.1\nbreakage = ["melting"]'), ["breakage", "melting"]),
    ("negative_speed", case_with("punch_velocity = 0.032", "punch_velocity = -0.032"), ["punch_velocity"]),
    ("end_strain_above_one", case_with("end_strain = 0.001", "end_strain = 1.5"), ["end_strain", "1.5"]),
    ("bad_control", case_with("end_strain = 0.001", 'end_strain = 0.001\ncontrol = "force"'), ["control", "force"]),
    (
        "bad_time_step_control",
        case_with("end_strain = 0.001", 'end_strain = 0.001\ntime_step_control = "auto"'),
        ["time_step_control", "auto"],
    ),
    (
        "density_scaling_below_one",
        case_with("end_strain = 0.001", "end_strain = 0.001\ndensity_scaling = 0.5"),
        ["density_scaling", "0.5"],
    ),
    (
        "time_step_too_large",
        case_with("end_strain = 0.001", "end_strain = 0.001\ntime_step = 1.0"),
        ["time_step", "proposed stable step"],
    ),
    ("gravity_not_a_vector", case_with("end_strain = 0.001", "end_strain = 0.001\ngravity = 9.81"), ["gravity"]),
    ("negative_frames", case_with("vtk_frames = 0", "vtk_frames = -3"), ["vtk_frames", "-3"]),
    ("missing_packing_file", case_with("porosity = 0.5", 'porosity = 0.5\nfile = "nope.csv"'), ["nope.csv"]),
    (
        "ice_above_melting",
        case_with("end_strain = 0.001", "end_strain = 0.001\ntemperature = 400.0"),
        ["temperature", "400.0", "273.15"],
    ),
    (
        "reference_above_melting",
        case_with("creep_m = 0.1", "creep_m = 0.1\nreference_temperature = 280.0"),
        ["reference_temperature", "280.0"],
    ),
    (
        "hold_beyond_end_strain",
        case_with("end_strain = 0.001", "end_strain = 0.001\nhold_strain = 0.002\nend_time = 0.01"),
        ["end_strain", "hold_strain"],
    ),
    ("run_too_short", case_with("end_strain = 0.001", "end_strain = 1e-12"), ["end_strain", "too short"]),
    ("punch_through_the_specimen", case_with("end_strain = 0.001", "end_time = 3600.0"), ["end_time", "through"]),
    ("absurd_frames", case_with("vtk_frames = 0", "vtk_frames = 100000"), ["ParaView frames", "--yes"]),
    (
        "missing_table",
        GOOD_CASE.replace("[bonding]\nlgen_max = 0.0007\n", "")
        .replace("[bond_material]", "[bond_material]")
        .replace("[loading]", "[loading]")
        .split("[output]")[0]
        .replace("[packing]", "[packing_]"),
        ["packing"],
    ),
]


RAW_CASES = [
    ("utf16_case", GOOD_CASE.encode("utf-16"), ["not UTF-8", "UTF-16"]),
    ("binary_case", bytes(range(256)) * 4, ["not UTF-8", "binary"]),
    ("nul_bytes_case", GOOD_CASE.encode() + b"\x00\x00", ["NUL bytes"]),
]


@pytest.mark.parametrize("name, text, fragments", CASES + RAW_CASES, ids=[c[0] for c in CASES + RAW_CASES])
def test_bad_case_file(tmp_path, capsys, name, text, fragments):
    f = tmp_path / "case.toml"
    f.write_bytes(text) if isinstance(text, bytes) else f.write_text(text)
    out = tmp_path / "out"
    rc = icebond(["micro", "run", str(f), "--out", str(out), "--no-progress"])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2, err
    assert len(err) == 1 and err[0].startswith("icebond micro run: error:") and "Traceback" not in err[0], err
    for frag in fragments:
        assert frag in err[0], err[0]
    assert not out.exists() or not any(out.iterdir())  # nothing half-written


BATCHES = [
    ("batch_not_toml", "[[cases]\n", ["not valid TOML"]),
    ("batch_empty", "", ["no cases"]),
    ("batch_unknown_table", "[sweeps]\nmaterial = 'glass'\n", ["sweeps"]),
    ("batch_bad_material", "[sweep]\nmaterial = 'steel'\n", ["material", "steel"]),
    ("batch_bad_rate", "[sweep]\nmaterial = 'glass'\nrate = 'fast'\n", ["rate", "fast"]),
    ("batch_missing_case_file", "[[cases]]\nname = 'a'\nfile = 'missing.toml'\n", ["missing.toml"]),
    (
        "batch_duplicate_names",
        "[[cases]]\nname = 'a'\nfile = 'c.toml'\n[[cases]]\nname = 'a'\nfile = 'c.toml'\n",
        ["a"],
    ),
    ("batch_bad_name", "[[cases]]\nname = '../up'\nfile = 'c.toml'\n", ["../up"]),
    ("batch_ranks_per_case", "[batch]\nranks_per_case = 0\n[sweep]\nmaterial = 'glass'\n", ["ranks_per_case"]),
]


@pytest.mark.parametrize("name, text, fragments", BATCHES, ids=[b[0] for b in BATCHES])
def test_bad_batch_file(tmp_path, capsys, name, text, fragments):
    (tmp_path / "c.toml").write_text(GOOD_CASE)
    f = tmp_path / "batch.toml"
    f.write_text(text)
    out = tmp_path / "out"
    rc = icebond(["micro", "batch", str(f), "--out", str(out)])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2, err
    assert len(err) == 1 and err[0].startswith("icebond micro batch: error:"), err
    for frag in fragments:
        assert frag in err[0], err[0]
    assert not out.exists() or not [p for p in out.rglob("*") if p.is_file()]


GOOD_CARD = NORTON_CARD
CARDS = [
    ("card_not_toml", "law = \n", ["card.toml"]),
    ("card_bad_law", GOOD_CARD.replace('law = "norton"', 'law = "plastic"'), ["law", "plastic"]),
    (
        "card_negative_modulus",
        GOOD_CARD.replace("youngs_modulus = 3.0e8", "youngs_modulus = -3.0e8"),
        ["youngs_modulus"],
    ),
    ("card_poisson", GOOD_CARD.replace("poisson = 0.3", "poisson = 0.5"), ["poisson"]),
    ("card_missing_norton", GOOD_CARD.split("[norton]")[0], ["norton"]),
    ("card_unknown_key", GOOD_CARD.replace("n = 3.0", "n = 3.0\nm = 2.0"), ["m"]),
    (
        "card_modulus_1e30",
        GOOD_CARD.replace("youngs_modulus = 3.0e8", "youngs_modulus = 1e30"),
        ["youngs_modulus", "1e+30", "1e+13"],
    ),
    ("card_binary", "\x00\x01", ["NUL"]),
]


@pytest.mark.parametrize("name, text, fragments", CARDS, ids=[c[0] for c in CARDS])
def test_bad_card(tmp_path, capsys, name, text, fragments):
    card = tmp_path / "card.toml"
    card.write_text(text)
    out = tmp_path / "out"
    rc = icebond(
        [
            "macro",
            "shaft",
            "--card",
            str(card),
            "--inner-radius",
            "1",
            "--outer-radius",
            "2",
            "--pressure",
            "1e6",
            "--duration",
            "10",
            "--out",
            str(out),
        ]
    )
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and "error" in err[0], err
    for frag in fragments:
        assert frag in err[0], err[0]
    assert not out.exists()


OPTIONS = [
    ("out_is_a_file", ["micro", "run", "--out", "{file}"], ["--out", "existing file"]),
    (
        "shaft_outer_inside_inner",
        [
            "macro",
            "shaft",
            "--card",
            "{card}",
            "--inner-radius",
            "2",
            "--outer-radius",
            "1",
            "--pressure",
            "1e6",
            "--duration",
            "10",
            "--out",
            "{tmp}/s",
        ],
        ["outer_radius"],
    ),
    (
        "shaft_negative_duration",
        [
            "macro",
            "shaft",
            "--card",
            "{card}",
            "--inner-radius",
            "1",
            "--outer-radius",
            "2",
            "--pressure",
            "1e6",
            "--duration",
            "-10",
            "--out",
            "{tmp}/s",
        ],
        ["duration"],
    ),
    ("unknown_level", ["mezzo", "run"], ["unknown level", "mezzo"]),
    (
        "experiments_zero_seeds",
        ["coupling", "experiments", "--quick", "--out", "{tmp}/o", "--seeds", "0"],
        ["--seeds", "integer >= 1"],
    ),
    (
        "shaft_duration_1e-300",
        [
            "macro",
            "shaft",
            "--card",
            "{card}",
            "--inner-radius",
            "1",
            "--outer-radius",
            "2",
            "--pressure",
            "1e6",
            "--duration",
            "1e-300",
            "--out",
            "{tmp}/s",
        ],
        ["duration", "1e-06"],
    ),
    (
        "shaft_negative_allowable",
        [
            "macro",
            "shaft",
            "--card",
            "{card}",
            "--inner-radius",
            "1",
            "--outer-radius",
            "2",
            "--pressure",
            "1e6",
            "--duration",
            "10",
            "--allowable-convergence",
            "-0.03",
            "--out",
            "{tmp}/s",
        ],
        ["allowable_convergence", "-0.03"],
    ),
    (
        "shaft_negative_design_rate",
        [
            "macro",
            "shaft",
            "--card",
            "{card}",
            "--inner-radius",
            "1",
            "--outer-radius",
            "2",
            "--pressure",
            "1e6",
            "--duration",
            "10",
            "--design-rate",
            "-1",
            "--out",
            "{tmp}/s",
        ],
        ["design_rate", "-1"],
    ),
    ("case_temperature_above_melting", ["micro", "case", "--temperature", "373.15"], ["temperature", "373.15"]),
    (
        "silo_friction_in_degrees",
        ["macro", "run", "{silo}", "--card", "{card}", "--out", "{tmp}/silo"],
        ["wall_friction", "35", "degrees"],
    ),
    (
        "shaft_thawed_wall",
        [
            "macro",
            "shaft",
            "--card",
            "{card}",
            "--inner-radius",
            "1",
            "--outer-radius",
            "2",
            "--pressure",
            "1e6",
            "--duration",
            "10",
            "--temperature-inner",
            "250",
            "--temperature-outer",
            "290",
            "--out",
            "{tmp}/s",
        ],
        ["temperature_outer", "290", "thawed"],
    ),
    (
        "shaft_zero_elements",
        [
            "macro",
            "shaft",
            "--card",
            "{card}",
            "--inner-radius",
            "1",
            "--outer-radius",
            "2",
            "--pressure",
            "1e6",
            "--duration",
            "10",
            "--radial-elements",
            "0",
            "--out",
            "{tmp}/s",
        ],
        ["radial_elements"],
    ),
    ("case_scale_above_one", ["micro", "case", "--scale", "2"], ["scale", "2"]),
    (
        "paper_set_without_value",
        ["micro", "paper", "--out", "{tmp}/p", "--set", "bond_material.creep_A"],
        ["--set", "KEY=VALUE"],
    ),
    ("paper_set_unknown_key", ["micro", "paper", "--out", "{tmp}/p", "--set", "bond_material.creep_B=1"], ["creep_B"]),
    (
        "paper_overrides_missing_file",
        ["micro", "paper", "--out", "{tmp}/p", "--overrides", "{tmp}/nope.toml"],
        ["nope.toml"],
    ),
    ("calibrate_missing_config", ["micro", "calibrate", "{tmp}/none.toml", "--out", "{tmp}/c"], ["none.toml"]),
    ("fit_missing_folder", ["coupling", "fit", "{tmp}/nothing", "--out", "{tmp}/new_card.toml"], ["nothing"]),
    ("fit_out_is_the_index", ["coupling", "fit", "{tmp}", "--out", "{tmp}/file"], ["file"]),
    (
        "experiments_bad_time_scale",
        ["coupling", "experiments", "--quick", "--out", "{tmp}/e", "--time-scale", "-1"],
        ["--time-scale", "-1"],
    ),
    ("pipeline_missing_config", ["pipeline", "{tmp}/none.toml", "--out", "{tmp}/pl"], ["none.toml"]),
]


@pytest.mark.parametrize("name, argv, fragments", OPTIONS, ids=[o[0] for o in OPTIONS])
def test_bad_command_line(tmp_path, capsys, name, argv, fragments):
    (tmp_path / "file").write_text("keep")
    (tmp_path / "card.toml").write_text(GOOD_CARD)
    (tmp_path / "silo.toml").write_text(
        'model = "silo"\n[silo]\nradius = 3.0\nheight = 15.0\ndensity = 1700.0\n'
        "wall_friction = 35.0\nduration = 1000.0\n"
    )
    argv = [
        a.format(file=tmp_path / "file", card=tmp_path / "card.toml", tmp=tmp_path, silo=tmp_path / "silo.toml")
        for a in argv
    ]
    rc = icebond(argv)
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and "Traceback" not in err[0], err
    for frag in fragments:
        assert frag in err[0], err[0]
    assert (tmp_path / "file").read_text() == "keep"
    assert not [p for p in tmp_path.rglob("*") if p.suffix in (".vtu", ".pvd", ".vtp")]  # nothing half-written


def test_the_corpus_is_large_enough():
    """At least 120 malformed or absurd inputs over the corpora of the suite: this file's, the typed card
    tables and the fit's overwrite guard (test_guards.py), the calibration configs (test_calibrate.py),
    the plans' limits (test_plans.py) and the pipeline's configs (test_pipeline.py)."""
    import importlib
    import sys
    from pathlib import Path

    # the corpora's modules by name, also when this file runs alone (tests/micro is then not on the path)
    micro_tests = str(Path(__file__).resolve().parents[1] / "micro")
    if micro_tests not in sys.path:
        sys.path.append(micro_tests)
    test_calibrate = importlib.import_module("test_calibrate")
    import test_guards
    import test_pipeline
    import test_plans

    here = len(CASES) + len(RAW_CASES) + len(BATCHES) + len(CARDS) + len(OPTIONS)
    elsewhere = (
        len(test_guards.BAD_TABLES)
        + 3
        + len(test_calibrate.BAD)
        + len(test_plans.LIMITS)
        + 1
        + len(test_pipeline.BAD)
        + 2
    )
    assert here >= 70 and here + elsewhere >= 120, (here, elsewhere)
