"""How much the curve of a paper case moves when only the time step changes: the floor under the 2 % check.

    python benchmarks/step_sensitivity.py alpha_alumina:high:75:Pa polyethylene:high:100:MPa ...
    python benchmarks/step_sensitivity.py --adaptive-safety 0.25 alpha_alumina:low:100:Pa
    python benchmarks/step_sensitivity.py --jobs 2          # the runs two at a time (one per core)
    python benchmarks/step_sensitivity.py alpha_alumina:high:75:Pa --perturbed   # + a perturbed fixed run
    python benchmarks/step_sensitivity.py alpha_alumina:high:75:Pa --only perturbed   # fixed and perturbed only
    python benchmarks/step_sensitivity.py sand:high:75:Pa:0.3 --perturbed   # sand at the quick scale

For each campaign case (material:rate:saturation:unit[:scale], as `icebond micro paper` builds it; the
scale of the specimen, default 1, 0.3 is the quick campaign's sand) four runs:
the fixed proposed step, the fixed step x 0.8 and x 0.6, and the adaptive step. Printed: the largest
stress difference up to the peak of the fixed run, as a fraction of that peak (the measure of
benchmarks/compare_campaigns.py), for fixed x0.8, fixed x0.6 and adaptive against fixed, the peaks and
the wall seconds. If two fixed steps, both stable and both well inside the leapfrog bound, differ by
more than 2 %, the curve is not determined to 2 % by the physics at all (the order in which bonds break
in a cascade decides it), and no integrator can pass a 2 % check against one of them there.
--perturbed adds the fixed step once more from an initial state moved by 1e-12 of each radius: if that
alone moves the curve by more than 2 %, the difference is chaos, not the step.
"""

from __future__ import annotations

import argparse
import time
from concurrent.futures import ProcessPoolExecutor

import numpy as np

from icebond.micro import compression, timestep
from icebond.micro.paper.campaign import campaign_case

DEFAULT_CASES = [
    "polyethylene:high:100:MPa",
    "polyethylene:high:75:MPa",
    "alpha_alumina:high:75:Pa",
    "alpha_alumina:low:75:MPa",
    "alpha_alumina:low:75:Pa",
    "alpha_alumina:low:100:Pa",
]


FACTORS = (("fixed", 1.0), ("x0.8", 0.8), ("x0.6", 0.6), ("adaptive", None))
PERTURBATION = 1e-12  # of each radius: the fixed step again, every particle moved by this much


def _run(spec: str, factor: float | None, safety: float, perturb: bool = False):
    timestep.ADAPTIVE_SAFETY = safety
    material, rate, sat, unit, *scale = spec.split(":")  # an optional fifth field: the specimen scale
    case = campaign_case(material, rate, int(sat), unit=unit, scale=float(scale[0]) if scale else 1.0)
    case.output.vtk_frames = 0
    case.output.checkpoints = 0
    if factor is not None:
        case.loading.time_step_control = "fixed"
        case.loading.time_step = factor * compression.build(case).time_step["proposed_time_step_s"]
    case = case.validate()
    test = compression.build(case)
    if perturb:  # a round-off-sized change of the initial state: what chaos alone does to the curve
        p, n = test.sim.p, test.sim.n_local
        rng = np.random.default_rng(12345)
        p.x[:n] += PERTURBATION * p.r[:n, None] * rng.uniform(-1.0, 1.0, (n, 3))
    t0 = time.perf_counter()
    res = compression.run(case, progress=False, test=test)
    return np.asarray(res.curve["strain"]), np.asarray(res.curve["stress_Pa"]), time.perf_counter() - t0


def _diff(ref, other) -> float:
    e, s = ref[0], ref[1]
    ip = int(np.argmax(s))
    return float(np.max(np.abs(np.interp(e[: ip + 1], other[0], other[1]) - s[: ip + 1])) / s[ip])


def main(
    specs: list[str],
    jobs: int = 1,
    safety: float = timestep.ADAPTIVE_SAFETY,
    perturbed: bool = False,
    only: list[str] | None = None,
) -> None:
    kinds = FACTORS + ((("perturbed", 1.0),) if perturbed else ())
    if only:
        kinds = tuple(k for k in kinds if k[0] == "fixed" or k[0] in only)
    with ProcessPoolExecutor(jobs) as pool:
        futures = {
            (spec, name): pool.submit(_run, spec, factor, safety, name == "perturbed")
            for spec in specs
            for name, factor in kinds
        }
        heads = " ".join(f"{n:>7.7s}" for n, _ in kinds[1:])
        print(f"{'case':34s} {heads}   peaks {' / '.join(n for n, _ in kinds)} (MPa)   wall (s)")
        for spec in specs:
            runs = {name: futures[spec, name].result() for name, _ in kinds}
            ref = runs["fixed"]
            peaks = " / ".join(f"{r[1].max() / 1e6:.4g}" for r in runs.values())
            walls = " / ".join(f"{r[2]:.0f}" for r in runs.values())
            cols = " ".join(f"{_diff(ref, runs[n]):7.2%}" for n, _ in kinds[1:])
            print(f"{spec:34s} {cols}   {peaks}   {walls}", flush=True)


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description="curve change from the time step alone, per campaign case")
    ap.add_argument("cases", nargs="*", default=DEFAULT_CASES, help="material:rate:saturation:unit")
    ap.add_argument(
        "--adaptive-safety",
        type=float,
        default=timestep.ADAPTIVE_SAFETY,
        help=f"fraction of the stiffness bound the adaptive step takes (default {timestep.ADAPTIVE_SAFETY})",
    )
    ap.add_argument("--jobs", type=int, default=1, help="runs at a time, one process each (default 1)")
    ap.add_argument(
        "--perturbed",
        action="store_true",
        help=f"also the fixed step with every particle moved by {PERTURBATION:g} of its radius",
    )
    ap.add_argument(
        "--only",
        nargs="+",
        choices=[n for n, _ in FACTORS[1:]] + ["perturbed"],
        help="only these runs besides the fixed one",
    )
    args = ap.parse_args()
    main(args.cases, args.jobs, args.adaptive_safety, args.perturbed or "perturbed" in (args.only or []), args.only)
