"""Frozen shaft wall with a temperature profile: a uniform -10 °C wall against -25 °C → 0 °C through it.

The wall and the load are those of example 20 (a = 3.5 m, b = 6.5 m, p = 1.8 MPa at 100 m depth, three
days unsupported); the card is example 20's frozen-sand card, whose rates hold at -10 °C, with a
``[temperature]`` table added.  The material is taken thermorheologically simple: at temperature T it
runs in reduced time dξ = a_T(T) dt, so every rate (Prony 1/τ_i, Norton A) is multiplied by a_T while
the moduli and exponents stay (macro/card.py, macro/README.md "Temperature").

Shift factors: the ice-literature Arrhenius law (Cuffey & Paterson, The Physics of Glaciers, 4th ed.
2010, §3.4: creep parameter A(T) = A* exp(-Q/R (1/T - 1/T*)) with T* = 263.15 K, Q = 60 kJ/mol below
-10 °C and 115 kJ/mol above), written as a table at -25, -10 and 0 °C:

    a_T = exp(-Q/R (1/T - 1/263.15)):  0.1906 (-25 °C),  1 (-10 °C),  6.850 (0 °C)

The table interpolates ln a_T linearly in 1/T, so with the regime change at a table point it is the
two-regime law exactly.  This is a literature stand-in: a card fitted by ``icebond coupling fit`` on
virtual experiments at several temperatures replaces it (same keys).

Temperature field: the freeze pipes keep the wall coldest at its inner face, -25 °C (248.15 K), and the
freezing front at its outer edge is at 0 °C (273.15 K); in between steady radial conduction,

    T(r) = T_a + (T_b - T_a) ln(r/a) / ln(b/a),

solved on the model's mesh by scikit-fem (macro/thermal.py; the thermal transient and the warming of
the excavated face by the shaft air are not modelled).  The inner half of the wall is colder than
-10 °C and the outer part warmer: a_T runs from 0.19 to 6.85.

What to expect: at t = 0 both walls give the same glassy Lamé response (a_T rescales time, not the
moduli).  Then the warm outer part relaxes fastest and sheds load onto the cold inner part: instead of
relaxing from Lamé's -5.07 MPa toward the uniform wall's steady -3.55 MPa (Odqvist, n = 3), the hoop
stress at the inner face grows in magnitude, toward -5.45 MPa in the stationary state with A(r).  And
the part with the highest stress is the cold, slow one, so the graded wall converges *less* than the
uniform -10 °C wall: for stationary Norton creep with A(r) the inner-wall rate follows from one
quadrature, p = (2/√3)^(1+1/n) |C|^(1/n) ∫ (A(r) r²)^(-1/n) dr/r, u̇(a) = |C|/a
(tests/reference/radial_creep_reference.py), here 0.69 of the uniform rate.  A uniform "mean" temperature would
thus overestimate the convergence and underestimate the inner-face stress.  (The design formulas in
design.json assume a uniform wall; with a profile they are evaluated at the warmest shift factor, the
conservative reading, and say so.)

Run:  python examples/22_frozen_wall_temperature.py --out out/wall_t          (full size, 8 s here)
      python examples/22_frozen_wall_temperature.py --out out/wall_t --smoke  (seconds)
"""

from __future__ import annotations

import importlib
import json
import sys
from dataclasses import replace
from pathlib import Path

from icebond.common.atomic import atomic_path, write_text
from icebond.macro.card import MaterialCard
from icebond.macro.shaft import run_shaft
from icebond.micro.laws.ice_temperature import creep_factor

sys.path.insert(0, str(Path(__file__).resolve().parent))
shaft_wall = importlib.import_module("20_shaft_wall")  # the wall, load and card of example 20

T_STAR = 263.15  # -10 °C: the card's reference temperature
T_INNER, T_OUTER = 248.15, 273.15  # -25 °C at the freeze pipes, 0 °C at the edge
ICE_Q = [6.0e4, 1.15e5]  # J/mol below / above -10 °C (Cuffey & Paterson)

TABLE_T = [T_INNER, T_STAR, T_OUTER]
CARD = {
    **shaft_wall.CARD,
    "temperature": {
        "reference": T_STAR,
        "law": "table",
        "temperatures": TABLE_T,
        # the ice bond's own two-regime law (micro/laws/ice_temperature.py) at the table points
        "shift": [round(creep_factor(T, T_STAR, ICE_Q, T_STAR), 6) for T in TABLE_T],
        "range": [T_INNER, T_OUTER],
    },
    "provenance": {
        "source": "example 20's hand-written frozen-sand card (-10 C) with the Arrhenius shift "
        "of Cuffey & Paterson (2010) as a table; to be replaced by a fitted card"
    },
}


def _figure(path, runs):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(11, 4.2), dpi=110)
    for label, res, style in runs:
        ax1.plot(res.time / 86400, res.convergence * 1e3, style, label=label)
        ax2.plot(res.profile["r_m"], res.profile["sigma_theta_Pa"] / 1e6, style, label=f"σ_θ, {label}")
    ax1.set_xlabel("time (days)")
    ax1.set_ylabel("inner-wall convergence (mm)")
    ax1.set_title("Convergence of the unsupported wall")
    ax2.set_xlabel("r (m)")
    ax2.set_ylabel("hoop stress at the end (MPa)")
    ax2.set_title("Hoop stress and temperature through the wall")
    graded = runs[-1][1].temperature
    twin = ax2.twinx()
    twin.plot(graded["r_m"], graded["temperature_K"] - 273.15, "C3:", label="T, graded")
    twin.set_ylabel("temperature (°C)", color="C3")
    for ax in (ax1, ax2):
        ax.grid(True, alpha=0.3)
        ax.legend(loc="best", fontsize=8)
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png")
    plt.close(fig)


def main(argv=None) -> dict:
    args = shaft_wall.arguments(argv, __doc__.splitlines()[0])
    card = MaterialCard.from_dict(CARD, source="example card")
    card.write_toml(args.out / "card.toml")
    base = shaft_wall.shaft_model(args.smoke)
    p = base.pressure
    uniform = run_shaft(card, replace(base, temperature=T_STAR), args.out / "uniform")
    graded = run_shaft(card, replace(base, temperature_inner=T_INNER, temperature_outer=T_OUTER), args.out / "graded")
    _figure(
        args.out / "convergence_temperature.png",
        [("uniform -10 °C", uniform, "C0-"), ("-25 °C → 0 °C", graded, "C1--")],
    )

    def rate(res):
        return float((res.convergence[-1] - res.convergence[-2]) / (res.time[-1] - res.time[-2]))

    summary = {
        "pressure_Pa": p,
        "shift_factors": dict(zip(("-25C", "-10C", "0C"), CARD["temperature"]["shift"])),
        "steps_uniform": uniform.steps,
        "steps_graded": graded.steps,
        "convergence_t0_uniform_m": float(uniform.convergence[0]),
        "convergence_t0_graded_m": float(graded.convergence[0]),
        "convergence_end_uniform_m": float(uniform.convergence[-1]),
        "convergence_end_graded_m": float(graded.convergence[-1]),
        "rate_end_uniform_m_per_s": rate(uniform),
        "rate_end_graded_m_per_s": rate(graded),
        "hoop_inner_end_uniform_Pa": float(uniform.profile["sigma_theta_Pa"][0]),
        "hoop_inner_end_graded_Pa": float(graded.profile["sigma_theta_Pa"][0]),
        "temperature_inner_graded_K": float(graded.temperature["temperature_K"][0]),
        "temperature_outer_graded_K": float(graded.temperature["temperature_K"][-1]),
        "design_shift_factor_graded": graded.design["temperature"]["design_formulas_shift_factor"],
    }
    write_text(args.out / "summary.json", json.dumps(summary, indent=2) + "\n")
    for k, v in summary.items():
        print(f"{k:34s} {v:.5g}" if isinstance(v, float) else f"{k:34s} {v}")
    return summary


if __name__ == "__main__":
    main(sys.argv[1:])
