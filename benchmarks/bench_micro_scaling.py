"""Strong scaling of one micro simulation over MPI ranks (the sand reference size, elastic bonds,
punch moving), stepping loop only.

    python benchmarks/bench_micro_scaling.py                      # 1 rank: the reference time
    mpiexec -n 2 python -m mpi4py benchmarks/bench_micro_scaling.py

Prints (rank 0) seconds per step, particle-steps/s, the parallel efficiency against a 1-rank run made
in the same job (--no-reference skips it), ghost bytes sent per step and rank, and the share of time
in communication (ghost refresh and every collective: global decisions and sums).
"""

from __future__ import annotations

import argparse
import os
import time

os.environ.setdefault("NUMBA_NUM_THREADS", "1")

from icebond.micro import compression  # noqa: E402
from icebond.micro.paper.presets import paper_case  # noqa: E402
from icebond.micro.parallel import SerialDomain, make_domain  # noqa: E402


def timed(domain, steps, material):
    case = paper_case(material, "high", 100)
    case.bond_material.creep_A = 0.0
    case.bond_material.law = "elastic"
    sim = compression.build(case, domain=domain).sim
    sim.run(100)
    c0 = domain.comm_seconds
    t0 = time.perf_counter()
    sim.run(steps)
    wall = time.perf_counter() - t0
    comm = domain.comm_seconds - c0
    return sim, wall, comm


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--steps", type=int, default=1000)
    ap.add_argument("--material", default="sand")
    ap.add_argument("--no-reference", action="store_true")
    a = ap.parse_args()
    domain = make_domain()
    ref = None
    if domain.parallel and not a.no_reference:
        # the 1-rank reference on rank 0 while the others wait, so it runs on an idle machine
        if domain.is_root:
            _, ref, _ = timed(SerialDomain(), a.steps, a.material)
        domain.ranks.barrier()
    sim, wall, comm = timed(domain, a.steps, a.material)
    if domain.parallel:
        wall = domain.allreduce_max(wall)
        comm = domain.allreduce_max(comm)
        nbytes = domain.allreduce_max(domain.bytes_per_step)
        local = domain.gather(sim.n_local)
    else:
        nbytes, local = 0, [sim.n_local]
    if domain.is_root:
        n = sum(local)
        line = (
            f"{domain.size} rank(s), {n} particles (per rank {local}): {wall / a.steps * 1e3:.3f} ms/step, "
            f"{n * a.steps / wall:.3e} particle-steps/s, comm {100 * comm / wall:.1f} % of the loop, "
            f"ghost bytes sent per step and rank {nbytes}"
        )
        if ref is not None:
            line += f"; 1 rank {ref / a.steps * 1e3:.3f} ms/step -> efficiency {ref / (domain.size * wall):.2f}"
        print(line, flush=True)


if __name__ == "__main__":
    main()
