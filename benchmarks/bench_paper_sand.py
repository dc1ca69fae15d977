"""The full-size sand case of the paper's campaign: wall time per simulated millisecond and the
projected run.

    python benchmarks/bench_paper_sand.py [--rate low] [--saturation 100] [--sim-ms 0.5] [--density-scaling 1]
    mpiexec -n 2 python -m mpi4py benchmarks/bench_paper_sand.py

Builds the paper case (about 11,200 particles, 66,000 creep bonds) as `icebond micro paper` runs it
(adaptive step, creep bonds), steps a stretch of simulated time from the start, and prints steps,
wall seconds, particle-steps/s, the step sizes, wall seconds per simulated millisecond and the wall
time projected to the end strain. The projection uses the step of the loaded stretch; the adaptive
step falls as the contacts stiffen under load, so the real run is longer (the campaign's timestep.csv
shows by how much).
"""

from __future__ import annotations

import argparse
import os
import resource
import time

os.environ.setdefault("NUMBA_NUM_THREADS", "1")

from icebond.micro import compression  # noqa: E402
from icebond.micro.paper.presets import DEFAULT_END_STRAIN, paper_case  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--rate", choices=("high", "low"), default="low")
    ap.add_argument("--saturation", type=int, choices=(100, 75), default=100)
    ap.add_argument("--scale", type=float, default=1.0)
    ap.add_argument("--sim-ms", type=float, default=0.5, help="simulated milliseconds to time (after a warm-up)")
    ap.add_argument("--density-scaling", type=float, default=1.0)
    ap.add_argument("--fixed", action="store_true", help="the fixed (Rayleigh) step instead of the adaptive one")
    ap.add_argument("--end-strain", type=float, default=DEFAULT_END_STRAIN)
    a = ap.parse_args()
    case = paper_case("sand", a.rate, a.saturation, scale=a.scale, end_strain=a.end_strain)
    case.loading.time_step_control = "fixed" if a.fixed else "adaptive"
    case.loading.density_scaling = a.density_scaling
    t0 = time.perf_counter()
    test = compression.build(case)
    build = time.perf_counter() - t0
    sim = test.sim
    sim.run(200)  # compile or load the cache, first neighbour list
    # warm-up of one tenth of the stretch, so the punch is in contact before the timing starts
    sim.run(end_time=sim.time + 0.1e-3 * a.sim_ms)
    step0, time0 = sim.step, sim.time
    t0 = time.perf_counter()
    sim.run(end_time=sim.time + 1e-3 * a.sim_ms)
    wall = time.perf_counter() - t0
    steps, simulated = sim.step - step0, sim.time - time0
    per_ms = wall / (simulated * 1e3)
    t_end_ms = test.t_end * 1e3
    if sim.domain.is_root:
        n, nb = test.n_particles, test.n_bonds
        print(
            f"sand {a.rate} {a.saturation} % scale {a.scale:g}: {n} particles, {nb} bonds, "
            f"{sim.domain.size} rank(s), density scaling {a.density_scaling:g}, "
            f"{'fixed' if a.fixed else 'adaptive'} step, build {build:.1f} s"
        )
        print(
            f"  {steps} steps for {simulated * 1e3:.3g} simulated ms in {wall:.1f} s: {wall / steps * 1e3:.2f} ms/step, "
            f"{n * steps / wall:.3g} particle-steps/s, {nb * steps / wall:.3g} bond-steps/s, dt now {sim.dt:.3g} s"
        )
        print(
            f"  {per_ms:.1f} wall s per simulated ms; to strain {a.end_strain:g} ({t_end_ms:.0f} ms): "
            f"{per_ms * t_end_ms / 3600:.2f} h projected at this step"
        )
        print(f"  peak RSS {resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024:.0f} MiB")


if __name__ == "__main__":
    main()
