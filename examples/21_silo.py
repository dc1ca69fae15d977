"""Silo of frozen humid bulk material: self-weight, wall friction, creep settlement and wall pressure.

A cylindrical silo of radius R is filled to height H with humid bulk material that freezes in cold
storage.  The FEM (axisymmetric, P2) applies the self-weight γ = ρ g at t = 0 against a rigid wall with
Coulomb friction μ (penalty contact, macro/wall.py) and a rough floor; the material follows the card
(Prony viscoelastic solid in series with a Norton dashpot) and creeps over months.

At t = 0 the wall pressure is compared with Janssen (1895):

    σ_h(z) = γ D / (4 μ) (1 - exp(-4 μ K z / D)),   K = ν/(1-ν) (confined elastic lateral ratio),

which assumes fully mobilised friction and a constant K; the FEM agrees with the trend within about
10 % over most of the height (macro/README.md).  Over time the deviatoric stresses relax by creep (J2,
isochoric), the lateral ratio rises toward 1 and the wall pressure increases, while the top settles.

References: Janssen, Z. Ver. Dtsch. Ing. 39 (1895) 1045; Nedderman, Statics and kinematics of granular
materials (1992), ch. 3.

Run:  python examples/21_silo.py --out out/silo          (full size: 90 days, fine mesh)
      python examples/21_silo.py --out out/silo --smoke  (seconds)
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from icebond.common.atomic import write_text
from icebond.macro import closed_forms as cf
from icebond.macro.card import MaterialCard
from icebond.macro.silo import SiloModel, run_silo

CARD = {
    "law": "prony-norton",
    "elastic": {"youngs_modulus": 5.0e7, "poisson": 0.3},
    "prony": {"shear_weights": [0.2], "times": [86400.0]},
    "norton": {"A": 2.0e-18, "n": 2.0},
    "strength": {"sigma_0": 1.5e6, "rate_0": 1.0e-3, "k": 0.1},
    "provenance": {"source": "hand-written example card for frozen humid bulk solid"},
}
RADIUS, HEIGHT, DENSITY, FRICTION = 3.0, 15.0, 1700.0, 0.35


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--smoke", action="store_true", help="coarse mesh and 10 days, for tests")
    args = ap.parse_args(argv)
    card = MaterialCard.from_dict(CARD, source="example card")
    card.write_toml(args.out / "card.toml")
    model = SiloModel(
        RADIUS,
        HEIGHT,
        DENSITY,
        FRICTION,
        duration=(10 if args.smoke else 90) * 86400.0,
        radial_elements=4 if args.smoke else 12,
        vertical_elements=20 if args.smoke else 60,
        snapshots=3 if args.smoke else 6,
        creep_increment=1e-3,
    )
    res = run_silo(card, model, args.out)
    d = res.wall_depth
    K = card.elastic.poisson / (1 - card.elastic.poisson)
    jan = cf.janssen_wall_pressure(d, DENSITY * 9.81, 2 * RADIUS, FRICTION, K)
    sel = (d > 0.1 * HEIGHT) & (d < 0.8 * HEIGHT)
    times = sorted(res.wall_pressure)
    p0, p1 = res.wall_pressure[times[0]], res.wall_pressure[times[-1]]
    summary = {
        "steps": res.steps,
        "janssen_max_deviation_t0": float(np.abs(p0[sel] / jan[sel] - 1).max()),
        "janssen_mean_deviation_t0": float(np.mean(p0[sel] / jan[sel] - 1)),
        "wall_pressure_mid_t0_Pa": float(np.interp(0.5 * HEIGHT, d, p0)),
        "wall_pressure_mid_end_Pa": float(np.interp(0.5 * HEIGHT, d, p1)),
        "janssen_mid_Pa": float(np.interp(0.5 * HEIGHT, d, jan)),
        "settlement_t0_m": float(res.settlement[0]),
        "settlement_end_m": float(res.settlement[-1]),
        "lateral_ratio_fem_t0": res.lateral_ratio,
    }
    write_text(args.out / "summary.json", json.dumps(summary, indent=2) + "\n")
    for k, v in summary.items():
        print(f"{k:30s} {v:.5g}" if isinstance(v, float) else f"{k:30s} {v}")
    return summary


if __name__ == "__main__":
    main(sys.argv[1:])
