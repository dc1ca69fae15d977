"""icebond.micro: bonded-particle DEM with the creep ice bond of Chan et al. (2022).

The Python API mirrors the CLI::

    from icebond.micro import load_case, build, run
    case = load_case("case.toml")          # or icebond.micro.case.Case(...) in Python
    result = run(case)                     # no files written unless out= is given
    result.curve["stress_Pa"], result.summary["youngs_modulus_Pa"]

Layout: ``state`` (struct-of-arrays particles, bonds, walls); ``laws`` (one file per law: parameters,
the NamedTuple bundle of its arrays and its numba kernel, registered by name in ``laws/__init__`` and
for its bundle in ``laws/interface``); ``neighbours`` (Verlet list), ``stepper`` (the numba loop over
the laws' bundles), ``timestep`` (fixed and adaptive step), ``simulation`` (the Simulation with its
ordered operations), ``drivers`` (wall meter, servo, hold, lateral probe); ``packing``, ``bonding``,
``fragments``, ``behaviour``; ``case`` (TOML <-> dataclasses), ``presets`` and ``data/`` (the paper's
tables), ``compression`` (the uniaxial test), ``batch`` (task farm), ``campaign`` and ``paper_report``
(the paper's campaign); ``output``, ``progress``, ``interrupt``; ``mpi`` (the one module that imports
mpi4py) and ``parallel`` (the slab domain on it); ``jit`` (the numba options every kernel uses);
``cli``.  micro imports neither ``icebond.macro`` nor ``icebond.coupling``; its kernels import no I/O,
no MPI and no case parsing.
"""
from __future__ import annotations

import hashlib
import os
from pathlib import Path

__all__ = ["load_case", "build", "run", "paper_case"]


def _numba_cache_dir() -> None:
    """Point numba's cache at a folder keyed by the content of every kernel source file.

    numba re-validates a cached function against its own file only, so a kernel that calls an edited
    kernel in another module would silently keep the old machine code. Keying the folder by all of
    micro's sources makes any change recompile everything, and keeps the cache out of a checkout that
    may be read-only. An explicit NUMBA_CACHE_DIR is respected.
    """
    if "NUMBA_CACHE_DIR" in os.environ:
        return
    here = Path(__file__).parent
    h = hashlib.sha256()
    for f in sorted(list(here.glob("*.py")) + list(here.glob("laws/*.py"))):
        h.update(f.name.encode())
        h.update(f.read_bytes())
    base = Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "icebond" / "numba"
    folder = base / h.hexdigest()[:16]
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError:
        return  # no writable cache: numba falls back to its default
    os.environ["NUMBA_CACHE_DIR"] = str(folder)
    import sys

    if "numba" in sys.modules:  # imported before us: its config has been read already
        from numba.core import config

        config.CACHE_DIR = str(folder)


_numba_cache_dir()


def __getattr__(name):
    # Lazy: importing micro must not compile numba kernels or parse anything.
    if name == "load_case":
        from .case import load_case

        return load_case
    if name in ("build", "run"):
        from . import compression

        return getattr(compression, name)
    if name == "paper_case":
        from .presets import paper_case

        return paper_case
    raise AttributeError(name)
