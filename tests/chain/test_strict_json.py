"""The suite's strict-JSON check (tests/conftest.py: every JSON file a session wrote, parsed with bare
constants refused, at the end of each session or pytest-xdist worker) can fail: it names a file with a
bare NaN or Infinity, and leaves strict files and files that are not JSON at all alone."""

from __future__ import annotations

import json
import tempfile
from pathlib import Path

from strict_json import bare_constants


def test_the_check_names_every_file_with_a_bare_constant():
    # outside the session's temporary folder, which the check itself scans at the end
    with tempfile.TemporaryDirectory() as folder:
        _check_in(Path(folder))


def _check_in(tmp_path: Path) -> None:
    good = tmp_path / "good.json"
    good.write_text(json.dumps({"E": 1.0, "note": None}))
    broken = tmp_path / "broken.json"
    broken.write_text('{"E": ')  # not JSON: a test's deliberately broken input, not judged
    nan = tmp_path / "sub" / "nan.json"
    nan.parent.mkdir()
    nan.write_text(json.dumps({"E": float("nan")}))
    inf = tmp_path / "inf.json"
    inf.write_text(json.dumps([1.0, -float("inf")]))
    bad = bare_constants([good, broken, nan, inf], tmp_path)
    assert bad == ["sub/nan.json: bare NaN", "inf.json: bare -Infinity"]
