"""`icebond micro calibrate`: a known parameter set recovered from its own results (synthetic truth),
the outputs, bounds, a restart, failed runs at zero weight, and bad configs in one line.

The specimen is the paper's polyethylene at scale 0.6 (44 particles, high rate, to 5 % strain), its
masses scaled by 100 (4,700 steps, about 0.4 s a run; the real masses take 31,700): the test is of the
calibration, not of the specimen's inertia. The normal strength is set far above the shear one, so that
the shear strength alone decides the peak, which rises with it (1.58, 2.32, 2.83 MPa at 1.5, 2, 2.5 MPa).
"""

from __future__ import annotations

import csv
import importlib.util
import json
import shutil
from pathlib import Path

import pytest

from icebond.coupling.cli import main as icebond
from icebond.micro.compression import run
from icebond.micro.paper.campaign import campaign_case

# icebond[calibrate]; the test command installs it (the config checks need no GrainLearning)
needs_grainlearning = pytest.mark.skipif(
    importlib.util.find_spec("grainlearning") is None,
    reason="GrainLearning is not installed (pip install -e '.[calibrate]')",
)

TRUTH = 2.0e6  # the shear strength of the truth
TEST = """[[tests]]
name = "pe"
paper = {{ material = "polyethylene", rate = "high", saturation = 100 }}
scale = 0.6
end_strain = 0.05
set = {{ "bond_material.normal_strength" = 1.0e8, "loading.density_scaling" = 100.0 }}
peak_stress_Pa = {{ value = {peak!r}, std = {std!r} }}
"""


def truth_peak() -> float:
    case = campaign_case("polyethylene", "high", 100, scale=0.6, end_strain=0.05)
    case.bond_material.normal_strength, case.bond_material.shear_strength = 1.0e8, TRUTH
    case.loading.density_scaling = 100.0
    case.output.vtk_frames = 0
    return run(case, progress=False).summary["peak_stress_Pa"]


@pytest.fixture(scope="module")
def truth(tmp_path_factory):
    folder = tmp_path_factory.mktemp("cal")
    peak = truth_peak()
    cfg = folder / "cal.toml"
    cfg.write_text(
        "[calibration]\nruns_per_iteration = 8\nmax_iterations = 3\nseeds = 1\n[parameters]\n"
        '"bond_material.shear_strength" = { low = 5e5, high = 1e7, scale = "log" }\n'
        + TEST.format(peak=peak, std=0.05 * peak)
    )
    out = folder / "out"
    assert icebond(["micro", "calibrate", str(cfg), "--out", str(out)]) == 0
    return cfg, out, peak


@needs_grainlearning
def test_a_known_parameter_is_recovered_from_its_own_results(truth):
    """The truth lies inside ci95 and the posterior mean within 10 % of it (the peak determines it)."""
    _, out, _ = truth
    res = json.loads((out / "calibration.json").read_text())
    p = res["parameters"]["bond_material.shear_strength"]
    assert p["ci95"][0] < TRUTH < p["ci95"][1]
    assert abs(p["mean"] / TRUTH - 1) < 0.10
    assert abs(res["best"]["bond_material.shear_strength"] / TRUTH - 1) < 0.10
    assert res["runs"] == res["samples"] == 8 * len(res["iterations"]) and res["failed_runs"] == []
    assert [it["iteration"] for it in res["iterations"]] == list(range(len(res["iterations"])))
    assert all(0 < it["ess"] <= 1 and it["sigma"] >= 1.0 for it in res["iterations"])


@needs_grainlearning
def test_outputs_samples_within_bounds_and_best_overrides(truth):
    cfg, out, _ = truth
    with open(out / "samples.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    res = json.loads((out / "calibration.json").read_text())
    assert len(rows) == res["samples"]
    assert list(rows[0]) == ["iteration", "sample", "bond_material.shear_strength", "misfit", "weight", "status"]
    x = [float(r["bond_material.shear_strength"]) for r in rows]
    assert min(x) >= 5e5 and max(x) <= 1e7
    last = [r for r in rows if int(r["iteration"]) == len(res["iterations"]) - 1]
    assert sum(float(r["weight"]) for r in last) == pytest.approx(1.0, rel=1e-9)
    best = min(rows, key=lambda r: float(r["misfit"]))
    assert float(best["bond_material.shear_strength"]) == res["best"]["bond_material.shear_strength"]
    import tomllib

    assert tomllib.loads((out / "best.toml").read_text()) == res["best"]
    report = (out / "report.md").read_text()
    for fig in ("posterior", "tests", "misfit"):
        assert f"figures/{fig}.png" in report and (out / "figures" / f"{fig}.png").stat().st_size > 1000
    # the best set runs as a campaign override
    assert (
        icebond(
            [
                "micro",
                "paper",
                "--out",
                str(out.parent / "camp"),
                "--materials",
                "polyethylene",
                "--rates",
                "high",
                "--saturations",
                "100",
                "--creep-stress-unit",
                "Pa",
                "--end-strain",
                "0.001",
                "--overrides",
                f"polyethylene={out / 'best.toml'}",
            ]
        )
        == 0
    )
    meta = json.loads((out.parent / "camp" / "campaign.json").read_text())
    assert meta["overrides"]["polyethylene"] == res["best"]


@needs_grainlearning
def test_a_restart_keeps_finished_runs_and_gives_the_same_result(truth, tmp_path):
    cfg, out, _ = truth
    again = tmp_path / "again"
    shutil.copytree(out, again)
    last = len(json.loads((out / "calibration.json").read_text())["iterations"]) - 1
    (again / "iterations" / f"iter{last:02d}.json").unlink()  # interrupted in the last iteration,
    for run_dir in sorted((again / "runs" / f"iter{last:02d}").iterdir())[:3]:  # 3 of its runs unfinished
        shutil.rmtree(run_dir)
    kept = {p: p.stat().st_mtime_ns for p in (again / "runs" / "iter00").rglob("summary.json")}
    assert icebond(["micro", "calibrate", str(cfg), "--out", str(again)]) == 0
    a = json.loads((out / "calibration.json").read_text())
    b = json.loads((again / "calibration.json").read_text())
    assert a["parameters"] == b["parameters"] and a["best"] == b["best"]
    assert all(p.stat().st_mtime_ns == t for p, t in kept.items())
    # another config in the same folder is refused in one line
    other = tmp_path / "other.toml"
    other.write_text(cfg.read_text().replace("max_iterations = 3", "max_iterations = 4"))
    assert icebond(["micro", "calibrate", str(other), "--out", str(again)]) == 2


@needs_grainlearning
def test_a_finished_calibration_run_again_rewrites_its_report_and_keeps_its_wall_time(truth, tmp_path):
    """A second run on a finished folder runs nothing: calibration.json keeps the iterations' summed time
    (not the seconds the rerun took), and report.md (regenerated) holds the best sample against its target."""
    cfg, out, peak = truth
    again = tmp_path / "again"
    shutil.copytree(out, again)
    (again / "report.md").unlink()
    before = json.loads((out / "calibration.json").read_text())
    runs = sorted(p.stat().st_mtime_ns for p in (again / "runs").rglob("summary.json"))
    assert icebond(["micro", "calibrate", str(cfg), "--out", str(again)]) == 0
    after = json.loads((again / "calibration.json").read_text())
    assert after["wall_seconds"] == before["wall_seconds"] > 10 * after["wall_seconds_this_invocation"]
    assert sorted(p.stat().st_mtime_ns for p in (again / "runs").rglob("summary.json")) == runs
    report = (again / "report.md").read_text()
    best = after["best_sample"]
    with open(again / "runs" / f"iter{best['iteration']:02d}" / f"s{best['sample']:03d}_pe" / "summary.json") as fh:
        got = json.load(fh)["peak_stress_Pa"]
    row = next(line for line in report.splitlines() if line.startswith("| `pe` peak_stress_Pa |"))
    cells = [c.strip() for c in row.strip("|").split("|")]
    assert cells[1] == f"{peak:.4g} ± {0.05 * peak:.3g}" and cells[2] == f"{got:.4g}"
    assert float(cells[3]) == pytest.approx((got - peak) / (0.05 * peak), rel=1e-2, abs=1e-3)
    assert cells[4] == ("100%" if got != peak else "0%")


@needs_grainlearning
def test_so_far_reports_the_finished_iterations_of_an_unfinished_calibration_and_runs_nothing(truth, tmp_path, capsys):
    """--so-far on a calibration interrupted in its last iteration: the outputs of the iterations before it
    (statistics of the last finished one, "complete": false, the report says so), no run started; on a
    folder with no finished iteration, or none at all, one line and exit 2."""
    cfg, out, _ = truth
    again = tmp_path / "again"
    shutil.copytree(out, again)
    full = json.loads((out / "calibration.json").read_text())
    last = len(full["iterations"]) - 1
    (again / "iterations" / f"iter{last:02d}.json").unlink()
    for name in ("calibration.json", "samples.csv", "best.toml", "report.md"):
        (again / name).unlink()
    runs = sorted(p.stat().st_mtime_ns for p in (again / "runs").rglob("summary.json"))
    assert icebond(["micro", "calibrate", str(cfg), "--out", str(again), "--so-far"]) == 0
    res = json.loads((again / "calibration.json").read_text())
    assert res["complete"] is False and full["complete"] is True
    assert [it["iteration"] for it in res["iterations"]] == list(range(last))
    assert res["wall_seconds"] == sum(it["wall_seconds"] for it in full["iterations"][:last])
    assert res["samples"] == 8 * last and len((again / "samples.csv").read_text().splitlines()) == 1 + 8 * last
    assert f"**Not finished:** {last} of at most 3 iterations" in (again / "report.md").read_text()
    assert sorted(p.stat().st_mtime_ns for p in (again / "runs").rglob("summary.json")) == runs
    capsys.readouterr()
    for k in range(last):
        (again / "iterations" / f"iter{k:02d}.json").unlink()
    assert icebond(["micro", "calibrate", str(cfg), "--out", str(again), "--so-far"]) == 2
    assert "no iteration finished yet" in capsys.readouterr().err
    assert icebond(["micro", "calibrate", str(cfg), "--out", str(tmp_path / "none"), "--so-far"]) == 2
    assert "no calibration there" in capsys.readouterr().err


@needs_grainlearning
def test_failed_runs_get_zero_weight_and_the_calibration_goes_on(tmp_path, capsys):
    """A fixed step far beyond the stable one blows the run up: those samples are recorded as failed,
    weigh nothing, and the stable ones carry the posterior."""
    cfg = tmp_path / "cal.toml"
    cfg.write_text(
        "[calibration]\nruns_per_iteration = 6\nmax_iterations = 1\nseeds = 1\n[parameters]\n"
        '"loading.time_step" = { low = 1e-7, high = 1e-4, scale = "log" }\n'
        '"bond_material.creep_integration" = { choices = ["exact", "explicit"] }\n'
        '[[tests]]\nname = "pe"\n'
        'paper = { material = "polyethylene", rate = "high", saturation = 100 }\n'
        'scale = 0.6\nend_strain = 0.002\nset = { "loading.time_step_control" = "fixed" }\n'
        "peak_stress_Pa = { value = 1.0e5, std = 1.0e4 }\n"
    )
    out = tmp_path / "out"
    assert icebond(["micro", "calibrate", str(cfg), "--out", str(out)]) == 0
    with open(out / "samples.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    failed = [r for r in rows if r["status"] == "failed"]
    assert 0 < len(failed) < len(rows)
    assert all(float(r["weight"]) == 0.0 and r["misfit"] == "" for r in failed)
    assert all(float(r["loading.time_step"]) > 1e-6 for r in failed)
    assert {json.loads(r["bond_material.creep_integration"]) for r in rows} == {"exact", "explicit"}
    res = json.loads((out / "calibration.json").read_text())
    assert len(res["failed_runs"]) == len(failed)
    assert all((out / "runs" / f"{name}.error.txt").is_file() for name in res["failed_runs"])


BAD = [
    ("[calibration]\nruns_per_iteration = 1\nmax_iterations = 2\nseeds = 1\n", "calibration.runs_per_iteration"),
    ("[calibration]\nruns_per_iteration = 4\nmax_iterations = 2\n", "calibration.seeds is missing"),
    ("[calibration]\nruns_per_iteration = 4\nmax_iterations = 2\nseeds = 1\nsamples = 3\n", "calibration.samples"),
    ('[parameters]\n"bond_material.normal_strength" = { low = 3e7, high = 1e6 }\n', "expected low < high"),
    ('[parameters]\n"bond_material.normal_strength" = { low = 0.0, high = 1e6, scale = "log" }\n', 'scale = "log"'),
    ('[parameters]\n"bond_material.normal_strength" = { low = 1e5, high = 1e6, scale = "ln" }\n', "scale"),
    ('[parameters]\n"bond_material.normal_strenght" = { low = 1e5, high = 1e6 }\n', "normal_strenght"),
    ('[parameters]\n"bond_material.normal_strength" = { low = 1e5, high = 1e6, tests = ["x"] }\n', "'x' is not a test"),
    (
        '[[tests]]\nname = "t"\npaper = { material = "steel", rate = "high", saturation = 100 }\npeak_stress_Pa = { max = 1e7 }\n',
        "paper.material",
    ),
    ('[[tests]]\nname = "t"\npaper = { material = "glass", rate = "high", saturation = 100 }\n', "no target"),
    (
        '[[tests]]\nname = "t"\npaper = { material = "glass", rate = "high", saturation = 100 }\npeak_stres_Pa = { max = 1e7 }\n',
        "peak_stres_Pa",
    ),
    (
        '[[tests]]\nname = "t"\npaper = { material = "glass", rate = "high", saturation = 100 }\npeak_stress_Pa = { value = 1e7 }\n',
        "std",
    ),
    (
        '[[tests]]\nname = "t"\npaper = { material = "glass", rate = "high", saturation = 100 }\nbehaviour = "crumbly"\n',
        "behaviour",
    ),
    ('[[tests]]\nname = "t"\ncase = "missing.toml"\npeak_stress_Pa = { max = 1e7 }\n', "no such file"),
    (
        '[calibration]\nruns_per_iteration = 4\nmax_iterations = 2\nseeds = 1\nclass_miss = "smooth"\n',
        "calibration.class_miss",
    ),
    (
        '[[tests]]\nname = "t"\npaper = { material = "glass", rate = "high", saturation = 100 }\ncurve = "c.csv"\n',
        "cannot read",
    ),
]
GOOD = {
    "calibration": "[calibration]\nruns_per_iteration = 4\nmax_iterations = 2\nseeds = 1\n",
    "parameters": '[parameters]\n"bond_material.normal_strength" = { low = 1e6, high = 2e7, scale = "log" }\n',
    "tests": '[[tests]]\nname = "t"\npaper = { material = "glass", rate = "high", saturation = 100 }\n'
    "peak_stress_Pa = { max = 9.95e6 }\n",
}


@pytest.mark.parametrize("text,fragment", BAD, ids=[f"bad{i}" for i in range(len(BAD))])
def test_a_bad_config_is_one_line_and_exit_2(text, fragment, tmp_path, capsys):
    part = (
        "calibration"
        if text.startswith("[calibration]")
        else "parameters"
        if text.startswith("[parameters]")
        else "tests"
    )
    cfg = tmp_path / "cal.toml"
    cfg.write_text("".join(text if k == part else v for k, v in GOOD.items()))
    assert icebond(["micro", "calibrate", str(cfg), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("icebond micro calibrate: error: ") and fragment in err[0], err
    assert not (tmp_path / "out").exists()


def test_among_equal_misfits_the_best_is_the_latest_iterations_heaviest_sample(tmp_path):
    """Bounds and classes met exactly leave many samples at misfit 0: the best is then one the posterior
    holds (the last iteration's largest weight), not the first corner of the first design."""
    from icebond.micro.calibrate import read_config, summarise

    cfg_path = tmp_path / "cal.toml"
    cfg_path.write_text(
        "[calibration]\nruns_per_iteration = 3\nmax_iterations = 2\nseeds = 1\n[parameters]\n"
        '"bond_material.shear_strength" = { low = 5e5, high = 1e7, scale = "log" }\n' + TEST.format(peak=1e6, std=1e5)
    )
    cfg = read_config(cfg_path)
    (tmp_path / "runs").mkdir()

    def it(k, x, misfit, w):
        return {
            "iteration": k,
            "u": [[0.0]] * 3,
            "params": [[v] for v in x],
            "status": ["done"] * 3,
            "misfit": misfit,
            "weights": w,
            "sigma": 1.0,
            "ess": 0.5,
            "wall_seconds": 1.0,
        }

    history = [
        it(0, [5e5, 1e6, 2e6], [0.0, 0.0, 4.0], [0.5, 0.5, 0.0]),
        it(1, [1.1e6, 1.3e6, 9e5], [0.0, 0.0, 0.5], [0.2, 0.7, 0.1]),
    ]
    res = summarise(cfg, history, tmp_path, 2.0)
    assert res["best_sample"] == {"iteration": 1, "sample": 1, "misfit": 0.0}
    assert res["best"]["bond_material.shear_strength"] == 1.3e6
    # a smaller misfit still wins over any weight
    history[1]["misfit"] = [0.1, 0.2, 0.3]
    res = summarise(cfg, history, tmp_path, 2.0)
    assert res["best_sample"]["iteration"] == 0 and res["best_sample"]["sample"] == 0


def test_a_choice_parameter_and_a_relation_from_the_config(tmp_path):
    """A categorical key samples each choice on its own unit interval and reaches the cases as the case
    key takes it; a relation's residual is its bound on the ratio of the two tests' summary numbers."""
    from icebond.micro.calibrate import read_config, sample_items, summarise

    cfg_path = tmp_path / "cal.toml"
    cfg_path.write_text(
        "[calibration]\nruns_per_iteration = 4\nmax_iterations = 1\nseeds = 1\n[parameters]\n"
        '"bond_material.creep_stress_unit" = { choices = ["Pa", "MPa"] }\n'
        '"bond_material.breakage" = { choices = [["normal", "shear", "strain"], ["strain"]] }\n'
        '"bond_material.normal_strength" = { low = 1e6, high = 1e7, scale = "log", also = ["bond_material.shear_strength"] }\n'
        '[[tests]]\nname = "hi"\npaper = { material = "glass", rate = "high", saturation = 100 }\n'
        "peak_stress_Pa = { max = 9.95e6 }\n"
        '[[tests]]\nname = "lo"\npaper = { material = "glass", rate = "low", saturation = 100 }\n'
        "peak_stress_Pa = { max = 9.95e6 }\n"
        '[[relations]]\nratio = ["hi", "lo"]\nof = "youngs_modulus_Pa"\nmin = 0.75\nmax = 1.25\n'
    )
    cfg = read_config(cfg_path)
    unit, breakage = cfg.parameters[:2]
    strength = cfg.parameters[2]
    assert strength.also == ("bond_material.shear_strength",)
    assert [unit.from_u(u) for u in (0.0, 0.99, 1.0, 1.999)] == ["Pa", "Pa", "MPa", "MPa"]
    assert breakage.from_u(1.5) == ("strain",) and unit.to_u("MPa") == 1.5
    items = sample_items(cfg, 0, [["MPa", ("strain",), 2.5e6]])
    assert {it.name for it in items} == {"iter00/s000_hi", "iter00/s000_lo"}
    assert all(
        it.case.bond_material.creep_stress_unit == "MPa"
        and it.case.bond_material.breakage == ["strain"]
        and it.case.bond_material.normal_strength == it.case.bond_material.shear_strength == 2.5e6
        for it in items
    )
    rel = cfg.relations[0]
    assert rel.residual(1.0e8, 1.0e8) == 0.0
    assert rel.residual(2.0e8, 1.0e8) == pytest.approx((2.0 - 1.25) / (0.05 * 1.25))
    assert rel.residual(None, 1.0e8) == 3.0
    history = [
        {
            "iteration": 0,
            "params": [["Pa", ["strain"], 2e6], ["MPa", ["strain"], 3e6], ["MPa", ["normal", "shear", "strain"], 4e6]],
            "u": [[0.5, 1.5, 6.3], [1.5, 1.5, 6.5], [1.5, 0.5, 6.6]],
            "misfit": [2.0, 1.0, None],
            "status": ["done", "done", "failed"],
            "weights": [0.25, 0.75, 0.0],
            "sigma": 1.0,
            "ess": 0.6,
            "wall_seconds": 1.0,
        }
    ]
    (tmp_path / "runs").mkdir()
    res = summarise(cfg, history, tmp_path, 1.0)
    assert res["parameters"]["bond_material.creep_stress_unit"]["probabilities"] == {'"Pa"': 0.25, '"MPa"': 0.75}
    assert res["parameters"]["bond_material.breakage"]["probabilities"] == {
        '["normal", "shear", "strain"]': 0.0,
        '["strain"]': 1.0,
    }
    assert res["best"] == {
        "bond_material.creep_stress_unit": "MPa",
        "bond_material.breakage": ["strain"],
        "bond_material.normal_strength": 3e6,
    }


def test_the_diagnostics_of_summary_json_are_targets_too(tmp_path):
    """A lower bound nothing else gives: the bonds must still carry the loading at the peak (their creep
    rate below the loading rate, summary.json's creep_to_loading_rate_at_peak), else a fast-creeping set
    relaxes a low-rate specimen to nothing and still meets a strength bound from above. A run that leaves
    the ratio undefined (null) misses like any undefined target."""
    from icebond.micro.calibrate import UNDEFINED_MISS, read_config

    cfg_path = tmp_path / "cal.toml"
    cfg_path.write_text(
        "[calibration]\nruns_per_iteration = 3\nmax_iterations = 1\nseeds = 1\n[parameters]\n"
        '"bond_material.creep_A" = { low = 1e-5, high = 0.1, scale = "log" }\n'
        '[[tests]]\nname = "lo"\npaper = { material = "glass", rate = "low", saturation = 100 }\n'
        "creep_to_loading_rate_at_peak = { max = 1.0 }\nplane_capacity_Pa = { min = 1e5 }\n"
    )
    test = read_config(cfg_path).tests[0]
    assert [t.key for t in test.targets] == ["creep_to_loading_rate_at_peak", "plane_capacity_Pa"]
    assert test.residuals({"creep_to_loading_rate_at_peak": 0.4, "plane_capacity_Pa": 2e6}, None) == [0.0, 0.0]
    relaxed = test.residuals({"creep_to_loading_rate_at_peak": 3.0, "plane_capacity_Pa": 2e6}, None)
    assert relaxed[0] == pytest.approx((3.0 - 1.0) / 0.05) and relaxed[1] == 0.0
    assert test.residuals({"creep_to_loading_rate_at_peak": None, "plane_capacity_Pa": 2e6}, None)[0] == UNDEFINED_MISS


def test_a_graded_class_miss_weighs_a_run_by_its_distance_to_the_wanted_class(tmp_path):
    """class_miss = "graded": a run of the wanted class costs nothing; a brittle run wanted softening costs
    BEHAVIOUR_MISS times its distance to softening (less than a constant miss, more for a sharper
    failure); the default keeps the constant miss of the committed calibrations."""
    from icebond.micro.calibrate import BEHAVIOUR_MISS, read_config

    def summary(span):  # a failed run: the 20 % drop within `span` of the peak (elastic strain 0.01)
        return {
            "behaviour": "brittle" if span <= 0.005 else "softening_dilatant",
            "post_peak_drop": 0.6,
            "failure_strain_span": span,
            "elastic_strain_at_peak": 0.01,
            "plastic_strain_at_peak": 0.0,
            "last_to_peak": 0.4,
        }

    text = (
        "[calibration]\nruns_per_iteration = 3\nmax_iterations = 1\nseeds = 1\nCLASS_MISS[parameters]\n"
        '"bond_material.creep_A" = { low = 1e-5, high = 0.1, scale = "log" }\n'
        '[[tests]]\nname = "lo"\npaper = { material = "sand", rate = "low", saturation = 100 }\n'
        'scale = 0.3\nbehaviour = ["softening_dilatant", "ductile_hardening"]\n'
    )
    cfg_path = tmp_path / "cal.toml"
    cfg_path.write_text(text.replace("CLASS_MISS", 'class_miss = "graded"\n'))
    graded = read_config(cfg_path).tests[0]
    cfg_path.write_text(text.replace("CLASS_MISS", ""))
    constant = read_config(cfg_path).tests[0]
    assert graded.residuals(summary(0.008), None) == [0.0] == constant.residuals(summary(0.008), None)
    sharp, gradual = (graded.residuals(summary(s), None)[0] for s in (0.0005, 0.004))
    assert BEHAVIOUR_MISS > sharp > gradual > 0.0
    assert constant.residuals(summary(0.0005), None) == constant.residuals(summary(0.004), None) == [BEHAVIOUR_MISS]


def test_a_scaled_paper_test_keeps_the_strain_rate_on_request_and_the_plan_says_which(tmp_path):
    """scale 0.3 alone keeps the paper's punch speed (3.33x the paper's strain rate, said in the plan);
    keep_strain_rate = true scales the punch speed with the specimen: the paper's strain rate."""
    from icebond.micro.calibrate import base_case, read_config, scale_notes
    from icebond.micro.paper.presets import paper_case

    body = (
        "[calibration]\nruns_per_iteration = 3\nmax_iterations = 1\nseeds = 1\n[parameters]\n"
        '"bond_material.creep_A" = { low = 1e-5, high = 0.1, scale = "log" }\n'
        '[[tests]]\nname = "kept"\npaper = { material = "sand", rate = "low", saturation = 100 }\nscale = 0.3\n'
        "keep_strain_rate = true\npeak_stress_Pa = { max = 9.95e6 }\n"
        '[[tests]]\nname = "fast"\npaper = { material = "sand", rate = "low", saturation = 100 }\nscale = 0.3\n'
        "peak_stress_Pa = { max = 9.95e6 }\n"
    )
    cfg_path = tmp_path / "cal.toml"
    cfg_path.write_text(body)
    cfg = read_config(cfg_path)
    full = paper_case("sand", "low", 100)
    rate = full.loading.punch_velocity / full.packing.specimen_height
    kept, fast = (base_case(cfg, t, 0) for t in cfg.tests)
    assert kept.loading.punch_velocity / kept.packing.specimen_height == pytest.approx(rate, rel=1e-12)
    assert fast.loading.punch_velocity == full.loading.punch_velocity
    notes = scale_notes(cfg)
    assert len(notes) == 1 and "'fast' at scale 0.3" in notes[0] and "3.33x the paper's" in notes[0]
    cfg_path.write_text(body.replace("keep_strain_rate = true", "keep_strain_rate = 1"))
    assert icebond(["micro", "calibrate", str(cfg_path), "--out", str(tmp_path / "o"), "--check"]) == 2


DOCS = Path(__file__).resolve().parents[2] / "docs" / "paper" / "calibrated"


def test_the_recorded_calibrations_of_the_paper_still_read_and_their_sets_land_on_the_paper_cases():
    """docs/paper/calibrated/ is the record of the paper's protocol, and its commands are for users to rerun:
    every calibration config there must still read and build each test's case, and every set it hands to
    `icebond micro paper --overrides` must name case keys that land on that material's case with their
    values (a key renamed in the code would otherwise surface only in the next campaign)."""
    from icebond.micro.calibrate import base_case, read_config
    from icebond.micro.case import with_overrides
    from icebond.micro.cli import read_overrides
    from icebond.micro.paper.presets import MATERIALS

    configs = [p for p in sorted(DOCS.glob("*.toml")) if "[calibration]" in p.read_text(encoding="utf-8")]
    assert {"sand_rate_window.toml", "alpha_alumina_order.toml", "glass_wide.toml"} <= {p.name for p in configs}

    def landed(case, key):
        table, field = key.split(".")
        return getattr(getattr(case, table), field)

    for path in configs:
        cfg = read_config(path)
        for test in cfg.tests:
            case = base_case(cfg, test, 0)
            assert case.packing.seed == 0, (path, test.name)
            for key, value in test.settings.items():  # the test's own `set` keys reach its case
                assert landed(case, key) == value, (path, test.name, key)
    sets = sorted(DOCS.glob("*/best.toml")) + sorted(DOCS.glob("order/*.toml")) + [DOCS / "sand_full_size.toml"]
    assert len(sets) >= 15
    for path in sets:
        name = path.parent.name if path.name == "best.toml" else path.stem
        material = next(m for m in MATERIALS if name.startswith(m))
        keys = read_overrides(path)["*"]
        assert "bond_material.normal_strength" in keys or "bond_material.fracture_strain" in keys, path
        case = with_overrides(campaign_case(material, "high", 100), keys, source=str(path))
        for key, value in keys.items():
            got = landed(case, key)
            assert (list(got) if isinstance(value, list) else got) == value, (path, key, got)
