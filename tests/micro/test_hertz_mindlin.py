"""Hertz-Mindlin contacts: Hertz force, restitution, Coulomb, rolling friction, objectivity, twins."""

import math

import numpy as np
import pytest
from hertz_mindlin_reference import pair_contact_forces_reference, wall_contact_forces_reference

from icebond.micro.laws.creep_bond import CreepBondParams
from icebond.micro.laws.hertz_mindlin import ContactMaterial, pair_contact_forces, pair_table, wall_contact_forces
from icebond.micro.simulation import Simulation
from icebond.micro.state import Bonds, Particles, Walls

R = 1.0e-3
RHO = 2500.0
GLASS = ContactMaterial(7.0e10, 0.22, 0.4, 0.05, 0.5)
STEEL = ContactMaterial(2.1e11, 0.3, 0.45, 0.05, 0.5)


def two(gap_or_overlap=0.0, mat=GLASS):
    x = np.array([[0.0, 0.0, 0.0], [2 * R - gap_or_overlap, 0.0, 0.0]])
    return Particles.spheres(x, np.array([R, R]), RHO), pair_table([mat], [STEEL])


def contact(p, table, uhist=None, dt=1e-8, kernel=pair_contact_forces):
    pairs = np.array([[0, 1]])
    uhist = np.zeros((1, 3)) if uhist is None else uhist
    p.f[:] = 0
    p.t[:] = 0
    p.roll[:] = 0
    kernel(
        p.x,
        p.v,
        p.w,
        p.f,
        p.t,
        p.roll,
        p.r,
        p.mass,
        p.inertia,
        p.mat,
        pairs,
        np.array([-1]),
        np.zeros(0, dtype=np.bool_),
        uhist,
        table,
        True,
        dt,
    )
    return uhist


def test_hertz_normal_force_is_analytic():
    for dn in (1e-8, 1e-6, 2e-5):
        p, tab = two(dn)
        contact(p, tab)
        estar = 1 / (2 * (1 - 0.22**2) / 7e10)
        assert p.f[1, 0] == pytest.approx(4 / 3 * estar * math.sqrt(R / 2) * dn**1.5, rel=1e-12)
        assert p.f[0, 0] == -p.f[1, 0]


def _collide(e, wall=False, v0=0.5):
    mat = ContactMaterial(7.0e10, 0.22, 0.4, 0.0, e)
    wmat = ContactMaterial(2.1e11, 0.3, 0.45, 0.0, e)
    if wall:
        p = Particles.spheres(np.array([[0.0, 0.0, R * (1 + 1e-9)]]), np.array([R]), RHO)
        p.v[0, 2] = -v0
        walls = Walls.build([{"name": "base", "kind": "plane", "point": (0, 0, 0), "normal": (0, 0, 1), "mat": 1}])
    else:
        p = Particles.spheres(np.array([[0.0, 0.0, 0.0], [2 * R * (1 + 1e-9), 0.0, 0.0]]), np.array([R, R]), RHO)
        p.v[0, 0], p.v[1, 0] = v0 / 2, -v0 / 2
        walls = Walls.build([])
    sim = Simulation(
        p,
        Bonds.create(p.x, np.zeros((0, 2), int), 1e-3),
        walls,
        pair_table([mat], [wmat]),
        CreepBondParams(3.5e8, 0.31).packed(),
        dt=2e-9,
    )
    sim.run(20000)
    return (p.v[0, 2] / v0) if wall else (p.v[1, 0] - p.v[0, 0]) / v0


@pytest.mark.parametrize("e", [0.1, 0.5, 0.9])
def test_measured_restitution_matches_input(e):
    # the damper's contact ODE is scale-free, so e_measured = e up to the time-step error
    assert _collide(e) == pytest.approx(e, rel=0.02)
    assert _collide(e, wall=True) == pytest.approx(e, rel=0.02)


def test_restitution_independent_of_impact_speed():
    assert _collide(0.5, v0=0.05) == pytest.approx(_collide(0.5, v0=2.0), rel=0.01)


def test_coulomb_limit_while_sliding():
    p, tab = two(1e-6)
    p.v[1, 1] = 1e-2  # j slides along y
    u = np.zeros((1, 3))
    for _ in range(6000):  # the spring reaches the cap after ~3000 steps
        contact(p, tab, u)
    fn = p.f[1, 0]
    assert abs(p.f[1, 1]) == pytest.approx(0.4 * fn, rel=1e-9)
    assert p.f[1, 1] < 0  # opposes the sliding


def test_mindlin_tangential_stiffness_before_sliding():
    dn = 1e-6
    p, tab = two(dn, mat=ContactMaterial(7.0e10, 0.22, 10.0, 0.0, 1.0))  # no damping, no slip
    p.v[1, 1] = 1e-4
    u = np.zeros((1, 3))
    dt = 1e-8
    for _ in range(100):
        contact(p, tab, u, dt=dt)
    g = 7e10 / (2 * 1.22)
    gstar = 1 / (2 * (2 - 0.22) / g)
    st = 8 * gstar * math.sqrt(R / 2 * dn)
    assert -p.f[1, 1] == pytest.approx(st * 100 * 1e-4 * dt, rel=1e-9)


def test_rolling_friction_capacity_is_mu_r_fn_r():
    p, tab = two(1e-6, mat=ContactMaterial(7.0e10, 0.22, 0.0, 0.05, 0.5))  # no sliding: torque is rolling only
    p.w[0, 2] = 5.0
    contact(p, tab, dt=1e-8)
    fn = p.f[1, 0]
    np.testing.assert_allclose(p.roll, 0.05 * fn * R, rtol=1e-12)
    assert np.all(p.t == 0.0)  # the kernel only collects the capacity; the integrator applies it


def _spinning_on_a_wall(dt, w0, torque):
    """A sphere resting on a plane under a fixed normal load, spun about x at w0 with an applied torque:
    the spin under rolling friction alone (the contact point is held, so no sliding force acts)."""
    from icebond.micro.stepper import leapfrog

    p, tab = two(1.0)  # the second particle is not used
    x = np.array([[0.0, 0.0, R - 1e-6]])
    q = Particles.spheres(x, np.array([R]), RHO)
    q.w[0, 0] = w0
    walls = Walls.build([{"name": "base", "kind": "plane", "point": (0, 0, 0), "normal": (0, 0, 1), "mat": 1}])
    table = pair_table([ContactMaterial(7.0e10, 0.22, 0.0, 0.1, 0.5)], [STEEL])
    h = np.zeros((1, 1, 3))
    ws = []
    for _ in range(int(round(1e-3 / dt))):
        q.f[:] = 0
        q.t[:] = 0
        q.roll[:] = 0
        wall_contact_forces(
            q.x,
            q.v,
            q.w,
            q.f,
            q.t,
            q.roll,
            q.r,
            q.mass,
            q.inertia,
            q.mat,
            1,
            walls.kind,
            walls.geom,
            walls.vel,
            walls.mat,
            h,
            np.zeros((1, 4)),
            table,
            dt,
        )
        q.f[:] = 0
        q.t[:] = 0  # only the rolling friction and the applied torque act
        q.t[0, 0] = torque
        leapfrog(q.x, q.v, q.w, q.f, q.t, q.roll, q.mass, q.inertia, np.zeros(3), dt, 1, q.x.copy())
        ws.append(q.w[0, 0])
    return np.array(ws), float(q.roll[0]), float(q.inertia[0])


@pytest.mark.parametrize("dt", [1e-6, 1e-7])
def test_rolling_friction_sticks_below_and_decelerates_above_its_capacity(dt):
    # below the capacity M_r a resting sphere does not roll at all, whatever dt (the old per-contact
    # cap let it creep-roll at a rate proportional to dt)
    _, m_r, inertia = _spinning_on_a_wall(dt, 0.0, 0.0)
    w, _, _ = _spinning_on_a_wall(dt, 0.0, 0.9 * m_r)
    assert np.all(w == 0.0)
    # spinning with no applied torque: constant deceleration M_r / I to rest at t = I w0 / M_r, then rest
    w0 = 2.0
    w, _, _ = _spinning_on_a_wall(dt, w0, 0.0)
    t = dt * np.arange(1, len(w) + 1)
    t_stop = inertia * w0 / m_r
    assert 2 * t_stop < t[-1]
    np.testing.assert_allclose(w, np.maximum(w0 - m_r / inertia * t, 0.0), atol=m_r / inertia * dt * (1 + 1e-9))
    # above the capacity it accelerates at (T - M_r) / I
    w, _, _ = _spinning_on_a_wall(dt, 0.0, 1.5 * m_r)
    np.testing.assert_allclose(w, 0.5 * m_r / inertia * t, rtol=1e-9)


def test_rigid_rotation_of_a_contacting_pair_gives_no_tangential_force():
    p, tab = two(1e-6)
    omega = np.array([0.3, -1.0, 2.0]) * 100
    u = np.zeros((1, 3))
    c = p.x.mean(axis=0)
    x0 = p.x.copy()
    dt = 1e-6
    fn0 = None
    for k in range(1, 500):
        ang = np.linalg.norm(omega) * k * dt
        a = omega / np.linalg.norm(omega)
        K = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
        Rm = np.eye(3) + math.sin(ang) * K + (1 - math.cos(ang)) * K @ K
        p.x[:] = c + (x0 - c) @ Rm.T
        p.v[:] = np.cross(omega, p.x - c)
        p.w[:] = omega
        contact(p, tab, u, dt=dt)
        n = (p.x[1] - p.x[0]) / np.linalg.norm(p.x[1] - p.x[0])
        fn = p.f[1] @ n
        fn0 = fn if fn0 is None else fn0
        # rolling friction torques are real (each particle spins); forces must be purely normal
        assert np.linalg.norm(p.f[1] - fn * n) < 1e-9 * fn
    assert fn == pytest.approx(fn0, rel=1e-9)


def _random_system(rng, n=60):
    x = rng.random((n, 3)) * 3e-3
    r = rng.uniform(0.3e-3, 0.5e-3, n)
    p = Particles.spheres(x, r, RHO, mat=rng.integers(0, 2, n))
    p.v[:] = rng.normal(0, 0.1, (n, 3))
    p.w[:] = rng.normal(0, 50.0, (n, 3))
    from icebond.micro.neighbours import find_pairs

    pairs = find_pairs(p.x, p.r, 0.0)
    return p, pairs


def test_pair_kernel_equals_numpy_reference():
    rng = np.random.default_rng(3)
    p, pairs = _random_system(rng)
    table = pair_table([GLASS, ContactMaterial(1e9, 0.36, 0.45, 0.1, 0.1)], [STEEL])
    nb = 10
    bonds_broken = rng.random(nb) < 0.5
    pair_bond = np.where(rng.random(len(pairs)) < 0.3, rng.integers(0, nb, len(pairs)), -1)
    u0 = rng.normal(0, 1e-7, (len(pairs), 3))
    outs = []
    for kern in (pair_contact_forces, pair_contact_forces_reference):
        q = p.take(np.arange(p.n))
        u = u0.copy()
        q.f[:] = 0
        q.t[:] = 0
        q.roll[:] = 0
        kern(
            q.x,
            q.v,
            q.w,
            q.f,
            q.t,
            q.roll,
            q.r,
            q.mass,
            q.inertia,
            q.mat,
            pairs,
            pair_bond,
            bonds_broken,
            u,
            table,
            False,
            1e-7,
        )
        outs.append((q.f, q.t, q.roll, u))
    assert np.abs(outs[0][0]).max() > 0
    for a, b in zip(*outs):
        np.testing.assert_allclose(a, b, rtol=1e-9, atol=1e-12 * np.abs(b).max())


def test_wall_kernel_equals_numpy_reference():
    rng = np.random.default_rng(5)
    p, _ = _random_system(rng)
    walls = Walls.build(
        [
            {"name": "base", "kind": "plane", "point": (0, 0, 0.4e-3), "normal": (0, 0, 1), "mat": 2},
            {
                "name": "punch",
                "kind": "plane",
                "point": (0, 0, 2.6e-3),
                "normal": (0, 0.1, -1),
                "mat": 2,
                "velocity": (0, 0, -0.1),
            },
            {"name": "lateral", "kind": "cylinder", "center": (1.5e-3, 1.5e-3), "radius": 1.4e-3, "mat": 2},
        ]
    )
    table = pair_table([GLASS, ContactMaterial(1e9, 0.36, 0.45, 0.1, 0.1)], [STEEL])
    h0 = rng.normal(0, 1e-7, (p.n, 3, 3))
    outs = []
    for kern in (wall_contact_forces, wall_contact_forces_reference):
        q = p.take(np.arange(p.n))
        h = h0.copy()
        wf = np.zeros((3, 4))
        q.f[:] = 0
        q.t[:] = 0
        q.roll[:] = 0
        kern(
            q.x,
            q.v,
            q.w,
            q.f,
            q.t,
            q.roll,
            q.r,
            q.mass,
            q.inertia,
            q.mat,
            q.n,
            walls.kind,
            walls.geom,
            walls.vel,
            walls.mat,
            h,
            wf,
            table,
            1e-7,
        )
        outs.append((q.f, q.t, q.roll, h, wf))
    assert np.abs(outs[0][4][:, 3]).min() > 0  # every wall touched something
    for a, b in zip(*outs):
        np.testing.assert_allclose(a, b, rtol=1e-9, atol=1e-12 * np.abs(b).max())
