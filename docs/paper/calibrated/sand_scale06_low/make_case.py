"""How case.toml was made (run from the repository root: python docs/paper/calibrated/sand_scale06_low/make_case.py,
then mpiexec -n 2 icebond micro run runs/sand06/low_case.toml --out runs/sand06/low --yes): sand's low rate at
100 % on the specimen shrunk to 0.6, at the paper's strain rate, masses x 100, with order/sand.toml's set (sample
10 of sand_rate_window, calibrated at scale 0.3) and its bond strength carried by the ratio of the two specimens'
plane capacities (printed), as sand_full_size.toml carries it to full size."""

import os

import tomllib

from icebond.micro import compression
from icebond.micro.case import case_to_toml
from icebond.micro.paper.campaign import campaign_case

with open("docs/paper/calibrated/order/sand.toml", "rb") as f:
    sets = tomllib.load(f)


def case_at(scale, strength_factor):
    """The campaign's case of sand low 100 % at `scale`, at the paper's strain rate, masses x 100, with the
    set and its bond strength x strength_factor."""
    ov = dict(sets)
    for key in ("bond_material.normal_strength", "bond_material.shear_strength"):
        ov[key] = sets[key] * strength_factor
    return campaign_case("sand", "low", 100, scale=scale, density_scaling=100.0, keep_strain_rate=True, overrides=ov)


os.makedirs("runs/sand06", exist_ok=True)
capacity = {}
for scale in (0.3, 0.6):
    t = compression.build(case_at(scale, 1.0))
    capacity[scale] = t.plane_capacity["plane_capacity_Pa"]
    print(scale, t.sim.p.n, t.plane_capacity)
f = capacity[0.3] / capacity[0.6]
c = case_at(0.6, f)
t = compression.build(c)
print("carried", f, t.plane_capacity)
open("runs/sand06/low_case.toml", "w").write(case_to_toml(c))
