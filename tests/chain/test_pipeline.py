"""`icebond pipeline`: the whole chain end to end, stage reuse, --from, config errors, --quiet, a real
SIGINT during the experiments, the 2-rank job, and the HTML report as a browser shows it.

One small pipeline (1 packing seed, coarse shaft mesh) is run once for the module; the tests that re-run
it work on copies of its folder (the stage hashes do not depend on where the folder is). Its experiments
stage goes on from the session's quick set (tests/conftest.py: the same runs, finished by an earlier
invocation, as an interrupted pipeline leaves them; the report is the same as a pipeline that ran them,
measured byte for byte), so the set runs once per session; the SIGINT and 2-rank tests run some of
its runs again.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import tomllib

from icebond.coupling import pipeline
from icebond.coupling.pipeline.config import read_config, stage_hashes
from icebond.coupling.pipeline.report import RUN_MARKER

SMALL = """\
[micro]
vtk_frames = 3
[experiments]
seeds = 1
[macro]
radial_elements = 4
angular_elements = 4
vtk_frames = 2
"""
ENV = {k: v for k, v in os.environ.items() if not k.startswith(("PMI_", "HYDRA_", "MPI"))}
ENV.update(NUMBA_NUM_THREADS="1", OMP_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1")
CLI = [sys.executable, "-m", "icebond.coupling.cli", "pipeline"]
STAGE_NAMES = ["micro", "experiments", "fit", "macro"]


def result_part(path: Path) -> str:
    """The report without its run information (which stages ran in this run, wall times, dates)."""
    text = Path(path).read_text(encoding="utf-8")
    assert text.count(RUN_MARKER) == 1
    return text.split(RUN_MARKER)[0]


@pytest.fixture(scope="module")
def config(tmp_path_factory) -> Path:
    p = tmp_path_factory.mktemp("cfg") / "small.toml"
    p.write_text(SMALL)
    return p


def interrupted_experiments(quick_set, config: Path, out: Path, drop=()) -> None:
    """out/.experiments.partial as an interrupted pipeline of `config` leaves it: the quick set's runs
    less those in drop, under the experiments stage's inputs hash."""
    from icebond.common.atomic import write_json

    folder = quick_set.copy_to(out / ".experiments.partial", drop=drop, index=False)
    write_json(
        folder / "stage_inputs.json",
        {"stage": "experiments", "inputs_sha256": stage_hashes(read_config(config))["experiments"]},
    )


@pytest.fixture(scope="module")
def base(tmp_path_factory, config, quick_set) -> Path:
    out = tmp_path_factory.mktemp("pipeline") / "run"
    interrupted_experiments(quick_set, config, out)
    assert pipeline.main([str(config), "--out", str(out), "--quiet"]) == 0
    return out


def copy_of(base: Path, tmp_path: Path) -> Path:
    dst = tmp_path / "run"
    shutil.copytree(base, dst)
    return dst


def with_macro(config: Path, tmp_path: Path, **keys) -> Path:
    text = config.read_text().replace(
        "[macro]\n", "[macro]\n" + "".join(f"{k} = {json.dumps(v)}\n" for k, v in keys.items())
    )
    p = tmp_path / "changed.toml"
    p.write_text(text)
    return p


# --- end to end ---------------------------------------------------------------------------------------------


def test_the_pipeline_runs_end_to_end_and_writes_the_report(base, config):
    for f in (
        "report.md",
        "report.html",
        "log.txt",
        "stages.json",
        "fit/card.toml",
        "fit/card.json",
        "micro/case.toml",
        "micro/particles.pvd",
        "micro/bonds.pvd",
        "experiments/experiments.json",
        "macro/macro.json",
        "macro/shaft/fields.pvd",
        "macro/shaft/design.json",
    ):
        assert (base / f).is_file(), f
    assert not list(base.glob(".*.partial"))
    md, page = (base / "report.md").read_text(), (base / "report.html").read_text()
    for text in (md, page):
        for needle in (
            "Lamé–Clapeyron",
            "Domke",
            "deformation criterion",
            "Hold-out errors",
            "Fit errors",
            "Uncertainty (seed to seed)",
            "macro/shaft/fields.pvd",
            "micro/particles.pvd",
            "norton-branches",
        ):
            assert needle in text, needle
    # every figure of the Markdown report is a file in the folder; the HTML page embeds them all
    figs = [line.split("](")[1].rstrip(")") for line in md.splitlines() if line.startswith("![")]
    assert len(figs) >= 8 and all((base / f).is_file() for f in figs)
    assert page.count('src="data:image/png;base64,') == len(figs)
    assert page.count("src=") == len(figs) and "<link" not in page and "<script" not in page
    # the shaft runs inside the card's validity: the card's longest fitted time, a pressure whose
    # elastic Lame stress lies inside the card's stress range
    card = tomllib.loads((base / "fit" / "card.toml").read_text())
    macro = json.loads((base / "macro" / "macro.json").read_text())
    m, val = macro["model"], card["validity"]
    assert card["provenance"]["time_scale"] == 200.0
    assert m["duration"] == pytest.approx(val["time_s"][1], rel=1e-12)
    a, b, p, nu = m["inner_radius"], m["outer_radius"], m["pressure"], card["elastic"]["poisson"]
    lame_vm = 2 * p * b * b / (b * b - a * a) * (1 - nu + nu * nu) ** 0.5
    assert 0.4 * val["stress_Pa"][1] < lame_vm <= 0.5 * val["stress_Pa"][1]
    assert macro["validity"]["within_validity"] and macro["validity"]["warnings"] == []
    assert macro["convergence_t0_m"] == pytest.approx(macro["lame_convergence_m"], rel=0.05)  # coarse mesh
    assert macro["convergence_end_m"] > macro["convergence_t0_m"]
    for key in ("lame_clapeyron_thickness_m", "domke_thickness_m", "deformation_criterion_thickness_m"):
        assert key in macro["design"]
    # the default allowable convergence (5 % of a) gives a verdict that says something: a thickness
    assert macro["design"]["allowable_convergence_m"] == pytest.approx(0.05 * a, rel=1e-12)
    need = macro["design"]["deformation_criterion_thickness_m"]
    assert need is not None and 0 < need < 50 * a
    verdict = next(line for line in md.splitlines() if line.startswith("**Verdict:**"))
    assert f"asks for at least {need:.4g} m" in verdict and ("within" in verdict) == (
        macro["convergence_end_m"] <= 0.05 * a
    )
    # the hashes on record are those of the config's stages
    stages = json.loads((base / "stages.json").read_text())
    expected = stage_hashes(read_config(config))
    assert list(stages["stages"]) == STAGE_NAMES and stages["last_run"]["ran"] == STAGE_NAMES
    for name in STAGE_NAMES:
        rec = json.loads((base / name / "stage.json").read_text())
        assert rec["inputs_sha256"] == stages["stages"][name]["inputs_sha256"] == expected[name]
    log = (base / "log.txt").read_text()
    assert "[experiments] phase 1" in log and "[macro] running" in log
    assert log.rstrip().splitlines()[-1].startswith("icebond pipeline: ")


def test_a_second_run_reuses_every_stage_and_writes_the_same_report(base, config, tmp_path, capsys):
    out = copy_of(base, tmp_path)
    before = (out / "experiments" / "experiments.json").stat().st_mtime_ns
    assert pipeline.main([str(config), "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    for name in STAGE_NAMES:
        assert f"[{name}] reused: its inputs did not change" in printed
    assert printed.rstrip().splitlines()[-1].endswith("ran: none; reused: micro, experiments, fit, macro")
    assert (out / "experiments" / "experiments.json").stat().st_mtime_ns == before
    assert result_part(out / "report.md") == result_part(base / "report.md")
    assert result_part(out / "report.html") == result_part(base / "report.html")
    assert json.loads((out / "stages.json").read_text())["last_run"]["reused"] == STAGE_NAMES


def test_changing_a_macro_parameter_reruns_the_shaft_only(base, config, tmp_path, capsys):
    out = copy_of(base, tmp_path)
    cfg = with_macro(config, tmp_path, pressure=3.0e5)
    assert pipeline.main([str(cfg), "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "ran: macro; reused: micro, experiments, fit" in printed
    assert "[macro] running: its inputs changed" in printed
    assert json.loads((out / "macro" / "macro.json").read_text())["model"]["pressure"] == 3.0e5
    assert (out / "experiments" / "experiments.json").read_bytes() == (
        base / "experiments" / "experiments.json"
    ).read_bytes()
    assert "earth pressure p | 0.3 MPa | [macro] pressure" in (out / "report.md").read_text()


@pytest.mark.slow
def test_from_fit_reruns_the_fit_and_the_shaft_to_the_same_result(base, config, tmp_path, capsys):
    out = copy_of(base, tmp_path)
    assert pipeline.main([str(config), "--out", str(out), "--from", "fit"]) == 0
    printed = capsys.readouterr().out
    assert "[fit] running: forced by --from fit" in printed and "[macro] running: forced by --from fit" in printed
    assert "ran: fit, macro; reused: micro, experiments" in printed
    # the fit is deterministic: the same card (but for its date and folder) and the same report
    assert result_part(out / "report.md") == result_part(base / "report.md")
    assert result_part(out / "report.html") == result_part(base / "report.html")


@pytest.mark.parametrize("edit", ["youngs_modulus", "corrupt"])
def test_an_edited_stage_output_is_refused_not_mixed(edit, base, config, tmp_path, capsys):
    """A hand-edited (or broken) card is neither used beside shaft results made with the original, nor
    silently replaced: one line naming the file and the way out, exit 2, nothing rerun."""
    out = copy_of(base, tmp_path)
    card = out / "fit" / "card.toml"
    text = card.read_text()
    if edit == "corrupt":
        card.write_text(text[: len(text) // 2] + "\n[[[")
    else:
        e = tomllib.loads(text)["elastic"]["youngs_modulus"]
        card.write_text(text.replace(f"youngs_modulus = {e!r}", f"youngs_modulus = {2 * e!r}", 1))
        assert card.read_text() != text
    assert pipeline.main([str(config), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "[fit] fit/card.toml changed after the stage wrote it" in err[0], err
    assert "--from fit" in err[0]
    assert result_part(out / "report.md") == result_part(base / "report.md")  # the old report stays
    assert (out / "macro" / "macro.json").read_bytes() == (base / "macro" / "macro.json").read_bytes()


@pytest.mark.parametrize(
    "gone,ran",
    [("macro/shaft/fields.pvd", "macro"), ("micro/curve.csv", "micro"), ("fit/plots/report.txt", "fit, macro")],
)
@pytest.mark.slow
def test_a_missing_stage_output_reruns_that_stage_and_what_reads_it(gone, ran, base, config, tmp_path, capsys):
    out = copy_of(base, tmp_path)
    (out / gone).unlink()
    assert pipeline.main([str(config), "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    stage = gone.split("/")[0]
    assert f"[{stage}] running: 1 of its output files are missing ({gone})" in printed
    assert printed.rstrip().splitlines()[-1].split("ran: ")[1].startswith(f"{ran};")
    if ran == "fit, macro":  # the shaft read the card the fit replaced
        assert "[macro] running: the fit stage it reads ran again since" in printed
    assert (out / gone).is_file()
    assert result_part(out / "report.md") == result_part(base / "report.md")


def test_a_duration_outside_the_cards_validity_is_refused_naming_the_key(base, config, tmp_path, capsys):
    out = copy_of(base, tmp_path)
    t_max = tomllib.loads((base / "fit" / "card.toml").read_text())["validity"]["time_s"][1]
    cfg = with_macro(config, tmp_path, duration=10 * t_max)
    assert pipeline.main([str(cfg), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "[macro] duration = " in err[0] and "allow_extrapolation = true" in err[0]
    assert result_part(out / "report.md") == result_part(base / "report.md")  # the old report stays


# --- configuration errors -------------------------------------------------------------------------------------

BAD = [
    ("[foo]\nx = 1\n", "unknown table [foo]"),
    ("[macro]\ndurration = 5.0\n", "[macro] unknown key durration = 5.0"),
    ('[macro]\nduration = "long"\n', '[macro] duration = "long": expected a number'),
    ("[macro]\nduration = -1.0\n", "[macro] duration = -1.0: expected a finite number > 0"),
    ('[micro]\nmaterial = "steel"\n', '[micro] material = "steel": expected one of'),
    ("[micro]\nsaturation = 50\n", "[micro] saturation = 50: expected one of [100, 75]"),
    ("[micro]\nscale = 0.3\n", "[micro] scale = 0.3: expected a number in [0.54, 1]"),
    ('[micro]\ncase = "missing.toml"\n', '[micro] case = "missing.toml": expected an existing case file'),
    ('[micro]\ncase = "c.toml"\nrate = "low"\n', '[micro] rate = "low": expected no rate with case'),
    ("[experiments]\nseeds = 0\n", "[experiments] seeds = 0: expected an integer >= 1"),
    ('[experiments]\nquick = "yes"\n', '[experiments] quick = "yes": expected true or false'),
    ('[fit]\nlaw = "kelvin"\n', '[fit] law = "kelvin": expected one of'),
    ("[fit]\ntime_scale = 0\n", "[fit] time_scale = 0: expected a finite number > 0"),
    ("[macro]\nouter_radius = 2.0\n", "[macro] outer_radius = 2.0: expected a radius > inner_radius"),
    ("[macro]\nradial_elements = 2.5\n", "[macro] radial_elements = 2.5: expected an integer"),
    ("[macro]\nangular_elements = 3\n", "[macro] angular_elements = 3: expected an even integer >= 2"),
    ("[macro]\npressure = -1e5\n", "[macro] pressure = -100000.0: expected a finite pressure >= 0"),
    ("quick = true\n", "quick = true: expected the tables [micro], [experiments], [fit], [macro]"),
    ("macro = 3\n", "macro = 3: expected a table [macro]"),
    ("[micro\n", "not valid TOML"),
]


@pytest.mark.parametrize("text,expected", BAD, ids=[b[1].split(":")[0][:40] for b in BAD])
def test_a_malformed_config_stops_with_one_line_naming_the_key(text, expected, tmp_path, capsys):
    cfg = tmp_path / "bad.toml"
    cfg.write_text(text)
    (tmp_path / "c.toml").write_text("")
    assert pipeline.main([str(cfg), "--out", str(tmp_path / "out")]) == 2
    captured = capsys.readouterr()
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1 and captured.out == "", captured
    assert lines[0].startswith(f"icebond pipeline: error: {cfg}: ") and expected in lines[0], lines[0]
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == ["log.txt"]  # nothing ran
    assert lines[0] in (tmp_path / "out" / "log.txt").read_text()


def test_a_missing_config_file_and_a_file_as_out_are_refused(tmp_path, capsys):
    assert pipeline.main([str(tmp_path / "none.toml"), "--out", str(tmp_path / "out")]) == 2
    assert "none.toml: no such config file" in capsys.readouterr().err
    (tmp_path / "file").write_text("keep")
    assert pipeline.main(["--out", str(tmp_path / "file")]) == 2
    assert "expected a folder" in capsys.readouterr().err and (tmp_path / "file").read_text() == "keep"


def test_the_default_config_is_the_quick_set_and_its_scale_reaches_the_experiments():
    from icebond.coupling.experiments import Plan, _base_case
    from icebond.micro.case import case_to_toml

    cfg = read_config(None)
    t = cfg.tables
    assert (t["micro"]["material"], t["micro"]["scale"], t["experiments"]["seeds"]) == ("polyethylene", 0.6, 2)
    assert t["experiments"]["quick"] and t["fit"] == {"law": "norton-branches", "time_scale": 200.0}
    assert t["macro"]["pressure"] is None and t["macro"]["duration"] is None  # derived from the card
    # run_experiments shrinks a case file by the quick set's scale: the pipeline hands it one that
    # comes out as the micro stage's agglomerate
    pre = pipeline.experiments_base_case(cfg.case, quick=True)
    import tempfile

    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "base.toml"
        path.write_text(case_to_toml(pre))
        got = _base_case(path, Plan.quick()).packing
    want = cfg.case.packing
    for k in ("specimen_diameter", "specimen_height", "porosity", "particle_diameter"):
        assert getattr(got, k) == pytest.approx(getattr(want, k), rel=1e-12), k
    # a stage's hash changes with its own table and every table before it, never with the later ones
    h0 = stage_hashes(cfg)
    cfg.tables["macro"]["inner_radius"] = 2.0
    h1 = stage_hashes(cfg)
    assert [h0[s] == h1[s] for s in STAGE_NAMES] == [True, True, True, False]
    cfg.tables["fit"]["time_scale"] = 100.0
    h2 = stage_hashes(cfg)
    assert [h1[s] == h2[s] for s in STAGE_NAMES] == [True, True, False, False]


# --- the command as a user runs it -----------------------------------------------------------------------------


def test_quiet_prints_only_the_final_line(base, config, tmp_path):
    out = copy_of(base, tmp_path)
    cfg = with_macro(config, tmp_path, pressure=4.0e5)  # the shaft runs again and would talk
    r = subprocess.run(
        CLI + [str(cfg), "--out", str(out), "--quiet"], env=ENV, capture_output=True, text=True, timeout=300
    )
    assert r.returncode == 0, r.stderr
    assert r.stderr == ""
    lines = r.stdout.splitlines()
    assert len(lines) == 1 and lines[0].startswith("icebond pipeline: ") and "ran: macro;" in lines[0]
    log = (out / "log.txt").read_text()
    assert "[macro] running: its inputs changed" in log and log.rstrip().endswith(lines[0])


@pytest.mark.slow
def test_sigint_during_the_experiments_then_a_rerun_gives_the_uninterrupted_report(base, config, tmp_path, quick_set):
    out = tmp_path / "run"
    interrupted_experiments(quick_set, config, out, drop=quick_set.SLOW_RATE_RUNS)  # two rate tests to run
    p = subprocess.Popen(
        CLI + [str(config), "--out", str(out), "--quiet"],
        env=ENV,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    log = out / "log.txt"
    t_end = time.monotonic() + 240
    # the first of the two has finished (with the one an earlier run finished: 2 done), the second is under way
    while time.monotonic() < t_end and p.poll() is None:
        if log.is_file() and "[batch] 2 done" in log.read_text():
            break
        time.sleep(0.1)
    time.sleep(0.5)
    assert p.poll() is None, p.communicate()
    p.send_signal(signal.SIGINT)
    stdout, stderr = p.communicate(timeout=120)
    assert p.returncode == 130, stderr
    # quiet: nothing on stdout, the one error line on stderr (the log has the stages' lines)
    assert stdout == "" and stderr.count("\n") == 1 and "interrupted; run the same command again" in stderr
    assert "[micro] done" in log.read_text() and stderr.strip() in log.read_text()
    assert (out / "micro" / "stage.json").is_file()  # the micro stage had finished
    assert not (out / "experiments").exists() and (out / ".experiments.partial").is_dir()
    r = subprocess.run(CLI + [str(config), "--out", str(out)], env=ENV, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    assert "[micro] reused" in r.stdout and "[experiments] running: going on from an interrupted run" in r.stdout
    assert "finished in an earlier run: skipped" in r.stdout
    assert result_part(out / "report.md") == result_part(base / "report.md")
    assert result_part(out / "report.html") == result_part(base / "report.html")


@pytest.mark.slow
def test_two_ranks_farm_the_experiments_to_the_same_report(base, config, tmp_path, quick_set):
    """The experiments stage interrupted with the creep tests left (3 of 8 runs), gone on with on 2 ranks:
    the two ranks farm them, and fit and shaft follow, to the 1-rank report. (The creep tests alone: the
    two slow rate tests, farmed in phase 1, added 7 s of runs and nothing the second phase's farm lacks.)"""
    out = copy_of(base, tmp_path)
    for name in ("experiments", "fit", "macro"):
        shutil.rmtree(out / name)
    creep = [d.name for d in (quick_set.folder / "runs").iterdir() if d.name.startswith("creep_")]
    interrupted_experiments(quick_set, config, out, drop=creep)
    mpiexec = str(Path(sys.executable).parent / "mpiexec")
    if not Path(mpiexec).is_file():
        pytest.skip("no mpiexec next to the interpreter")
    r = subprocess.run(
        [mpiexec, "-n", "2"] + CLI + [str(config), "--out", str(out)],
        env=ENV,
        capture_output=True,
        text=True,
        timeout=400,
    )
    assert r.returncode == 0, r.stderr
    assert r.stdout.count("icebond pipeline: ") == 1  # rank 0 alone prints
    assert "ran: experiments, fit, macro; reused: micro" in r.stdout
    batch = json.loads((out / "experiments" / "runs" / "batch.json").read_text())
    # runs/batch.json is the second phase's: the 3 creep tests run, the relaxation and confined tests kept
    assert batch["ranks"] == 2 and batch["cases"] == 5 and batch["skipped_as_finished"] == 2
    assert result_part(out / "report.md") == result_part(base / "report.md")


# --- the report as a person sees it ------------------------------------------------------------------------------


def _chromium() -> str | None:
    for name in ("chromium", "chromium-browser", "google-chrome", "google-chrome-stable"):
        if path := shutil.which(name):
            return path
    return None


NEEDS_BROWSER = pytest.mark.skipif(
    _chromium() is None and not os.environ.get("ICEBOND_REQUIRE_BROWSER"),
    reason="no Chromium (chromium, chromium-browser, google-chrome); .ci/run installs "
    "it and sets ICEBOND_REQUIRE_BROWSER, so there the test runs",
)

# appended to a copy of report.html: once the page has loaded, every figure's state and the page's
# width against the window's go into the DOM, which --dump-dom prints
_PROBE = """<script>window.addEventListener('load', function () {
  var imgs = Array.from(document.images);
  var ok = imgs.filter(function (i) { return i.complete && i.naturalWidth > 0; }).length;
  var d = document.documentElement;
  document.body.setAttribute('data-probe', 'images=' + ok + '/' + imgs.length + ' scroll=' + d.scrollWidth +
                             ' client=' + d.clientWidth);
});</script></body>"""


@NEEDS_BROWSER
def test_the_html_report_loads_every_figure_without_horizontal_overflow(base, tmp_path):
    """A real browser, headless, at a laptop's 1200 px: every embedded figure decodes, and nothing is wider
    than the window (no horizontal scroll bar)."""
    import re

    assert _chromium() is not None, "ICEBOND_REQUIRE_BROWSER is set but no Chromium is installed"
    page = tmp_path / "probe.html"
    page.write_text((base / "report.html").read_text(encoding="utf-8").replace("</body>", _PROBE, 1), encoding="utf-8")
    r = subprocess.run(
        [
            _chromium(),
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            f"--user-data-dir={tmp_path / 'p'}",
            "--window-size=1200,900",
            "--virtual-time-budget=10000",
            "--dump-dom",
            page.as_uri(),
        ],
        capture_output=True,
        text=True,
        timeout=180,
    )
    m = re.search(r'data-probe="images=(\d+)/(\d+) scroll=(\d+) client=(\d+)"', r.stdout)
    assert m, (r.stdout[-500:], r.stderr[-2000:])
    ok, n, scroll, client = map(int, m.groups())
    figs = (base / "report.md").read_text().count("![")
    assert n == figs and ok == n, (ok, n, figs)
    assert scroll <= client, f"the page is {scroll} px wide in a {client} px window"


@NEEDS_BROWSER
def test_the_html_report_renders_in_headless_chromium(base, tmp_path):
    import numpy as np
    from PIL import Image

    png = tmp_path / "report.png"
    r = subprocess.run(
        [
            _chromium(),
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--hide-scrollbars",
            f"--user-data-dir={tmp_path / 'profile'}",
            "--window-size=1200,9000",
            f"--screenshot={png}",
            (base / "report.html").resolve().as_uri(),
        ],
        capture_output=True,
        text=True,
        timeout=180,
    )
    assert png.is_file(), r.stderr
    if os.environ.get("ICEBOND_KEEP_RENDER"):
        shutil.copy(png, os.environ["ICEBOND_KEEP_RENDER"])
    img = np.asarray(Image.open(png).convert("RGB")).astype(int)
    assert img.shape[:2] == (9000, 1200)
    inked = np.flatnonzero((img < 235).any(axis=2).any(axis=1))
    assert inked.size and inked.max() > 4000  # the page is long: figures are shown, not broken

    # the section headings' blue and the figures' colours (matplotlib's C0 blue, C1 orange) are there
    def share(rgb, tol=12):
        return np.mean(np.all(np.abs(img - np.array(rgb)) <= tol, axis=2))

    assert share((44, 93, 143)) > 1e-5  # h2 headings #2c5d8f
    assert share((31, 119, 180)) > 1e-4  # C0 lines and markers in the embedded PNGs
    assert share((255, 127, 14)) > 1e-5  # C1
