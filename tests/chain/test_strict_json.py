"""Every JSON file the test suite wrote is strict JSON: no bare NaN or Infinity (Python writes them, strict
parsers such as browsers' JSON.parse and jq refuse them). It runs after the others (tests/conftest.py
puts it last) and reads every *.json under the session's temporary folder."""

from __future__ import annotations

import json

import pytest


def _refuse(name):
    raise ValueError(f"bare {name}")


def test_every_json_file_the_suite_wrote_is_strict(tmp_path_factory):
    base = tmp_path_factory.getbasetemp()
    files = [p for p in base.rglob("*.json") if p.is_file()]
    if len(files) < 20:
        pytest.skip(f"only {len(files)} JSON files under {base}: run with the rest of the suite")
    bad = []
    for p in files:
        try:
            text = p.read_text(encoding="utf-8")
            json.loads(text)
        except ValueError:  # not JSON at all: a broken file a test wrote on purpose to be refused
            continue
        try:
            json.loads(text, parse_constant=_refuse)
        except ValueError as exc:
            bad.append(f"{p.relative_to(base)}: {exc}")
    assert not bad, f"{len(bad)} of {len(files)} JSON files are not strict: " + "; ".join(bad[:10])
