"""A servo creep test on the full-size paper polyethylene specimen (230 particles), with and without
density scaling: the cost of long creep holds and how far mass scaling moves the creep curve.

    python benchmarks/creep_density_scaling.py --hold 0.05 --scalings 1 100 1000 10000
    python benchmarks/creep_density_scaling.py --hold 4 --stress 2e5 --scalings 100
    python benchmarks/creep_density_scaling.py --stress 1.58e5 --scalings 1 3 10 --temperature 243.15

For each density-scaling factor F: one creep run (the stress ramped over `ramp-factor` x 1.2 sigma /
(E r0) with E = 95 MPa and r0 the paper's high-rate strain rate, then held for `hold` s, adaptive step,
end strain 12 %), printed as JSON: wall seconds, steps, the step range, the inertial number, the final
strain, and — against the first factor given — the largest and the RMS strain difference over the
hold as a fraction of the first run's final strain (the 2 % check of issue 13).
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from icebond.micro import compression
from icebond.micro.paper.presets import paper_case

MODULUS_HS = 9.5e7  # Pa: polyethylene 100 % high-rate modulus of the full-size campaign (docs/paper/full)


def creep_run(stress: float, hold: float, scaling: float, ramp_factor: float, temperature: float | None = None) -> dict:
    case = paper_case("polyethylene", "high", 100)
    if temperature is not None:
        case.loading.temperature = temperature
    r0 = case.loading.punch_velocity / case.packing.specimen_height
    ramp = 1.2 * stress / (MODULUS_HS * r0) * ramp_factor
    ld = case.loading
    ld.control, ld.target_stress, ld.ramp_time, ld.end_time, ld.end_strain = "stress", stress, ramp, ramp + hold, 0.12
    ld.time_step_control, ld.time_step, ld.density_scaling = "adaptive", None, scaling
    case.output.vtk_frames, case.output.checkpoints, case.output.progress, case.output.curve_points = 0, 0, False, 400
    t0 = time.perf_counter()
    res = compression.run(case.validate())
    s = res.summary
    return {
        "density_scaling": scaling,
        "ramp_s": ramp,
        "wall_s": time.perf_counter() - t0,
        "steps": s["steps"],
        "dt_min_s": s["dt_min_s"],
        "dt_max_s": s["dt_max_s"],
        "inertial_number": s["inertial_number"],
        "time": np.asarray(res.curve["time_s"]),
        "strain": np.asarray(res.curve["strain"]),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--stress", type=float, default=1.0e6, help="creep stress (Pa, default 1e6)")
    ap.add_argument("--hold", type=float, default=0.05, help="hold after the ramp (s of micro time)")
    ap.add_argument("--ramp-factor", type=float, default=1.0, help="ramp time x this (default 1)")
    ap.add_argument(
        "--temperature",
        type=float,
        default=None,
        help="[loading] temperature in K (default: the bond's reference, 263.15 K)",
    )
    ap.add_argument(
        "--scalings",
        type=float,
        nargs="+",
        default=[1.0, 100.0, 1000.0],
        help="density-scaling factors; the first is the reference",
    )
    args = ap.parse_args()
    ref = None
    for f in args.scalings:
        run = creep_run(args.stress, args.hold, f, args.ramp_factor, args.temperature)
        t, e = run.pop("time"), run.pop("strain")
        run["final_strain"] = float(e[-1])
        run["strain_at_s"] = {f"{x:g}": float(np.interp(x, t, e)) for x in (0.05, 0.2, 0.5, 1.0, 2.0) if x <= t[-1]}
        if ref is None:
            ref = (t, e)
        else:
            hold = ref[0] > run["ramp_s"]
            diff = np.interp(ref[0], t, e)[hold] - ref[1][hold]
            run["max_diff_of_final"] = float(np.max(np.abs(diff)) / ref[1][-1])
            run["rms_diff_of_final"] = float(np.sqrt(np.mean(diff**2)) / ref[1][-1])
        print(json.dumps(run), flush=True)


if __name__ == "__main__":
    main()
