"""Macro benchmark (not a test): time per time step and peak memory of a frozen-wall creep history.

    python benchmarks/bench_macro.py --case axisymmetric --dofs 50000 --steps 100
    python benchmarks/bench_macro.py --case 3d --dofs 200000 --steps 5
    python benchmarks/bench_macro.py --case 3d --dofs 50000 --steps 5 --solver direct

Axisymmetric: frozen ring a = 3.5 m, b = 6.5 m, height 6 m, P2 triangles, u_z = 0 at the bottom, earth
pressure growing with depth on the outer face, prony-norton card, fixed steps of one hour (so every step
is a creep step with Newton).  3D: quarter of the ring, P1 tetrahedra, symmetry planes, same load.
``--solver`` picks the linear solver (default "auto": direct SuperLU for small systems, CG with
smoothed-aggregation AMG above a number of free DOFs, see macro/linsolve.py).  Prints DOFs, set-up time,
mean time per step, Newton iterations, the linear solver used with its LU factorisations, AMG set-ups and
Krylov iterations, and the peak resident memory of the process.
"""

from __future__ import annotations

import argparse
import resource
import time

import numpy as np

from icebond.macro import meshes
from icebond.macro.card import MaterialCard
from icebond.macro.discretisation import Discretisation
from icebond.macro.laws import law_from_card
from icebond.macro.loads import Dirichlet, LoadSet, Pressure
from icebond.macro.solver import Controls, Output, Problem, TimeStepping

CARD = MaterialCard.from_dict(
    {
        "law": "prony-norton",
        "elastic": {"youngs_modulus": 8.0e8, "poisson": 0.3},
        "prony": {"shear_weights": [0.25, 0.15], "times": [3600.0, 86400.0]},
        "norton": {"A": 5.0e-28, "n": 3.0},
    }
)
A, B, H, P0, GRAD = 3.5, 6.5, 6.0, 1.8e6, 1.8e4  # pressure 1.8 MPa at the top, +18 kPa per m of depth


def build(case: str, dofs: int, solver: str = "auto"):
    if case == "axisymmetric":
        # P2 triangles on an nr x nz grid: 2 (2nr+1)(2nz+1) DOFs with nz = 2 nr
        nr = max(2, int(round(np.sqrt(dofs / 16.0))))
        mesh = meshes.rectangle(A, B, 0.0, H, nr, 2 * nr)
        disc = Discretisation(mesh, "axisymmetric", 2)
        bcs = [Dirichlet("bottom", ("z",))]
        loads = [Pressure("right", P0 + GRAD * H, gradient=(0.0, -GRAD))]
    else:
        # P1 tetrahedra on an nr x ntheta x nz grid: 3 (n+1)^3 DOFs
        n = max(2, int(round((dofs / 3.0) ** (1 / 3))) - 1)
        mesh = meshes.annular_sector_3d(A, B, H, n, n, n)
        disc = Discretisation(mesh, "3d", 1)
        bcs = [Dirichlet("bottom", ("z",)), Dirichlet("x_axis", ("y",)), Dirichlet("y_axis", ("x",))]
        loads = [Pressure("outer", P0 + GRAD * H, gradient=(0.0, 0.0, -GRAD))]
    return Problem(disc, law_from_card(CARD), LoadSet(disc, bcs, loads), linear_solver=solver)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--case", choices=("axisymmetric", "3d"), default="axisymmetric")
    ap.add_argument("--dofs", type=int, default=50000)
    ap.add_argument("--steps", type=int, default=100)
    ap.add_argument("--dt", type=float, default=3600.0)
    ap.add_argument("--solver", choices=("auto", "direct", "iterative"), default="auto")
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    prob = build(args.case, args.dofs, args.solver)
    t_setup = time.perf_counter() - t0
    iters, stamps = [], []

    def rec(_, st):
        iters.append(st.iterations)
        stamps.append(time.perf_counter())

    controls = Controls(args.steps * args.dt, dt_initial=args.dt, dt_max=args.dt, fixed_steps=True)
    t1 = time.perf_counter()
    TimeStepping(prob, controls, [Output(rec)]).run()
    total = time.perf_counter() - t1
    per_step = np.diff(stamps)
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    print(
        f"case {args.case}: {prob.disc.ndofs} DOFs ({prob.system.nfree} free), {prob.disc.nelems} elements, "
        f"{prob.disc.nelems * prob.disc.nqp} quadrature points"
    )
    print(
        f"set-up {t_setup:.2f} s; initial (t = 0) step {stamps[0] - t1:.2f} s; {len(per_step)} creep steps "
        f"in {stamps[-1] - stamps[0]:.2f} s -> {per_step.mean():.3f} s/step (median {np.median(per_step):.3f}); "
        f"total {total:.2f} s"
    )
    ls = prob.solver
    print(
        f"Newton iterations per step {np.mean(iters[1:]):.2f}; linear solver {ls.method} ({ls.solves} solves): "
        f"LU factorisations {ls.factorisations}, AMG set-ups {ls.amg_setups}, Krylov iterations "
        f"{ls.krylov_iterations}; peak memory {peak:.0f} MiB"
    )


if __name__ == "__main__":
    main()
