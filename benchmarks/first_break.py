"""When does the first bond break? The paper's polyethylene specimen (high rate, 100 %, 230 spheres)
with its creep bond (A = 0.1, m = 0.1, sigma in Pa), fixed step, one process.

    python benchmarks/first_break.py                     # exact and explicit creep numerics
    python benchmarks/first_break.py --numerics exact    # one of them
    python benchmarks/first_break.py --musen-defaults    # breakage by MUSEN's default fracture strain 0.1

Prints, per numerics: the step and time of the first break, the punch strain then, and which bond. Written to run on older checkouts too (it uses paper_case, build and
Simulation.run only), so the time of the first break can be compared across code versions:

    git worktree add /tmp/old <commit> && python benchmarks/first_break.py --tree /tmp/old
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time

os.environ.setdefault("NUMBA_NUM_THREADS", "1")


def _import_tree(tree: str) -> None:
    """Import icebond from another checkout: a folder with icebond/{micro,macro,coupling} linked to it."""
    d = tempfile.mkdtemp(prefix="icebond_tree_")
    os.makedirs(os.path.join(d, "icebond"))
    for pkg in ("micro", "macro", "coupling", "common"):
        if os.path.isdir(os.path.join(tree, pkg)):
            os.symlink(os.path.join(os.path.abspath(tree), pkg), os.path.join(d, "icebond", pkg))
    sys.path.insert(0, d)
    sys.path.insert(1, os.path.abspath(tree))  # checkouts from before the icebond.* names import `micro`


def _micro():
    """(compression, paper_case) of icebond.micro, or of the top-level `micro` of an older checkout."""
    import importlib

    for pkg in ("icebond.micro", "micro"):
        try:
            return (importlib.import_module(f"{pkg}.compression"), importlib.import_module(f"{pkg}.presets").paper_case)
        except ModuleNotFoundError:
            continue
    raise SystemExit("no icebond.micro or micro package found")


# MUSEN's ModelSBCreep defaults that an older checkout can also express: breakage by the tensile
# fracture strain 0.1 alone (FRACTURE_BY_STRESS = 0, FRACTURE_STRAIN_COMPRESSION = 0)
MUSEN_DEFAULTS = {"breakage": ["strain"], "fracture_strain": 0.1}


def first_break(numerics: str | None, musen_defaults: bool = False, max_steps: int = 2_000_000) -> dict:
    compression, paper_case = _micro()

    case = paper_case("polyethylene", "high", 100)
    if numerics is not None:
        case.bond_material.creep_integration = numerics
    if musen_defaults:
        for key, value in MUSEN_DEFAULTS.items():
            setattr(case.bond_material, key, value)
    case.loading.end_strain = 0.5
    case.output.vtk_frames = 0
    case.output.checkpoints = 0
    case.loading.time_step_control, case.loading.time_step = "fixed", None
    test = compression.build(case)
    sim = test.sim
    t0 = time.perf_counter()
    steps = 0
    while steps < max_steps:
        sim.run(1)
        steps += 1
        if sim.b.broken.any():
            k = int(sim.b.broken.nonzero()[0][0])
            return {
                "numerics": numerics or "(this version's)",
                "step": steps,
                "time_s": sim.time,
                "strain": sim.time * case.loading.punch_velocity / case.packing.specimen_height,
                "bond": k,
                "pair": sim.b.pairs[k].tolist(),
                "bonds": sim.b.n,
                "dt_s": sim.dt,
                "wall_s": time.perf_counter() - t0,
            }
    raise SystemExit(f"no bond broke in {max_steps} steps")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--numerics", choices=("exact", "explicit"), nargs="+", default=None)
    ap.add_argument(
        "--musen-defaults",
        action="store_true",
        help="breakage by MUSEN's default fracture strain 0.1 alone instead of Table 4's strengths",
    )
    ap.add_argument("--tree", default=None, help="another checkout to import icebond from (its own numerics)")
    a = ap.parse_args()
    if a.tree:
        _import_tree(a.tree)
    for numerics in a.numerics or ([None] if a.tree else ["exact", "explicit"]):
        r = first_break(numerics, a.musen_defaults)
        print(
            f"{r['numerics']:>18s}: first break at step {r['step']} t = {r['time_s']:.6e} s (strain "
            f"{r['strain']:.5f}), bond {r['bond']} {r['pair']} of {r['bonds']}, dt {r['dt_s']:.4e} s, "
            f"{r['wall_s']:.1f} s wall",
            flush=True,
        )


if __name__ == "__main__":
    main()
