"""A bond law from outside the package, for tests/micro/test_law_interface.py: an axial bar.

Each bond is a bar of the bond material's modulus and section: the force along the bond is
E A_b (L - L0) / L0, nothing else (no shear, bending or breakage). Its history is the time each bond
has been carried (`age`, s): checkpoints and the migration between ranks must keep it with its bond.
Importing this module registers the law as "spring" (the one registry line, at the bottom).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import NamedTuple

import numpy as np

from icebond.micro import laws
from icebond.micro.jit import kernel
from icebond.micro.laws.interface import bond_forces, implements


@dataclass
class SpringMaterial:
    """[bond_material] for law = "spring"."""

    youngs_modulus: float
    poisson: float
    diameter: float
    law: str = "spring"

    def check(self, t):
        t.positive("youngs_modulus")
        t.between("poisson", -1.0, 0.5, open_hi=True)
        t.positive("diameter")

    def kernel_params(self, temperature):
        return self

    def packed(self) -> np.ndarray:
        return np.array([self.youngs_modulus])


class SpringArrays(NamedTuple):
    pairs: np.ndarray
    L0: np.ndarray
    area: np.ndarray
    age: np.ndarray
    params: np.ndarray

    @classmethod
    def of(cls, sim):
        return cls(sim.b.pairs, sim.b.L0, sim.b.area, sim.b.age, sim.bond_params)


@implements(bond_forces, SpringArrays)
@kernel
def spring_step(P, B, n_local, dt):
    E = B.params[0]
    for q in range(B.pairs.shape[0]):
        i, j = B.pairs[q, 0], B.pairs[q, 1]
        d = P.x[j] - P.x[i]
        L = math.sqrt(d[0] ** 2 + d[1] ** 2 + d[2] ** 2)
        s = E * B.area[q] * (L - B.L0[q]) / (B.L0[q] * L)
        for c in range(3):
            P.f[i, c] += s * d[c]
            P.f[j, c] -= s * d[c]
        B.age[q] += dt
    return 0


laws.register_bond_law(
    "spring",
    laws.BondLaw(SpringMaterial, SpringArrays, history={"age": lambda n, unit: np.zeros(n)}, outputs={"age_s": "age"}),
)


# --- the case the tests run it with -----------------------------------------------------------------
# Two spheres on the axis, 0.2 mm apart and bonded, between the base and the punch: the punch squeezes
# the bar (and the two Hertz contacts with the walls, much stiffer).
R, GAP, BOND_E, BOND_D, PUNCH_V, END_TIME = 1.0e-3, 0.2e-3, 1.0e7, 1.0e-3, 1.0e-4, 0.05
PARTICLE_E, PARTICLE_NU, WALL_E, WALL_NU = 1.0e11, 0.25, 2.0e11, 0.3
HEIGHT = 4 * R + GAP


def write_case(folder, checkpoints: int = 0, vtk_frames: int = 0) -> Path:
    folder = Path(folder)
    (folder / "packing.csv").write_text(f"x,y,z,r\n0,0,{R!r},{R!r}\n0,0,{3 * R + GAP!r},{R!r}\n")
    (folder / "bonds.csv").write_text("i,j\n0,1\n")
    (folder / "case.toml").write_text(f"""name = "spring_bar"
[particle_material]
youngs_modulus = {PARTICLE_E!r}
poisson = {PARTICLE_NU!r}
density = 2500.0
sliding_friction = 0.0
rolling_friction = 0.0
restitution = 0.5
[wall_material]
youngs_modulus = {WALL_E!r}
poisson = {WALL_NU!r}
sliding_friction = 0.0
rolling_friction = 0.0
[bond_material]
law = "spring"
youngs_modulus = {BOND_E!r}
poisson = 0.3
diameter = {BOND_D!r}
[packing]
specimen_diameter = {2 * R!r}
specimen_height = {HEIGHT!r}
file = "packing.csv"
[bonding]
file = "bonds.csv"
contact_between_bonded = false
[loading]
punch_velocity = {PUNCH_V!r}
end_time = {END_TIME!r}
[output]
curve_points = 50
vtk_frames = {vtk_frames}
progress = false
checkpoints = {checkpoints}
""")
    return folder / "case.toml"
