"""``icebond macro``: run a model file, or the shaft-wall design check, with a material card.

    icebond macro run MODEL.toml --card CARD --out DIR
    icebond macro shaft --card CARD --inner-radius A --outer-radius B --pressure P --duration T --out DIR
                        [--axisymmetric-height H] [--temperature K | --temperature-inner K --temperature-outer K]

Errors in the inputs are reported as one line (exit status 2); a solver that cannot converge exits
with status 3.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

_PROG = ["icebond macro"]  # "icebond macro shaft" once the command is known: the prefix of every message


def _log(msg: str):
    print(f"{_PROG[0]}: {msg}", file=sys.stderr)


EXIT = (
    "exit status: 0 done, 2 a bad input: card, model file or option (one line naming it, nothing "
    "written), 3 the solver did not converge, 130 interrupted"
)


RUN_EPILOG = (
    """examples:
  icebond macro run shaft.toml --card card.toml --out runs/shaft
  with shaft.toml:
    model = "shaft"
    [shaft]
    inner_radius = 3.5
    outer_radius = 6.5
    pressure = 1.8e6
    duration = 259200.0

"""
    + EXIT
    + "\n"
)

SHAFT_EPILOG = (
    """examples:
  icebond macro shaft --card card.toml --inner-radius 3 --outer-radius 5 --pressure 2e6 \\
      --duration 3600 --out runs/shaft
  icebond macro shaft --card card.toml --inner-radius 3 --outer-radius 5 --pressure 2e6 \\
      --duration 3600 --axisymmetric-height 1 --out runs/ring      # axisymmetric ring instead
  icebond macro shaft --card card.toml --inner-radius 3 --outer-radius 5 --pressure 2e6 \\
      --duration 3600 --temperature-inner 248.15 --temperature-outer 273.15 --out runs/warm
      # -25 C at the freeze pipes, 0 C at the edge (the card needs a [temperature] table)

"""
    + EXIT
    + "\n"
)


def _plan_options(p) -> None:
    from icebond.common.plan import add_plan_options

    add_plan_options(p, "macro/estimate.py LIMITS: 200,000 elements, 2000 ParaView frames, 7 days")


def _parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(
        prog="icebond macro",
        description="scikit-fem models driven by a material card",
        epilog="examples:\n  icebond macro shaft --card card.toml --inner-radius 3 "
        "--outer-radius 5 --pressure 2e6 --duration 3600 --out runs/shaft\n"
        "  icebond macro run silo.toml --card card.toml --out runs/silo\n"
        "Run 'icebond macro COMMAND --help' for a command's options.",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    sub = ap.add_subparsers(dest="command", required=True)
    run = sub.add_parser(
        "run",
        help="run a model file (shaft, silo or custom)",
        description="Run a model file ([shaft], [silo] or [custom] tables: macro/README.md) "
        "with a material card; writes summary.json, the time series and .pvd "
        "files for ParaView into --out.",
        epilog=RUN_EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    run.add_argument("model", type=Path, help="model TOML")
    run.add_argument("--card", type=Path, required=True, help="material card (TOML or JSON)")
    run.add_argument("--out", type=Path, required=True, metavar="DIR", help="output folder (made if missing)")
    _plan_options(run)
    run.add_argument(
        "--allow-extrapolation",
        action="store_true",
        help="run even when the request lies outside the card's [validity] (the results then "
        "carry the warning: validity.json, the summary, the VTK field data)",
    )
    sh = sub.add_parser(
        "shaft",
        help="frozen shaft wall under external earth pressure (plane strain)",
        description="Frozen wall around an unsupported shaft excavation under earth pressure: "
        "creep of the wall over the unsupported period, checked against the "
        "classic design formulas (Lame-Clapeyron, Domke, the deformation criterion).",
        epilog=SHAFT_EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    sh.add_argument("--card", type=Path, required=True, help="material card (TOML or JSON) of the frozen ground")
    sh.add_argument("--inner-radius", type=float, required=True, help="excavation radius a (m)")
    sh.add_argument("--outer-radius", type=float, required=True, help="outer radius of the frozen wall b (m)")
    sh.add_argument("--pressure", type=float, required=True, help="earth pressure on the outer face (Pa)")
    sh.add_argument("--duration", type=float, required=True, help="unsupported period (s)")
    sh.add_argument("--out", type=Path, required=True, metavar="DIR", help="output folder (made if missing)")
    sh.add_argument(
        "--axisymmetric-height",
        type=float,
        default=None,
        help="model an axisymmetric ring of this height (u_z = 0 top and bottom) instead",
    )
    sh.add_argument("--order", type=int, choices=(1, 2), default=2, help="element order (default 2)")
    sh.add_argument(
        "--radial-elements",
        type=int,
        default=16,
        help="elements across the wall thickness (default 16; the Lame error is second order "
        "in it: 0.5 %% at 16 with order 2)",
    )
    sh.add_argument(
        "--allowable-convergence",
        type=float,
        default=None,
        help="for the deformation criterion (m; default 1 %% of the inner radius)",
    )
    _plan_options(sh)
    sh.add_argument(
        "--allow-extrapolation",
        action="store_true",
        help="run even when the duration or the Lame stress lies outside the card's [validity] "
        "(the results then carry the warning)",
    )
    sh.add_argument(
        "--design-rate",
        type=float,
        default=None,
        help="strain rate for the card's strength in the design formulas (1/s; default rate_0)",
    )
    sh.add_argument(
        "--temperature",
        type=float,
        default=None,
        help="uniform wall temperature (K; the card needs [temperature]; not with the two below)",
    )
    sh.add_argument(
        "--temperature-inner",
        type=float,
        default=None,
        help="temperature of the inner face (K), with --temperature-outer: steady radial "
        "conduction through the wall (the card needs [temperature])",
    )
    sh.add_argument(
        "--temperature-outer",
        type=float,
        default=None,
        help="temperature of the outer face (K), with --temperature-inner",
    )
    return ap


def _shaft_temperatures(args) -> dict:
    """The temperature options as ShaftModel fields; one-line errors name the options."""
    inner, outer = args.temperature_inner, args.temperature_outer
    if (inner is None) != (outer is None):
        given, missing = (
            ("--temperature-inner", "--temperature-outer")
            if inner is not None
            else ("--temperature-outer", "--temperature-inner")
        )
        raise ValueError(
            f"{given} = {inner if inner is not None else outer!r}: expected {missing} as well "
            "(the conduction profile through the wall needs both faces)"
        )
    if args.temperature is not None and inner is not None:
        raise ValueError(
            f"--temperature = {args.temperature!r}: expected either a uniform --temperature or "
            "--temperature-inner with --temperature-outer, not both"
        )
    return {"temperature": args.temperature, "temperature_inner": inner, "temperature_outer": outer}


def _announce(kind: str, model, args) -> bool:
    """Print the plan; True when --check stops here (LimitError above a limit without --yes)."""
    from icebond.common.plan import Plan, announce

    from .estimate import shaft_plan, silo_plan

    plan = (
        shaft_plan(model, _PROG[0])
        if kind == "shaft"
        else silo_plan(model, _PROG[0])
        if kind == "silo"
        else Plan(_PROG[0], [f"custom model for {getattr(model, 'duration', 0):.4g} s"])
    )
    return announce(plan, yes=args.yes, check=args.check, log=lambda line: print(line, file=sys.stderr))


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    _PROG[0] = f"icebond macro {args.command}"
    from .card import CardError, load_card
    from .model import ModelError, load_model, run_model, write_summary
    from .shaft import ShaftModel, run_shaft
    from .solver import ConvergenceError

    try:
        card = load_card(args.card)
        if args.command == "run":
            kind, model = load_model(args.model)
            if _announce(kind, model, args):
                return 0
            args.out.mkdir(parents=True, exist_ok=True)
            write_summary(args.out, kind, model, card)
            result = run_model(
                kind, model, card, args.out, log=_log, allow_extrapolation=args.allow_extrapolation, progress=True
            )
        else:
            model = ShaftModel(
                args.inner_radius,
                args.outer_radius,
                args.pressure,
                args.duration,
                axisymmetric_height=args.axisymmetric_height,
                order=args.order,
                radial_elements=args.radial_elements,
                allowable_convergence=args.allowable_convergence,
                design_rate=args.design_rate,
                **_shaft_temperatures(args),
            )
            kind = "shaft"
            if _announce(kind, model, args):
                return 0
            result = run_shaft(
                card, model, args.out, log=_log, allow_extrapolation=args.allow_extrapolation, progress=True
            )
    except (CardError, ModelError, ValueError) as exc:
        _log(f"error: {exc}")
        return 2
    except ConvergenceError as exc:
        _log(f"solver failed: {exc}")
        return 3
    except BrokenPipeError:
        raise  # stdout's reader went away (| head): icebond.coupling.cli ends quietly
    except OSError as exc:
        _log(f"error: {exc}")
        return 2
    if kind == "shaft":
        d = result.design
        print(
            f"shaft: {result.steps} steps, inner-wall convergence {result.convergence[-1] * 1e3:.4g} mm "
            f"after {result.time[-1]:.4g} s -> {args.out}"
        )
        for key in ("lame_clapeyron_thickness_m", "domke_thickness_m", "deformation_criterion_thickness_m"):
            if key in d:
                v = d[key]
                print(f"  {key.replace('_m', '').replace('_', ' ')}: {'not reachable' if v is None else f'{v:.4g} m'}")
    elif kind == "silo":
        print(
            f"silo: {result.steps} steps, settlement {result.settlement[-1] * 1e3:.4g} mm, "
            f"K(t=0) = {result.lateral_ratio:.3f} -> {args.out}"
        )
    else:
        print(f"custom model: {result[1].step} steps to t = {result[1].t:.4g} s -> {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
