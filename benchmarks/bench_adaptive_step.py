"""Adaptive against fixed time step on one paper case: steps, wall time and the curve difference.

    python benchmarks/bench_adaptive_step.py glass high 100            # full size
    python benchmarks/bench_adaptive_step.py sand low 100 --scale 0.3

Prints, for the fixed step, half the fixed step and the adaptive step: steps, wall seconds,
particle-steps/s, peak stress and strain, and the largest difference to the fixed-step curve up to its
peak, as a fraction of the peak (the acceptance measure of the adaptive step: below 2 %).
"""

from __future__ import annotations

import argparse
import resource
import time

import numpy as np

from icebond.micro import compression
from icebond.micro.paper.presets import MATERIALS, RATES, paper_case


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("material", choices=MATERIALS)
    ap.add_argument("rate", choices=RATES)
    ap.add_argument("saturation", type=int, choices=(100, 75))
    ap.add_argument("--scale", type=float, default=1.0)
    ap.add_argument("--end-strain", type=float, default=0.1)
    ap.add_argument("--no-half", action="store_true", help="skip the run at half the fixed step")
    a = ap.parse_args()
    runs = [("fixed", 1.0)] + ([] if a.no_half else [("fixed/2", 0.5)]) + [("adaptive", None)]
    curves = {}
    for name, fac in runs:
        c = paper_case(a.material, a.rate, a.saturation, scale=a.scale, end_strain=a.end_strain)
        c.output.progress = False
        c.loading.stop_after_peak = 0.5
        if fac is None:
            c.loading.time_step_control = "adaptive"
        else:
            c.loading.time_step = compression.build(c).time_step["proposed_time_step_s"] * fac
        t0 = time.perf_counter()
        res = compression.run(c)
        wall = time.perf_counter() - t0
        s = res.summary
        curves[name] = res.curve
        ref = curves["fixed"]
        ip = int(np.argmax(ref["stress_Pa"]))
        g = np.interp(ref["strain"][: ip + 1], res.curve["strain"], res.curve["stress_Pa"])
        diff = np.max(np.abs(g - ref["stress_Pa"][: ip + 1])) / ref["stress_Pa"][ip]
        print(
            f"{name:9s} steps {s['steps']:9d}  wall {wall:7.1f} s  {s['n_particles'] * s['steps'] / wall:.3g} "
            f"particle-steps/s  dt {s['dt_min_s']:.3g}..{s['dt_max_s']:.3g} s  peak {s['peak_stress_Pa'] / 1e6:.4g} MPa "
            f"at {s['peak_strain']:.4g}  curve diff to fixed {diff:.2%}",
            flush=True,
        )
    print(f"peak memory {resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024:.0f} MiB")


if __name__ == "__main__":
    main()
