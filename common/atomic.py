"""Atomic file output: a result file appears complete or not at all (temporary file beside it, then
os.replace), with the mode the user's umask gives. Figures are written the same way."""

from __future__ import annotations

import json
import os
import tempfile
from contextlib import contextmanager
from pathlib import Path


def umask_mode() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return 0o666 & ~mask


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
        os.chmod(tmp, umask_mode())  # mkstemp makes 0600; the file gets the mode open() would give
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


def write_bytes(path, data: str | bytes) -> Path:
    """``data`` (text as UTF-8, or bytes) to ``path``, atomically; returns the path."""
    with atomic_path(path) as tmp:
        tmp.write_bytes(data.encode("utf-8") if isinstance(data, str) else data)
    return Path(path)


def write_text(path, text: str) -> Path:
    return write_bytes(path, text)


def write_csv(path, header: list[str], rows, float_format=repr) -> Path:
    """A CSV of ``rows`` (sequences) under ``header``, floats written by ``float_format`` (repr: every
    digit, so the file gives back the numbers bit for bit), atomically."""
    import csv
    import io

    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(header)
    for row in rows:
        w.writerow(
            [
                float_format(float(v))
                if isinstance(v, float) or getattr(getattr(v, "dtype", None), "kind", "") == "f"
                else v
                for v in row
            ]
        )
    return write_text(path, buf.getvalue())


def strict_json(data):
    """``data`` with every value JSON has: NaN and infinities become null (JSON has no such numbers;
    Python would write bare NaN, which strict parsers refuse), numpy scalars and arrays plain values,
    tuples lists. The caller puts the reason for a null beside it where it has one."""
    import math

    if isinstance(data, dict):
        return {str(k): strict_json(v) for k, v in data.items()}
    if isinstance(data, (list, tuple)):
        return [strict_json(v) for v in data]
    if isinstance(data, bool) or data is None or isinstance(data, (str, int)):
        return data
    if isinstance(data, float):
        return data if math.isfinite(data) else None
    try:
        import numpy as np
    except ImportError:  # pragma: no cover - numpy is a dependency
        np = None
    if np is not None:
        if isinstance(data, np.ndarray):
            return strict_json(data.tolist())
        if isinstance(data, np.bool_):
            return bool(data)
        if isinstance(data, np.integer):
            return int(data)
        if isinstance(data, np.floating):
            return strict_json(float(data))
    return data


def json_text(data, **dumps) -> str:
    """Strict JSON text (strict_json; ``dumps``: json.dumps options, e.g. default=str for other objects)."""
    return json.dumps(strict_json(data), allow_nan=False, **dumps)


def write_json(path, data, **dumps) -> Path:
    """``data`` as strict JSON (json_text) indented by 2 with a final newline, atomically."""
    return write_text(path, json_text(data, indent=2, **dumps) + "\n")


def figure(width: float, height: float):
    """A matplotlib Figure on the Agg canvas (no pyplot state, no display needed)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width, height), layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def save_figure(fig, path, dpi: int = 100) -> Path:
    """The figure as a PNG at ``path``, atomically."""
    with atomic_path(path, suffix=".png") as tmp:
        fig.savefig(tmp, dpi=dpi)
    return Path(path)
