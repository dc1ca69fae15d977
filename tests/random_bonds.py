"""A random system of bonds with a random history and motion (some bonds broken): the input on which the
creep bond's numba kernel and its NumPy twin are compared (tests/micro/test_creep_bond.py,
tests/micro/test_musen_semantics.py)."""

from __future__ import annotations

import numpy as np

from icebond.micro.state import Bonds


def random_bonds(seed: int, n: int = 40, n_pairs: int = 120):
    """(positions after a random move, two identical Bonds, velocities, angular velocities)."""
    rng = np.random.default_rng(seed)
    x = rng.random((n, 3)) * 4e-3
    pairs = np.array(sorted({tuple(sorted(rng.choice(n, 2, replace=False))) for _ in range(n_pairs)}))
    b1 = Bonds.create(x, pairs, rng.uniform(0.2e-3, 0.6e-3, len(pairs)))
    b1.eps_cr[:] = rng.normal(0, 1e-4, b1.n)
    b1.ut[:] = rng.normal(0, 1e-7, (b1.n, 3))
    b1.mb[:] = rng.normal(0, 1e-7, (b1.n, 3))
    b1.mt[:] = rng.normal(0, 1e-7, b1.n)
    b1.sigma_n[:] = rng.normal(0, 3e4, b1.n)  # a stress history: both creep updates, both signs
    b1.broken[:5] = True
    b2 = b1.take(np.arange(b1.n))
    xs = x + rng.normal(0, 2e-5, x.shape)
    v = rng.normal(0, 1e-2, x.shape)
    w = rng.normal(0, 10.0, x.shape)
    return xs, b1, b2, v, w
