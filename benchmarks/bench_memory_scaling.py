"""Memory and step cost against specimen size: the paper's sand (high rate, 100 %, creep bonds) at
scales 0.3, 0.6 and 1.0.

    python benchmarks/bench_memory_scaling.py [--scales 0.3 0.6 1.0] [--steps 300]

Each size runs in a fresh process (peak RSS is a per-process high-water mark): a tiny specimen first
(scale 0.15: the interpreter, numpy, numba's runtime and the loaded kernels, the baseline), then the
size itself, stepped with benchmarks/bench_micro_step.py's ``bench`` (200 warm-up steps, then the timed
ones). Prints particles, bonds, ms per step, peak RSS and the RSS above the baseline per particle and
per bond; then the exponents b of memory above the baseline ~ N^b and of the step time ~ N^b over the
particle count N (least squares in log-log), over all sizes and over the two largest (the smallest
specimen's memory is near the resolution of the high-water mark).
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
BASELINE_SCALE = 0.15


def measure(scale: float, steps: int) -> dict:
    """In this process: the baseline specimen, then the one at `scale`."""
    sys.path.insert(0, str(HERE))
    from bench_micro_step import bench

    bench("sand", 50, creep=True, scale=BASELINE_SCALE)
    base = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    r = bench("sand", steps, creep=True, scale=scale)
    return {"scale": scale, "baseline_rss_MiB": base, **r}


def slope(x, y) -> float:
    return float(np.polyfit(np.log(x), np.log(y), 1)[0])


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scales", type=float, nargs="+", default=[0.3, 0.6, 1.0])
    ap.add_argument("--steps", type=int, default=300, help="timed steps per size (default 300)")
    ap.add_argument("--child", type=float, help=argparse.SUPPRESS)
    a = ap.parse_args()
    if a.child is not None:
        print(json.dumps(measure(a.child, a.steps)))
        return
    env = dict(os.environ, NUMBA_NUM_THREADS="1")
    rows = []
    for scale in a.scales:
        cmd = [sys.executable, __file__, "--child", repr(scale), "--steps", str(a.steps)]
        done = subprocess.run(cmd, capture_output=True, text=True, env=env, check=True)
        r = json.loads(done.stdout.strip().splitlines()[-1])
        r["ms_per_step"] = 1e3 * r["seconds"] / r["steps"]
        r["above_MiB"] = r["peak_rss_MiB"] - r["baseline_rss_MiB"]
        rows.append(r)
        print(
            f"scale {scale:4.2f}: {r['particles']:6d} particles {r['bonds']:6d} bonds, {r['ms_per_step']:.3f} ms/step, "
            f"peak RSS {r['peak_rss_MiB']:.0f} MiB (baseline {r['baseline_rss_MiB']:.0f}: "
            f"+{r['above_MiB']:.1f} MiB, {1024 * r['above_MiB'] / r['particles']:.2f} KiB/particle, "
            f"{1024 * r['above_MiB'] / r['bonds']:.2f} KiB/bond), build {r['build_seconds']:.1f} s",
            flush=True,
        )
    usable = [r for r in rows if r["above_MiB"] > 0]
    if len(usable) >= 2:
        for part in (usable, usable[-2:]) if len(usable) > 2 else (usable,):
            n = [r["particles"] for r in part]
            print(
                f"exponents over N = {min(n)}..{max(n)} particles ({len(part)} sizes): memory above the baseline "
                f"~ N^{slope(n, [r['above_MiB'] for r in part]):.2f}, step time ~ N^"
                f"{slope(n, [r['ms_per_step'] for r in part]):.2f}"
            )
    else:
        print("fewer than two sizes above the baseline: no exponent")


if __name__ == "__main__":
    main()
