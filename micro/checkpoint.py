"""A run's checkpoint: the whole system's state (Simulation.state_arrays, gathered on rank 0) plus what
the experiment keeps of its own (curve samples, meters, wall time), in one .npz written atomically, and
the case's sha256, so that a restart refuses a checkpoint of another case."""

from __future__ import annotations

import io
import zipfile
from pathlib import Path

import numpy as np

from .case import CaseError
from .output import write_atomic

CHECKPOINT = "checkpoint.npz"


def save(path: Path, sim, extra: dict) -> None:
    """Write sim's state and the arrays of `extra` (name -> array; with ``case_sha256``) to path.
    Collective under MPI: every rank calls it, rank 0 writes."""
    data = sim.state_arrays()
    if data is None:  # not rank 0: it has given its part
        return
    data |= extra
    buf = io.BytesIO()
    np.savez(buf, **data)
    write_atomic(path, buf.getvalue())


def load(path: Path, sim, digest: str) -> dict:
    """The arrays of the checkpoint at path (read on rank 0, every rank gets them), after loading its state
    into sim. A damaged file or one of another case (its case_sha256 differs from `digest`) is a CaseError
    in one line that says what to do."""

    def read():
        try:
            with np.load(path, allow_pickle=False) as f:
                data = {k: f[k] for k in f.files}
            data["case_sha256"]
        except (zipfile.BadZipFile, OSError, ValueError, KeyError, EOFError) as exc:
            raise CaseError(
                f"{path}: the checkpoint cannot be read ({type(exc).__name__}: {exc}; truncated or "
                "damaged): remove it to run the case from the start"
            ) from None
        if str(data["case_sha256"]) != digest:
            raise CaseError(
                f"{path}: checkpoint of another case (its sha256 differs): remove it or use another --out folder"
            )
        return data

    data = sim.domain.on_root(read)
    sim.load_state_arrays(data)
    return data
