"""Every command's --help explains every option and shows examples; `micro case --scale` says what the
scale does to the porosity, on stderr and in the case file it writes."""
from __future__ import annotations

import argparse
import tomllib

import pytest

from icebond.coupling.cli import main as icebond
from icebond.micro.presets import paper_case

COMMANDS = [["micro", "run"], ["micro", "batch"], ["micro", "paper"], ["micro", "case"], ["macro", "run"],
            ["macro", "shaft"], ["coupling", "experiments"], ["coupling", "fit"], ["pipeline"]]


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
    bare = [a.option_strings or [a.dest] for a in _parser_of(cmd)._actions
            if not isinstance(a, argparse._HelpAction) and not a.help]
    assert bare == []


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
