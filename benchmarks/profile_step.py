"""Where a micro step's time goes: each kernel of the step timed alone on a paper specimen, one core.

    python benchmarks/profile_step.py                       # full-size sand (11,136 spheres), high rate
    python benchmarks/profile_step.py --material polyethylene --steps 20000
    python benchmarks/profile_step.py --strain 0.01         # profiled at 1 % strain (loaded bonds)

The specimen is built and loaded by the punch to --strain (default 0.002), with the paper's creep bond
(A, m of Table 4, sigma in Pa); then, from copies of that state, each kernel runs --steps times:
the bonds with creep, the same bonds elastic (A = 0), the particle pairs (Hertz-Mindlin), the walls, the
leapfrog integrator, and one neighbour-list rebuild; and the whole step loop (stepper.run_steps) with
creep and elastic bonds. Printed: microseconds per step for each, and particle-steps/s and bond-steps/s
of the whole loop with creep and elastic bonds.
"""

from __future__ import annotations

import argparse
import copy
import os
import time

os.environ.setdefault("NUMBA_NUM_THREADS", "1")

import numpy as np  # noqa: E402

from icebond.micro import compression, stepper  # noqa: E402
from icebond.micro.laws.creep_bond import P_A  # noqa: E402
from icebond.micro.laws.creep_bond import creep_bond_step as bond_forces
from icebond.micro.laws.hertz_mindlin import hertz_mindlin_pair_step as pair_forces  # noqa: E402
from icebond.micro.laws.hertz_mindlin import hertz_mindlin_wall_step as wall_forces  # noqa: E402
from icebond.micro.paper.presets import paper_case  # noqa: E402


def _timed(fn, steps: int) -> float:
    fn()  # compile or load
    t0 = time.perf_counter()
    for _ in range(steps):
        fn()
    return (time.perf_counter() - t0) / steps * 1e6


def profile(material: str, rate: str, steps: int, strain: float) -> dict:
    case = paper_case(material, rate, 100)
    case.output.vtk_frames = 0
    case.output.checkpoints = 0
    test = compression.build(case)
    sim = test.sim
    h = case.packing.specimen_height
    sim.run(end_time=strain * h / case.loading.punch_velocity)
    out = {
        "material": material,
        "particles": sim.p.n,
        "bonds": int((~sim.b.broken).sum()),
        "pairs": len(sim.pairs),
        "dt_s": sim.dt,
    }
    base = copy.deepcopy(sim)

    def fresh():
        s = copy.deepcopy(base)
        return s, s.bundles()

    s, (P, B, C, W) = fresh()
    out["bonds_creep_us"] = _timed(lambda: bond_forces(P, B, s.n_local, s.dt), steps)
    s, (P, B, C, W) = fresh()
    B.params[P_A] = 0.0
    out["bonds_elastic_us"] = _timed(lambda: bond_forces(P, B, s.n_local, s.dt), steps)
    s, (P, B, C, W) = fresh()
    out["pairs_us"] = _timed(lambda: pair_forces(P, C, s.n_local, s.dt), steps)
    out["walls_us"] = _timed(lambda: wall_forces(P, W, s.n_local, s.dt), steps)
    out["leapfrog_us"] = _timed(
        lambda: stepper.leapfrog(
            P.x, P.v, P.w, P.f, P.t, P.roll, P.mass, P.inertia, s.gravity, 0.0, s.n_local, s.x_ref
        ),
        steps,
    )
    s, _ = fresh()
    out["rebuild_us"] = _timed(s.rebuild_neighbours, 3)
    for name, A in (("loop_creep_us", None), ("loop_elastic_us", 0.0)):
        s, (P, B, C, W) = fresh()
        if A is not None:
            B.params[P_A] = A
        inf = np.inf

        def loop():
            stepper.run_steps(steps, s.dt, s.gravity, inf, inf, s.n_local, s.x_ref, P, B, C, W, s.walls.force_sum)

        loop()
        s, (P, B, C, W) = fresh()
        if A is not None:
            B.params[P_A] = A
        t0 = time.perf_counter()
        loop()
        out[name] = (time.perf_counter() - t0) / steps * 1e6
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--material", default="sand")
    ap.add_argument("--rate", default="high")
    ap.add_argument("--steps", type=int, default=None, help="timed steps per kernel (default 2000; 20000 for spheres)")
    ap.add_argument("--strain", type=float, default=0.002, help="punch strain the state is profiled at")
    a = ap.parse_args()
    steps = a.steps or (2000 if a.material == "sand" else 20000)
    r = profile(a.material, a.rate, steps, a.strain)
    print(
        f"{r['material']}: {r['particles']} particles, {r['bonds']} bonds, {r['pairs']} pairs, dt {r['dt_s']:.3g} s, "
        f"at strain {a.strain:g}"
    )
    for k in (
        "bonds_creep_us",
        "bonds_elastic_us",
        "pairs_us",
        "walls_us",
        "leapfrog_us",
        "rebuild_us",
        "loop_creep_us",
        "loop_elastic_us",
    ):
        print(f"  {k[:-3]:14s} {r[k]:10.1f} us" + (" per rebuild" if k == "rebuild_us" else " per step"))
    for k in ("loop_creep_us", "loop_elastic_us"):
        print(
            f"  {k[5:-3]:8s} bonds: {r['particles'] / r[k] * 1e6:.3e} particle-steps/s, "
            f"{r['bonds'] / r[k] * 1e6:.3e} bond-steps/s"
        )
    print(f"  creep / elastic step: {r['loop_creep_us'] / r['loop_elastic_us']:.2f}")


if __name__ == "__main__":
    main()
