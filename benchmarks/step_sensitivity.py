"""How much the curve of a paper case moves when only the time step changes: the floor under the 2 % check.

    python benchmarks/step_sensitivity.py alpha_alumina:high:75:Pa polyethylene:high:100:MPa ...
    python benchmarks/step_sensitivity.py --adaptive-safety 0.25 alpha_alumina:low:100:Pa

For each campaign case (material:rate:saturation:unit, as `icebond micro paper` builds it) four runs:
the fixed proposed step, the fixed step x 0.8 and x 0.6, and the adaptive step. Printed: the largest
stress difference up to the peak of the fixed run, as a fraction of that peak (the measure of
benchmarks/compare_campaigns.py), for fixed x0.8, fixed x0.6 and adaptive against fixed, the peaks and
the wall seconds. If two fixed steps, both stable and both well inside the leapfrog bound, differ by
more than 2 %, the curve is not determined to 2 % by the physics at all (the order in which bonds break
in a cascade decides it), and no integrator can pass a 2 % check against one of them there.
"""
from __future__ import annotations

import argparse
import time

import numpy as np

from icebond.micro import compression, timestep
from icebond.micro.campaign import campaign_case

DEFAULT_CASES = ["polyethylene:high:100:MPa", "polyethylene:high:75:MPa", "alpha_alumina:high:75:Pa",
                 "alpha_alumina:low:75:MPa", "alpha_alumina:low:75:Pa", "alpha_alumina:low:100:Pa"]


def _run(case):
    t0 = time.perf_counter()
    res = compression.run(case, progress=False)
    return np.asarray(res.curve["strain"]), np.asarray(res.curve["stress_Pa"]), time.perf_counter() - t0


def _diff(ref, other) -> float:
    e, s = ref[0], ref[1]
    ip = int(np.argmax(s))
    return float(np.max(np.abs(np.interp(e[: ip + 1], other[0], other[1]) - s[: ip + 1])) / s[ip])


def main(specs: list[str]) -> None:
    print(f"{'case':34s} {'x0.8':>7s} {'x0.6':>7s} {'adapt':>7s}   peaks fixed / x0.8 / x0.6 / adaptive (MPa)   wall (s)")
    for spec in specs:
        material, rate, sat, unit = spec.split(":")
        runs = {}
        for name, factor in (("fixed", 1.0), ("x0.8", 0.8), ("x0.6", 0.6), ("adaptive", None)):
            case = campaign_case(material, rate, int(sat), unit=unit)
            case.output.vtk_frames = 0
            case.output.checkpoints = 0
            if factor is not None:
                case.loading.time_step_control = "fixed"
                proposed = compression.build(case).time_step["proposed_time_step_s"]
                case.loading.time_step = factor * proposed
            runs[name] = _run(case.validate())
        ref = runs["fixed"]
        peaks = " / ".join(f"{r[1].max() / 1e6:.4g}" for r in runs.values())
        walls = " / ".join(f"{r[2]:.0f}" for r in runs.values())
        print(f"{spec:34s} {_diff(ref, runs['x0.8']):7.2%} {_diff(ref, runs['x0.6']):7.2%} "
              f"{_diff(ref, runs['adaptive']):7.2%}   {peaks}   {walls}", flush=True)


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description="curve change from the time step alone, per campaign case")
    ap.add_argument("cases", nargs="*", default=DEFAULT_CASES, help="material:rate:saturation:unit")
    ap.add_argument("--adaptive-safety", type=float, default=timestep.ADAPTIVE_SAFETY,
                    help=f"fraction of the stiffness bound the adaptive step takes (default "
                         f"{timestep.ADAPTIVE_SAFETY})")
    args = ap.parse_args()
    timestep.ADAPTIVE_SAFETY = args.adaptive_safety
    main(args.cases)
