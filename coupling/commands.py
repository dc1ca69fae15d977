"""`icebond coupling ...`: virtual experiments on the micro model, and the fit to a material card."""

from __future__ import annotations

import argparse
import sys


def _parser() -> argparse.ArgumentParser:
    from .timescale import PAPER_TIME_SCALE

    ap = argparse.ArgumentParser(
        prog="icebond coupling",
        description="micro virtual experiments -> homogenised law -> material card",
        epilog="examples:\n  mpiexec -n 2 icebond coupling experiments --quick --out runs/exp\n"
        "  icebond coupling fit runs/exp --out card.toml --time-scale 200\n"
        "Run 'icebond coupling COMMAND --help' for a command's options.",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    sub = ap.add_subparsers(dest="command", required=True)
    e = sub.add_parser(
        "experiments",
        help="run the virtual experiments (task farm under mpiexec)",
        description="Virtual experiments on the micro model: uniaxial tests at several strain "
        "rates, creep, relaxation and a confined test, over several packing seeds; "
        "restartable.",
        epilog="examples:\n  mpiexec -n 2 icebond coupling experiments --quick --out runs/exp\n"
        "  icebond coupling fit runs/exp --out card.toml --time-scale 200\n"
        "  icebond coupling experiments --quick --out runs/expT --temperatures 248.15 263.15 "
        "273.15\n"
        "  mpiexec -n 2 icebond coupling experiments --out runs/exp_long --long   # + 1 h holds\n\n"
        "exit status: 0 done, 2 a bad case or option (one line), 130 interrupted (finished runs "
        "and checkpoints are kept: the same command goes on)\n",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    e.add_argument("case", nargs="?", help="micro case TOML (default: the paper's polyethylene, 100 %%)")
    e.add_argument(
        "--out", required=True, metavar="DIR", help="output folder (made if missing; finished runs are kept)"
    )
    e.add_argument(
        "--quick",
        action="store_true",
        help="reduced set: fewer rates and seeds, short holds, smaller specimen (a few minutes)",
    )
    e.add_argument("--seeds", type=int, default=None, help="number of packing seeds (default 5, quick 2)")
    e.add_argument(
        "--temperatures",
        type=float,
        nargs="+",
        default=None,
        metavar="K",
        help="run the set at each of these temperatures (K, at least 2, distinct; the fit needs 3) "
        "into OUT/T<K>K/ and OUT/temperatures.json, as one task farm",
    )
    e.add_argument(
        "--long",
        action="store_true",
        help="also long creep holds at the --long-levels on the first seed, each covering "
        "--long-hold s of real time or ending where the specimen creeps to the end strain; "
        "adaptive step, the largest density scaling of x100, 30, 10, 3 that a short hold shows "
        "to move the creep curve by < 2 %% (experiments.json 'long')",
    )
    e.add_argument(
        "--long-levels",
        type=float,
        nargs="+",
        default=None,
        metavar="F",
        help="the long holds' stress levels as fractions of the slowest rate test's peak stress, "
        "each in (0, 1) (default 0.03 0.06 0.1: at the short holds' 0.3-0.7 the specimen "
        "creeps to the end strain within minutes of real time)",
    )
    from icebond.common.plan import add_plan_options

    add_plan_options(e, "20,000 runs, 14 days; a run: 2e8 steps, 2e6 particles")
    e.add_argument(
        "--long-hold",
        type=float,
        default=3600.0,
        metavar="S",
        help="real seconds a long hold covers (default 3600: one hour)",
    )
    e.add_argument(
        "--time-scale",
        type=float,
        default=PAPER_TIME_SCALE,
        metavar="S",
        help=f"real seconds per micro second (default {PAPER_TIME_SCALE:g}, the paper's punch speed-up): "
        "sizes --long-hold and is recorded in experiments.json, where the fit reads it",
    )
    f = sub.add_parser(
        "fit",
        help="fit the homogenised law to an experiments folder and write the card",
        description="Fit the card to an experiments folder; a folder with temperatures.json "
        "(experiments --temperatures) gives a temperature-dependent card "
        "(time-temperature superposition, coupling/README.md 'Temperature').",
        epilog="examples:\n  icebond coupling fit runs/exp --out card.toml             # real time: the experiments' time_scale\n"
        "  icebond coupling fit runs/exp --out card_prony.toml --law prony-norton\n\n"
        "exit status: 0 done, 2 a bad folder, option or fit (one line; an --out that would "
        "replace an input or a file the fit did not write is refused)\n",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    f.add_argument("folder", help="folder written by 'icebond coupling experiments'")
    f.add_argument(
        "--out",
        required=True,
        metavar="CARD.toml",
        help="card file (TOML; a .json twin and CARD_report/ are written beside it)",
    )
    f.add_argument(
        "--time-scale",
        type=float,
        default=None,
        metavar="S",
        help="real seconds per micro second: the card's times are stretched and its rates shrunk by S "
        "(default: the time_scale the experiments recorded; another S reads micro time anew, refused for "
        "a set with long holds)",
    )
    f.add_argument(
        "--law",
        type=_fit_law_name,
        default="norton-branches",
        metavar="LAW",
        help="law to fit: norton-branches, a spring in parallel with a dictionary of Norton branches, "
        "each with its own exponents (default), prony-norton, a Prony series in series with one "
        "strain-hardening Norton dashpot, or a plug-in law's name (an icebond.card_laws entry point)",
    )
    return ap


def _fit_law_name(name: str) -> str:
    from .fit.common import law_fit_names

    names = law_fit_names()
    if name not in names:
        raise argparse.ArgumentTypeError(f"invalid choice: {name!r} (choose from {', '.join(names)})")
    return name


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    from icebond.micro.case import CaseError

    try:
        if args.command == "experiments":
            return _experiments(args)
        return _fit(args)
    except CaseError as exc:
        print(f"icebond coupling {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except ValueError as exc:  # FitError and CardError are ValueErrors with one clear line
        print(f"icebond coupling {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:  # Ctrl-C / SIGTERM: finished runs and checkpoints stay, the same command resumes
        print(
            f"icebond coupling {args.command}: interrupted; finished runs and checkpoints are kept: run the "
            "same command again to go on",
            file=sys.stderr,
        )
        return 130


def _experiments(args) -> int:
    from icebond.micro.mpi import world

    from .experiments import run_experiments

    if args.temperatures is not None:  # checked here so that the message names the option
        from .experiments.temperature_set import MIN_EXPERIMENT_TEMPERATURES, check_temperatures

        check_temperatures(args.temperatures, "--temperatures", MIN_EXPERIMENT_TEMPERATURES)
    from dataclasses import replace

    from .experiments import Plan, check_long_levels

    if args.seeds is not None and args.seeds < 1:
        raise ValueError(f"--seeds {args.seeds}: expected an integer >= 1 (the packing seeds 0 .. N-1)")
    for opt, value in (("--long-hold", args.long_hold), ("--time-scale", args.time_scale)):
        if not (value > 0 and value < float("inf")):
            raise ValueError(f"{opt} = {value!r}: expected a finite number > 0")
    plan = replace(
        Plan.quick() if args.quick else Plan(),
        long=args.long,
        long_hold_real=args.long_hold,
        time_scale=args.time_scale,
    )
    if args.long_levels is not None:  # checked here so that the message names the option
        check_long_levels(args.long_levels, f"--long-levels = {' '.join(f'{f:g}' for f in args.long_levels)}")
        plan = replace(plan, long_creep_fractions=list(args.long_levels))
    job = world()
    root = job.is_root
    path = run_experiments(
        args.case,
        args.out,
        quick=args.quick,
        seeds=args.seeds,
        comm=job,
        progress=(lambda s: print(s, flush=True)) if root else (lambda s: None),
        temperatures=args.temperatures,
        plan=plan,
        check=args.check,
        yes=args.yes,
    )
    if root and path is not None:
        print(f"experiments written to {path}")
    return 0


def _fit(args) -> int:
    from dataclasses import replace
    from pathlib import Path

    from .experiments.temperature_set import is_temperature_set
    from .fit import write_card
    from .report import plot_fit
    from .timescale import resolve_time_scale, to_real_time

    _refuse_fit_overwrite(args)
    if is_temperature_set(args.folder):
        return _fit_temperatures(args)
    from .data import load_experiments
    from .fit import fit_experiment_set

    data = load_experiments(args.folder)
    time_scale, whence = resolve_time_scale(
        args.time_scale, data.time_scale, data.long, f"{Path(args.folder) / 'experiments.json'}"
    )
    result = fit_experiment_set(data, law=args.law)
    out = Path(args.out)
    # the card may go to real time; the plots compare the law with the micro curves in micro time
    write_card(replace(result, card=to_real_time(result.card, time_scale)), out)
    report = out.parent / f"{out.stem}_report"
    pngs = plot_fit(result, report)
    hold = result.holdout
    print(
        f"law {result.card.law}: card written to {out} (and {out.with_suffix('.json')}); {len(pngs)} plots "
        f"in {report}; "
        f"hold-out RMS {hold.get('max_rms', float('nan')):.3f} (target {hold.get('target_rms', 0.1)}); "
        f"real time = micro time x {time_scale:g}, {whence}"
    )
    if data.long:  # experiments --long: what the long holds changed
        from .experiments.long_creep import write_long_comparison

        short = fit_experiment_set(replace(data, experiments=[e for e in data.experiments if not e.long]), law=args.law)
        paths, cmp = write_long_comparison(result, short, time_scale, report)
        v = cmp["validity_time_real_s"]
        ends = "; ".join(
            f"{r['stress_Pa'] / 1e6:.3g} MPa to {r['end_time_real_s']:.4g} s: micro {r['micro_strain']:.4g}, "
            f"card {r['card_error']:+.1%}, short-time card {r['short_card_error']:+.1%}"
            for r in cmp["holds"]
        )
        print(
            f"long holds ({ends}); validity time_s {v['short_card'][1]:.4g} s -> {v['card'][1]:.4g} s "
            f"(real time at time_scale {time_scale:g}); {paths[1]}"
        )
    return 0


def _is_fit_card(path) -> bool:
    """A card this command wrote: a TOML or JSON card whose [provenance] names the fit's icebond version."""
    from pathlib import Path

    from icebond.common.schema import InputError, read_json, read_toml

    path = Path(path)
    try:
        data = read_json(path, "card") if path.suffix.lower() == ".json" else read_toml(path, "card")
    except InputError:
        return False
    return isinstance(data, dict) and "law" in data and "fit_icebond_version" in (data.get("provenance") or {})


def _refuse_fit_overwrite(args) -> None:
    """The card, its JSON twin and its report folder must not replace an input, nor a file that is not a
    card of a previous fit (OverwriteError: one line, exit 2)."""
    from pathlib import Path

    from icebond.common.outputs import files_under, refuse_overwrite

    out = Path(args.out)
    if out.suffix.lower() == ".json":
        raise ValueError(f"--out {args.out}: expected a .toml path for the card (the JSON copy goes next to it)")
    inputs = files_under(Path(args.folder))
    option = f"--out {args.out}"
    refuse_overwrite(
        option, [out, out.with_suffix(".json")], inputs, _is_fit_card, "a card written by 'icebond coupling fit'"
    )
    report = out.parent / f"{out.stem}_report"
    refuse_overwrite(option, files_under(report), inputs, lambda p: True, "")


def _fit_temperatures(args) -> int:
    """A folder with temperatures.json: the temperature-dependent card (coupling/fit/temperature.py)."""
    from dataclasses import replace
    from pathlib import Path

    from .experiments.temperature_set import INDEX, load_temperature_set
    from .fit import write_card
    from .fit.temperature import fit_temperatures
    from .report.temperature import plot_temperature_fit
    from .timescale import resolve_time_scale, to_real_time

    recorded = load_temperature_set(args.folder).time_scale
    time_scale, _ = resolve_time_scale(args.time_scale, recorded, False, str(Path(args.folder) / INDEX))
    result = fit_temperatures(args.folder, law=args.law)
    out = Path(args.out)
    # the shift factors are dimensionless: only the base card's times and rates go to real time
    write_card(replace(result, card=to_real_time(result.card, time_scale)), out)
    report = out.parent / f"{out.stem}_report"
    pngs = plot_temperature_fit(result, report)
    law, hold, t = result.law, result.holdout, result.table
    q = f", Q = {law.activation_energy:.4g} J/mol" if law.law == "arrhenius" else ""
    shifts = ", ".join(f"{a:.3g}" for a in t["shift_fitted"])
    print(
        f"law {result.card.law}, temperature law {law.law}{q} at {', '.join(f'{T:g}' for T in law.temperatures)} K "
        f"(reference {result.reference:g} K; master curve: shifts {shifts}, {t['iterations']} sweeps"
        f"{'' if t['converged'] else ' NOT converged'}): card written to {out} (and {out.with_suffix('.json')}); "
        f"{len(pngs)} plots in {report}; hold-out RMS {hold['max_rms']:.3f} at {hold['temperature_K']:g} K "
        f"from the other temperatures (target {hold['target_rms']}{'' if hold['within_target'] else ': ABOVE'})"
    )
    return 0
