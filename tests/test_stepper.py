"""The time loop's pieces against their twins and closed forms: leapfrog, wall motion, time step."""
import math

import numpy as np
import pytest

from icebond.micro.laws.creep_bond import _cos_sin
from icebond.micro.state import Bonds, Particles
from icebond.micro.stepper import leapfrog, leapfrog_reference
from icebond.micro.timestep import bond_critical_time, propose_time_step, rayleigh_time


def test_leapfrog_equals_numpy_reference():
    rng = np.random.default_rng(2)
    n = 50
    state = [rng.normal(size=(n, 3)) for _ in range(5)]
    mass, inertia = rng.uniform(1, 2, n), rng.uniform(1, 2, n)
    g = np.array([0.0, 0.0, -9.81])
    x_ref = state[0] + rng.normal(0, 0.1, (n, 3))
    # rolling capacities: none, some that only slow the spin, some that stop it within the step
    roll = np.where(rng.random(n) < 0.3, 0.0, rng.uniform(0, 3e3, n))
    a = [s.copy() for s in state]
    b = [s.copy() for s in state]
    ra = leapfrog(*a, roll, mass, inertia, g, 1e-3, 40, x_ref)
    rb = leapfrog_reference(*b, roll, mass, inertia, g, 1e-3, 40, x_ref)
    stopped = np.all(a[2][:40] == 0.0, axis=1)
    assert 0 < stopped.sum() < 30  # both branches taken
    for u, v in zip(a, b):
        np.testing.assert_allclose(u, v, rtol=1e-14, atol=1e-15)
    np.testing.assert_allclose(ra, rb, rtol=1e-13)
    np.testing.assert_array_equal(a[0][40:], state[0][40:])  # ghosts (rows >= n_local) are not moved


def test_leapfrog_reports_nan_as_infinite_speed():
    x = np.zeros((2, 3))
    v = np.zeros((2, 3))
    v[1, 0] = np.nan
    _, vmax = leapfrog(x, v, np.zeros((2, 3)), np.zeros((2, 3)), np.zeros((2, 3)), np.zeros(2), np.ones(2), np.ones(2),
                       np.zeros(3), 1e-3, 2, np.zeros((2, 3)))
    assert vmax == math.inf


@pytest.mark.parametrize("phi", [0.0, 1e-12, 3e-7, -2e-4, 9.9e-3, 0.05, -1.3])
def test_series_cos_sin_is_exact_to_double_precision(phi):
    c, s = _cos_sin(phi)
    assert c == pytest.approx(math.cos(phi), rel=2e-16, abs=0)
    assert s == pytest.approx(math.sin(phi), rel=2e-16, abs=1e-300)


def test_rayleigh_time_and_bond_critical_time_closed_forms():
    r, rho, E, nu = 0.25e-3, 2640.0, 72e9, 0.2
    G = E / (2 * (1 + nu))
    assert rayleigh_time(np.array([r]), rho, E, nu) == pytest.approx(
        math.pi * r * math.sqrt(rho / G) / (0.1631 * nu + 0.8766))
    # one bond between two equal spheres: translation limit sqrt(2 m / k) with k = max(E, G) A / L0
    x = np.array([[0.0, 0, 0], [0.5e-3, 0, 0]])
    p = Particles.spheres(x, np.array([r, r]), rho)
    b = Bonds.create(x, [[0, 1]], 0.3e-3)
    Eb, nub = 3.5e8, 0.31
    k = Eb * b.area[0] / b.L0[0]
    kr = Eb * b.inertia[0] / b.L0[0] + Eb / (2 * (1 + nub)) * b.area[0] / b.L0[0] * (0.5 * b.L0[0]) ** 2
    expected = min(math.sqrt(2 * p.mass[0] / k), math.sqrt(2 * p.inertia[0] / kr))
    assert bond_critical_time(p, b, Eb, nub) == pytest.approx(expected, rel=1e-12)
    prop = propose_time_step(p, b, rho, E, nu, Eb, nub)
    assert prop["proposed_time_step_s"] == pytest.approx(min(0.2 * prop["rayleigh_time_s"], 0.3 * expected))
