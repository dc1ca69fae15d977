"""The time loop's pieces against their twins and independent references: leapfrog, the series cos/sin,
the Rayleigh time (exact Rayleigh-wave root) and the bond time-step limit (eigenvalues of two bonded spheres)."""

import math

import numpy as np
import pytest
from stepper_reference import leapfrog_reference

from icebond.micro.laws.creep_bond import CreepBondParams, _cos_sin, creep_bond_forces
from icebond.micro.laws.hertz_mindlin import ContactMaterial, pair_table
from icebond.micro.simulation import Simulation, SimulationError
from icebond.micro.state import Bonds, Particles, Walls
from icebond.micro.stepper import leapfrog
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
    _, vmax = leapfrog(
        x,
        v,
        np.zeros((2, 3)),
        np.zeros((2, 3)),
        np.zeros((2, 3)),
        np.zeros(2),
        np.ones(2),
        np.ones(2),
        np.zeros(3),
        1e-3,
        2,
        np.zeros((2, 3)),
    )
    assert vmax == math.inf


@pytest.mark.parametrize("phi", [0.0, 1e-12, 3e-7, -2e-4, 9.9e-3, 0.05, -1.3])
def test_series_cos_sin_is_exact_to_double_precision(phi):
    c, s = _cos_sin(phi)
    assert c == pytest.approx(math.cos(phi), rel=2e-16, abs=0)
    assert s == pytest.approx(math.sin(phi), rel=2e-16, abs=1e-300)


def _rayleigh_root(nu):
    """c_R / c_S: the root in (0, 1) of the Rayleigh equation (2 - x^2)^2 = 4 sqrt(1 - x^2) sqrt(1 - k x^2),
    k = c_S^2 / c_P^2 = (1 - 2 nu) / (2 (1 - nu)) (Achenbach, Wave propagation in elastic solids, 5.11)."""
    from scipy.optimize import brentq

    k = (1 - 2 * nu) / (2 * (1 - nu))
    return brentq(
        lambda x: (2 - x * x) ** 2 - 4 * math.sqrt(1 - x * x) * math.sqrt(1 - k * x * x), 0.5, 1 - 1e-12, xtol=1e-15
    )


@pytest.mark.parametrize("nu", [0.0, 0.1, 0.2, 0.25, 0.31, 0.4, 0.5])
def test_rayleigh_time_against_the_exact_rayleigh_wave_speed(nu):
    """t_R = pi r / c_R for the smallest particle, c_R from the exact root of the Rayleigh equation
    (c_S = sqrt(G / rho)).  The code's 0.1631 nu + 0.8766 is a linear fit of c_R / c_S; against the
    exact root it is off by at most 0.30 % on 0 <= nu <= 0.5 (measured: -0.29 % at nu = 0, +0.22 % at
    0.25, -0.30 % at 0.5), so 0.35 % it is: the known root (x = 0.9194 at nu = 0.25) and any slip
    in G, rho or r (factor sqrt(2 (1 + nu)) for E in place of G) lie far outside."""
    assert _rayleigh_root(0.25) == pytest.approx(0.91940, abs=1e-5)  # the textbook value
    r, rho, E = np.array([0.4e-3, 0.25e-3, 0.3e-3]), 2640.0, 72e9
    G = E / (2 * (1 + nu))
    exact = math.pi * r.min() / (_rayleigh_root(nu) * math.sqrt(G / rho))
    assert rayleigh_time(r, rho, E, nu) == pytest.approx(exact, rel=3.5e-3)


def _two_bonded_spheres(r=0.25e-3, rho=2640.0):
    x = np.array([[0.0, 0, 0], [0.5e-3, 0, 0]])
    return Particles.spheres(x, np.array([r, r]), rho), Bonds.create(x, [[0, 1]], 0.3e-3)


EB, NUB = 3.5e8, 0.31


def _exact_leapfrog_limit(p, b):
    """2 / omega_max of the linearised two-sphere system: the stiffness matrix column by column from one
    call of the bond kernel per degree of freedom (a displacement d = v dt, or a rotation w dt), then the
    generalised eigenvalues K phi = omega^2 M phi."""
    params = CreepBondParams(EB, NUB).packed()
    dt, d = 1e-9, 1e-12
    K = np.zeros((12, 12))
    for a in range(12):
        bb = b.take(np.arange(b.n))
        x, v, w = p.x.copy(), np.zeros_like(p.x), np.zeros_like(p.x)
        part, comp = divmod(a, 6)
        if comp < 3:
            x[part, comp] += d
            v[part, comp] = d / dt
        else:
            w[part, comp - 3] = d / dt
        f, t = np.zeros_like(x), np.zeros_like(x)
        creep_bond_forces(
            x,
            v,
            w,
            f,
            t,
            bb.pairs,
            bb.L0,
            bb.area,
            bb.inertia,
            bb.radius,
            bb.eps_cr,
            bb.sigma_n,
            bb.ut,
            bb.mt,
            bb.mb,
            bb.n_prev,
            bb.broken,
            params,
            dt,
        )
        K[:, a] = -np.concatenate([f[0], t[0], f[1], t[1]]) / d
    assert np.abs(K - K.T).max() < 1e-8 * np.abs(K).max()  # a conservative linear system
    M = np.concatenate([np.repeat([p.mass[0], p.inertia[0]], 3), np.repeat([p.mass[1], p.inertia[1]], 3)])
    omega2 = np.linalg.eigvalsh(0.5 * (K + K.T) / np.sqrt(np.outer(M, M)))
    return 2.0 / math.sqrt(omega2.max())


def _blows_up(p, b, dt):
    sim = Simulation(
        p,
        b,
        Walls.build([]),
        pair_table([ContactMaterial(1e9, 0.3, 0.3, 0.0, 0.5)], []),
        CreepBondParams(EB, NUB).packed(),
        dt=dt,
        dt_proposed=dt,
        contact_bonded=False,
    )
    rng = np.random.default_rng(0)
    sim.p.v[:] = rng.normal(0, 1e-6, p.v.shape)
    sim.p.w[:] = rng.normal(0, 1e-2, p.w.shape)
    try:
        sim.run(20000)
    except SimulationError:
        return True
    return False


def test_the_reference_leapfrog_limit_is_where_the_integrator_goes_unstable():
    """The eigenvalue limit of the next test is the integrator's: 1 % below it 20000 steps stay bounded,
    1 % above it the run blows up within a few dozen steps (measured: step 56)."""
    p, b = _two_bonded_spheres()
    t_exact = _exact_leapfrog_limit(p, b)
    assert not _blows_up(*_two_bonded_spheres(), 0.99 * t_exact)
    assert _blows_up(*_two_bonded_spheres(), 1.01 * t_exact)


def test_bond_critical_time_is_below_the_exact_leapfrog_limit_of_two_bonded_spheres():
    """micro/timestep.py: 'leapfrog is stable for dt < sqrt(2 m_i / sum_k k_ik) ...' (a Gershgorin bound).
    For one bond between two equal spheres the exact limit is 2 / omega_max of the 12-DOF system; the
    bound must not exceed it (it may be below: Gershgorin is conservative)."""
    p, b = _two_bonded_spheres()
    t_exact = _exact_leapfrog_limit(p, b)
    t_code = bond_critical_time(p, b, EB, NUB)
    assert t_code <= t_exact, t_code / t_exact


def test_proposed_step_is_the_smaller_fraction_of_the_two_limits():
    rho, E, nu = 2640.0, 72e9, 0.2
    p, b = _two_bonded_spheres(rho=rho)
    prop = propose_time_step(p, b, rho, E, nu, EB, NUB)
    assert prop["rayleigh_time_s"] == rayleigh_time(p.r, rho, E, nu)
    assert prop["bond_critical_time_s"] == bond_critical_time(p, b, EB, NUB)
    fractions = {"rayleigh": 0.2 * prop["rayleigh_time_s"], "bonds": 0.3 * prop["bond_critical_time_s"]}
    assert prop["proposed_time_step_s"] == min(fractions.values())
    assert prop["limited_by"] == min(fractions, key=fractions.get)


def test_bond_critical_time_is_close_to_the_exact_limit_and_the_run_is_stable_just_below_it():
    """The block-Gershgorin bound is conservative but not by much for two spheres (within 25 % of the
    exact 2 / omega_max), and the integrator stays bounded at 0.99 of it."""
    p, b = _two_bonded_spheres()
    t_exact = _exact_leapfrog_limit(p, b)
    t_code = bond_critical_time(p, b, EB, NUB)
    assert 0.75 * t_exact < t_code <= t_exact
    assert not _blows_up(*_two_bonded_spheres(), 0.99 * t_code)
