"""Atomic file output: every result file appears complete or not at all (temp file, then os.replace).

The one atomic-write helper of macro and coupling: macro's writers (``macro.output``, the card, the
shaft/silo/model summaries) and coupling's (the fit's card and report, the synthetic experiments) all
write through :func:`atomic_path`, :func:`write_text` or :func:`write_json`.  micro keeps its own
(``micro/output.py``: ``write_atomic``), because micro imports neither macro nor coupling.
"""
from __future__ import annotations

import os
import tempfile
from contextlib import contextmanager
from pathlib import Path


@contextmanager
def atomic_path(path, suffix: str | None = None):
    """Yield a temporary path next to ``path`` (same suffix, so writers that pick a format by the
    extension keep working); it is renamed onto ``path`` when the block finishes without error."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.stem}.", suffix=suffix or path.suffix, dir=path.parent)
    os.close(fd)
    try:
        yield Path(tmp)
        mask = os.umask(0)
        os.umask(mask)
        os.chmod(tmp, 0o666 & ~mask)  # mkstemp makes 0600; the file gets the mode open() would give
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


def write_text(path, text: str) -> Path:
    """``text`` (UTF-8) to ``path``, atomically; returns the path."""
    with atomic_path(path) as tmp:
        tmp.write_text(text, encoding="utf-8")
    return Path(path)


def write_json(path, data, **dumps) -> Path:
    """``data`` as strict JSON (NaN and infinities as null: icebond.common.atomic.json_text) indented by 2
    with a final newline (``dumps``: more ``json.dumps`` options, e.g. ``default=str``), atomically."""
    from icebond.common.atomic import json_text

    return write_text(path, json_text(data, indent=2, **dumps) + "\n")
