"""`icebond micro ...`: run a case, print a paper case."""
from __future__ import annotations

import argparse
import json
import sys


def _parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="icebond micro", description="Bonded-particle DEM micro-solver")
    sub = ap.add_subparsers(dest="command", required=True)
    r = sub.add_parser("run", help="run one case (uniaxial compression)")
    r.add_argument("case", nargs="?", help="case TOML file (default: the built-in default case)")
    r.add_argument("--out", required=True, help="output folder")
    r.add_argument("--no-progress", action="store_true", help="no progress bar")
    r.add_argument("--restart", action="store_true", help="go on from DIR/checkpoint.npz if it is there")
    bt = sub.add_parser("batch", help="run a list or sweep of cases (task farm under mpiexec)")
    bt.add_argument("batch", help="batch TOML file")
    bt.add_argument("--out", required=True, help="output folder: one sub-folder per case")
    c = sub.add_parser("case", help="print a complete case TOML for a configuration of the paper")
    from .presets import MATERIALS, RATES

    c.add_argument("--material", choices=MATERIALS, default="polyethylene")
    c.add_argument("--rate", choices=RATES, default="high")
    c.add_argument("--saturation", type=int, choices=(100, 75), default=100)
    c.add_argument("--scale", type=float, default=1.0, help="shrink the specimen by this factor (0, 1]")
    c.add_argument("--seed", type=int, default=0)
    c.add_argument("--end-strain", type=float, default=None)
    return ap


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    from .case import CaseError
    from .simulation import SimulationError

    try:
        if args.command == "case":
            return _case(args)
        if args.command == "batch":
            return _batch(args)
        return _run(args)
    except (CaseError, SimulationError) as exc:
        print(f"icebond micro {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("icebond micro: interrupted; results so far are written", file=sys.stderr)
        return 130


def _case(args) -> int:
    from .case import case_to_toml
    from .presets import DEFAULT_END_STRAIN, paper_case

    case = paper_case(args.material, args.rate, args.saturation, scale=args.scale, seed=args.seed,
                      end_strain=DEFAULT_END_STRAIN if args.end_strain is None else args.end_strain)
    sys.stdout.write(f"# icebond micro case --material {args.material} --rate {args.rate} "
                     f"--saturation {args.saturation} --scale {args.scale:g}\n")
    sys.stdout.write(case_to_toml(case))
    return 0


def _run(args) -> int:
    from . import compression
    from .case import load_case
    from .presets import default_case

    case = load_case(args.case) if args.case else default_case()
    res = compression.run(case, out=args.out, progress=False if args.no_progress else None, restart=args.restart)
    s = res.summary
    if res.test.sim.domain.rank != 0:
        return 0
    keys = ["n_particles", "n_bonds", "n_broken_bonds", "youngs_modulus_Pa", "peak_stress_Pa", "peak_strain",
            "failed", "breakage_stress_Pa", "breakage_strain", "behaviour", "n_fragments", "steps", "dt_s",
            "wall_seconds"]
    print(json.dumps({k: s[k] for k in keys}))
    return 0


def _batch(args) -> int:
    from .batch import run_batch

    from .parallel import world

    report = run_batch(args.batch, args.out, progress=lambda line: print(line, flush=True))
    comm = world()
    if report["failed"] and (comm is None or comm.Get_rank() == 0):
        print(f"icebond micro batch: {len(report['failed'])} case(s) failed: {', '.join(report['failed'])} "
              f"(see {args.out}/NAME.error.txt)", file=sys.stderr)
    return 1 if report["failed"] else 0
