"""`icebond micro ...`: run a case, a batch, the paper's campaign; print a paper case."""

from __future__ import annotations

import argparse
import json
import math
import shlex
import sys
from pathlib import Path


def _plan_options(p) -> None:
    from icebond.common.plan import add_plan_options

    add_plan_options(
        p,
        "micro/estimate.py LIMITS: 2e6 particles, 2e8 steps, 2000 ParaView frames, 7 days a run; "
        "a farm: 20,000 runs, 14 days",
    )


def _stderr(line: str) -> None:
    from .mpi import world

    if world().is_root:
        print(line, file=sys.stderr, flush=True)


def _parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(
        prog="icebond micro",
        description="Bonded-particle DEM micro-solver",
        epilog="examples:\n  icebond micro case --material glass > glass.toml\n"
        "  icebond micro run glass.toml --out runs/glass\n"
        "  mpiexec -n 2 icebond micro paper --out runs/paper --quick\n"
        "Run 'icebond micro COMMAND --help' for a command's options.",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    sub = ap.add_subparsers(dest="command", required=True)
    r = sub.add_parser(
        "run",
        help="run one case (uniaxial compression)",
        description="Run one uniaxial compression case; writes curve.csv, lateral.csv, "
        "timestep.csv, walls.csv, summary.json and particles.pvd/bonds.pvd (VTK "
        "for ParaView) into --out. Under mpiexec the specimen is cut into slabs.",
        epilog=RUN_EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    r.add_argument("case", nargs="?", help="case TOML file (default: the built-in default case)")
    r.add_argument("--out", required=True, metavar="DIR", help="output folder (made if missing)")
    r.add_argument("--no-progress", action="store_true", help="no progress bar")
    r.add_argument("--restart", action="store_true", help="go on from DIR/checkpoint.npz if it is there")
    _plan_options(r)
    bt = sub.add_parser(
        "batch",
        help="run a list or sweep of cases (task farm under mpiexec)",
        description="Run the cases of a batch file ([[cases]] and/or a [sweep] of paper "
        "configurations); restartable: finished cases are skipped.",
        epilog=BATCH_EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    bt.add_argument("batch", help="batch TOML file")
    bt.add_argument("--out", required=True, metavar="DIR", help="output folder: one sub-folder per case")
    _plan_options(bt)
    _paper_parser(sub)
    _calibrate_parser(sub)
    c = sub.add_parser(
        "case",
        help="print a complete case TOML for a configuration of the paper",
        description="Print the case file of one configuration of Chan et al. (2022) "
        "(Tables 3-5), with the adaptive time step ([loading] time_step_control; "
        "'fixed' gives the worst-case step of the whole run), to edit and run with "
        "'icebond micro run'.",
        epilog=CASE_EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    from .paper.presets import DEFAULT_END_STRAIN, MATERIALS, RATES

    c.add_argument(
        "--material",
        choices=MATERIALS,
        default="polyethylene",
        help="particle material (paper Table 3; default: polyethylene)",
    )
    c.add_argument(
        "--rate",
        choices=RATES,
        default="high",
        help="punch speed: high (paper's fast test) or low (8x slower) (default: high)",
    )
    c.add_argument(
        "--saturation",
        type=int,
        choices=(100, 75),
        default=100,
        help="water saturation in %%: sets bond diameter and strengths (Tables 4-5; default: 100)",
    )
    c.add_argument(
        "--scale",
        type=float,
        default=1.0,
        help="shrink the specimen (not the particles) by this factor in (0, 1]; the porosity is "
        "corrected for the wall layer and the change printed (default: 1, the paper's size)",
    )
    c.add_argument("--seed", type=int, default=0, help="packing seed: another random agglomerate (default: 0)")
    c.add_argument(
        "--end-strain",
        type=float,
        default=None,
        metavar="X",
        help=f"strain at which the run ends (default: {DEFAULT_END_STRAIN:g})",
    )
    c.add_argument(
        "--temperature",
        type=float,
        default=None,
        metavar="K",
        help="[loading] temperature in K: the bond creep's Arrhenius factor at it "
        "(micro/laws/ice_temperature.py; default: none, the paper's -10 C = 263.15 K)",
    )
    return ap


RUN_EPILOG = """examples:
  icebond micro case --material glass --rate low > glass_low.toml
  icebond micro run glass_low.toml --out runs/glass_low
  mpiexec -n 2 icebond micro run glass_low.toml --out runs/glass_low   # slabs over 2 ranks, same result
  icebond micro run glass_low.toml --out runs/glass_low --restart      # after Ctrl-C: goes on exactly

Prints one JSON line with the main summary values.
exit status: 0 done, 1 the results could not be written, 2 a bad case file or option (one line naming
it), 130 interrupted (Ctrl-C, SIGTERM: the results so far and a checkpoint are written; --restart goes on)
"""

BATCH_EPILOG = """examples:
  mpiexec -n 2 icebond micro batch sweep.toml --out runs/sweep
  with sweep.toml:
    [sweep]
    material = "glass"
    rate = ["high", "low"]
    saturation = [100, 75]
    seed = [0, 1]

exit status: 0 done, 1 a case failed (DIR/NAME.error.txt; the others go on), 2 a bad batch file or
option (one line), 130 interrupted (the same command goes on: finished cases are kept)
"""

CASE_EPILOG = """examples:
  icebond micro case --material sand --rate low --saturation 75 > sand_low_75.toml
  icebond micro case --material sand --scale 0.3 > sand_small.toml     # prints the porosity change
  icebond micro case --temperature 243.15 > pe_243K.toml    # -30 C: bond creep x0.105 (Arrhenius)

exit status: 0 the case printed, 2 a bad option (one line)
"""

PAPER_EPILOG = """examples:
  icebond micro paper --out runs/paper --quick          # sand shrunk, the rest full size
  mpiexec -n 2 icebond micro paper --out runs/paper     # the full campaign over 2 ranks
  icebond micro paper --out runs/pe --materials polyethylene --rates high --creep-stress-unit Pa
  icebond micro paper --out runs/paper --quick          # again: skips finished cases, resumes the rest
  icebond micro paper --out runs/paper_fixed --quick --time-step-control fixed   # the fixed-step reference
  python benchmarks/compare_campaigns.py runs/paper_fixed runs/paper             # adaptive against fixed

Writes DIR/<material>_<rate>_<saturation>/ (run files; seed0/, seed1/, ... with --seeds N > 1),
DIR/table.csv, DIR/campaign.json, DIR/report.md and DIR/figures/; the MPa reading of the creep law
in DIR/creep_MPa/ (same layout).
exit status: 0 done, 1 a case failed (DIR/NAME.error.txt), 2 a bad option (one line), 130 interrupted
(the same command goes on where it stopped)
"""


def _positive_int(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        v = 0
    if v < 1 or str(v) != text.strip():
        raise argparse.ArgumentTypeError(f"{text!r}: expected an integer >= 1")
    return v


def _open_unit_fraction(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        v = math.nan
    if not 0.0 < v < 1.0:
        raise argparse.ArgumentTypeError(f"{text!r}: expected a strain in (0, 1), e.g. 0.06")
    return v


def _paper_parser(sub) -> None:
    from .case import TIME_STEP_CONTROLS
    from .paper.campaign import QUICK_SAND_SCALE
    from .paper.presets import DEFAULT_END_STRAIN, MATERIALS, RATES, SATURATIONS

    p = sub.add_parser(
        "paper",
        help="run the paper's uniaxial campaign (task farm under mpiexec), write table and report",
        description="Uniaxial compression campaign of Chan et al. (2022): material x rate x saturation "
        "(16 configurations by default), adaptive time step, each run stopped once the stress "
        "fell below half its peak; then table.csv, campaign.json and report.md. Restartable: "
        "the same command again skips finished cases and resumes the others.",
        epilog=PAPER_EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--out", required=True, metavar="DIR", help="campaign folder (made if missing)")
    p.add_argument(
        "--quick",
        action="store_true",
        help=f"shrink the sand specimen by {QUICK_SAND_SCALE:g} (a few hundred particles instead "
        "of ~11,200; porosity corrected for the wall layer); the others stay full size",
    )
    p.add_argument(
        "--seeds",
        type=_positive_int,
        default=1,
        metavar="N",
        help="packing seeds 0..N-1 per configuration; the table gives means and X_std columns (default: 1)",
    )
    p.add_argument(
        "--materials",
        nargs="+",
        choices=MATERIALS,
        default=list(MATERIALS),
        metavar="M",
        help=f"materials to run, of {', '.join(MATERIALS)} (default: all)",
    )
    p.add_argument(
        "--rates",
        nargs="+",
        choices=RATES,
        default=list(RATES),
        metavar="R",
        help=f"punch speeds, of {', '.join(RATES)} (default: both)",
    )
    p.add_argument(
        "--saturations",
        nargs="+",
        type=int,
        choices=SATURATIONS,
        default=list(SATURATIONS),
        metavar="S",
        help=f"saturations in %%, of {', '.join(map(str, SATURATIONS))} (default: both)",
    )
    p.add_argument(
        "--creep-stress-unit",
        choices=("Pa", "MPa", "both"),
        default="both",
        help="unit of sigma in the creep law A sigma^m: Pa (the reference code's), MPa "
        "(into DIR/creep_MPa/) or both in one farm (default: both)",
    )
    p.add_argument(
        "--density-scaling",
        type=float,
        default=1.0,
        metavar="F",
        help="particle masses x F at the low rate, x F/64 at the high rate (the same inertial "
        "number): larger steps for quasi-static runs; default 1 (off). Checked: F = 100 "
        "changes the sand low-rate curve by 0.1 %% of its peak (summary: inertial_number)",
    )
    p.add_argument(
        "--density-scaled",
        nargs="+",
        choices=MATERIALS,
        default=list(MATERIALS),
        metavar="M",
        help="the materials --density-scaling applies to; the others keep their masses "
        "(default: all). docs/paper/README.md shows where the scaling passes the 2 %% check",
    )
    p.add_argument(
        "--keep-strain-rate",
        action="store_true",
        help="scale the punch speed with a scaled specimen (--quick's sand), so that it is loaded at the "
        "paper's strain rate; without it the specimen keeps the paper's punch speed (sand at 0.3: 3.33x "
        "the paper's strain rate, where creeping bonds relax less)",
    )
    p.add_argument(
        "--end-strain",
        type=_open_unit_fraction,
        default=DEFAULT_END_STRAIN,
        metavar="X",
        help=f"strain at which a run ends if it has not failed before (default: {DEFAULT_END_STRAIN:g})",
    )
    p.add_argument(
        "--time-step-control",
        choices=sorted(TIME_STEP_CONTROLS),
        default="adaptive",
        help="adaptive: the step follows the stiffness present (default); fixed: the paper case's "
        "worst-case step throughout, the reference to check the adaptive step against "
        "(benchmarks/compare_campaigns.py)",
    )
    p.add_argument(
        "--set",
        dest="settings",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="set a case key on every run (dotted, VALUE in TOML: --set "
        "bond_material.creep_integration=explicit --set bond_material.fracture_strain=0.02); "
        "repeatable; after --overrides",
    )
    p.add_argument(
        "--overrides",
        action="append",
        default=[],
        metavar="[MATERIAL=]FILE",
        help="case keys from a TOML file (dotted keys; a table per material applies to that "
        "material, e.g. the best.toml of 'icebond micro calibrate'); MATERIAL= restricts a "
        "whole file to one material; repeatable",
    )
    _plan_options(p)
    p.add_argument(
        "--ranks-per-case",
        type=_positive_int,
        default=1,
        metavar="N",
        help="under mpiexec, groups of N ranks run each case domain-decomposed (the same "
        "answers): the cases finish one after another, each sooner, instead of all "
        "running at once (default: 1)",
    )


def _calibrate_parser(sub) -> None:
    c = sub.add_parser(
        "calibrate",
        help="Bayesian calibration of case keys against measured tests (task farm under mpiexec)",
        description="Calibrate chosen case keys (dotted, with bounds) against tests (paper configurations or "
        "case files, with targets on summary.json numbers, the behaviour class and a curve) with "
        "GrainLearning's iterative Bayesian filter; restartable. Config format: python -m pydoc "
        "icebond.micro.calibrate.",
        epilog="examples:\n  icebond micro calibrate cal.toml --out runs/cal\n"
        "  mpiexec -n 2 icebond micro calibrate cal.toml --out runs/cal     # the runs over 2 ranks\n"
        "  icebond micro calibrate cal.toml --out runs/cal --so-far     # the report of the iterations so far\n"
        "  icebond micro paper --out runs/paper --overrides alpha_alumina=runs/cal/best.toml\n"
        "exit status: 0 done, 2 bad config or folder, 130 interrupted (the same command goes on)",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    c.add_argument("config", help="calibration config TOML ([calibration], [parameters], [[tests]])")
    c.add_argument("--out", required=True, metavar="DIR", help="calibration folder (made if missing; restartable)")
    c.add_argument(
        "--so-far",
        action="store_true",
        help="run nothing: write calibration.json, samples.csv, best.toml and report.md from the iterations "
        "DIR has finished (an interrupted or running calibration)",
    )
    _plan_options(c)


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    args = _parser().parse_args(argv)
    from icebond.common.schema import InputError

    from .case import CaseError
    from .simulation import SimulationError

    try:
        if getattr(args, "out", None) is not None:
            _check_out(args.out)
        if args.command == "case":
            return _case(args)
        if args.command == "batch":
            return _batch(args)
        if args.command == "paper":
            return _paper(args, argv)
        if args.command == "calibrate":
            from .calibrate import main_calibrate

            return main_calibrate(args)
        return _run(args)
    except (CaseError, SimulationError, InputError) as exc:
        from .mpi import world

        if world().is_root:  # every rank raises it alike: one line, not one per rank
            print(f"icebond micro {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except BrokenPipeError:
        raise  # stdout's reader went away (| head): not a failure of the results (icebond.coupling.cli)
    except OSError as exc:
        from .mpi import world

        if world().parallel:  # one rank alone: the job-wide abort (icebond.coupling.cli) ends every rank
            raise
        print(f"icebond micro {args.command}: error: cannot write the results: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("icebond micro: interrupted; results so far are written", file=sys.stderr)
        return 130


def _check_restart(out: Path, case) -> None:
    """--restart with nothing to go on from: a completed run is refused (it would be run again from the
    start), a folder without a checkpoint starts from the beginning and says so."""
    from .case import CaseError
    from .checkpoint import CHECKPOINT
    from .mpi import world

    if (out / CHECKPOINT).is_file():
        return
    try:
        summary = json.loads((out / "summary.json").read_text())
    except (OSError, ValueError):
        summary = None
    if summary is not None and summary.get("completed"):
        same = summary.get("case_sha256") == case.digest()
        raise CaseError(
            f"--restart: {out} holds a completed run of {'this' if same else 'another'} case and no "
            f"checkpoint: nothing to go on from (remove {out / 'summary.json'} or choose another --out "
            "to run it again)"
        )
    if world().is_root:
        print(
            f"icebond micro run: note: --restart: no checkpoint in {out}: the run starts from the beginning",
            file=sys.stderr,
        )


def _check_out(out: str) -> None:
    """--out names a folder, made if missing; an existing file there is refused before anything runs
    (every rank sees the same file system, so under mpiexec every rank refuses alike)."""
    from pathlib import Path

    from .case import CaseError

    if Path(out).exists() and not Path(out).is_dir():
        raise CaseError(f"--out {out}: expected a folder (made if missing), got an existing file")


def _case(args) -> int:
    from .case import case_to_toml
    from .paper.presets import DEFAULT_END_STRAIN, paper_case, unreported_settings

    case = paper_case(
        args.material,
        args.rate,
        args.saturation,
        scale=args.scale,
        seed=args.seed,
        end_strain=DEFAULT_END_STRAIN if args.end_strain is None else args.end_strain,
    )
    # a case to run, not a reference: the step follows the stiffness present, as in micro paper
    case.loading.time_step_control, case.loading.time_step = "adaptive", None
    at = ""
    if args.temperature is not None:
        case.loading.temperature = args.temperature
        case.validate()  # a bad temperature: the case's own message, naming the key
        at = f" --temperature {args.temperature:g}"
    sys.stdout.write(
        f"# icebond micro case --material {args.material} --rate {args.rate} "
        f"--saturation {args.saturation} --scale {args.scale:g} --seed {args.seed}{at}\n"
    )
    if args.scale != 1.0:
        p0 = paper_case(args.material, args.rate, args.saturation).packing.porosity
        note = (
            f"--scale {args.scale:g} changes the porosity {p0:g} -> {case.packing.porosity:.4g}: a smaller "
            "specimen has relatively more loosely packed wall layer, so the same bulk packing is more porous "
            "(icebond.micro.paper.presets.scaled_porosity)"
        )
        sys.stdout.write(f"# {note}\n")
        print(f"icebond micro case: note: {note}", file=sys.stderr)
    sys.stdout.write("# settings the paper does not report (micro/paper/paper.toml [unreported]):\n")
    for dotted, entry in unreported_settings().items():
        shown = repr(entry["value"]) if "value" in entry else "(case default)"
        sys.stdout.write(f"#   {dotted} = {shown}: {entry['source']}\n")
    sys.stdout.write(case_to_toml(case))
    return 0


def _run(args) -> int:
    from . import compression
    from .case import load_case
    from .paper.presets import default_case

    case = load_case(args.case) if args.case else default_case()
    from .case import plausibility_warnings
    from .mpi import world

    for w in plausibility_warnings(case) if world().is_root else ():
        print(f"icebond micro run: warning: {w}", file=sys.stderr)
    from icebond.common.plan import announce

    from .estimate import case_plan

    if announce(case_plan(case, "icebond micro run"), yes=args.yes, check=args.check, log=_stderr):
        return 0
    if args.restart:
        _check_restart(Path(args.out), case)
    res = compression.run(case, out=args.out, progress=False if args.no_progress else None, restart=args.restart)
    s = res.summary
    if res.test.sim.domain.rank != 0:
        return 0
    keys = [
        "n_particles",
        "n_bonds",
        "n_broken_bonds",
        "youngs_modulus_Pa",
        "peak_stress_Pa",
        "peak_strain",
        "failed",
        "breakage_stress_Pa",
        "breakage_strain",
        "behaviour",
        "n_fragments",
        "steps",
        "dt_s",
        "wall_seconds",
    ]
    from icebond.common.atomic import json_text

    print(json_text({k: s[k] for k in keys}))
    return 0


def _batch(args) -> int:
    from icebond.common.plan import announce

    from .batch import load_batch, run_batch
    from .estimate import items_plan
    from .mpi import world

    items, _ = load_batch(args.batch)
    if announce(items_plan(items, "icebond micro batch", world().size), yes=args.yes, check=args.check, log=_stderr):
        return 0
    report = run_batch(args.batch, args.out, progress=lambda line: print(line, flush=True))
    if world().is_root:
        earlier = report["skipped_as_finished"]
        print(
            f"icebond micro batch: {report['done']} of {report['cases']} cases done"
            f"{f' ({earlier} in an earlier run)' if earlier else ''}, {len(report['failed'])} failed, in "
            f"{report['wall_seconds']:.1f} s on {report['ranks']} rank(s) -> {Path(args.out) / 'batch.json'}",
            flush=True,
        )
    if report["failed"] and world().is_root:
        print(
            f"icebond micro batch: {len(report['failed'])} case(s) failed: {', '.join(report['failed'])} "
            f"(see {args.out}/NAME.error.txt)",
            file=sys.stderr,
        )
    return 1 if report["failed"] else 0


def parse_setting(text: str, option: str = "--set") -> tuple[str, object]:
    """KEY=VALUE with VALUE read as a TOML value (a bare word that is not TOML is a string)."""
    import tomllib

    from .case import CaseError

    key, eq, raw = text.partition("=")
    key, raw = key.strip(), raw.strip()
    if not eq or not key or not raw:
        raise CaseError(f"{option} {text!r}: expected KEY=VALUE, e.g. bond_material.fracture_strain=0.02")
    try:
        value = tomllib.loads(f"v = {raw}")["v"]
    except tomllib.TOMLDecodeError:
        value = raw
    return key, value


def flat_overrides(table: dict, prefix: str = "") -> dict:
    """Nested TOML tables as dotted keys ({"bond_material": {"x": 1}} -> {"bond_material.x": 1})."""
    out = {}
    for k, v in table.items():
        if isinstance(v, dict):
            out.update(flat_overrides(v, f"{prefix}{k}."))
        else:
            out[f"{prefix}{k}"] = v
    return out


def read_overrides(path, what: str = "overrides") -> dict:
    """An overrides file: {"*": {dotted: value}, material: {dotted: value}} (top-level keys apply to every
    material, a table named after a material to that one)."""
    from icebond.common.schema import read_toml

    from .case import CaseError
    from .paper.presets import MATERIALS

    data = read_toml(path, what, CaseError)
    out = {"*": flat_overrides({k: v for k, v in data.items() if k not in MATERIALS})}
    for m in MATERIALS:
        if m in data:
            if not isinstance(data[m], dict):
                raise CaseError(f"{path}: {m} = {data[m]!r}: expected a table of case keys for {m}")
            out[m] = flat_overrides(data[m])
    return out


def campaign_overrides(files: list[str], settings: list[str]) -> dict:
    """--overrides [MATERIAL=]FILE ... then --set KEY=VALUE ...: {"*" or material: {dotted: value}}."""
    from .case import CaseError
    from .paper.presets import MATERIALS

    out: dict = {}
    for spec in files:
        material, eq, path = spec.partition("=")
        if not eq or material not in MATERIALS:
            material, path = None, spec
        for who, keys in read_overrides(path).items():
            if material is not None and keys and who not in ("*", material):
                raise CaseError(f"--overrides {spec}: a file given for {material} holds a table for {who}")
            out.setdefault(material or who, {}).update(keys)
    for text in settings:
        key, value = parse_setting(text)
        # --set comes last, so it wins over a material's own table too, where that table sets the key
        # (material_overrides lets the material's table win over "*")
        for table in [out.setdefault("*", {}), *(keys for who, keys in out.items() if who != "*")]:
            table[key] = value
    return {k: v for k, v in out.items() if v}


def _paper(args, argv) -> int:
    from icebond.common.schema import InputError

    from .case import CaseError
    from .mpi import world
    from .paper.campaign import run_campaign

    root = world().is_root
    units = ("Pa", "MPa") if args.creep_stress_unit == "both" else (args.creep_stress_unit,)
    try:
        overrides = campaign_overrides(args.overrides, args.settings)
        result = run_campaign(
            args.out,
            quick=args.quick,
            seeds=args.seeds,
            materials=args.materials,
            rates=args.rates,
            saturations=args.saturations,
            creep_stress_units=units,
            end_strain=args.end_strain,
            density_scaling=args.density_scaling,
            density_scaled=args.density_scaled,
            time_step_control=args.time_step_control,
            ranks_per_case=args.ranks_per_case,
            overrides=overrides,
            keep_strain_rate=args.keep_strain_rate,
            check=args.check,
            yes=args.yes,
            progress=lambda line: print(line, flush=True),
            command="icebond micro " + shlex.join(argv),
        )
    except (CaseError, InputError) as exc:  # raised alike on every rank (decided on rank 0): one line
        if root:
            print(f"icebond micro paper: error: {exc}", file=sys.stderr)
        return 2
    if "plan" in result:  # --check
        return 0
    if result["failed"] and root:
        print(
            f"icebond micro paper: {len(result['failed'])} case(s) failed: {', '.join(result['failed'])} "
            f"(see {args.out}/NAME.error.txt)",
            file=sys.stderr,
        )
    return 1 if result["failed"] else 0
