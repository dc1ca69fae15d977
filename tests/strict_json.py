"""The strict-JSON check of the suite's outputs (tests/conftest.py runs it on every JSON file a session
wrote): no bare NaN or Infinity."""

from __future__ import annotations

import json
from pathlib import Path


def _refuse(name):
    raise ValueError(f"bare {name}")


def bare_constants(files: list[Path], base: Path) -> list[str]:
    """'<file relative to base>: <why>' for every JSON file with a bare NaN, Infinity or -Infinity; a file
    that is not JSON at all (a broken file a test wrote on purpose, to be refused) is not judged."""
    bad = []
    for p in files:
        try:
            text = p.read_text(encoding="utf-8")
            json.loads(text)
        except ValueError:
            continue
        try:
            json.loads(text, parse_constant=_refuse)
        except ValueError as exc:
            bad.append(f"{p.relative_to(base)}: {exc}")
    return bad
