"""Compile (or load from numba's cache) every kernel a run of micro uses, by running a tiny specimen.

The step loop is compiled for the classes of the laws' bundles and the other kernels for the arrays
a run hands them, so the surest way to compile exactly what a run needs is a run: the paper's sand
preset shrunk to a quarter (148 particles, 653 bonds), 244 adaptive steps, written nowhere.
``icebond compile`` calls this before a large mpiexec job, so that its ranks load the kernels instead
of each compiling them at once.
"""

from __future__ import annotations

from icebond.common.numba_cache import kernel_stats

SPECIMEN = ("sand", "high", 100)  # material, rate, saturation of the paper's presets
SCALE = 0.25
END_STRAIN = 1e-4  # 244 adaptive steps (the shortest run a case may ask for is about 100)


def compile_kernels() -> dict:
    """Run the tiny specimen (module docstring); returns :func:`kernel_stats` of micro's kernels."""
    from .compression import build, run
    from .paper.presets import paper_case
    from .parallel import SerialDomain

    case = paper_case(*SPECIMEN, scale=SCALE)
    case.output.progress = False
    case.output.vtk_frames = 0
    case.output.checkpoints = 0
    case.loading.end_strain = END_STRAIN
    run(case, test=build(case, domain=SerialDomain()))  # this process alone, under mpiexec too
    return kernel_stats("icebond.micro")
