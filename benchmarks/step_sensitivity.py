"""How much the curve of a paper case moves when only the time step changes: the floor under the 2 % check.

    python benchmarks/step_sensitivity.py alpha_alumina:high:75:Pa polyethylene:high:100:MPa ...
    python benchmarks/step_sensitivity.py --adaptive-safety 0.25 alpha_alumina:low:100:Pa
    python benchmarks/step_sensitivity.py --jobs 2          # the runs two at a time (one per core)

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
from concurrent.futures import ProcessPoolExecutor

import numpy as np

from icebond.micro import compression, timestep
from icebond.micro.campaign import campaign_case

DEFAULT_CASES = ["polyethylene:high:100:MPa", "polyethylene:high:75:MPa", "alpha_alumina:high:75:Pa",
                 "alpha_alumina:low:75:MPa", "alpha_alumina:low:75:Pa", "alpha_alumina:low:100:Pa"]


FACTORS = (("fixed", 1.0), ("x0.8", 0.8), ("x0.6", 0.6), ("adaptive", None))


def _run(spec: str, factor: float | None, safety: float):
    timestep.ADAPTIVE_SAFETY = safety
    material, rate, sat, unit = spec.split(":")
    case = campaign_case(material, rate, int(sat), unit=unit)
    case.output.vtk_frames = 0
    case.output.checkpoints = 0
    if factor is not None:
        case.loading.time_step_control = "fixed"
        case.loading.time_step = factor * compression.build(case).time_step["proposed_time_step_s"]
    t0 = time.perf_counter()
    res = compression.run(case.validate(), progress=False)
    return np.asarray(res.curve["strain"]), np.asarray(res.curve["stress_Pa"]), time.perf_counter() - t0


def _diff(ref, other) -> float:
    e, s = ref[0], ref[1]
    ip = int(np.argmax(s))
    return float(np.max(np.abs(np.interp(e[: ip + 1], other[0], other[1]) - s[: ip + 1])) / s[ip])


def main(specs: list[str], jobs: int = 1, safety: float = timestep.ADAPTIVE_SAFETY) -> None:
    with ProcessPoolExecutor(jobs) as pool:
        futures = {(spec, name): pool.submit(_run, spec, factor, safety) for spec in specs
                   for name, factor in FACTORS}
        print(f"{'case':34s} {'x0.8':>7s} {'x0.6':>7s} {'adapt':>7s}   peaks fixed / x0.8 / x0.6 / adaptive (MPa)   "
              "wall (s)")
        for spec in specs:
            runs = {name: futures[spec, name].result() for name, _ in FACTORS}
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
    ap.add_argument("--jobs", type=int, default=1, help="runs at a time, one process each (default 1)")
    args = ap.parse_args()
    main(args.cases, args.jobs, args.adaptive_safety)
