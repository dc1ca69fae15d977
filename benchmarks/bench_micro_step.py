"""Throughput of the micro stepping loop alone (no output), punch moving: elastic and creep bonds
side by side, in one process.

    python benchmarks/bench_micro_step.py [--size small|large|both] [--steps N]

Prints, for the elastic bond (A = 0) and the paper's creep bond (Table 4's A and m, sigma in Pa),
particle-steps/s, bond-steps/s and the creep / elastic cost per step, and the peak memory (RSS), for
the two reference sizes of the paper: 230 particles / ~1,100 bonds (polyethylene, 100 %) and
~11,200 / ~66,000 (sand, 100 %). Both runs start from the same fresh specimen (the creep bond's
costliest regime is the build-up of stress at the start: benchmarks/profile_step.py --strain gives
the kernels later in the run).
"""

from __future__ import annotations

import argparse
import os
import resource
import time

os.environ.setdefault("NUMBA_NUM_THREADS", "1")

from icebond.micro import compression  # noqa: E402
from icebond.micro.paper.presets import paper_case  # noqa: E402


def bench(material: str, steps: int, creep: bool = False, scale: float = 1.0) -> dict:
    case = paper_case(material, "high", 100, scale=scale)
    if not creep:
        case.bond_material.creep_A = 0.0
        case.bond_material.law = "elastic"
    t0 = time.perf_counter()
    test = compression.build(case)
    t_build = time.perf_counter() - t0
    sim = test.sim
    sim.run(200)  # compile (or load the cache) and settle the first neighbour list
    rebuilds0 = sim.n_rebuilds
    t0 = time.perf_counter()
    sim.run(steps)
    wall = time.perf_counter() - t0
    n, nb = sim.p.n, sim.b.n
    return {
        "material": material,
        "particles": n,
        "bonds": nb,
        "verlet_pairs": len(sim.pairs),
        "steps": steps,
        "seconds": wall,
        "particle_steps_per_s": n * steps / wall,
        "bond_steps_per_s": nb * steps / wall,
        "rebuilds": sim.n_rebuilds - rebuilds0,
        "build_seconds": t_build,
        "dt_s": sim.dt,
        "peak_rss_MiB": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
    }


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--size", choices=["small", "large", "both"], default="both")
    ap.add_argument("--steps", type=int, default=None, help="timed steps (default 20000 small, 2000 large)")
    a = ap.parse_args()
    sizes = {"small": ("polyethylene", 20000), "large": ("sand", 2000)}
    for name in ["small", "large"] if a.size == "both" else [a.size]:
        material, steps = sizes[name]
        runs = {}
        for label, creep in (("elastic", False), ("creep", True)):
            r = runs[label] = bench(material, a.steps or steps, creep)
            print(
                f"{name:5s} {label:7s} {r['particles']:6d} particles {r['bonds']:6d} bonds {r['verlet_pairs']:6d} "
                f"pairs: {r['particle_steps_per_s']:.3e} particle-steps/s, {r['bond_steps_per_s']:.3e} bond-steps/s, "
                f"{r['seconds']:.2f} s for {r['steps']} steps ({r['rebuilds']} list rebuilds), "
                f"build {r['build_seconds']:.1f} s, peak RSS {r['peak_rss_MiB']:.0f} MiB",
                flush=True,
            )
        print(
            f"{name:5s} creep / elastic cost per step: "
            f"{runs['elastic']['particle_steps_per_s'] / runs['creep']['particle_steps_per_s']:.2f}"
        )


if __name__ == "__main__":
    main()
