"""Frozen shaft wall (artificial ground freezing): convergence, stress redistribution and wall thickness.

A shaft of excavation radius a is sunk through water-bearing ground frozen into a cylinder a <= r <= b.
During the unsupported period (excavation of a section until the lining is placed) the inner face is
free and the earth pressure p = K γ z acts on the outer face.  The frozen soil follows the material card
(here a hand-written frozen-sand card; coupling writes fitted ones), a Prony viscoelastic solid in
series with a Norton dashpot:

    ε = ε_ve + ε_cr,  σ from G(t) = G0 (g∞ + Σ g_i e^(-t/τ_i)),  ε̇_cr = 3/2 A q^(n-1) s.

The FEM (plane strain, P2) gives the inner-wall convergence u(a, t) and the redistribution of the hoop
stress from the elastic Lamé field, σ_θ(a) = -2 p b²/(b²-a²), to the steady creep field of
Odqvist/Finnie–Heller, σ_θ(a) = -p (2/n)/(1 - (a/b)^(2/n)), with the steady convergence rate
u̇(a) = (√3/2)^(n+1) A a [(2p/n)/(1 - (a/b)^(2/n))]^n.  Next to it the classic thickness formulas
(macro/design.py): Lamé–Clapeyron E = a[√(σ/(σ-2p)) - 1], Domke E = a[0.29 p/σ + 2.3 (p/σ)²] and the
deformation criterion (after Vyalov) u(a, t) <= u_allow, evaluated with the card's law.

References: Lamé & Clapeyron (1833); Domke (1915); Vyalov, Rheological properties and bearing capacity
of frozen soils (1965); Finnie & Heller, Creep of engineering materials (1959); Andersland & Ladanyi,
Frozen ground engineering (2004), ch. 9.

Run:  python examples/20_shaft_wall.py --out out/shaft        (full size, about a minute)
      python examples/20_shaft_wall.py --out out/shaft --smoke (seconds)
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from icebond.common.atomic import write_text
from icebond.macro import closed_forms as cf
from icebond.macro.card import MaterialCard
from icebond.macro.shaft import ShaftModel, run_shaft

CARD = {
    "law": "prony-norton",
    "elastic": {"youngs_modulus": 8.0e8, "poisson": 0.3},
    "prony": {"shear_weights": [0.25, 0.15], "times": [3600.0, 86400.0]},
    "norton": {"A": 5.0e-28, "n": 3.0},
    "strength": {"sigma_0": 8.0e6, "rate_0": 1.0e-3, "k": 0.12},
    "provenance": {"source": "hand-written example card for frozen sand at about -10 C"},
}
DEPTH, UNIT_WEIGHT, LATERAL_RATIO = 100.0, 2.0e4, 0.9  # p = K γ z = 1.8 MPa
A_IN, B_OUT = 3.5, 6.5


def arguments(argv, description: str):
    ap = argparse.ArgumentParser(description=description)
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--smoke", action="store_true", help="small mesh and one day, for tests")
    return ap.parse_args(argv)


def shaft_model(smoke: bool) -> ShaftModel:
    """The wall, its load and the unsupported period of this example (example 22 takes the same)."""
    n = 6 if smoke else 24
    return ShaftModel(
        A_IN,
        B_OUT,
        LATERAL_RATIO * UNIT_WEIGHT * DEPTH,
        duration=86400.0 if smoke else 3 * 86400.0,
        radial_elements=n,
        angular_elements=n,
        allowable_convergence=0.05,
        design_rate=1e-5,
        creep_increment=1e-4,
    )


def main(argv=None) -> dict:
    args = arguments(argv, __doc__.splitlines()[0])
    card = MaterialCard.from_dict(CARD, source="example card")
    card.write_toml(args.out / "card.toml")
    model = shaft_model(args.smoke)
    p = model.pressure
    res = run_shaft(card, model, args.out)
    n, A = card.norton.n, card.norton.A
    st_lame = cf.lame_external(A_IN, B_OUT, p, A_IN)[1]
    st_steady = cf.norton_tube_stresses(A_IN, B_OUT, p, n, A_IN)[1]
    rate_fem = (res.convergence[-1] - res.convergence[-2]) / (res.time[-1] - res.time[-2])
    summary = {
        "pressure_Pa": p,
        "steps": res.steps,
        "convergence_t0_m": float(res.convergence[0]),
        "convergence_lame_glassy_m": float(
            -cf.lame_displacement(A_IN, B_OUT, p, card.elastic.youngs_modulus, card.elastic.poisson, A_IN)
        ),
        "convergence_end_m": float(res.convergence[-1]),
        "rate_end_fem_m_per_s": float(rate_fem),
        "rate_steady_closed_form_m_per_s": float(cf.norton_tube_convergence_rate(A_IN, B_OUT, p, A, n)),
        "hoop_inner_end_Pa": float(res.profile["sigma_theta_Pa"][0]),
        "hoop_inner_lame_Pa": float(st_lame),
        "hoop_inner_steady_Pa": float(st_steady),
        **{k: v for k, v in res.design.items() if k.endswith("thickness_m")},
    }
    write_text(args.out / "summary.json", json.dumps(summary, indent=2) + "\n")
    for k, v in summary.items():
        print(f"{k:36s} {v:.5g}" if isinstance(v, float) else f"{k:36s} {v}")
    return summary


if __name__ == "__main__":
    main(sys.argv[1:])
