"""``icebond compile``: compile every numba kernel of micro and macro into numba's cache now.

A process that finds a kernel in the cache loads it in milliseconds; one that does not compiles it (47
functions of micro and macro: 18-22 s with this command in fresh clones on the project's 2-core machine). Under ``mpiexec`` with an empty cache every rank
compiles the same kernels at once, so a large job on a new machine, or after an update, can spend its
first minute compiling N times over. Running ``icebond compile`` once before it (or under mpiexec: rank 0
compiles, the others wait) leaves every rank a cache to load. micro and macro compile in two processes
where there are two cores (one under mpiexec).
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor

EPILOG = """examples:
  icebond compile                                   # before: mpiexec -n 64 icebond micro batch ...
  icebond compile --serial                          # one process

Prints one line: the kernels loaded from the cache and compiled, and the cache folder.
exit status: 0 done, 2 a bad option

"""


def _micro() -> dict:
    from icebond.micro.precompile import compile_kernels

    return compile_kernels()


def _macro() -> dict:
    from icebond.macro.precompile import compile_kernels

    return compile_kernels()


def compile_all(serial: bool = False) -> dict:
    """Compile (or load) micro's and macro's kernels; {"micro": stats, "macro": stats, "seconds": s}
    (stats: icebond.common.numba_cache.kernel_stats)."""
    import icebond.micro  # noqa: F401  (sets NUMBA_CACHE_DIR, which the worker processes inherit)

    t0 = time.perf_counter()
    if serial or (os.cpu_count() or 1) < 2:
        out = {"micro": _micro(), "macro": _macro()}
    else:
        with ProcessPoolExecutor(max_workers=2) as pool:
            jobs = {"micro": pool.submit(_micro), "macro": pool.submit(_macro)}
            out = {name: job.result() for name, job in jobs.items()}
    out["seconds"] = time.perf_counter() - t0
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="icebond compile",
        description=__doc__.split("\n\n")[0].split(": ", 1)[1],
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--serial", action="store_true", help="compile micro and macro in this process only")
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:
        return int(exc.code or 0)
    from icebond.micro.mpi import world

    job = world()
    # under mpiexec rank 0 compiles in its own process: no fork of an MPI process
    out = job.on_root(lambda: compile_all(args.serial or job.parallel))
    if job.is_root:
        n = {k: sum(out[p][k] for p in ("micro", "macro")) for k in ("loaded", "compiled")}
        print(
            f"icebond compile: {n['compiled']} function(s) compiled, {n['loaded']} kernel(s) loaded from the "
            f"cache ({out['seconds']:.1f} s); cache {os.environ.get('NUMBA_CACHE_DIR') or 'numba default'}",
            file=sys.stderr,
        )
    return 0
