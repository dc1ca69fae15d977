"""`icebond micro paper` (micro/paper/campaign.py): layout, table, restart, seeds, both creep readings, report,
nested batch names and the CLI. Small subsets: polyethylene at the high rate, mostly at scale 0.7
(73 particles, ~1-3 s a run once the kernels are cached)."""

from __future__ import annotations

import csv
import json
import math

import numpy as np
import pytest

from icebond.micro import cli
from icebond.micro.batch import BatchItem, check_names, load_batch, partial_folder, run_items
from icebond.micro.case import CaseError
from icebond.micro.paper import campaign
from icebond.micro.paper.campaign import run_name
from icebond.micro.paper.presets import paper_case

HEADER = (
    "material,rate,saturation,n_particles,n_bonds,youngs_modulus_Pa,breakage_stress_Pa,breakage_strain,"
    "broken_bond_fraction,n_fragments,largest_fragment_fraction,behaviour,steps,wall_seconds"
).split(",")
NUMERIC = [h for h in HEADER if h not in ("material", "rate", "saturation", "behaviour")]
CLASSES = {"brittle", "brittle_after_yield", "ductile_hardening", "softening_dilatant"}
SMALL = dict(materials=["polyethylene"], rates=["high"], scale=0.7)


def read_table(path):
    with open(path, newline="") as fh:
        rows = list(csv.reader(fh))
    return rows[0], [dict(zip(rows[0], r)) for r in rows[1:]]


def summary(folder):
    return json.loads((folder / "summary.json").read_text())


def num(cell):
    return math.nan if cell == "" else float(cell)


@pytest.fixture(scope="module")
def pa(tmp_path_factory):
    """The two saturations, sigma in Pa, to 3 % strain: the 75 % specimen fails, the 100 % one not yet."""
    out = tmp_path_factory.mktemp("paper")
    lines = []
    result = campaign.run_campaign(
        out, saturations=[100, 75], creep_stress_units=("Pa",), end_strain=0.03, progress=lines.append, **SMALL
    )
    return out, result, lines


def test_layout_table_and_report(pa):
    out, result, lines = pa
    assert result["failed"] == [] and result["batch"]["done"] == 2
    for name in ("polyethylene_high_100", "polyethylene_high_75"):
        run = out / name
        for f in ("curve.csv", "summary.json", "lateral.csv", "timestep.csv", "particles.pvd"):
            assert (run / f).is_file(), f
        assert list((run / "vtk").glob("particles_*.vtp"))
        s = summary(run)
        assert s["time_step_control"] == "adaptive" and s["creep_stress_unit"] == "Pa" and s["completed"]
    assert not list(out.glob(".*.partial")) and not (out / "creep_MPa").exists()
    header, rows = read_table(out / "table.csv")
    assert header == HEADER
    assert [(r["material"], r["rate"], r["saturation"]) for r in rows] == [
        ("polyethylene", "high", "100"),
        ("polyethylene", "high", "75"),
    ]
    by_sat = {r["saturation"]: r for r in rows}
    for sat, r in by_sat.items():
        s = summary(out / f"polyethylene_high_{sat}")
        for k in ("n_particles", "n_bonds", "n_fragments", "steps"):
            assert int(r[k]) == s[k], k
        assert float(r["youngs_modulus_Pa"]) == s["youngs_modulus_Pa"]
        assert float(r["broken_bond_fraction"]) == pytest.approx(s["n_broken_bonds"] / s["n_bonds"])
        assert 0.0 <= float(r["broken_bond_fraction"]) <= 1.0
        assert r["behaviour"] in CLASSES
        if s["failed"]:
            assert float(r["breakage_stress_Pa"]) == s["breakage_stress_Pa"] > 0 and s["stopped_after_peak"]
        else:
            assert r["breakage_stress_Pa"] == "" and r["breakage_strain"] == ""
    # Table 5 against Table 3: about half the bonds at 75 %
    assert 0.35 < int(by_sat["75"]["n_bonds"]) / int(by_sat["100"]["n_bonds"]) < 0.65
    assert by_sat["75"]["breakage_stress_Pa"] != ""  # it failed: stopped after the peak
    meta = json.loads((out / "campaign.json").read_text())
    assert list(meta)[:7] == [
        "quick",
        "seeds",
        "creep_stress_unit",
        "command",
        "sand_scale",
        "end_strain",
        "wall_seconds",
    ]
    assert meta["creep_stress_unit"] == "Pa" and meta["seeds"] == 1 and meta["end_strain"] == 0.03
    assert meta["command"].startswith("icebond micro paper --out ") and "--end-strain 0.03" in meta["command"]
    assert meta["cases"]["polyethylene_high_75"] == summary(out / "polyethylene_high_75")
    assert meta["runs"] == ["polyethylene_high_100", "polyethylene_high_75"]
    assert (out / "report.md").is_file() and result["report"] == str(out / "report.md")
    # the diagnostics: each case's creep against loading rate and its plane capacity, from summary.json
    report = (out / "report.md").read_text()
    assert "## Diagnostics" in report
    for sat in ("100", "75"):
        s = summary(out / f"polyethylene_high_{sat}")
        assert s["plane_capacity_Pa"] > 0 and isinstance(s["bonds_relaxed"], bool)
        row = next(
            line
            for line in report.splitlines()
            if line.startswith(f"| polyethylene_high_{sat} |") and "MPa" in line and ("no" in line or "yes" in line)
        )
        assert f"{s['creep_to_loading_rate_at_peak']:.3g}" in row
    assert lines[-1] == f"report: {out / 'report.md'}"
    assert any(line.startswith("[batch] 2 done") for line in lines)


def test_restart_skips_every_case_and_gives_the_same_table(pa):
    out, _, _ = pa
    before = (out / "table.csv").read_bytes()
    lines = []
    result = campaign.run_campaign(
        out,
        saturations=[100, 75],
        creep_stress_units=("Pa",),
        end_strain=0.03,
        progress=lines.append,
        report=False,
        **SMALL,
    )
    assert result["batch"]["skipped_as_finished"] == 2 and result["failed"] == []
    assert any("2 of 2 cases finished in an earlier run: skipped" in line for line in lines)
    assert not any(" done in " in line for line in lines)
    assert (out / "table.csv").read_bytes() == before


def test_finished_runs_of_another_campaign_stop_it_before_it_runs(pa, capsys):
    out, _, _ = pa
    with pytest.raises(CaseError, match="another campaign.*polyethylene_high_100.*case_sha256"):
        campaign.run_campaign(
            out, saturations=[100, 75], creep_stress_units=("Pa",), end_strain=0.02, report=False, **SMALL
        )
    with pytest.raises(CaseError, match="one-seed run where seed folders are expected"):
        campaign.run_campaign(
            out, seeds=2, saturations=[100], creep_stress_units=("Pa",), end_strain=0.03, report=False, **SMALL
        )
    # the CLI: exit 2 with one line (full size is another case than these scale-0.7 runs)
    assert (
        cli.main(
            [
                "paper",
                "--out",
                str(out),
                "--materials",
                "polyethylene",
                "--rates",
                "high",
                "--creep-stress-unit",
                "Pa",
                "--end-strain",
                "0.03",
            ]
        )
        == 2
    )
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("icebond micro paper: error: ") and "--out" in err[0]


def test_table_row_of_several_seeds():
    base = dict(
        n_particles=10,
        n_bonds=40,
        n_fragments=1,
        largest_fragment_fraction=1.0,
        steps=100,
        wall_seconds=1.0,
        youngs_modulus_Pa=1e7,
    )
    s = [
        dict(
            base,
            n_broken_bonds=0,
            failed=False,
            breakage_stress_Pa=None,
            breakage_strain=None,
            behaviour="ductile_hardening",
        ),
        dict(
            base,
            n_broken_bonds=20,
            failed=True,
            breakage_stress_Pa=3e6,
            breakage_strain=0.02,
            behaviour="brittle",
            youngs_modulus_Pa=3e7,
            n_bonds=50,
        ),
        dict(
            base,
            n_broken_bonds=10,
            failed=False,
            breakage_stress_Pa=None,
            breakage_strain=None,
            behaviour="brittle",
            youngs_modulus_Pa=None,
        ),
    ]
    row = dict(zip(campaign.table_header(3), campaign.table_row("glass", "low", 75, s)))
    assert row["breakage_stress_Pa"] == 3e6 and row["breakage_stress_Pa_std"] == ""  # the one seed that failed
    assert row["youngs_modulus_Pa"] == pytest.approx(2e7) and row["youngs_modulus_Pa_std"] == pytest.approx(
        np.std([1e7, 3e7], ddof=1)
    )
    assert row["broken_bond_fraction"] == pytest.approx(np.mean([0, 0.4, 0.25]))
    assert row["n_bonds_std"] == pytest.approx(np.std([40, 50, 40], ddof=1))
    assert row["behaviour"] == "brittle"
    none_failed = dict(zip(campaign.table_header(2), campaign.table_row("glass", "low", 75, [s[0], s[2]])))
    assert none_failed["breakage_stress_Pa"] == "" and none_failed["breakage_strain_std"] == ""
    assert none_failed["behaviour"] == "ductile_hardening"  # a tie: the earliest seed's class


def test_two_seeds_give_means_and_std_columns(tmp_path):
    result = campaign.run_campaign(
        tmp_path,
        seeds=2,
        saturations=[75],
        creep_stress_units=("Pa",),
        end_strain=0.01,
        progress=lambda s: None,
        report=False,
        **SMALL,
    )
    assert result["failed"] == []
    cfg = tmp_path / "polyethylene_high_75"
    assert sorted(p.name for p in cfg.iterdir()) == ["seed0", "seed1"]
    s0, s1 = summary(cfg / "seed0"), summary(cfg / "seed1")
    assert s0["case_sha256"] != s1["case_sha256"]  # two packings
    header, rows = read_table(tmp_path / "table.csv")
    assert header == HEADER + [f"{h}_std" for h in NUMERIC] and len(rows) == 1
    r = rows[0]
    for k in ("n_particles", "n_bonds", "youngs_modulus_Pa", "steps", "wall_seconds", "largest_fragment_fraction"):
        assert float(r[k]) == pytest.approx(np.mean([s0[k], s1[k]]), rel=1e-12), k
        assert num(r[f"{k}_std"]) == pytest.approx(np.std([s0[k], s1[k]], ddof=1), rel=1e-12, abs=1e-12), k
    fr = [s["n_broken_bonds"] / s["n_bonds"] for s in (s0, s1)]
    assert float(r["broken_bond_fraction"]) == pytest.approx(np.mean(fr))
    assert r["behaviour"] in {s0["behaviour"], s1["behaviour"]}
    meta = json.loads((tmp_path / "campaign.json").read_text())
    assert meta["seeds"] == 2 and meta["cases"]["polyethylene_high_75"] == s0
    assert meta["runs"] == ["polyethylene_high_75/seed0", "polyethylene_high_75/seed1"]


def test_both_creep_readings_in_one_farm(tmp_path):
    lines = []
    result = campaign.run_campaign(tmp_path, saturations=[75], end_strain=0.01, progress=lines.append, **SMALL)
    assert result["batch"]["cases"] == 2 and result["failed"] == []
    for folder, unit in ((tmp_path, "Pa"), (tmp_path / "creep_MPa", "MPa")):
        header, rows = read_table(folder / "table.csv")
        assert header == HEADER and len(rows) == 1
        assert summary(folder / "polyethylene_high_75")["creep_stress_unit"] == unit
        assert json.loads((folder / "campaign.json").read_text())["creep_stress_unit"] == unit
    assert not list((tmp_path / "creep_MPa").glob(".*.partial"))
    report = (tmp_path / "report.md").read_text()
    assert "Creep law read with sigma in Pa against sigma in MPa" in report and "was not run" not in report


def test_the_mpa_reading_alone_then_the_pa_reading_in_the_same_folder(tmp_path):
    kw = dict(saturations=[75], end_strain=0.01, progress=lambda s: None, **SMALL)
    result = campaign.run_campaign(tmp_path, creep_stress_units=("MPa",), **kw)
    assert (tmp_path / "creep_MPa" / "table.csv").is_file() and (tmp_path / "creep_MPa" / "campaign.json").is_file()
    assert not (tmp_path / "table.csv").exists() and not (tmp_path / "campaign.json").exists()
    assert not (tmp_path / "polyethylene_high_75").exists()
    assert result["report"] == str(tmp_path / "creep_MPa" / "report.md")  # no Pa reading to report on
    result = campaign.run_campaign(tmp_path, creep_stress_units="Pa", **kw)
    assert result["batch"]["cases"] == 1 and result["report"] == str(tmp_path / "report.md")
    assert "was not run" not in (tmp_path / "report.md").read_text()  # both readings compared


def test_a_failing_case_is_reported_and_left_out_of_the_table(tmp_path, monkeypatch, capsys):
    real = campaign.campaign_case

    def small_and_broken(material, rate, saturation, **kw):
        case = real(material, rate, saturation, **dict(kw, scale=0.7))
        if saturation == 100:  # a valid case that fails when built: 1 ms is far beyond the stable step
            case.loading.time_step_control = "fixed"
            case.loading.time_step = 1e-3
        return case

    monkeypatch.setattr(campaign, "campaign_case", small_and_broken)
    code = cli.main(
        [
            "paper",
            "--out",
            str(tmp_path),
            "--materials",
            "polyethylene",
            "--rates",
            "high",
            "--creep-stress-unit",
            "Pa",
            "--end-strain",
            "0.005",
        ]
    )
    assert code == 1
    io = capsys.readouterr()
    assert "1 case(s) failed: polyethylene_high_100" in io.err
    assert "polyethylene_high_75: done" in io.out and "polyethylene_high_100: failed" in io.out
    assert "time_step = 0.001 s" in (tmp_path / "polyethylene_high_100.error.txt").read_text()
    _, rows = read_table(tmp_path / "table.csv")
    assert [r["saturation"] for r in rows] == ["75"]
    assert json.loads((tmp_path / "campaign.json").read_text())["missing"] == ["polyethylene_high_100"]
    assert "not run: polyethylene_high_100" in (tmp_path / "report.md").read_text()


def test_cli_runs_a_quick_campaign(tmp_path, capsys):
    """--quick shrinks the sand alone; --keep-strain-rate pushes it at the paper's punch speed x its scale,
    so its summary's loading rate is the full-size specimen's; the flag is in campaign.json, the command,
    the plan line and the report's note."""
    argv = ["paper", "--out", str(tmp_path), "--quick", "--materials", "polyethylene", "sand", "--rates", "high"]
    argv += ["--saturations", "75", "--creep-stress-unit", "Pa", "--end-strain", "0.001", "--keep-strain-rate"]
    assert cli.main(argv) == 0
    out = capsys.readouterr().out
    assert out.strip().splitlines()[-1] == f"report: {tmp_path / 'report.md'}" and (tmp_path / "report.md").is_file()
    assert "the paper's strain rate (--keep-strain-rate)" in out
    _, rows = read_table(tmp_path / "table.csv")
    pe = next(r for r in rows if r["material"] == "polyethylene")
    assert int(pe["n_particles"]) > 200  # full size with --quick (sand alone shrinks)
    meta = json.loads((tmp_path / "campaign.json").read_text())
    assert meta["quick"] is True and meta["sand_scale"] == campaign.QUICK_SAND_SCALE
    assert meta["keep_strain_rate"] is True and meta["command"] == "icebond micro " + " ".join(argv)
    for m in ("polyethylene", "sand"):
        full = paper_case(m, "high", 75)
        got = json.loads((tmp_path / run_name(m, "high", 75, 0, 1, "Pa") / "summary.json").read_text())
        assert got["loading_rate_per_s"] == pytest.approx(
            full.loading.punch_velocity / full.packing.specimen_height, rel=1e-9
        ), m
    assert "(--keep-strain-rate): it is loaded at the paper's strain rate" in (tmp_path / "report.md").read_text()


def test_without_keep_strain_rate_the_quick_sand_keeps_the_punch_speed_and_the_plan_says_so(tmp_path, capsys):
    full = paper_case("sand", "low", 100)
    fast = campaign.campaign_case("sand", "low", 100, scale=campaign.QUICK_SAND_SCALE)
    assert fast.loading.punch_velocity == full.loading.punch_velocity  # 1/0.3 times the strain rate
    kept = campaign.campaign_case("sand", "low", 100, scale=campaign.QUICK_SAND_SCALE, keep_strain_rate=True)
    assert kept.loading.punch_velocity / kept.packing.specimen_height == pytest.approx(
        full.loading.punch_velocity / full.packing.specimen_height, rel=1e-12
    )
    assert cli.main(["paper", "--out", str(tmp_path / "p"), "--quick", "--materials", "sand", "--check"]) == 0
    assert "the paper's punch speed: 3.33x its strain rate (--keep-strain-rate keeps it)" in capsys.readouterr().out
    assert not (tmp_path / "p" / "campaign.json").exists()
    with pytest.raises(CaseError, match="keep_strain_rate = 1: expected true or false"):
        campaign.run_campaign(tmp_path / "q", materials=["sand"], keep_strain_rate=1, check=True)


def test_set_and_overrides_reach_every_case_and_the_record(tmp_path, capsys):
    """--overrides FILE (a table per material) and --set KEY=VALUE (every material, last) are in each
    run's case and in campaign.json; the run differs from the campaign without them."""
    over = tmp_path / "over.toml"
    over.write_text(
        '[polyethylene]\n"bond_material.fracture_strain" = 0.001\n[glass]\n"bond_material.fracture_strain" = 0.5\n'
    )
    out = tmp_path / "camp"
    argv = [
        "paper",
        "--out",
        str(out),
        "--materials",
        "polyethylene",
        "--rates",
        "high",
        "--saturations",
        "75",
        "--creep-stress-unit",
        "Pa",
        "--end-strain",
        "0.004",
        "--overrides",
        str(over),
        "--set",
        "bond_material.creep_integration=explicit",
        "--set",
        "bond_material.stress_sign=total_strain",
    ]
    assert cli.main(argv) == 0
    meta = json.loads((out / "campaign.json").read_text())
    assert meta["overrides"] == {
        "polyethylene": {
            "bond_material.fracture_strain": 0.001,
            "bond_material.creep_integration": "explicit",
            "bond_material.stress_sign": "total_strain",
        }
    }
    s = summary(out / "polyethylene_high_75")
    assert s["n_broken_bonds"] > 0  # 0.1 % fracture strain: bonds go long before the 0.4 % end strain
    # a wrong key is one line naming it, before anything runs
    bad = [
        "paper",
        "--out",
        str(tmp_path / "bad"),
        "--materials",
        "polyethylene",
        "--set",
        "bond_material.fracture_strian=1",
    ]
    assert cli.main(bad) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "fracture_strian" in err[0] and "did you mean 'fracture_strain'" in err[0]
    assert not (tmp_path / "bad").exists() or not any((tmp_path / "bad").iterdir())


def test_set_wins_over_a_materials_own_overrides_table(tmp_path):
    """--set is applied after --overrides: a key that a material's table sets too (a calibrated set given
    as MATERIAL=FILE, or a [material] table) takes the --set value for that material, not the file's."""
    best = tmp_path / "best.toml"
    best.write_text('"bond_material.creep_A" = 0.05\n"bond_material.fracture_strain" = 0.01\n')
    tables = tmp_path / "tables.toml"
    tables.write_text('[glass]\n"bond_material.creep_A" = 0.002\n')
    out = cli.campaign_overrides([f"sand={best}", str(tables)], ["bond_material.creep_A=0.0633"])
    sand = campaign.material_overrides(out, "sand")
    assert sand == {"bond_material.creep_A": 0.0633, "bond_material.fracture_strain": 0.01}
    assert campaign.material_overrides(out, "glass") == {"bond_material.creep_A": 0.0633}
    assert campaign.material_overrides(out, "polyethylene") == {"bond_material.creep_A": 0.0633}
    case = campaign.campaign_case("sand", "low", 100, overrides=sand)
    assert case.bond_material.creep_A == 0.0633


def test_quick_prints_the_sand_porosity_correction_once(tmp_path, monkeypatch):
    class Stop(Exception):
        pass

    def stop(*args, **kwargs):
        raise Stop

    monkeypatch.setattr(campaign, "run_items", stop)
    lines = []
    with pytest.raises(Stop):  # stopped where the farm would start
        campaign.run_campaign(tmp_path, quick=True, materials=["sand"], progress=lines.append)
    notes = [line for line in lines if "sand scaled" in line]
    assert len(notes) == 1
    assert notes[0].startswith(f"[paper] sand scaled {campaign.QUICK_SAND_SCALE:g}: porosity 0.42 -> 0.4")
    assert lines[0].startswith("[paper] 8 runs: 4 configurations")  # 2 rates x 2 saturations x Pa, MPa


@pytest.mark.parametrize(
    "argv, words",
    [
        (["--materials", "steel"], ["--materials", "steel", "polyethylene"]),
        (["--rates", "medium"], ["--rates", "medium", "high"]),
        (["--saturations", "50"], ["--saturations", "50", "100"]),
        (["--seeds", "0"], ["--seeds", "'0'", "integer >= 1"]),
        (["--seeds", "two"], ["--seeds", "'two'", "integer >= 1"]),
        (["--end-strain", "1.5"], ["--end-strain", "'1.5'", "(0, 1)"]),
        (["--end-strain", "0"], ["--end-strain", "'0'", "(0, 1)"]),
        (["--creep-stress-unit", "kPa"], ["--creep-stress-unit", "kPa", "both"]),
        (["--time-step-control", "rayleigh"], ["--time-step-control", "rayleigh", "adaptive", "fixed"]),
    ],
)
def test_cli_bad_values_exit_2_naming_option_value_and_expectation(tmp_path, capsys, argv, words):
    with pytest.raises(SystemExit) as exc:
        cli.main(["paper", "--out", str(tmp_path)] + argv)
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1].startswith("icebond micro paper: error: argument ")
    assert all(w in err[-1] for w in words), err[-1]
    assert not any(tmp_path.iterdir())


def test_density_scaling_for_the_named_materials_only(tmp_path):
    result = campaign.run_campaign(
        tmp_path,
        materials=["polyethylene", "glass"],
        rates=["low"],
        saturations=[75],
        creep_stress_units=("Pa",),
        end_strain=0.002,
        scale=0.7,
        progress=lambda s: None,
        density_scaling=100.0,
        density_scaled=["glass"],
    )
    assert result["failed"] == []
    assert summary(tmp_path / "glass_low_75")["density_scaling"] == 100.0
    assert summary(tmp_path / "polyethylene_low_75")["density_scaling"] == 1.0
    meta = json.loads((tmp_path / "campaign.json").read_text())
    assert meta["density_scaled_materials"] == ["glass"]
    assert "--density-scaling 100 --density-scaled glass" in meta["command"]
    assert "x1.5625 at the high rate, x100 at the low rate, for glass only" in (tmp_path / "report.md").read_text()


def test_fixed_time_step_campaign_is_the_reference_twin(tmp_path):
    result = campaign.run_campaign(
        tmp_path,
        materials=["glass"],
        rates=["high"],
        saturations=[75],
        creep_stress_units=("Pa",),
        end_strain=0.002,
        scale=0.7,
        progress=lambda s: None,
        time_step_control="fixed",
    )
    assert result["failed"] == []
    s = summary(tmp_path / "glass_high_75")
    assert s["time_step_control"] == "fixed" and s["dt_min_s"] == s["dt_max_s"]
    meta = json.loads((tmp_path / "campaign.json").read_text())
    assert meta["time_step_control"] == "fixed" and meta["command"].endswith("--time-step-control fixed")
    assert "; time step: fixed" in (tmp_path / "report.md").read_text()
    adaptive = campaign.campaign_items(["glass"], ["high"], [75], 1, ("Pa",), {"glass": 0.7}, 0.002)[0].case
    assert adaptive.loading.time_step_control == "adaptive"


def test_python_bad_values():
    for kw, msg in (
        (dict(materials=["steel"]), "materials"),
        (dict(seeds=0), "seeds"),
        (dict(end_strain=1.0), "end_strain"),
        (dict(creep_stress_units=("kPa",)), "creep_stress_units"),
        (dict(saturations=[50]), "saturations"),
        (dict(density_scaled=["ice"]), "density_scaled"),
        (dict(time_step_control="rayleigh"), "time_step_control = 'rayleigh': expected one of adaptive, fixed"),
        (dict(ranks_per_case=0), "ranks_per_case = 0: expected an integer >= 1"),
        (dict(ranks_per_case=True), "ranks_per_case = True"),
    ):
        with pytest.raises(CaseError, match=msg):
            campaign.run_campaign("unused", **kw)


def test_help_has_every_option_and_an_example(capsys):
    with pytest.raises(SystemExit) as exc:
        cli.main(["paper", "--help"])
    assert exc.value.code == 0
    text = capsys.readouterr().out
    for opt in (
        "--out",
        "--quick",
        "--seeds",
        "--materials",
        "--rates",
        "--saturations",
        "--creep-stress-unit",
        "--end-strain",
        "--density-scaling",
        "--density-scaled",
        "--time-step-control",
        "--ranks-per-case",
    ):
        assert opt in text
    assert "icebond micro paper --out runs/paper --quick" in text and "mpiexec -n 2 icebond micro paper" in text


# --- nested batch names (micro/batch.py) ------------------------------------------------------------------


def test_batch_name_rules():
    check_names(["a", "b/c", "creep_MPa/glass_low_75/seed0", "x.y-z/w_1"], "t")
    for bad, msg in (
        ("bad name", "expected letters, digits, '_', '-', '.' (not starting with '.')"),
        (".hidden", "expected letters, digits, '_', '-', '.' (not starting with '.')"),
        ("a/.b", "segment '.b'"),
        ("a//b", "segment ''"),
        ("/a", "segment ''"),
        ("a/", "segment ''"),
        ("a/b c", "segment 'b c'"),
        ("../a", "segment '..'"),
    ):
        with pytest.raises(CaseError, match="t: case name") as exc:
            check_names([bad], "t")
        assert msg in str(exc.value), bad
    with pytest.raises(CaseError, match=r"unique, repeated: \['a/b'\]"):
        check_names(["a/b", "a/b"], "t")
    with pytest.raises(CaseError, match=r"\['a'\] are also folders of the cases \['a/b/c'\]"):
        check_names(["a", "a/b/c"], "t")
    assert partial_folder("D", "a/b/c").as_posix() == "D/a/b/.c.partial"
    assert partial_folder("D", "c").as_posix() == "D/.c.partial"


def test_batch_file_accepts_nested_names_and_keeps_its_errors(tmp_path):
    f = tmp_path / "b.toml"
    f.write_text('[[cases]]\nname = "grp/pe"\npaper = { material = "polyethylene", scale = 0.7 }\n')
    items, _ = load_batch(f)
    assert [it.name for it in items] == ["grp/pe"] and items[0].case.name == "grp/pe"
    f.write_text('[[cases]]\nname = "bad name"\npaper = { material = "polyethylene" }\n')
    with pytest.raises(
        CaseError,
        match=r"b.toml: case name 'bad name': expected letters, digits, '_', '-', '.' "
        r"\(not starting with '.'\)$",
    ):
        load_batch(f)
    f.write_text(
        '[[cases]]\nname = "x"\npaper = { material = "polyethylene" }\n'
        '[[cases]]\nname = "x"\npaper = { material = "glass" }\n'
    )
    with pytest.raises(CaseError, match=r"case names must be unique, repeated: \['x'\]"):
        load_batch(f)


def test_failing_case_in_a_nested_name(tmp_path):
    bad = paper_case("polyethylene", scale=0.7)
    bad.loading.time_step = 1e-3  # refused when built
    good = paper_case("polyethylene", scale=0.7, end_strain=0.002)
    good.output.vtk_frames = 0
    items = [BatchItem("grp/bad", bad), BatchItem("grp/sub/good", good)]
    report = run_items(items, tmp_path, progress=lambda s: None)
    assert report["failed"] == ["grp/bad"] and report["done"] == 1
    assert "time_step = 0.001 s" in (tmp_path / "grp" / "bad.error.txt").read_text()
    assert (tmp_path / "grp" / "sub" / "good" / "summary.json").is_file()
    assert not (tmp_path / "grp" / "sub" / ".good.partial").exists()
    assert json.loads((tmp_path / "batch.json").read_text())["failed"] == ["grp/bad"]
    lines = []
    report = run_items(items, tmp_path, progress=lines.append)  # restarted: skips good, retries bad
    assert report["skipped_as_finished"] == 1 and report["failed"] == ["grp/bad"]
    assert lines[0] == "[batch] 1 of 2 cases finished in an earlier run: skipped"


@pytest.mark.mpi
def test_campaign_on_two_ranks(tmp_path_factory):
    """Run by the MPI pass (mpiexec -n 2 ... -m mpi): one farm over both ranks, files written once, the
    same result and the same errors on every rank."""
    from pathlib import Path

    from mpi4py import MPI

    comm = MPI.COMM_WORLD
    if comm.Get_size() != 2:
        pytest.skip("needs mpiexec -n 2 (the MPI pass: -m mpi)")
    rank = comm.Get_rank()
    out = Path(comm.bcast(str(tmp_path_factory.mktemp("paper_mpi")) if rank == 0 else None, root=0))
    lines = []
    kw = dict(
        saturations=[100, 75], creep_stress_units=("Pa",), progress=lines.append, report=False, comm=comm, **SMALL
    )
    result = campaign.run_campaign(out, end_strain=0.01, **kw)
    assert result["failed"] == [] and result["batch"]["ranks"] == 2 and result["batch"]["done"] == 2
    assert len(set(comm.allgather(json.dumps(result, sort_keys=True)))) == 1
    if rank == 0:
        _, rows = read_table(out / "table.csv")
        assert [r["saturation"] for r in rows] == ["100", "75"]
        meta = json.loads((out / "campaign.json").read_text())
        assert meta["command"].startswith("mpiexec -n 2 icebond micro paper")
        assert lines[0].startswith("[paper] 2 runs")
    else:
        assert lines == []
    comm.Barrier()
    with pytest.raises(CaseError, match="another campaign"):
        campaign.run_campaign(out, end_strain=0.02, **kw)
    # both ranks on each case in turn (domain decomposition): the same table, bit for bit, but the times
    grouped = out.parent / (out.name + "_grouped")
    result = campaign.run_campaign(grouped, end_strain=0.01, ranks_per_case=2, **kw)
    assert result["failed"] == [] and result["batch"]["ranks_per_case"] == 2
    if rank == 0:
        header, rows = read_table(out / "table.csv")
        header2, rows2 = read_table(grouped / "table.csv")
        assert header2 == header and len(rows2) == len(rows) == 2
        for r, r2 in zip(rows, rows2):
            assert {k: v for k, v in r2.items() if k != "wall_seconds"} == {
                k: v for k, v in r.items() if k != "wall_seconds"
            }
        meta = json.loads((grouped / "campaign.json").read_text())
        assert meta["ranks"] == 2 and meta["ranks_per_case"] == 2
        assert summary(grouped / "polyethylene_high_100")["ranks"] == 2
        assert summary(out / "polyethylene_high_100")["ranks"] == 1
        assert meta["command"].endswith("--ranks-per-case 2")


@pytest.mark.slow
def test_a_restarted_campaign_reports_the_wall_time_of_all_its_invocations(tmp_path):
    import os
    import signal
    import subprocess
    import sys
    import time

    env = {k: v for k, v in os.environ.items() if not k.startswith(("PMI_", "HYDRA_", "MPI"))}
    env.update(NUMBA_NUM_THREADS="1", OMP_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1")
    out = tmp_path / "paper"
    script = (
        "import sys\nfrom icebond.micro.paper import campaign\n"
        "campaign.run_campaign(sys.argv[1], saturations=[100, 75], creep_stress_units=('Pa',), end_strain=0.1,"
        " materials=['polyethylene'], rates=['high'], scale=0.7, report=True,"
        " progress=lambda s: print(s, flush=True))\n"
    )
    p = subprocess.Popen(
        [sys.executable, "-c", script, str(out)], env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )
    first = p.stdout.readline()
    assert first.startswith("[paper] 2 runs"), (first, p.stderr.read() if p.poll() is not None else "")
    # into the first case (its .partial folder is there), then 0.6 s more: the signal must come while it runs
    deadline = time.monotonic() + 120
    while not list(out.glob(".*.partial")) and p.poll() is None and time.monotonic() < deadline:
        time.sleep(0.05)
    time.sleep(0.6)
    assert p.poll() is None
    p.send_signal(signal.SIGINT)
    p.communicate(timeout=120)
    assert p.returncode != 0 and not (out / "campaign.json").exists()
    state = json.loads((out / campaign.WALL_STATE).read_text())
    assert state["invocations"] == 1 and state["wall_seconds"] >= 0.6
    r = subprocess.run([sys.executable, "-c", script, str(out)], env=env, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    meta = json.loads((out / "campaign.json").read_text())
    assert meta["invocations"] == 2
    assert meta["wall_seconds"] == pytest.approx(
        state["wall_seconds"] + meta["wall_seconds_this_invocation"], rel=1e-12
    )
    assert meta["wall_seconds"] >= meta["wall_seconds_this_invocation"] + 0.6
    assert f"- wall time: {meta['wall_seconds']:.0f} s over 2 invocations" in (out / "report.md").read_text()
