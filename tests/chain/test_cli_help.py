"""Every command's --help explains every option and shows examples; `micro case --scale` says what the
scale does to the porosity, on stderr and in the case file it writes."""

from __future__ import annotations

import argparse

import pytest
import tomllib

from icebond.coupling.cli import main as icebond
from icebond.micro.paper.presets import paper_case

COMMANDS = [
    ["micro", "run"],
    ["micro", "batch"],
    ["micro", "paper"],
    ["micro", "case"],
    ["micro", "calibrate"],
    ["macro", "run"],
    ["macro", "shaft"],
    ["coupling", "experiments"],
    ["coupling", "fit"],
    ["pipeline"],
]


def _parser_of(cmd):
    import importlib

    from icebond.coupling.cli import LEVELS

    mod = importlib.import_module(LEVELS[cmd[0]][0])
    parser = mod._parser()
    if len(cmd) == 1:
        return parser
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return sub.choices[cmd[1]]


@pytest.mark.parametrize("cmd", COMMANDS, ids=[" ".join(c) for c in COMMANDS])
def test_help_has_examples_and_every_option_a_text(cmd, capsys):
    with pytest.raises(SystemExit) as exc:
        icebond(cmd + ["--help"])
    assert exc.value.code == 0
    text = capsys.readouterr().out
    assert "example" in text.lower() and "icebond " + " ".join(cmd) in text
    bare = [
        a.option_strings or [a.dest]
        for a in _parser_of(cmd)._actions
        if not isinstance(a, argparse._HelpAction) and not a.help
    ]
    assert bare == []
    assert "exit status: 0 " in text and " 2 " in text.split("exit status:")[1]
    # an example that goes on over the next line ends with a backslash
    lines = text.splitlines()
    for a, b in zip(lines, lines[1:]):
        if a.lstrip().startswith(("icebond ", "mpiexec ")) and b.startswith("      --"):
            assert a.rstrip().endswith("\\"), a
    # ... and no two example lines were joined (a backslash-newline inside the help string itself)
    assert not [line for line in lines if line.lstrip().startswith("icebond ") and "      --" in line]
    # output folders are DIR everywhere
    outs = [a for a in _parser_of(cmd)._actions if "--out" in a.option_strings]
    assert all(a.metavar in ("DIR", "CARD.toml") for a in outs), [a.metavar for a in outs]


@pytest.mark.parametrize(
    "level", [[], ["micro"], ["macro"], ["coupling"]], ids=["icebond", "micro", "macro", "coupling"]
)
def test_every_level_shows_an_example(level, capsys):
    if level:
        with pytest.raises(SystemExit) as exc:
            icebond(level + ["--help"])
        assert exc.value.code == 0
    else:
        assert icebond(["--help"]) == 0
    text = capsys.readouterr().out
    assert "examples:" in text and "icebond " in text.split("examples:")[1]


def test_the_error_prefix_names_the_command(tmp_path, capsys):
    assert (
        icebond(
            [
                "macro",
                "shaft",
                "--card",
                str(tmp_path / "none.toml"),
                "--inner-radius",
                "3",
                "--outer-radius",
                "5",
                "--pressure",
                "1e5",
                "--duration",
                "10",
                "--out",
                str(tmp_path / "o"),
            ]
        )
        == 2
    )
    assert capsys.readouterr().err.startswith("icebond macro shaft: error: ")


def test_case_at_a_temperature_writes_it_and_refuses_a_bad_one(capsys, tmp_path):
    from icebond.micro.case import load_case

    assert icebond(["micro", "case", "--temperature", "243.15"]) == 0
    out = capsys.readouterr().out
    assert out.splitlines()[0].endswith("--seed 0 --temperature 243.15")
    (tmp_path / "c.toml").write_text(out)
    case = load_case(tmp_path / "c.toml")
    assert case.loading.temperature == 243.15 and case.temperature == 243.15
    assert case.loading.time_step_control == "adaptive" and case.loading.time_step is None
    assert icebond(["micro", "case", "--temperature", "0"]) == 2
    out, err = capsys.readouterr()
    assert out == "" and "[loading] temperature = 0.0: expected an absolute temperature > 0 in K" in err


def test_case_scale_reports_the_porosity_change(capsys):
    assert icebond(["micro", "case", "--material", "sand", "--scale", "0.5"]) == 0
    out, err = capsys.readouterr()
    p_full = paper_case("sand").packing.porosity
    p_scaled = paper_case("sand", scale=0.5).packing.porosity
    line = f"--scale 0.5 changes the porosity {p_full:g} -> {p_scaled:.4g}"
    assert line in err and f"# {line}" in out and p_scaled > p_full
    assert tomllib.loads(out)["packing"]["porosity"] == p_scaled  # the comment is a comment


def test_a_reader_that_went_away_ends_the_command_quietly():
    """`icebond micro case | head`: when stdout's reader has gone the command stops with SIGPIPE's status
    (141) and no traceback, not with BrokenPipeError's."""
    import os
    import subprocess
    import sys

    for args in (["--help"], ["micro", "case", "--material", "glass"]):
        r, w = os.pipe()
        os.close(r)  # the reader is gone before the first write
        try:
            p = subprocess.run(
                [sys.executable, "-m", "icebond.coupling.cli", *args], stdout=w, stderr=subprocess.PIPE, text=True
            )
        finally:
            os.close(w)
        assert p.returncode == 141, p.stderr
        assert "Traceback" not in p.stderr and "BrokenPipe" not in p.stderr, p.stderr
