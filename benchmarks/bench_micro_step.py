"""Throughput of the micro stepping loop alone (no output), punch moving, elastic bonds.

    python benchmarks/bench_micro_step.py [--size small|large|both] [--steps N]

Prints particle-steps/s, bond-steps/s and peak memory (RSS) for the two reference sizes of the paper:
230 particles / ~1,100 bonds (polyethylene, 100 %) and ~11,200 / ~66,000 (sand, 100 %).
Target on one core: >= 1.6e6 particle-steps/s on the large case.
"""
from __future__ import annotations

import argparse
import os
import resource
import time

os.environ.setdefault("NUMBA_NUM_THREADS", "1")

from icebond.micro import compression  # noqa: E402
from icebond.micro.presets import paper_case  # noqa: E402


def bench(material: str, steps: int) -> dict:
    case = paper_case(material, "high", 100)
    case.bond_material.creep_A = 0.0  # elastic bonds, as the issue asks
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
    return {"material": material, "particles": n, "bonds": nb, "verlet_pairs": len(sim.pairs),
            "steps": steps, "seconds": wall, "particle_steps_per_s": n * steps / wall,
            "bond_steps_per_s": nb * steps / wall, "rebuilds": sim.n_rebuilds - rebuilds0,
            "build_seconds": t_build, "dt_s": sim.dt,
            "peak_rss_MiB": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--size", choices=["small", "large", "both"], default="both")
    ap.add_argument("--steps", type=int, default=None, help="timed steps (default 20000 small, 2000 large)")
    a = ap.parse_args()
    sizes = {"small": ("polyethylene", 20000), "large": ("sand", 2000)}
    for name in (["small", "large"] if a.size == "both" else [a.size]):
        material, steps = sizes[name]
        r = bench(material, a.steps or steps)
        print(f"{name:5s} {r['particles']:6d} particles {r['bonds']:6d} bonds {r['verlet_pairs']:6d} pairs: "
              f"{r['particle_steps_per_s']:.3e} particle-steps/s, {r['bond_steps_per_s']:.3e} bond-steps/s, "
              f"{r['seconds']:.2f} s for {r['steps']} steps ({r['rebuilds']} list rebuilds), "
              f"build {r['build_seconds']:.1f} s, peak RSS {r['peak_rss_MiB']:.0f} MiB")


if __name__ == "__main__":
    main()
