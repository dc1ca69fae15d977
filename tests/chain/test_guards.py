"""Data-loss and guard defects (issue 'nothing silent', section 1): no command overwrites its inputs or a
file it did not write, and every table of a card is typed, so that [validity] cannot be misread.

Each test runs the real command-line entry in-process on files written here and checks the one error
line, the exit code, and that the files that were there are byte for byte as before.
"""

from __future__ import annotations

import hashlib
from pathlib import Path

import pytest
from cards import NORTON_CARD  # tests/cards.py

from icebond.coupling.cli import main as icebond
from icebond.coupling.synthetic import write_synthetic_experiments
from icebond.macro.card import MaterialCard

TRUE = MaterialCard.from_dict(
    {
        "law": "norton-branches",
        "elastic": {"youngs_modulus": 3.0e8, "poisson": 0.3},
        "branches": {"weights": [0.4, 0.3], "rates": [1.0, 30.0], "n": 1.0},
        "strength": {"sigma_0": 3.0e6, "rate_0": 0.1, "k": 0.1},
    }
)


def digests(folder) -> dict:
    return {
        str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(folder.rglob("*"))
        if p.is_file()
    }


def one_error_line(capsys, *fragments) -> str:
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    assert "Traceback" not in err
    for f in fragments:
        assert f in err, (f, err)
    return err


@pytest.fixture(scope="module")
def experiments(tmp_path_factory):
    folder = tmp_path_factory.mktemp("exp")
    write_synthetic_experiments(folder, TRUE, [0], [0.01, 1.0], [1e6], [0.004], points=60, confined=False)
    return folder


def test_fit_refuses_to_overwrite_the_experiment_index(experiments, capsys):
    before = digests(experiments)
    assert icebond(["coupling", "fit", str(experiments), "--out", str(experiments / "experiments.toml")]) == 2
    one_error_line(capsys, "experiments.json", "is an input")
    assert digests(experiments) == before  # nothing replaced, nothing added


def test_fit_refuses_to_overwrite_a_file_it_did_not_write(experiments, tmp_path, capsys):
    notes = tmp_path / "notes.json"
    notes.write_text('{"mine": true}\n')
    assert icebond(["coupling", "fit", str(experiments), "--out", str(tmp_path / "notes.toml")]) == 2
    one_error_line(capsys, "notes.json", "is not a card written by 'icebond coupling fit'")
    assert notes.read_text() == '{"mine": true}\n'
    assert not (tmp_path / "notes.toml").exists()


def test_fit_refuses_a_json_card_path_before_fitting(experiments, tmp_path, capsys):
    assert icebond(["coupling", "fit", str(experiments), "--out", str(tmp_path / "card.json")]) == 2
    one_error_line(capsys, "--out", "expected a .toml path")
    assert list(tmp_path.iterdir()) == []


def test_fit_overwrites_its_own_card(experiments, tmp_path, capsys):
    out = tmp_path / "card.toml"
    assert icebond(["coupling", "fit", str(experiments), "--out", str(out)]) == 0
    first = out.read_text()
    assert icebond(["coupling", "fit", str(experiments), "--out", str(out)]) == 0  # a rerun replaces it
    assert out.with_suffix(".json").is_file() and out.read_text().split("date")[0] == first.split("date")[0]


# --- typed cards ---------------------------------------------------------------------------------------

BAD_TABLES = [
    ("time_s_string", '[validity]\ntime_s = "12 s"\n', ["validity.time_s", '"12 s"', "range [low, high]"]),
    ("time_s_word", '[validity]\ntime_s = [0.0, "forever"]\n', ["validity.time_s", "forever"]),
    ("time_s_reversed", "[validity]\ntime_s = [20.0, 1.0]\n", ["validity.time_s", "reversed"]),
    ("time_s_one_number", "[validity]\ntime_s = 12.0\n", ["validity.time_s", "12.0"]),
    ("time_s_three", "[validity]\ntime_s = [0.0, 1.0, 2.0]\n", ["validity.time_s"]),
    ("time_s_nan", "[validity]\ntime_s = [0.0, nan]\n", ["validity.time_s", "nan"]),
    ("time_s_inf", "[validity]\ntime_s = [0.0, inf]\n", ["validity.time_s", "inf"]),
    ("stress_negative", "[validity]\nstress_Pa = [-1.0, 1e6]\n", ["validity.stress_Pa", ">= 0"]),
    ("validity_unknown_key", "[validity]\ntime_sec = [0.0, 10.0]\n", ["validity.time_sec", "did you mean 'time_s'"]),
    ("validity_not_table", 'validity = "always"\n', ["validity"]),
    ("confined_not_bool", "[validity]\nconfined_tests = 1\n", ["validity.confined_tests", "true or false"]),
    ("misspelt_table", "[validty]\ntime_s = [0.0, 10.0]\n", ["[validty]", "did you mean [validity]"]),
    ("time_scale_string", '[provenance]\ntime_scale = "200"\n', ["provenance.time_scale", '"200"']),
    ("time_scale_zero", "[provenance]\ntime_scale = 0.0\n", ["provenance.time_scale", "> 0"]),
    ("seeds_strings", '[provenance]\nseeds = ["a"]\n', ["provenance.seeds"]),
    ("holdout_rms_string", '[holdout]\nmax_rms = "small"\n', ["holdout.max_rms", "small"]),
]


@pytest.mark.parametrize("name,table,fragments", BAD_TABLES, ids=[c[0] for c in BAD_TABLES])
def test_every_card_table_is_typed(name, table, fragments, tmp_path, capsys):
    card = tmp_path / "card.toml"
    card.write_text(NORTON_CARD + table)
    out = tmp_path / "out"
    code = icebond(
        [
            "macro",
            "shaft",
            "--card",
            str(card),
            "--inner-radius",
            "3",
            "--outer-radius",
            "5",
            "--pressure",
            "1e5",
            "--duration",
            "1.5",
            "--out",
            str(out),
        ]
    )
    assert code == 2
    one_error_line(capsys, str(card), *fragments)
    assert not out.exists() or not any(out.iterdir())


def test_a_valid_range_is_the_guard(tmp_path, capsys):
    """The typed range is what the run is checked against: 1.5 s inside [0, 12] runs, 15 s is refused."""
    card = tmp_path / "card.toml"
    card.write_text(NORTON_CARD + "[validity]\ntime_s = [0, 12]\n[notes]\nwho = 'me'\n")
    args = [
        "macro",
        "shaft",
        "--card",
        str(card),
        "--inner-radius",
        "3",
        "--outer-radius",
        "5",
        "--pressure",
        "1e5",
        "--radial-elements",
        "2",
    ]
    assert icebond(args + ["--duration", "15", "--out", str(tmp_path / "long")]) == 2
    one_error_line(capsys, "duration 15 s exceeds the card's time_s range (up to 12 s")
    assert icebond(args + ["--duration", "1.5", "--out", str(tmp_path / "short")]) == 0


def test_numba_cache_falls_back_to_a_writable_folder(tmp_path, monkeypatch, capsys):
    """HOME unset or read-only: NUMBA_CACHE_DIR goes to a folder of the temporary one, said once; a
    NUMBA_CACHE_DIR the user set is kept. (Root writes to read-only folders, so 'not writable' is the
    probe's answer here, not the file system's.)"""
    import os
    import sys
    import types

    from icebond.common import numba_cache

    monkeypatch.setattr(numba_cache, "_writable", lambda folder: not str(folder).startswith(str(tmp_path / "home")))
    monkeypatch.delenv("NUMBA_CACHE_DIR", raising=False)
    monkeypatch.delenv("XDG_CACHE_HOME", raising=False)
    monkeypatch.setenv("HOME", str(tmp_path / "home"))
    monkeypatch.setattr(numba_cache.tempfile, "gettempdir", lambda: str(tmp_path / "tmp"))
    # as if numba were not imported yet: this process's numba keeps its cache folder
    monkeypatch.setattr(numba_cache, "sys", types.SimpleNamespace(modules={}, stderr=sys.stderr))
    pkg = Path(numba_cache.__file__).parents[1] / "micro"
    got = numba_cache.configure(pkg)
    assert got == str(tmp_path / "tmp" / f"icebond-numba-{os.getuid()}" / numba_cache.cache_key(pkg))
    assert os.environ["NUMBA_CACHE_DIR"] == got and "NUMBA_CACHE_DIR" in capsys.readouterr().err
    monkeypatch.setenv("NUMBA_CACHE_DIR", "/users/own")
    assert numba_cache.configure(pkg) is None and os.environ["NUMBA_CACHE_DIR"] == "/users/own"


def test_numba_cache_is_keyed_by_the_kernel_modules_only(tmp_path):
    """Editing a report or the command line keeps every compiled kernel; editing a kernel module (a law,
    of micro or of macro) gives another cache folder, so no kernel keeps machine code of an edited one it
    calls."""
    import shutil

    from icebond.common import numba_cache

    pkgs = []
    for src in numba_cache.kernel_packages():
        pkgs.append(tmp_path / src.name)
        shutil.copytree(src, pkgs[-1], ignore=shutil.ignore_patterns("__pycache__"))
    micro, macro = pkgs
    names = {p.relative_to(micro).as_posix() for p in numba_cache.kernel_sources(micro)}
    assert {"jit.py", "stepper.py", "laws/creep_bond.py", "laws/hertz_mindlin.py", "laws/interface.py"} <= names
    assert "paper/report.py" not in names and "cli.py" not in names
    assert {p.name for p in numba_cache.kernel_sources(macro)} == {"uniaxial_kernels.py"}
    key = numba_cache.cache_key(*pkgs)
    (micro / "paper" / "report.py").write_text((micro / "paper" / "report.py").read_text() + "\n# edited\n")
    (macro / "shaft.py").write_text((macro / "shaft.py").read_text() + "\n# edited\n")
    assert numba_cache.cache_key(*pkgs) == key
    (macro / "uniaxial_kernels.py").write_text((macro / "uniaxial_kernels.py").read_text() + "\n# edited\n")
    key2 = numba_cache.cache_key(*pkgs)
    assert key2 != key
    (micro / "laws" / "creep_bond.py").write_text((micro / "laws" / "creep_bond.py").read_text() + "\n# edited\n")
    assert numba_cache.cache_key(*pkgs) not in (key, key2)
