"""Calibration throughput: a farm of small runs as `icebond micro calibrate` farms them (micro.batch.run_items,
the calibration's output settings: no ParaView frames), on every rank of mpiexec.

    python benchmarks/bench_farm.py                         # 40 runs on 1 rank
    mpiexec -n 2 python -m mpi4py benchmarks/bench_farm.py --runs 200

The runs: the paper's polyethylene specimen at scale 0.6 (44 particles), high rate, to 5 % strain, each
its own packing seed (the campaign's settings, as a calibration test). Prints runs per hour of the
whole farm (the interpreter's start and the kernels' loading excluded: once per rank), the rank-seconds
per run, and, from five runs timed alone, the shares of building the specimen, stepping (with the
curve's sampling) and writing the files.
"""

from __future__ import annotations

import argparse
import os
import shutil
import tempfile
import time
from pathlib import Path

os.environ.setdefault("NUMBA_NUM_THREADS", "1")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=40)
    ap.add_argument("--out", default=None, help="farm folder (default: a temporary one, removed after)")
    a = ap.parse_args()
    from icebond.micro.batch import BatchItem, run_items
    from icebond.micro.compression import build
    from icebond.micro.mpi import world
    from icebond.micro.paper.campaign import campaign_case

    job = world()
    out = Path(a.out or (job.bcast(tempfile.mkdtemp(prefix="icebond_farm_")) if job.parallel else tempfile.mkdtemp()))
    warm = campaign_case("polyethylene", "high", 100, scale=0.6, end_strain=0.05)
    build(warm).sim.run(10)  # load the kernels before the clock starts (every rank does so once)
    items = []
    for k in range(a.runs):
        case = campaign_case("polyethylene", "high", 100, seed=k, scale=0.6, end_strain=0.05)
        case.output.vtk_frames = 0
        case.name = f"run{k:04d}"
        items.append(BatchItem(case.name, case))
    job.barrier()
    t0 = time.perf_counter()
    report = run_items(items, out, comm=job, progress=lambda line: None, source="bench_farm")
    wall = time.perf_counter() - t0
    if job.is_root:
        print(
            f"{len(items)} runs on {job.size} rank(s) in {wall:.1f} s: {3600 * len(items) / wall:,.0f} runs/hour, "
            f"{wall * job.size / len(items):.2f} rank-seconds a run; failed: {report['failed']}",
            flush=True,
        )
        # where a run's time goes, measured on five of them alone: building the specimen, the run (stepping
        # with its sampling), and writing the files
        from icebond.micro.compression import run
        from icebond.micro.parallel import SerialDomain

        # on rank 0 alone: the probes' systems must not be decomposed over the world's ranks, which no
        # longer take part (a world domain here waited forever in its first broadcast)
        t_build = t_run = t_files = 0.0
        for k in range(5):
            case = campaign_case("polyethylene", "high", 100, seed=1000 + k, scale=0.6, end_strain=0.05)
            case.output.vtk_frames = 0
            t = time.perf_counter()
            test = build(case, domain=SerialDomain())
            t_build += time.perf_counter() - t
            t = time.perf_counter()
            run(case, test=test, progress=False)
            t_run += time.perf_counter() - t
            test = build(case, domain=SerialDomain())
            t = time.perf_counter()
            run(case, out=out / f"probe{k}", test=test, progress=False)
            t_files += time.perf_counter() - t
        t_files -= t_run
        total = t_build + t_run + t_files
        print(
            f"a run alone: build {t_build / 5:.3f} s ({t_build / total:.0%}), stepping with its sampling "
            f"{t_run / 5:.3f} s ({t_run / total:.0%}), files {t_files / 5:.3f} s ({t_files / total:.0%})"
        )
        if a.out is None:
            shutil.rmtree(out, ignore_errors=True)


if __name__ == "__main__":
    main()
