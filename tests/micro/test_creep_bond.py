"""The creep solid bond against closed forms (Maxwell-Norton relaxation, constant-stress creep,
yield, breakage, beam stiffnesses, objectivity) and against its NumPy twin."""

import math

import numpy as np
import pytest
from creep_bond_reference import creep_bond_forces_reference
from random_bonds import random_bonds  # tests/random_bonds.py

from icebond.micro.laws.creep_bond import CreepBondParams, bond_energy, creep_bond_forces, creep_relax
from icebond.micro.state import Bonds

E, NU = 3.5e8, 0.31
G = E / (2 * (1 + NU))
L0 = 1.0e-3
D = 0.5e-3


def pair(L=L0):
    x = np.array([[0.0, 0.0, 0.0], [L, 0.0, 0.0]])
    return x, Bonds.create(np.array([[0.0, 0.0, 0.0], [L0, 0.0, 0.0]]), [[0, 1]], D)


def step(x, b, params, dt, v=None, w=None, kernel=creep_bond_forces):
    v = np.zeros_like(x) if v is None else v
    w = np.zeros_like(x) if w is None else w
    f = np.zeros_like(x)
    t = np.zeros_like(x)
    nb = kernel(
        x,
        v,
        w,
        f,
        t,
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
        params.packed(),
        dt,
    )
    return f, t, nb


@pytest.mark.parametrize("A,m", [(0.1, 0.1), (1e-6, 1.0), (1e-16, 3.0), (0.3, 0.16)])
def test_relaxation_at_fixed_strain_follows_maxwell_norton(A, m):
    # held strain: d sigma/dt = -E A sigma^m  =>  sigma^(1-m) = sigma0^(1-m) - (1-m) E A t  (m != 1)
    eps0 = 2e-3
    sigma0 = E * eps0
    params = CreepBondParams(E, NU, creep_A=A, creep_m=m)
    x, b = pair(L0 * (1 + eps0))
    b.sigma_n[0] = sigma0  # the strain jump is there at t = 0 (a step's own increment is spread over it)
    if m == 1.0:
        t_end = 3.0 / (E * A)
    else:
        t_end = sigma0 ** (1 - m) / ((1 - m) * E * A) if m < 1 else 10.0 / (E * A * sigma0 ** (m - 1))
    dt = t_end / 4000
    worst = 0.0
    for k in range(1, 4001):
        step(x, b, params, dt)
        t = k * dt
        if m == 1.0:
            exact = sigma0 * math.exp(-E * A * t)
        else:
            q = sigma0 ** (1 - m) - (1 - m) * E * A * t
            exact = q ** (1 / (1 - m)) if q > 0 else 0.0
        worst = max(worst, abs(b.sigma_n[0] - exact) / sigma0)
        assert b.sigma_n[0] >= 0.0  # never overshoots through zero (no chatter)
    # the update is the exact solution at frozen strain: only round-off remains (1 % is the bound)
    assert worst < 1e-6


@pytest.mark.parametrize("m,A", [(0.1, 0.1), (0.5, 1e-6), (0.9, 1e-8)])
def test_coarse_steps_follow_the_closed_form_where_explicit_creep_would_chatter(m, A):
    """Frozen strain and frozen shear displacement, 7.5 steps per relaxation time.  d s/dt = -K A s^m
    (K = E for sigma, G for tau = |u_t| G / L0) reaches s = 0 at t* = s0^(1-m) / ((1-m) K A); the
    explicit Eq. 6 takes off x = dt K A s^(m-1) of s per step and flips its sign once x > 1 - for every
    m < 1 in the step that contains t*, for m = 0.9 already in the first (x = 1/(7.5 (1-m)) = 1.33).
    After every step the kernel's normal stress, shear stress and shear force equal the exact solution
    at that time, s(t)^(1-m) = s0^(1-m) - (1-m) K A t, and stay at exactly zero once it is reached.
    Tolerance 1e-12 of s0: round-off only (measured <= 2.3e-14); any time-stepping error at 7.5 steps
    per t* would be of the order of s itself."""
    eps0, u0 = 2e-3, 1e-6  # sigma0 = 0.7 MPa, tau0 = 0.13 MPa
    params = CreepBondParams(E, NU, creep_A=A, creep_m=m)
    x, b = pair(L0 * (1 + eps0))
    b.ut[0] = [0.0, u0, 0.0]
    s0, tau0 = E * eps0, G * u0 / L0
    b.sigma_n[0] = s0  # held from t = 0 on, as the shear displacement is
    dt = s0 ** (1 - m) / ((1 - m) * E * A) / 7.5
    area = math.pi * D**2 / 4

    def exact(s_0, K, t):
        q = s_0 ** (1 - m) - (1 - m) * K * A * t
        return q ** (1 / (1 - m)) if q > 0 else 0.0

    zero_sigma = zero_tau = 0
    for k in range(1, 13):
        f, _, _ = step(x, b, params, dt)
        tau = np.linalg.norm(b.ut[0]) * G / L0
        assert abs(b.sigma_n[0] - exact(s0, E, k * dt)) < 1e-12 * s0, k
        assert abs(tau - exact(tau0, G, k * dt)) < 1e-12 * tau0, k
        assert abs(-f[1, 1] - exact(tau0, G, k * dt) * area) < 1e-12 * tau0 * area, k
        assert b.sigma_n[0] >= 0.0 and b.ut[0, 1] >= 0.0 and b.ut[0, 0] == b.ut[0, 2] == 0.0
        zero_sigma += b.sigma_n[0] == 0.0
        zero_tau += tau == 0.0
    assert zero_sigma == 5  # from step 8 on (t* = 7.5 dt)
    assert zero_tau == (8 if m == 0.1 else 4 if m == 0.5 else 0)  # shear's own t*: 4.4, 8.6, 16.7 dt


def test_a_bond_near_zero_stress_relaxes_fully_in_one_step():
    # sigma0 = 0.35 Pa: the closed form reaches zero after t* = sigma0^0.9 / (0.9 E A) = 1.2e-8 s,
    # a thousandth of the step; the whole elastic strain has crept, exactly, and nothing chatters
    params = CreepBondParams(E, NU, creep_A=0.1, creep_m=0.1)
    x, b = pair(L0 * (1 + 1e-9))
    eps = (x[1, 0] - L0) / L0
    b.sigma_n[0] = E * eps
    for _ in range(50):
        step(x, b, params, 1e-5)
        assert b.sigma_n[0] == 0.0 and b.eps_cr[0] == pytest.approx(eps, rel=1e-12)


def test_constant_stress_creep_strain_is_A_sigma_m_t():
    # drive the strain along the constant-stress solution eps(t) = sigma/E + A sigma^m t:
    # the bond must then hold sigma and carry eps_cr = A sigma^m t
    A, m, sigma = 0.1, 0.1, 2.0e5
    params = CreepBondParams(E, NU, creep_A=A, creep_m=m)
    rate = A * sigma**m
    x, b = pair()
    dt = 1e-6
    n = 20000
    for k in range(1, n + 1):
        x[1, 0] = L0 * (1 + sigma / E + rate * k * dt)
        step(x, b, params, dt)
    t = n * dt
    # within a step the strain is frozen: the stored end-of-step stress sits below the continuous one by
    # at most the one-step increment E rate dt (119 Pa here; measured 41 Pa), the creep strain off by at
    # most rate dt = 3.4e-7 (measured 1.2e-7, i.e. 1.7e-5 of rate t = 0.0068)
    assert abs(b.sigma_n[0] - sigma) <= E * rate * dt
    assert abs(b.eps_cr[0] - rate * t) <= rate * dt


def test_yield_cap_tension_and_compression():
    sy = 1.0e5
    params = CreepBondParams(E, NU, yield_strength=sy, yield_compression_ratio=3.0)
    x, b = pair()
    for eps in np.linspace(0, 2e-3, 50):
        x[1, 0] = L0 * (1 + eps)
        step(x, b, params, 1e-6)
        assert b.sigma_n[0] == pytest.approx(min(E * eps, sy), rel=1e-9)
    # unloading is elastic from the plastic strain
    plastic = b.eps_cr[0]
    assert plastic == pytest.approx(2e-3 - sy / E, rel=1e-9)
    x, b = pair()
    for eps in np.linspace(0, -3e-3, 50):
        x[1, 0] = L0 * (1 + eps)
        step(x, b, params, 1e-6)
        assert b.sigma_n[0] == pytest.approx(max(E * eps, -3 * sy), rel=1e-9)


def _break_when(params, move, n=400):
    """Apply move(x, v, w, k) each step until the bond breaks; return the step it broke at."""
    x, b = pair()
    for k in range(1, n + 1):
        v, w = np.zeros_like(x), np.zeros_like(x)
        move(x, v, w, k)
        _, _, nb = step(x, b, params, 1e-6, v=v, w=w)
        if nb:
            assert b.broken[0]
            return k, b
    return None, b


def test_breakage_by_normal_stress_only():
    smax = 1.0e5  # breaks at eps = smax / E
    params = CreepBondParams(E, NU, normal_strength=smax)
    d_eps = 1e-6

    def pull(x, v, w, k):
        x[1, 0] = L0 * (1 + k * d_eps)

    k, b = _break_when(params, pull)
    assert k == math.ceil(smax / E / d_eps - 1e-9)
    # compression does not break it by Eq. 13 (signed sigma_n)
    k, _ = _break_when(params, lambda x, v, w, k: x.__setitem__((1, 0), L0 * (1 - k * d_eps)))
    assert k is None


def test_breakage_by_shear_only():
    tmax = 1.0e5  # |u_t| = tmax L0 / G
    params = CreepBondParams(E, NU, shear_strength=tmax)
    vy = 1e-4
    dt = 1e-6

    def shear(x, v, w, k):
        v[1, 1] = vy
        x[1, 1] = vy * dt * k  # position follows the velocity

    k, _ = _break_when(params, shear, n=10000)
    # relative tangential velocity at the centre is vy (no spin): u_t grows by vy dt per step
    expected = tmax * L0 / G / (vy * dt)
    assert k == pytest.approx(expected, rel=0.01)


def test_breakage_by_bending_and_torsion_only():
    smax = 1.0e5
    I = math.pi * D**4 / 64
    dt = 1e-6
    wz = 1.0  # bending: rotation of j about z; M_b = E I theta / L0, breaks at M_b R / I = smax
    k, _ = _break_when(
        CreepBondParams(E, NU, normal_strength=smax), lambda x, v, w, k: w.__setitem__((1, 2), wz), n=10000
    )
    theta = smax * I / (D / 2) * L0 / (E * I)
    # bending rotation also shears the bond centre (w x h n), which Eq. 13 ignores: only M_b counts
    assert k * wz * dt == pytest.approx(theta, rel=0.01)
    tmax = 1.0e5  # torsion: M_t = G J theta / L0, breaks at M_t R / J = tmax
    k, _ = _break_when(
        CreepBondParams(E, NU, shear_strength=tmax), lambda x, v, w, k: w.__setitem__((1, 0), wz), n=10000
    )
    assert k * wz * dt == pytest.approx(tmax / (D / 2) * L0 / G, rel=0.01)


def test_breakage_by_strain_only():
    params = CreepBondParams(E, NU, fracture_strain=0.995e-3, fracture_strain_compressive=1.995e-3)
    k, _ = _break_when(params, lambda x, v, w, k: x.__setitem__((1, 0), L0 * (1 + k * 1e-5)))
    assert k == 100
    k, _ = _break_when(params, lambda x, v, w, k: x.__setitem__((1, 0), L0 * (1 - k * 1e-5)))
    assert k == 200


def test_broken_bond_stays_broken_and_gives_no_force():
    params = CreepBondParams(E, NU, normal_strength=1e4)
    x, b = pair(L0 * 1.01)
    _, _, nb = step(x, b, params, 1e-6)
    assert nb == 1
    x[1, 0] = L0
    f, t, nb = step(x, b, params, 1e-6)
    assert nb == 0 and b.broken[0] and not f.any() and not t.any()


def test_beam_stiffnesses():
    params = CreepBondParams(E, NU)
    area = math.pi * D**2 / 4
    I = math.pi * D**4 / 64
    # axial: F = E A eps
    x, b = pair(L0 * 1.001)
    f, _, _ = step(x, b, params, 1e-6)
    assert -f[1, 0] == pytest.approx(E * area * 1e-3, rel=1e-12)
    # shear: a small transverse displacement delta of j (no rotation): F_t = G A delta / L0
    x, b = pair()
    delta, n = 1e-8, 100
    dt = 1e-6
    for k in range(1, n + 1):
        x[1, 1] = delta * k / n
        f, t, _ = step(x, b, params, dt, v=np.array([[0, 0, 0], [0, delta / n / dt, 0]]))
    assert -f[1, 1] == pytest.approx(G * area * delta / L0, rel=1e-3)
    # bending and torsion: rotation theta of j about z and about the bond axis
    for axis, stiff in ((2, E * I / L0), (0, G * 2 * I / L0)):
        x, b = pair()
        w = np.zeros_like(x)
        w[1, axis] = 1e-3
        for _ in range(100):
            f, t, _ = step(x, b, params, dt, w=w)
        theta = 100 * dt * 1e-3
        moment = b.mt[0] if axis == 0 else b.mb[0, 2]
        assert -moment == pytest.approx(stiff * theta, rel=1e-9)


def _rotation(axis, angle):
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    K = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + math.sin(angle) * K + (1 - math.cos(angle)) * K @ K


@pytest.mark.parametrize("axis", [(0, 0, 1), (1, 0, 0), (1, 2, 3)])
def test_rigid_rotation_is_objective(axis):
    params = CreepBondParams(E, NU)
    x0, b = pair()
    dt = 1e-6
    # pre-load: shear, bend and twist the bond a little
    v = np.zeros_like(x0)
    v[1, 1] = 1e-3
    w = np.array([[0, 0, 0], [2e-2, 0, 5e-2]])
    for _ in range(20):
        x0[1] += v[1] * dt
        f0, t0, _ = step(x0, b, params, dt, v=v, w=w)
    F0 = np.linalg.norm(f0[1])
    M0 = math.hypot(np.linalg.norm(b.mb[0]), b.mt[0])
    # now rotate the pair rigidly with omega about `axis` (positions set exactly, velocities consistent)
    omega = 50.0 * np.asarray(axis, float) / np.linalg.norm(axis)
    c = 0.5 * (x0[0] + x0[1])
    n_steps = 2000
    for k in range(1, n_steps + 1):
        R = _rotation(omega, np.linalg.norm(omega) * k * dt)
        x = c + (x0 - c) @ R.T
        vel = np.cross(omega, x - c)
        wk = np.tile(omega, (2, 1))
        f, t, _ = step(x, b, params, dt, v=vel, w=wk)
    R = _rotation(omega, np.linalg.norm(omega) * n_steps * dt)  # 0.1 rad total
    # magnitudes preserved; directions follow the rotation
    assert np.linalg.norm(f[1]) == pytest.approx(F0, rel=1e-6)
    assert math.hypot(np.linalg.norm(b.mb[0]), b.mt[0]) == pytest.approx(M0, rel=1e-6)
    assert np.allclose(f[1], R @ f0[1], rtol=0, atol=1e-3 * F0)
    # an unloaded pair stays unloaded under rigid rotation
    x0, b = pair()
    for k in range(1, 200):
        R = _rotation(omega, np.linalg.norm(omega) * k * dt)
        x = c + (x0 - c) @ R.T
        f, t, _ = step(x, b, params, dt, v=np.cross(omega, x - c), w=np.tile(omega, (2, 1)))
    assert np.abs(f).max() < 1e-12 * E * D**2 and np.abs(t).max() < 1e-15 * E * D**3


def test_energy_function_matches_work_of_axial_stretch():
    params = CreepBondParams(E, NU)
    x, b = pair(L0 * 1.002)
    step(x, b, params, 1e-6)
    e = bond_energy(x, b.pairs, b.L0, b.area, b.inertia, b.eps_cr, b.ut, b.mt, b.mb, b.broken, params.packed())
    area = math.pi * D**2 / 4
    assert e == pytest.approx(0.5 * E * area / L0 * (0.002 * L0) ** 2, rel=1e-12)


def test_creep_relax_closed_forms():
    assert creep_relax(1.0, 0.5, 1.0) == pytest.approx(math.exp(-0.5))
    assert creep_relax(4.0, 1.0, 0.5) == pytest.approx((2.0 - 0.5) ** 2)
    assert creep_relax(4.0, 100.0, 0.5) == 0.0
    assert creep_relax(2.0, 0.1, 2.0) == pytest.approx(1.0 / (0.5 + 0.1))
    assert creep_relax(3.0, 0.0, 0.1) == 3.0
    # the small-step series branch (k dt s^(m-1) < 1e-3) against the same closed forms
    assert creep_relax(4.0, 1e-5, 0.5) == pytest.approx((2.0 - 0.5e-5) ** 2, rel=1e-14)
    assert creep_relax(2.0e6, 1.0e-3, 0.1) == pytest.approx((2.0e6**0.9 - 0.9e-3) ** (1 / 0.9), rel=1e-14)
    assert creep_relax(2.0, 1e-5, 2.0) == pytest.approx(1.0 / (0.5 + 1e-5), rel=1e-14)


@pytest.mark.parametrize("A,m", [(0.1, 0.1), (0.3, 0.16)])  # mostly split; mostly loaded steps
def test_kernel_equals_numpy_reference_on_random_bonds(A, m):
    xs, b1, b2, v, w = random_bonds(7)  # random history, random motion, some bonds already broken
    params = CreepBondParams(
        E,
        NU,
        creep_A=A,
        creep_m=m,
        yield_strength=3e5,
        normal_strength=1.5e6,
        shear_strength=1.5e6,
        fracture_strain=0.02,
    )
    f1, t1, nb1 = step(xs, b1, params, 1e-6, v=v, w=w)
    f2, t2, nb2 = step(xs, b2, params, 1e-6, v=v, w=w, kernel=creep_bond_forces_reference)
    assert nb1 == nb2 and nb1 > 0 and (~b1.broken).sum() > 50
    np.testing.assert_array_equal(b1.broken, b2.broken)
    for a, c in [
        (f1, f2),
        (t1, t2),
        (b1.ut, b2.ut),
        (b1.mb, b2.mb),
        (b1.mt, b2.mt),
        (b1.eps_cr, b2.eps_cr),
        (b1.sigma_n, b2.sigma_n),
        (b1.n_prev, b2.n_prev),
    ]:
        # 2e-6: the kernel's Newton stops within about 1e-8 of |s| on a loaded step (a vector's small
        # components take a larger relative share), the twin's bracketing goes to round-off; split bonds
        # agree to round-off
        np.testing.assert_allclose(a, c, rtol=2e-6, atol=1e-12 * np.abs(c).max())


# (A, m, stretch rate): alpha-alumina's bond (Table 4, sigma in Pa) at half the low punch rate, and three
# exponents with A set so that the flow stress (rate / A)^(1/m) is 35 Pa, built up within 1e-7 s
FLOWS = [(0.3, 0.16, 0.5)] + [(35.0**-m, m, 1.0) for m in (0.1, 0.5, 3.0)]


@pytest.mark.parametrize("A,m,rate", FLOWS)
@pytest.mark.parametrize("n", [10, 100, 1000])
def test_steady_flow_stress_is_the_laws_at_any_step(A, m, rate, n):
    """A bond stretched at a constant rate its creep outruns flows at the stress where the law's creep
    rate equals the stretch rate, A sigma^m = eps_dot, whatever the step (10 to 1000 steps over 0.1 ms,
    relative creep per step 0.7 to 700). The split (whole increment first, then relaxing: creep_relax of
    the trial stress each step) ends its steps at a stress that depends on dt instead: 0 of the flow
    stress at 10 and 100 steps, 0.67 of it at 1000, for alpha-alumina's A and m. Checked once the transient has gone: 40 x the
    decay time of a disturbance, sigma_ss / (m E eps_dot). Tolerance 1e-7: the strain's round-off
    (L - L0 of a 1 mm bond stretched by 0.01 %: 4e-12 of it, times E eps / sigma_ss ~ 1e3)."""
    params = CreepBondParams(E, NU, creep_A=A, creep_m=m)
    flow = (rate / A) ** (1.0 / m)
    dt = 1e-4 / n
    assert E * A * dt * flow ** (m - 1.0) > 1e-3  # the loaded step is what is tested
    settled = max(40 * flow / (min(m, 1.0) * E * rate), 3 * dt)  # and from the third step on: the
    # first step from rest lands within 3 % of the flow stress, then each step takes R'(s) of what is left
    x, b = pair()
    checked = 0
    for k in range(1, n + 1):
        x[1, 0] = L0 * (1 + rate * k * dt)
        step(x, b, params, dt)
        if k * dt >= settled:
            assert b.sigma_n[0] == pytest.approx(flow, rel=1e-7), k
            checked += 1
    assert checked >= n // 2


def test_linear_maxwell_under_a_constant_rate_is_exact_at_coarse_steps():
    """m = 1: sigma(t) = E eps_dot tau (1 - e^(-t/tau)), tau = 1/(E A), at every step of a run with
    10 steps per tau (the loaded step is the exact exponential integrator there; tolerance: round-off)."""
    A, rate = 1e-6, 10.0
    params = CreepBondParams(E, NU, creep_A=A, creep_m=1.0)
    tau = 1.0 / (E * A)
    dt = tau / 10
    x, b = pair()
    for k in range(1, 60):
        x[1, 0] = L0 * (1 + rate * k * dt)
        step(x, b, params, dt)
        assert b.sigma_n[0] == pytest.approx(E * rate * tau * -math.expm1(-k * dt / tau), rel=1e-11), k


def test_shear_flow_under_a_constant_sliding_rate_is_the_laws():
    """The same for the shear displacement: particle j slides past i at speed v, the bond's shear strain
    rate v / L0 flows at tau = ((v / L0) / A)^(1/m) (the law on tau = |u_t| G / L0, Eqs. 9-12)."""
    A, m, v = 0.3, 0.16, 5e-4
    params = CreepBondParams(E, NU, creep_A=A, creep_m=m)
    dt = 1e-6
    x, b = pair()
    vel = np.zeros_like(x)
    vel[1, 1] = v
    for k in range(1, 40):
        x[1, 1] = v * k * dt
        step(x, b, params, dt, v=vel)
    tau = np.linalg.norm(b.ut[0]) * G / L0
    assert tau == pytest.approx(((v / L0) / A) ** (1.0 / m), rel=1e-6)


@pytest.mark.parametrize("m", [0.1, 0.16, 0.5, 1.0, 3.0])
@pytest.mark.parametrize("y", [1e-6, 9.99e-4, 1.001e-3, 0.5, 3.0])
def test_loaded_step_weight_against_its_closed_form(m, y):
    """psi = (1 - rho)/y with rho = (1 - (1-m) y)^(1/(1-m)) (e^-y for m = 1; 0 once fully relaxed, as
    at y = 3 for m = 0.1 to 0.5), the exact relaxation ratio of one step: the kernel's series below
    y = 1e-3 and its expm1/log1p form above, both within 1e-11 (the series' omitted y^4 terms: 7.8e-12
    for m = 3 at y = 1e-3) of the closed form evaluated here in extended precision. Its derivatives
    (they steer and stop the loaded step's Newton) against central differences of that closed form
    (h = 1e-12 y, 60 digits: exact to far below the tolerances): psi' within 1e-7 (the series' omitted
    4 C4 y^3) and psi'' within 1e-4 (12 C4 y^2: psi'' only sizes Newton's remaining error) or 1e-6
    absolute (m = 0.5, where psi = 1 - y/4 and psi'' = 0: the closed form's cancellation just above
    y = 1e-3, round-off over y^2)."""
    from decimal import Decimal, localcontext

    from icebond.micro.laws.creep_bond import _psi, _psi_given_rho

    with localcontext() as ctx:
        ctx.prec = 60
        M = Decimal(m)

        def psi(Y):
            if m == 1.0:
                rho = (-Y).exp()
            else:
                inner = 1 - (1 - M) * Y
                rho = (inner.ln() / (1 - M)).exp() if inner > 0 else Decimal(0)
            return (1 - rho) / Y

        Y = Decimal(y)
        h = Y * Decimal("1e-12")
        exact = float(psi(Y))
        d1 = float((psi(Y + h) - psi(Y - h)) / (2 * h))
        d2 = float((psi(Y + h) - 2 * psi(Y) + psi(Y - h)) / (h * h))
        rho_exact = 1 - psi(Y) * Y
    p, dp, d2p = _psi(y, m)
    assert p == pytest.approx(exact, rel=1e-11, abs=0)
    assert dp == pytest.approx(d1, rel=1e-7, abs=0)
    assert d2p == pytest.approx(d2, rel=1e-4, abs=1e-6)
    if y >= 1e-3:
        # from a caller's rho rounded to double (as R(s)/s is): 1 - rho carries rho's round-off, relative
        # to psi = (1 - rho)/y about eps rho / (1 - rho) <= 2.2e-16 / 1e-3 at y >= 1e-3: within 1e-12
        rho = float(rho_exact)
        p2, dp2, d2p2 = _psi_given_rho(y, m, rho, 1.0 - rho)
        assert p2 == pytest.approx(exact, rel=1e-12, abs=0)
        assert dp2 == pytest.approx(d1, rel=1e-7, abs=0)
        assert d2p2 == pytest.approx(d2, rel=1e-4, abs=1e-6)


@pytest.mark.parametrize("m", [0.1, 0.16, 0.5, 3.0])
def test_loaded_step_newton_within_its_stated_accuracy(m):
    """creep_normal (kernel: thresholds instead of x per bond, Newton stopped by its error estimate)
    against the twin's bracketing to round-off on 2000 random steps across the regimes (old stress
    1e-3 to 1e7 Pa, increments 1e-4 to 3 times it of either sign, relative creep of one step 1e-4 to
    1e4): the loaded step's |s| within the stated 1e-8 of |s|, the split to round-off (the twin's psi by
    expm1 / log1p: where the step ends in a near-cancellation, |s| << |d|, a psi off by round-off over y
    moved the twin's |s| by 4e-8)."""
    from creep_bond_reference import _creep_step_py

    from icebond.micro.laws.creep_bond import creep_normal, creep_power_tables, creep_thresholds

    rng = np.random.default_rng(11)
    tables = creep_power_tables(m)
    worst = 0.0
    for _ in range(2000):
        s_old = 10.0 ** rng.uniform(-3, 7) * rng.choice([-1.0, 1.0])
        d = abs(s_old) * 10.0 ** rng.uniform(-4, 0.5) * rng.choice([-1.0, 1.0])
        k_dt = 10.0 ** rng.uniform(-4, 4) * abs(s_old) ** (1.0 - m)  # x at the old stress
        split, gone = creep_thresholds(k_dt, m)
        got = creep_normal(s_old + d, s_old, k_dt, m, abs(s_old) + abs(d), split, gone, *tables)
        want = float(_creep_step_py(np.array([s_old]), np.array([d]), k_dt, m)[0])
        worst = max(worst, abs(got - want) / max(abs(want), 1e-300))
        assert got == pytest.approx(want, rel=1e-8, abs=1e-12 * (abs(s_old) + abs(d))), (s_old, d, k_dt)
    # the error estimate stopped Newton short of round-off somewhere (worst 4.8e-9 to 4.9e-9 for these m):
    # a Newton that always ran to round-off would leave ~1e-15, and the check of its stopping rule nothing
    assert worst > 1e-10
