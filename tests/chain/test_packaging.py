"""The installed layout: icebond.micro, icebond.macro, icebond.coupling and nothing generic at the top.

The folders micro/, macro/ and coupling/ sit at the top of the checkout, where `import micro` works
from the checkout itself (the current folder is on sys.path); so the import checks run in a fresh
interpreter in another folder, as a user's script would.
"""

from __future__ import annotations

import ast
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
LEVELS = ("micro", "macro", "coupling")


def python_elsewhere(code: str, cwd: Path) -> subprocess.CompletedProcess:
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    return subprocess.run([sys.executable, "-c", code], cwd=cwd, env=env, capture_output=True, text=True, timeout=120)


@pytest.mark.parametrize("level", LEVELS)
def test_no_generic_top_level_package_outside_the_checkout(level, tmp_path):
    r = python_elsewhere(f"import {level}", tmp_path)
    assert r.returncode != 0 and f"No module named '{level}'" in r.stderr


def test_the_three_levels_import_under_icebond_with_their_data(tmp_path):
    r = python_elsewhere(
        "import icebond.micro, icebond.macro, icebond.coupling\n"
        "from icebond.micro.paper.presets import paper_data\n"
        "print(icebond.micro.__file__); print(icebond.macro.__file__); print(icebond.coupling.__file__)\n"
        "print(sorted(paper_data()['materials']))",
        tmp_path,
    )
    assert r.returncode == 0, r.stderr
    files = r.stdout.split()
    for level, f in zip(LEVELS, files):
        assert Path(f).resolve() == ROOT / level / "__init__.py"  # the editable install points at the checkout
    assert files[3:] == ["['alpha_alumina',", "'glass',", "'polyethylene',", "'sand']"]


def test_the_command_is_icebond(tmp_path):
    exe = Path(sys.executable).with_name("icebond")
    r = subprocess.run([str(exe), "micro", "--help"], cwd=tmp_path, capture_output=True, text=True, timeout=120)
    assert r.returncode == 0 and "usage: icebond micro" in r.stdout


def _absolute_level_imports(path: Path) -> list[str]:
    """`import micro...` / `from macro... import` lines (absolute, bare level names) in one file."""
    bad = []
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        names = []
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names = [node.module]
        bad += [f"{path.relative_to(ROOT)}:{node.lineno}: {n}" for n in names if n.split(".")[0] in LEVELS]
    return bad


def test_no_file_of_ours_imports_a_bare_level_name():
    """Importing `micro` next to `icebond.micro` would load every module (and numba kernel) twice."""
    files = [p for d in LEVELS + ("tests", "examples", "benchmarks") for p in (ROOT / d).rglob("*.py")]
    assert len(files) > 50
    bad = [line for f in files for line in _absolute_level_imports(f)]
    assert bad == []
