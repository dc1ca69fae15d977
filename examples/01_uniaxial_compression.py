"""Uniaxial compression of frozen agglomerates: the paper's configurations (Chan et al. 2022, Sec. 3.2).

A cylinder D = 10 mm, H = 16 mm of spheres (Table 3) is bonded by ice bridges wherever the surface gap
is below L_gen_max, then compressed by a punch at 32 mm/s ("high", 200 x the experiment's 1e-2 1/s)
or 4 mm/s ("low"). The bonds follow the creep solid-bond model (Eqs. 3-15):

    sigma = E (eps - eps_cr),   d eps_cr / dt = A sign(sigma) |sigma|^m   (sigma in Pa, Table 4),

break by Eq. 13 (sigma_n + |M_b| R_b / I >= sigma_max) or Eq. 14 (tau + |M_t| R_b / J >= tau_max).
Contacts are Hertz-Mindlin with e = 0.1. Stress = punch force / (pi D^2 / 4), strain = punch
displacement / H; Young's modulus = slope between 10 % and 50 % of the peak before the peak; breakage
stress = peak. With A = 0.1, m = 0.1 the bond creep rate is ~0.3 1/s almost independently of stress, so
at the low speed (0.25 1/s) the bonds relax as fast as they are loaded and the particle skeleton
carries the load: low-rate curves are softer and ductile, high-rate curves stiff and brittle.

    python examples/01_uniaxial_compression.py --out runs/ex01            # full size (minutes)
    python examples/01_uniaxial_compression.py --out runs/ex01 --smoke    # small specimens, seconds

Writes one folder per configuration (curve.csv, summary.json, ParaView series), table.csv and
curves.png, and prints the table.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from icebond.micro import paper_case, run  # noqa: E402
from icebond.micro.output import write_csv  # noqa: E402


def main(argv=None) -> list[dict]:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="runs/ex01")
    ap.add_argument("--smoke", action="store_true", help="small specimens and strains (for tests)")
    ap.add_argument("--materials", nargs="+", default=["polyethylene", "glass", "alpha_alumina", "sand"])
    a = ap.parse_args(argv)
    out = Path(a.out)
    materials = ["polyethylene"] if a.smoke else a.materials
    rows = []
    fig, ax = plt.subplots(figsize=(7, 4.5))
    for material in materials:
        for rate in ("high", "low"):
            case = paper_case(material, rate, 100, scale=0.6 if a.smoke else 1.0)
            if a.smoke:
                case.loading.end_strain = 0.05 if rate == "high" else 0.012
                case.output.vtk_frames = 2
            case.output.progress = not a.smoke
            res = run(case, out=out / case.name)
            s = res.summary
            rows.append(
                {
                    "case": case.name,
                    "particles": s["n_particles"],
                    "bonds": s["n_bonds"],
                    "youngs_modulus_MPa": s["youngs_modulus_Pa"] / 1e6,
                    "peak_stress_MPa": s["peak_stress_Pa"] / 1e6,
                    "peak_strain": s["peak_strain"],
                    "failed": s["failed"],
                    "behaviour": s["behaviour"],
                    "broken_bonds": s["n_broken_bonds"],
                    "wall_seconds": s["wall_seconds"],
                }
            )
            ax.plot(res.curve["strain"] * 100, res.curve["stress_Pa"] / 1e6, label=case.name)
            print(json.dumps(rows[-1]))
    ax.set_xlabel("strain (%)")
    ax.set_ylabel("stress (MPa)")
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out / "curves.png", dpi=120)
    keys = list(rows[0])
    write_csv(out / "table.csv", keys, [[r[k] for r in rows] for k in keys])
    return rows


if __name__ == "__main__":
    main()
