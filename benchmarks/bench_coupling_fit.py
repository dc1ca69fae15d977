"""Throughput of the norton-branches fit: the dictionary's unit-response kernel and a whole fit.

    python benchmarks/bench_coupling_fit.py [--folder DIR] [--samples N] [--seeds S]

1. Kernel: ``coupling.card_response.branch_responses`` on one strain history (N samples) for the default
   dictionary (every grid rate x every (n, α) of ``coupling.fit.branches``): branch-steps/s, where a
   branch-step is one backward-Euler update of one unit branch (samples x sub-steps x branches).
2. Fit: ``fit_experiments(DIR)`` (default law) on DIR, or on a synthetic set written from a
   two-mechanism card (S seeds, 3 rates, 3 creep levels, a relaxation and a confined test each);
   wall time, experiments/s and peak memory (RSS).

The full micro set of coupling/README.md (50 curves) is the reference case: pass ``--folder`` with it.
"""

from __future__ import annotations

import argparse
import os
import resource
import tempfile
import time

os.environ.setdefault("NUMBA_NUM_THREADS", "1")

import numpy as np  # noqa: E402

from icebond.coupling.card_response import branch_responses  # noqa: E402
from icebond.coupling.fit import fit_experiments  # noqa: E402
from icebond.coupling.fit.branches import VARPRO_SUBSTEPS, dictionary  # noqa: E402
from icebond.coupling.synthetic import write_synthetic_experiments  # noqa: E402
from icebond.macro.card import MaterialCard  # noqa: E402

CARD = MaterialCard.from_dict(
    {
        "law": "norton-branches",
        "elastic": {"youngs_modulus": 3.0e8, "poisson": 0.3},
        "branches": {"weights": [0.4, 0.3], "rates": [10.0, 0.1], "n": [0.1, 0.4], "hardening": [0.0, 1.0]},
        "strength": {"sigma_0": 3.0e6, "rate_0": 0.1, "k": 0.1},
    }
)


def bench_kernel(samples: int, repeat: int = 3) -> dict:
    rates = 10.0 ** (np.arange(-4, 15) / 2)  # 19 rates, as the full micro set's grid
    a, n, alpha = dictionary(rates)
    t = np.linspace(0.0, 0.25, samples)
    x = 0.04 * t / t[-1]
    branch_responses(t[:3], x[:3], a[:2], n[:2], alpha[:2], VARPRO_SUBSTEPS)  # compile / load cache
    best = np.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        branch_responses(t, x, a, n, alpha, VARPRO_SUBSTEPS)
        best = min(best, time.perf_counter() - t0)
    steps = (samples - 1) * VARPRO_SUBSTEPS * a.size
    return {"branches": a.size, "samples": samples, "seconds": best, "branch_steps_per_s": steps / best}


def bench_fit(folder, seeds: int) -> dict:
    tmp = None
    if folder is None:
        tmp = tempfile.TemporaryDirectory()
        folder = tmp.name
        write_synthetic_experiments(
            folder, CARD, list(range(seeds)), [0.01, 0.1, 1.0], [1e6, 2e6, 3e6], [0.004], points=300, confined=[0.1]
        )
    t0 = time.perf_counter()
    r = fit_experiments(folder)
    wall = time.perf_counter() - t0
    out = {
        "experiments": len(r.experiments),
        "seconds": wall,
        "experiments_per_s": len(r.experiments) / wall,
        "holdout_max_rms": r.holdout.get("max_rms"),
        "branches": len(r.card.branches.weights),
        "peak_rss_MiB": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
    }
    if tmp is not None:
        tmp.cleanup()
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--folder", default=None, help="experiments folder (default: a synthetic set)")
    ap.add_argument("--samples", type=int, default=300, help="samples of the kernel's strain history")
    ap.add_argument("--seeds", type=int, default=2, help="seeds of the synthetic set")
    a = ap.parse_args()
    k = bench_kernel(a.samples)
    print(
        f"kernel: {k['branches']} dictionary branches x {k['samples']} samples x {VARPRO_SUBSTEPS} sub-steps "
        f"in {k['seconds'] * 1e3:.1f} ms: {k['branch_steps_per_s']:.3e} branch-steps/s"
    )
    f = bench_fit(a.folder, a.seeds)
    print(
        f"fit: {f['experiments']} experiments in {f['seconds']:.1f} s ({f['experiments_per_s']:.2f} "
        f"experiments/s, pooled + per-seed fits), {f['branches']} branches on the card, hold-out max RMS "
        f"{100 * f['holdout_max_rms']:.2f} %, peak RSS {f['peak_rss_MiB']:.0f} MiB"
    )


if __name__ == "__main__":
    main()
