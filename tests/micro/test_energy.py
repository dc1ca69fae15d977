"""Conservation: an undamped elastic bonded cluster keeps its energy and momentum over 1e5 steps."""

import numpy as np

from icebond.micro.laws.creep_bond import CreepBondParams, bond_energy
from icebond.micro.laws.hertz_mindlin import ContactMaterial, pair_table
from icebond.micro.simulation import Simulation
from icebond.micro.state import Bonds, Particles, Walls
from icebond.micro.timestep import propose_time_step


def test_elastic_bonded_cluster_conserves_energy_and_momentum():
    rng = np.random.default_rng(11)
    # a 3x3x2 cubic cluster of touching spheres, each bonded to its lattice neighbours
    r = 0.5e-3
    g = np.array([[i, j, k] for i in range(3) for j in range(3) for k in range(2)], float) * 2.02 * r
    d = np.linalg.norm(g[:, None] - g[None], axis=2)
    pairs = np.argwhere(np.triu((d > 0) & (d < 2.02 * r * 1.5)))
    p = Particles.spheres(g, np.full(len(g), r), 2500.0)
    b = Bonds.create(p.x, pairs, 0.6e-3)
    p.v[:] = rng.normal(0, 1e-3, p.v.shape)
    p.w[:] = rng.normal(0, 1.0, p.w.shape)
    params = CreepBondParams(3.5e8, 0.31)  # A = 0: elastic; no breakage
    mat = ContactMaterial(7e10, 0.22, 0.0, 0.0, 1.0)  # undamped and frictionless if they touch
    dt = propose_time_step(p, b, 2500.0, 7e10, 0.22, 3.5e8, 0.31)["proposed_time_step_s"]
    sim = Simulation(p, b, Walls.build([]), pair_table([mat], []), params.packed(), dt)
    pk = params.packed()

    def energy():
        return sim.kinetic_energy() + bond_energy(
            p.x, b.pairs, b.L0, b.area, b.inertia, b.eps_cr, b.ut, b.mt, b.mb, b.broken, pk
        )

    sim.run(1)
    e0 = energy()
    mom0 = (p.mass[:, None] * p.v).sum(axis=0)
    es = []
    for _ in range(100):
        sim.run(1000)
        es.append(energy())
    es = np.array(es)
    # leapfrog has no secular drift: the energy error stays bounded; the incremental (rotated) shear
    # and moment springs are conservative to first order only, so allow 1 % over 1e5 steps
    assert np.abs(es - e0).max() / e0 < 0.01
    # and no trend: the last tenth is not further off than the first tenth by more than 0.2 %
    assert abs(es[-10:].mean() - es[:10].mean()) / e0 < 2e-3
    mom = (p.mass[:, None] * p.v).sum(axis=0)
    assert np.abs(mom - mom0).max() <= 1e-12 * np.abs(p.mass[:, None] * p.v).sum()
