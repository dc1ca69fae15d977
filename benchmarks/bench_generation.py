"""Timings of agglomerate generation and of the pair search on the sand packing.

    python benchmarks/bench_generation.py [--seeds 0 1 2]

Prints, per particle size of paper Table 3 (specimen D = 10 mm, H = 16 mm): generation time,
random placements tried, relaxation iterations, particle count and bond counts at L_max of
Tables 3 and 5 (L_min = -max_overlap); then find_pairs on the sand packing (median of repeats).
The first call of each kernel compiles or loads the numba cache; it is timed separately.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))

from icebond.micro.bonding import generate_bonds  # noqa: E402
from icebond.micro.neighbours import find_pairs  # noqa: E402
from icebond.micro.packing import Cylinder, _generate, generate_packing  # noqa: E402

SPECIMEN = Cylinder(10e-3, 16e-3)
TOL = 1e-7
CASES = [  # name, d, porosity, L_max 100 %, L_max 75 %
    ("polyethylene d=1.8mm", 1.8e-3, 0.44, 0.7e-3, 0.01e-3),
    ("sand d=0.5mm", 0.5e-3, 0.42, 0.2e-3, 0.01e-3),
]


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    ap.add_argument("--repeats", type=int, default=50, help="find_pairs repetitions")
    args = ap.parse_args(argv)

    t = time.perf_counter()
    generate_packing(SPECIMEN, 1.8e-3, 0.46, 0)
    print(f"warm-up (numba compile or cache load + one small packing): {time.perf_counter() - t:.2f} s\n")

    sand = None
    print(
        f"{'case':<22}{'seed':>5}{'time/s':>9}{'tries':>7}{'iters':>8}{'N':>7}{'bonds100':>10}{'bonds75':>9}{'ratio':>7}"
    )
    for name, d, por, lmax, lmax75 in CASES:
        n = int(round((1 - por) * SPECIMEN.volume / (math.pi / 6 * d**3)))
        for seed in args.seeds:
            t = time.perf_counter()
            x, r, info = _generate(SPECIMEN, d, 0.0, n, seed, TOL, 200_000, por)
            dt = time.perf_counter() - t
            b100 = len(generate_bonds(x, r, -TOL, lmax, 1e-3)[0])
            b75 = len(generate_bonds(x, r, -TOL, lmax75, 1e-3)[0])
            print(
                f"{name:<22}{seed:>5}{dt:>9.2f}{info['attempts']:>7}{info['iterations']:>8}{len(r):>7}"
                f"{b100:>10}{b75:>9}{b75 / b100:>7.3f}"
            )
            if d == 0.5e-3 and sand is None:
                sand = (x, r)

    x, r = sand
    print(f"\nfind_pairs on the sand packing (N = {len(r)}), {args.repeats} repeats:")
    for margin, label in [(0.0, "contacts"), (0.025e-3, "Verlet skin 0.05 d"), (0.2e-3, "bond generation L_max")]:
        find_pairs(x, r, margin)
        ts = []
        for _ in range(args.repeats):
            t = time.perf_counter()
            p = find_pairs(x, r, margin)
            ts.append(time.perf_counter() - t)
        print(
            f"  margin {margin * 1e3:6.3f} mm ({label:<22}): median {np.median(ts) * 1e3:6.2f} ms, "
            f"min {min(ts) * 1e3:6.2f} ms, {len(p)} pairs"
        )
    # Fragments far away switch the grid to hashed cells; the cost must stay about the same.
    xs = x.copy()
    xs[::100] += 1.0  # every 100th particle 1 m away
    ts = []
    for _ in range(args.repeats):
        t = time.perf_counter()
        find_pairs(xs, r, 0.025e-3)
        ts.append(time.perf_counter() - t)
    print(
        f"  sparse box (1 % of particles 1 m away, hashed cells, skin): median {np.median(ts) * 1e3:6.2f} ms, "
        f"min {min(ts) * 1e3:6.2f} ms"
    )


if __name__ == "__main__":
    main()
