"""Before a command runs long it says what it will do and about how long that takes; --check stops there
(exit 0, nothing written); above a documented limit it refuses in one line unless --yes."""

from __future__ import annotations

import pytest
from cards import NORTON_CARD  # tests/cards.py

from icebond.coupling.cli import main as icebond
from icebond.micro.compression import build
from icebond.micro.estimate import estimate_case
from icebond.micro.paper.presets import paper_case

CASE_ARGS = ["--material", "polyethylene", "--scale", "0.6"]


@pytest.fixture
def files(tmp_path, capsys):
    assert icebond(["micro", "case"] + CASE_ARGS) == 0
    case = tmp_path / "case.toml"
    case.write_text(capsys.readouterr().out.replace("end_strain = 0.06", "end_strain = 0.01"))
    (tmp_path / "batch.toml").write_text(
        '[[cases]]\nname = "a"\nfile = "case.toml"\n[[cases]]\nname = "b"\nfile = "case.toml"\n'
    )
    (tmp_path / "card.toml").write_text(NORTON_CARD)
    (tmp_path / "silo.toml").write_text(
        'model = "silo"\n[silo]\nradius = 3.0\nheight = 15.0\ndensity = 1700.0\n'
        "wall_friction = 0.35\nduration = 1000.0\n"
    )
    (tmp_path / "cal.toml").write_text(
        "[calibration]\nruns_per_iteration = 4\nmax_iterations = 2\nseeds = 1\n"
        '[parameters]\n"bond_material.shear_strength" = { low = 1e6, high = 1e7 }\n'
        '[[tests]]\nname = "t"\ncase = "case.toml"\npeak_stress_Pa = { max = 9.95e6 }\n'
    )
    return tmp_path


SHAFT = ["--inner-radius", "3", "--outer-radius", "5", "--pressure", "1e5", "--duration", "10"]
CHECKS = [
    ("micro run", ["micro", "run", "{case}", "--out", "{out}"], "icebond micro run"),
    ("micro batch", ["micro", "batch", "{batch}", "--out", "{out}"], "icebond micro batch"),
    ("micro paper", ["micro", "paper", "--out", "{out}", "--quick"], "icebond micro paper"),
    ("micro calibrate", ["micro", "calibrate", "{cal}", "--out", "{out}"], "icebond micro calibrate"),
    (
        "coupling experiments",
        ["coupling", "experiments", "{case}", "--quick", "--out", "{out}"],
        "icebond coupling experiments",
    ),
    ("macro shaft", ["macro", "shaft", "--card", "{card}", *SHAFT, "--out", "{out}"], "icebond macro shaft"),
    ("macro run", ["macro", "run", "{silo}", "--card", "{card}", "--out", "{out}"], "icebond macro run"),
    ("pipeline", ["pipeline", "--out", "{out}"], "icebond pipeline"),
]


def _argv(argv, files):
    return [
        a.format(
            case=files / "case.toml",
            batch=files / "batch.toml",
            cal=files / "cal.toml",
            card=files / "card.toml",
            silo=files / "silo.toml",
            out=files / "out",
        )
        for a in argv
    ]


@pytest.mark.parametrize("name,argv,prefix", CHECKS, ids=[c[0] for c in CHECKS])
def test_check_prints_the_plan_and_runs_nothing(name, argv, prefix, files, capsys):
    assert icebond(_argv(argv, files) + ["--check"]) == 0
    captured = capsys.readouterr()
    text = captured.out + captured.err
    assert f"{prefix}: plan: " in text and f"{prefix}: plan: about " in text and f"{prefix}: check: valid" in text
    assert not (files / "out").exists()


LIMITS = [
    (
        "frames",
        ["micro", "run", "{case}", "--out", "{out}"],
        "ParaView frames",
        "vtk_frames = 20",
        "vtk_frames = 100000",
    ),
    (
        "seeds",
        ["coupling", "experiments", "{case}", "--quick", "--seeds", "1000000", "--out", "{out}"],
        "runs",
        None,
        None,
    ),
    (
        "elements",
        ["macro", "shaft", "--card", "{card}", *SHAFT, "--radial-elements", "100000", "--out", "{out}"],
        "elements",
        None,
        None,
    ),
]


@pytest.mark.parametrize("name,argv,what,old,new", LIMITS, ids=[x[0] for x in LIMITS])
def test_above_a_limit_it_refuses_unless_yes(name, argv, what, old, new, files, capsys):
    if old is not None:
        case = files / "case.toml"
        case.write_text(case.read_text().replace(old, new))
    assert icebond(_argv(argv, files)) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1].endswith("above the limit; give --yes to run it anyway, or --check to see the plan only")
    assert what in err[-1] and "error:" in err[-1]
    assert not (files / "out").exists()
    assert icebond(_argv(argv, files) + ["--yes", "--check"]) == 0  # --yes lifts it (--check: still nothing run)


def test_the_pipeline_refuses_absurd_frames_in_its_config(tmp_path, capsys):
    cfg = tmp_path / "chain.toml"
    cfg.write_text("[macro]\nvtk_frames = 100000\n")
    assert icebond(["pipeline", str(cfg), "--out", str(tmp_path / "out"), "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "[macro] ParaView frames" in err[0]


@pytest.mark.parametrize(
    "material,scale", [("polyethylene", 1.0), ("glass", 1.0), ("alpha_alumina", 1.0), ("sand", 0.3)]
)
def test_the_estimate_is_the_built_specimen_within_its_stated_accuracy(material, scale):
    """The counts from the volume and porosity and the step from one particle and its bonds, against the
    built specimen and its proposed step: particles within 2 %, the step within a factor of 2."""
    case = paper_case(material, "high", 100, scale=scale)
    e = estimate_case(case)
    test = build(case)
    assert abs(e["particles"] / test.n_particles - 1) < 0.02
    assert 0.5 < e["dt_s"] / test.sim.dt < 2.0
