"""icebond.micro: bonded-particle DEM with the creep ice bond of Chan et al. (2022).

The Python API mirrors the CLI::

    from icebond.micro import load_case, build, run
    case = load_case("case.toml")          # or icebond.micro.case.Case(...) in Python
    result = run(case)                     # no files written unless out= is given
    result.curve["stress_Pa"], result.summary["youngs_modulus_Pa"]

Layout: ``state`` (struct-of-arrays particles, bonds, walls); ``laws`` (one file per law: its case table,
its per-bond history, the NamedTuple bundle of its arrays and its numba kernel, registered by name in
``laws/__init__`` and for its bundle in ``laws/interface``); ``neighbours`` (Verlet list), ``stepper`` (the numba loop over
the laws' bundles), ``timestep`` (fixed and adaptive step), ``simulation`` (the Simulation with its
ordered operations), ``drivers`` (wall meter, servo, hold, lateral probe); ``packing``, ``bonding``,
``fragments``, ``behaviour``; ``case`` (TOML <-> dataclasses), ``compression`` (the uniaxial test),
``batch`` (task farm), ``calibrate`` and ``calibration_report`` (Bayesian calibration of case keys);
``paper/`` (the paper's campaign: ``presets`` and ``paper.toml``, its tables and statements as cases and
data, ``campaign`` and ``report``); ``output``, ``progress``, ``interrupt``; ``mpi`` (the one module that imports
mpi4py) and ``parallel`` (the slab domain on it); ``jit`` (the numba options every kernel uses);
``cli``.  micro imports neither ``icebond.macro`` nor ``icebond.coupling``; its kernels import no I/O,
no MPI and no case parsing.
"""

from __future__ import annotations

from icebond.common.numba_cache import configure as configure_numba_cache

__all__ = ["load_case", "build", "run", "paper_case"]


# numba's cache keyed by the kernel modules only (icebond.common.numba_cache), before any kernel compiles
configure_numba_cache()


def __getattr__(name):
    # Lazy: importing micro must not compile numba kernels or parse anything.
    if name == "load_case":
        from .case import load_case

        return load_case
    if name in ("build", "run"):
        from . import compression

        return getattr(compression, name)
    if name == "paper_case":
        from .paper.presets import paper_case

        return paper_case
    raise AttributeError(name)
