"""The multiscale chain: micro virtual experiments -> homogenised law -> frozen shaft wall design check.

1. Virtual experiments on the paper's polyethylene agglomerate (100 % saturation) with the bonded-
   particle model: constant strain rate at several rates, servo-controlled creep, relaxation after a
   strain step, a confined test, over packing seeds (`icebond coupling experiments`).
2. Fit of the homogenised law (`icebond coupling fit`): a spring in parallel with Maxwell branches whose
   dashpots are strain-hardening power laws, ds_i/dt = de/dt - a_i |s_i|^n_i p_i^-alpha_i, picked by NNLS
   from a dictionary of rates a_i and exponents (n_i, alpha_i): the micro bonds creep with m = 0.1 and
   carry the fast curves (branches with n ~ 0.1), the particle skeleton carries the slow creep (hardening
   branches). Plus a rate-dependent strength sigma_f = sigma_0 (rate/rate_0)^k, parameters from the
   pooled seeds, their seed-to-seed scatter, and hold-out validation on a rate and a creep level the fit
   did not see. The micro model runs 200 x faster than the experiments (paper Sec. 3.2), so the card is
   converted to real time: branch rates a_i -> a_i/200, rate_0 -> rate_0/200.
3. A frozen shaft wall (inner radius a, outer radius b, earth pressure p on the outer face, plane
   strain) under the card's law (`icebond macro shaft`): inner-wall convergence over the unsupported
   period and the stress profile, next to the classic thickness formulas (Lame-Clapeyron, Domke,
   Vyalov). The card's [validity] table says which times and stresses the micro experiments covered:
   by default the shaft runs for the longest fitted time; a longer --duration (or a pressure whose
   Lame stress is beyond the fitted stresses) is refused unless --allow-extrapolation, and then the
   summary and the shaft's validity.json say what was extrapolated (macro/validity.py).

    python examples/10_multiscale_chain.py --out runs/chain            # full experiment set (long)
    python examples/10_multiscale_chain.py --out runs/chain --smoke    # quick set, about a minute
"""

from __future__ import annotations

import argparse
import json
from dataclasses import replace
from pathlib import Path

from icebond.coupling.experiments import run_experiments
from icebond.coupling.fit import fit_experiments, write_card
from icebond.coupling.timescale import to_real_time

TIME_SCALE = 200.0  # real seconds per micro second: the paper's punch speed-up


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="runs/chain")
    ap.add_argument("--smoke", action="store_true", help="quick experiment set, short shaft history")
    ap.add_argument(
        "--seeds",
        type=int,
        default=None,
        help="packing seeds of the experiments (default: the set's, 2 quick or 5 full)",
    )
    ap.add_argument("--inner-radius", type=float, default=3.0)
    ap.add_argument("--outer-radius", type=float, default=5.0)
    ap.add_argument("--pressure", type=float, default=0.5e6, help="earth pressure on the frozen wall (Pa)")
    ap.add_argument(
        "--duration",
        type=float,
        default=None,
        help="unsupported period (s; default: the card's time_s range, the longest fitted time)",
    )
    ap.add_argument(
        "--allow-extrapolation",
        action="store_true",
        help="run the shaft even outside the card's [validity] (the summary says what)",
    )
    a = ap.parse_args(argv)
    out = Path(a.out)
    quiet = (lambda s: None) if a.smoke else print
    # runs already finished in OUT/experiments (the same case) are kept: a rerun goes on from there
    exp = run_experiments(None, out / "experiments", quick=a.smoke, seeds=a.seeds, progress=quiet)
    result = fit_experiments(exp.parent)
    card = to_real_time(result.card, TIME_SCALE)
    write_card(replace(result, card=card), out / "card.toml")

    from icebond.macro import ShaftModel, run_shaft

    covered = card.extra["validity"]["time_s"][1]
    duration = covered if a.duration is None else a.duration
    model = ShaftModel(
        inner_radius=a.inner_radius,
        outer_radius=a.outer_radius,
        pressure=a.pressure,
        duration=duration,
        radial_elements=6 if a.smoke else 16,
        angular_elements=4 if a.smoke else 16,
        vtk_frames=3 if a.smoke else 8,
    )
    shaft = run_shaft(card, model, out=out / "shaft", allow_extrapolation=a.allow_extrapolation)
    summary = {
        "youngs_modulus_Pa": card.elastic.youngs_modulus,
        "poisson": card.elastic.poisson,
        "law": card.law,
        "branch_rates_per_s": list(card.branches.rates) if card.branches else [],
        "branch_weights": list(card.branches.weights) if card.branches else [],
        "branch_exponents": [list(v) for v in card.branches.exponents] if card.branches else [],
        "prony_weights": list(card.prony.shear_weights) if card.prony else [],
        "relaxation_times_s": list(card.prony.times) if card.prony else [],
        "holdout_max_rms": result.holdout.get("max_rms"),
        "holdout_within_target": result.holdout.get("within_target"),
        "final_convergence_m": float(shaft.convergence[-1]),
        "shaft_steps": shaft.steps,
        "design": shaft.design,
        "experiments_cover_s": covered,
        "extrapolated": bool(shaft.validity["warnings"]),
        "validity_warnings": shaft.validity["warnings"],
    }
    (out / "summary.json").write_text(json.dumps(summary, indent=2, default=float))
    print(json.dumps({k: v for k, v in summary.items() if k != "design"}, default=float))
    return summary


if __name__ == "__main__":
    main()
