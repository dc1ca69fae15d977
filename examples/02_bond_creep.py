"""One ice bond: Maxwell-Norton relaxation and Norton creep against their closed forms.

A bond of Young's modulus E held at a fixed total strain relaxes by d sigma/dt = -E A sigma^m:

    sigma(t)^(1-m) = sigma0^(1-m) - (1-m) E A t          (m != 1; sigma = 0 from t* on, m < 1)

and under a constant stress its creep strain grows as eps_cr = A sigma^m t. With the paper's
A = 0.1 Pa^-m/s, m = 0.1 (Table 4) the relaxation is almost linear in time and ends in finite time
t* = sigma0^(1-m) / ((1-m) E A). The explicit update of the paper's Eq. 6 is stiff here
(dt m E A sigma^(m-1) grows without bound as sigma -> 0); icebond integrates the step exactly, so
the curve below matches the closed form to round-off at any time step and never crosses zero.

    python examples/02_bond_creep.py --out runs/ex02 [--smoke]
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from icebond.micro.laws.creep_bond import CreepBondParams, creep_bond_forces  # noqa: E402
from icebond.micro.state import Bonds  # noqa: E402


def relaxation(E=3.5e8, nu=0.31, A=0.1, m=0.1, eps0=2e-3, steps=2000, L0=1e-3, d=0.5e-3):
    x = np.array([[0.0, 0.0, 0.0], [L0 * (1 + eps0), 0.0, 0.0]])
    b = Bonds.create(np.array([[0.0, 0.0, 0.0], [L0, 0.0, 0.0]]), [[0, 1]], d)
    p = CreepBondParams(E, nu, creep_A=A, creep_m=m).packed()
    sigma0 = E * eps0
    b.sigma_n[0] = sigma0  # stretched at t = 0: the jump is the bond's state before the first step
    t_star = sigma0 ** (1 - m) / ((1 - m) * E * A)
    dt = 1.2 * t_star / steps
    z = np.zeros_like(x)
    t, s, exact = [], [], []
    for k in range(1, steps + 1):
        creep_bond_forces(
            x,
            z,
            z,
            z.copy(),
            z.copy(),
            b.pairs,
            b.L0,
            b.area,
            b.inertia,
            b.radius,
            b.eps_cr,
            b.sigma_n,
            b.ut,
            b.mt,
            b.mb,
            b.n_prev,
            b.broken,
            p,
            dt,
        )
        t.append(k * dt)
        s.append(b.sigma_n[0])
        q = sigma0 ** (1 - m) - (1 - m) * E * A * k * dt
        exact.append(q ** (1 / (1 - m)) if q > 0 else 0.0)
    return np.array(t), np.array(s), np.array(exact), t_star


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="runs/ex02")
    ap.add_argument("--smoke", action="store_true")
    a = ap.parse_args(argv)
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    t, s, exact, t_star = relaxation(steps=200 if a.smoke else 2000)
    err = float(np.max(np.abs(s - exact)) / exact[0] if exact[0] else math.nan)
    fig, ax = plt.subplots(figsize=(6, 4))
    ax.plot(t * 1e3, s / 1e3, label="icebond bond")
    ax.plot(t * 1e3, exact / 1e3, "k--", label="closed form")
    ax.axvline(t_star * 1e3, color="grey", lw=0.5)
    ax.set_xlabel("time (ms)")
    ax.set_ylabel("bond stress (kPa)")
    ax.legend()
    fig.tight_layout()
    fig.savefig(out / "relaxation.png", dpi=120)
    result = {"t_star_s": t_star, "max_relative_error": err, "min_stress_Pa": float(s.min())}
    print(result)
    return result


if __name__ == "__main__":
    main()
