"""micro.paper.report on synthetic campaign folders: verdicts on data built to agree and to differ."""

from __future__ import annotations

import csv
import io
import json
import os
import shutil

import numpy as np
import pytest

from icebond.micro.paper.presets import paper_data
from icebond.micro.paper.report import compare_readings, evaluate, load_campaign, write_report

MATERIALS = ("polyethylene", "glass", "alpha_alumina", "sand")
# E and strength (MPa) per saturation, rate, material: built to agree with every statement of the paper
E = {
    100: {"high": (60, 50, 80, 200), "low": (40, 50, 60, 100)},
    75: {"high": (30, 25, 40, 90), "low": (28, 24, 38, 80)},
}
S = {
    100: {"high": (3.0, 1.5, 4.0, 5.0), "low": (2.0, 1.5, 3.0, 4.5)},
    75: {"high": (0.6, 0.3, 0.8, 1.0), "low": (0.4, 0.3, 0.6, 0.9)},
}
HEADER = [
    "material",
    "rate",
    "saturation",
    "n_particles",
    "n_bonds",
    "youngs_modulus_Pa",
    "breakage_stress_Pa",
    "breakage_strain",
    "broken_bond_fraction",
    "n_fragments",
    "largest_fragment_fraction",
    "behaviour",
    "steps",
    "wall_seconds",
]
NUMERIC = [h for h in HEADER if h not in ("material", "rate", "saturation", "behaviour")]


def default_cases() -> dict:
    d = paper_data()
    accepted = {(t["saturation"], t["rate"], t["surface"]): t["accepted"][0] for t in d["table2"]}
    cases = {}
    for s in (100, 75):
        for r in ("high", "low"):
            for i, m in enumerate(MATERIALS):
                n = d["counts"][m]["particles"][str(s)]
                sizes = [int(0.6 * n), int(0.3 * n), 2] if s == 100 else [int(0.95 * n), 3, 2]
                cases[f"{m}_{r}_{s}"] = dict(
                    E=E[s][r][i] * 1e6,
                    S=S[s][r][i] * 1e6,
                    failed=True,
                    n_particles=n,
                    n_bonds=d["counts"][m]["bonds"][str(s)],
                    sizes=sizes,
                    loose=5,
                    behaviour=accepted[(s, r, d["surface"][m])],
                )
    return cases


def _csv(header, rows) -> str:
    buf = io.StringIO()
    csv.writer(buf, lineterminator="\n").writerows([header] + rows)
    return buf.getvalue()


def _frame(folder, n=30):
    import pyvista as pv

    rng = np.random.default_rng(0)
    cloud = pv.PolyData(rng.uniform(0, 10e-3, (n, 3)))
    cloud.point_data["radius"] = np.full(n, 0.8e-3)
    cloud.point_data["fragment"] = np.where(np.arange(n) < 5, -1, np.arange(n) % 3).astype(np.int64)
    (folder / "vtk").mkdir()
    cloud.save(folder / "vtk" / "particles_00001.vtp")
    (folder / "particles.pvd").write_text(
        '<?xml version="1.0"?>\n<VTKFile type="Collection" version="0.1"><Collection>\n'
        '<DataSet timestep="0.0" group="" part="0" file="vtk/particles_00000.vtp"/>\n'
        '<DataSet timestep="0.5" group="" part="0" file="vtk/particles_00001.vtp"/>\n</Collection></VTKFile>\n'
    )


def write_campaign(
    root, over=None, seeds=1, unit="Pa", frames=("polyethylene_high_100", "glass_high_75"), quick=False, sand_scale=1.0
):
    """A campaign folder as `icebond micro paper` writes it; `over` = {case: {key: value}} changes cases.
    A spec's "behaviour" may be a list (one class per seed); E and strength vary by ±5 % over seeds."""
    cases = default_cases()
    for name, changes in (over or {}).items():
        cases[name].update(changes)
    rows, summaries0 = [], {}
    for name, c in cases.items():
        m, r, s = name.rsplit("_", 2)
        per_seed = []
        for k in range(seeds):
            f = 1 + 0.05 * (k - (seeds - 1) / 2)
            beh = c["behaviour"][k] if isinstance(c["behaviour"], list) else c["behaviour"]
            e, st = c["E"] * f, c["S"] * f
            summ = dict(
                n_particles=c["n_particles"],
                n_bonds=c["n_bonds"],
                n_broken_bonds=10,
                youngs_modulus_Pa=e,
                peak_stress_Pa=st,
                peak_strain=st / e,
                breakage_stress_Pa=st if c["failed"] else None,
                breakage_strain=st / e if c["failed"] else None,
                failed=c["failed"],
                behaviour=beh,
                dilatant=False,
                n_fragments=len(c["sizes"]),
                largest_fragment_fraction=c["sizes"][0] / c["n_particles"],
                loose_particles=c["loose"],
                fragment_sizes=c["sizes"],
                dt_min_s=1e-8,
                dt_max_s=2e-8,
                steps=100,
                wall_seconds=1.0,
                creep_stress_unit=unit,
                stopped_after_peak=c["failed"],
            )
            run = root / name / (f"seed{k}" if seeds > 1 else "")
            run.mkdir(parents=True, exist_ok=True)
            (run / "summary.json").write_text(json.dumps(summ))
            strain = np.linspace(0, 2 * st / e, 12)
            stress = np.where(strain <= st / e, e * strain, 0.3 * st)
            (run / "curve.csv").write_text(
                _csv(
                    ["time_s", "strain", "stress_Pa", "broken_bonds"],
                    [[t, a, b, 0] for t, a, b in zip(strain, strain, stress)],
                )
            )
            (run / "lateral.csv").write_text(
                _csv(["time_s", "lateral_strain", "lateral_stress_Pa"], [[t, 0.1 * t, 0.0] for t in strain])
            )
            (run / "timestep.csv").write_text(
                _csv(["time_s", "dt_s", "limited_by"], [[t, 1e-8 * (1 + t), "rayleigh"] for t in strain])
            )
            if name in frames and k == 0:
                _frame(run)
            per_seed.append(summ)
        summaries0[name] = per_seed[0]
        vals = {h: [p[h] if h in p else None for p in per_seed] for h in NUMERIC}
        vals["broken_bond_fraction"] = [p["n_broken_bonds"] / p["n_bonds"] for p in per_seed]
        mean = {h: "" if any(v is None for v in vs) else float(np.mean(vs)) for h, vs in vals.items()}
        row = [m, r, s] + [mean[h] for h in HEADER[3:11]] + [per_seed[0]["behaviour"]]
        row += [mean["steps"], mean["wall_seconds"]]
        if seeds > 1:
            row += ["" if mean[h] == "" else float(np.std(vals[h])) for h in NUMERIC]
        rows.append(row)
    header = HEADER + ([f"{h}_std" for h in NUMERIC] if seeds > 1 else [])
    (root / "table.csv").write_text(_csv(header, rows))
    (root / "campaign.json").write_text(
        json.dumps(
            dict(
                quick=quick,
                seeds=seeds,
                creep_stress_unit=unit,
                command="icebond micro paper --out X",
                sand_scale=sand_scale,
                wall_seconds=123.0,
                cases=summaries0,
            )
        )
    )
    return root


def verdicts(folder) -> dict:
    return {s["id"]: s["verdict"] for s in evaluate(folder)}


def test_all_statements_agree_on_agreeing_data(tmp_path):
    v = verdicts(write_campaign(tmp_path))
    assert set(v) == {s["id"] for s in paper_data()["statements"]}
    assert all(x == "agrees" for x in v.values()), {k: x for k, x in v.items() if x != "agrees"}
    assert all(s["why"] == "" for s in evaluate(tmp_path))


@pytest.mark.parametrize(
    "over, statement",
    [
        ({"glass_high_100": {"E": 100e6}}, "modulus_rate_100_glass"),  # glass E rises with the rate
        ({"sand_low_100": {"E": 300e6}}, "modulus_rate_100"),
        ({"alpha_alumina_low_100": {"S": 4.5e6}}, "strength_rate_100"),
        ({"glass_high_100": {"S": 1.9e6}}, "strength_rate_100_glass"),  # x1.27 > 1.25
        ({"polyethylene_low_100": {"S": 1.0e6}}, "glass_weakest_100"),
        ({"alpha_alumina_high_100": {"S": 6.0e6}}, "sand_strongest_100"),
        ({"polyethylene_high_75": {"S": 4.0e6}}, "saturation_weaker"),  # 75 % stronger than 100 %
        ({"glass_low_75": {"E": 60e6}}, "saturation_weaker"),
        ({"glass_low_75": {"S": 1.4e6}}, "saturation_strength_drops_more"),  # strength x0.93 > E x0.48
        ({"sand_high_75": {"E": 110e6}}, "modulus_rate_75_slight"),  # x1.375
        ({"sand_high_75": {"S": 0.8e6}}, "strength_rate_75_sand"),
        ({"glass_high_100": {"behaviour": "ductile_hardening"}}, "table2_100_high_smooth"),
        ({"sand_low_75": {"behaviour": "brittle"}}, "table2_75_low_rough"),
        ({"polyethylene_high_100": {"sizes": [225, 2]}}, "fracture_100_large_pieces"),
        ({"glass_high_75": {"sizes": [100, 90, 10]}}, "fracture_75_small_pieces"),
        ({"glass_high_75": {"sizes": [80, 3], "loose": 150}}, "fracture_75_small_pieces"),  # main body gone
        ({"glass_high_75": {"sizes": [230], "loose": 0}}, "fracture_75_small_pieces"),  # nothing shed
    ],
)
def test_statement_differs_on_data_built_to_differ(tmp_path, over, statement):
    v = verdicts(write_campaign(tmp_path, over=over))
    assert v[statement] == "differs"
    assert sum(x == "differs" for x in v.values()) <= 2, v  # the change hits its own statement (+ at most one)
    s = next(s for s in evaluate(tmp_path) if s["id"] == statement)
    assert s["why"] and s["icebond"]


@pytest.mark.parametrize(
    "what, factor, verdict",
    [
        ("n_particles", 1.14, "agrees"),
        ("n_particles", 0.86, "agrees"),
        ("n_particles", 1.16, "differs"),
        ("n_bonds", 1.24, "agrees"),
        ("n_bonds", 0.76, "agrees"),
        ("n_bonds", 1.26, "differs"),
        ("n_bonds", 0.74, "differs"),
    ],
)
def test_count_bands(tmp_path, what, factor, verdict):
    n = default_cases()["glass_low_75"][what]
    v = verdicts(write_campaign(tmp_path, over={"glass_low_75": {what: round(n * factor)}}))
    assert v["counts_particles" if what == "n_particles" else "counts_bonds"] == verdict


def test_counts_of_a_shrunk_sand_specimen_are_scaled(tmp_path):
    # sand at scale 0.5 holds ~1/8 of the particles (slightly fewer: looser wall layer)
    over = {
        f"sand_{r}_{s}": {"n_particles": 1300, "n_bonds": 7700 if s == 100 else 3950}
        for r in ("high", "low")
        for s in (100, 75)
    }
    v = verdicts(write_campaign(tmp_path, over=over, quick=True, sand_scale=0.5))
    assert v["counts_particles"] == "agrees" and v["counts_bonds"] == "agrees"
    assert verdicts(write_campaign(tmp_path / "full", over=over))["counts_particles"] == "differs"


@pytest.mark.parametrize("strength, flagged", [(7.0e6, True), (5.0e6, False), (10.5e6, True)])
def test_load_cell_flag(tmp_path, strength, flagged):
    write_campaign(tmp_path, over={"sand_high_100": {"S": strength}})
    s = next(s for s in evaluate(tmp_path) if s["id"] == "load_cell_limit")
    assert s["verdict"] == ("differs" if flagged else "agrees")
    assert ("sand_high_100" in s["icebond"]) == flagged


def test_unfailed_specimen_uses_its_peak(tmp_path):
    write_campaign(tmp_path, over={"sand_low_100": {"failed": False, "behaviour": "ductile_hardening"}})
    c = load_campaign(tmp_path)
    k = c.get("sand", "low", 100)
    assert not k.failed and k.value("strength") == pytest.approx(4.5e6)
    s = next(s for s in evaluate(tmp_path) if s["id"] == "strength_rate_100")
    assert s["verdict"] == "agrees" and "n.f." in s["icebond"]


def test_multi_seed_folders(tmp_path):
    write_campaign(
        tmp_path,
        seeds=3,
        over={
            "glass_high_100": {"behaviour": ["brittle_after_yield", "brittle", "brittle"]},
            "polyethylene_high_100": {"behaviour": ["brittle", "softening_dilatant", "softening_dilatant"]},
        },
    )
    c = load_campaign(tmp_path)
    k = c.get("glass", "high", 100)
    assert len(k.folders) == 3 and [f.name for f in k.folders] == ["seed0", "seed1", "seed2"]
    assert k.value("E") == pytest.approx(50e6) and k.std("E") > 0
    assert k.behaviour == "brittle"  # the most common class, not seed 0's
    assert k.fragments()[1] == pytest.approx(69 / 230)
    v = verdicts(tmp_path)
    assert v["table2_100_high_smooth"] == "differs"  # polyethylene: softening in 2 of 3 seeds
    assert sum(x == "differs" for x in v.values()) == 1
    s = next(s for s in evaluate(tmp_path) if s["id"] == "table2_100_high_smooth")
    assert "2/3 seeds" in s["icebond"]


def test_missing_cases_are_not_run(tmp_path):
    write_campaign(tmp_path)
    for r in ("high", "low"):
        shutil.rmtree(tmp_path / f"sand_{r}_75")
    rows = (tmp_path / "table.csv").read_text().splitlines()
    (tmp_path / "table.csv").write_text("\n".join(r for r in rows if not r.startswith("sand,") or ",100," in r) + "\n")
    v = verdicts(tmp_path)
    assert v["strength_rate_75_sand"] == "not run"
    assert v["modulus_rate_75_slight"] == "agrees"  # judged on the other materials
    assert all(x == "not run" for x in verdicts(tmp_path / "absent").values())


def _png_ok(path):
    return path.exists() and path.stat().st_size > 0 and path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_write_report_without_mpa_reading(tmp_path):
    # glass has the most fragments at 75 %, polyethylene (frames) at 100 % beats sand (none)
    write_campaign(
        tmp_path,
        quick=True,
        sand_scale=0.5,
        over={
            "sand_high_100": {"S": 7.0e6, "sizes": [6000, 3000, 100, 50, 9]},
            "glass_high_75": {"sizes": [219, 3, 2, 2]},
        },
    )
    report = write_report(tmp_path).read_text()
    for s in paper_data()["statements"]:
        assert s["id"] in report
    assert "The MPa reading was not run" in report
    assert sum("MPa reading was not run" in line for line in report.splitlines()) == 1
    assert "icebond micro paper --out X" in report and "sand_scale = 0.5" in report
    assert "- sand_high_100: 7 MPa" in report
    cmp = compare_readings(tmp_path)
    assert not cmp["mpa_run"] and all(s["MPa"] == "not run" for s in cmp["statements"])
    figs = tmp_path / "figures"
    for name in ("curves_100", "curves_75", "youngs_modulus", "strength", "timestep_sand"):
        assert _png_ok(figs / f"{name}.png"), name
        assert f"figures/{name}.png" in report
    if "rendering of" in report:  # only where this machine cannot render off-screen
        pytest.skip("pyvista off-screen rendering unavailable: " + report.split("rendering of", 1)[1][:200])
    for s in (100, 75):
        assert _png_ok(figs / f"fragments_{s}.png") and f"figures/fragments_{s}.png" in report
    assert "fracture pattern of glass_high_75" in report and "fracture pattern of polyethylene_high_100" in report
    assert not [p for p in os.listdir(figs) if p.startswith(".")]  # no temporary files left


def test_write_report_with_mpa_reading(tmp_path):
    write_campaign(tmp_path, frames=())
    # with sigma in MPa the bonds relax less: say E no longer rises with the rate for sand
    write_campaign(tmp_path / "creep_MPa", unit="MPa", frames=(), over={"sand_low_100": {"E": 250e6}})
    cmp = compare_readings(tmp_path)
    assert cmp["mpa_run"] and cmp["agreements"]["Pa"] == cmp["agreements"]["MPa"] + 1
    row = next(r for r in cmp["cases"] if r["case"] == "sand_low_100")
    assert row["Pa"]["E"] == pytest.approx(100e6) and row["MPa"]["E"] == pytest.approx(250e6)
    report = write_report(tmp_path).read_text()
    assert "not run (no `creep_MPa/`" not in report
    assert "only the Pa reading: modulus_rate_100" in report
    assert "Fracture rendering of" not in report or "failed" in report


def test_every_statement_has_a_basis_for_the_papers_protocol():
    """Calibrated at 100 %, 75 % predicted: a statement on 100 % cases only is "calibrated", one that a 75 %
    case enters "predicted", the counts are "inputs", the load cell covers both."""
    from icebond.micro.paper.report import _paper, statement_basis

    basis = {st["id"]: statement_basis(st) for st in _paper()["statements"]}
    assert basis["modulus_rate_100"] == basis["table2_100_low_smooth"] == "calibrated"
    assert basis["saturation_weaker"] == basis["table2_75_high_rough"] == basis["strength_rate_75_sand"] == "predicted"
    assert basis["counts_bonds"] == "inputs" and basis["load_cell_limit"] == "both"
    assert set(basis.values()) == {"calibrated", "predicted", "inputs", "both"}
