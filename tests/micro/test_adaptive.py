"""The adaptive time step, stop after the peak and the reading of the creep coefficient's unit.

The stiffness the adaptive step sums is checked against the Hertz contact's own force law (a finite
difference of the force kernel, not the formula retyped); the adaptive run against the fixed step on
a small specimen; the restart under adaptive stepping bit for bit.
"""

import math

import numpy as np
import pytest
from timestep_reference import contact_stiffness_sums_reference, stiffness_time_step_reference

from icebond.micro import compression
from icebond.micro.laws.creep_bond import creep_bond_forces
from icebond.micro.laws.hertz_mindlin import ContactMaterial, pair_contact_forces, pair_table
from icebond.micro.neighbours import find_pairs
from icebond.micro.paper.presets import paper_case
from icebond.micro.state import Bonds, Particles, Walls
from icebond.micro.system import bond_params
from icebond.micro.timestep import (
    ADAPTIVE_SAFETY,
    LADDER_STEPS,
    LIMITS,
    contact_stiffness_sums,
    largest_speed_squared,
    stiffness_time_step,
)

GLASS = ContactMaterial(7.23e10, 0.22, 0.4, 0.05, 0.1)
STEEL = ContactMaterial(2.1e11, 0.3, 0.45, 0.05, 0.1)


def small(control="adaptive", end_strain=0.004, **loading):
    c = paper_case("sand", "high", 100, scale=0.25, end_strain=end_strain)
    c.output.progress = False
    c.output.vtk_frames = 0
    c.output.curve_points = 60
    c.loading.time_step_control = control
    for k, v in loading.items():
        setattr(c.loading, k, v)
    return c


def test_contact_stiffness_is_the_slope_of_the_hertz_force():
    r = 0.85e-3
    table = pair_table([GLASS], [STEEL])
    for dn in (1e-8, 1e-7, 3e-6):

        def force(d):
            p = Particles.spheres(np.array([[0, 0, 0], [2 * r - d, 0, 0]]), np.array([r, r]), 2500.0)
            pair_contact_forces(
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
                np.array([[0, 1]]),
                np.array([-1]),
                np.zeros(0, dtype=np.bool_),
                np.zeros((1, 3)),
                table,
                True,
                1e-9,
            )
            return p.f[1, 0]

        h = 1e-4 * dn
        slope = (force(dn + h) - force(dn - h)) / (2 * h)
        p = Particles.spheres(np.array([[0, 0, 0], [2 * r - dn, 0, 0]]), np.array([r, r]), 2500.0)
        kt, kr = np.zeros(2), np.zeros(2)
        contact_stiffness_sums(
            p.x,
            p.r,
            p.mat,
            2,
            np.array([[0, 1]]),
            np.array([-1]),
            np.zeros(0, dtype=np.bool_),
            table,
            True,
            np.zeros(0, dtype=np.int64),
            np.zeros((0, 6)),
            np.zeros(0, dtype=np.int64),
            kt,
            kr,
        )
        assert kt[0] == kt[1] == pytest.approx(slope, rel=1e-6)


def test_stiffness_kernel_equals_numpy_reference():
    rng = np.random.default_rng(7)
    n = 80
    x = rng.random((n, 3)) * 3e-3
    r = rng.uniform(0.3e-3, 0.5e-3, n)
    mat = rng.integers(0, 2, n)
    pairs = find_pairs(x, r, 0.0)
    nb = 12
    broken = rng.random(nb) < 0.5
    pair_bond = np.where(rng.random(len(pairs)) < 0.3, rng.integers(0, nb, len(pairs)), -1)
    walls = Walls.build(
        [
            {"name": "base", "kind": "plane", "point": (0, 0, 0.4e-3), "normal": (0, 0, 1), "mat": 2},
            {"name": "lateral", "kind": "cylinder", "center": (1.5e-3, 1.5e-3), "radius": 1.4e-3, "mat": 2},
        ]
    )
    table = pair_table([GLASS, ContactMaterial(1e9, 0.36, 0.45, 0.1, 0.1)], [STEEL])
    out = []
    for kern in (contact_stiffness_sums, contact_stiffness_sums_reference):
        kt, kr = np.zeros(n), np.zeros(n)
        kern(x, r, mat, n - 5, pairs, pair_bond, broken, table, False, walls.kind, walls.geom, walls.mat, kt, kr)
        out.append((kt, kr))
    assert np.count_nonzero(out[0][0]) > n // 2
    for a, b in zip(*out):
        np.testing.assert_allclose(a, b, rtol=1e-12)


def test_time_step_of_a_mass_on_springs_is_the_leapfrog_limit():
    # two free particles of mass m joined by one spring k: the relative motion has omega^2 = 2 k / m
    # (reduced mass m / 2), and leapfrog is stable for omega dt < 2 (at rest: no impact stiffness)
    m, inertia, k = 2.0e-6, 1.0e-12, 3.0e5
    dt, limit = stiffness_time_step(
        np.array([m, m]),
        np.array([inertia] * 2),
        np.array([1e-3] * 2),
        np.array([k, k]),
        np.zeros(2),
        np.zeros(2),
        np.zeros(2),
        2,
        1e9,
        0.0,
    )
    assert LIMITS[limit] == "bonds"
    assert dt == pytest.approx(ADAPTIVE_SAFETY * 2 / math.sqrt(2 * k / m), rel=1e-12)


def test_stiffness_time_step_kernel_is_its_numpy_twin_to_the_last_bit():
    """Rows where bonds, contacts or the impact limit, translation or rotation: the same step and limit
    as the NumPy code the kernel replaced, to the bit (the adaptive runs stay what they were); only the
    first n rows count; no rows give (inf, 0)."""
    rng = np.random.default_rng(7)
    seen = set()
    for trial in range(300):
        n = int(rng.integers(1, 40))
        size = n + 3
        r = rng.uniform(0.5e-3, 1e-3, size)
        mass = 900.0 * 4.0 / 3.0 * np.pi * r**3
        inertia = 0.4 * mass * r**2
        scale = 10.0 ** rng.uniform(2, 6, (4, 1))
        kb_t, kb_r, kc_t, kc_r = rng.uniform(0, 1, (4, size)) * scale * np.array([[1], [1e-6], [1], [1e-6]])
        kb_t[rng.random(size) < 0.3] = 0.0
        kc_t[rng.random(size) < 0.3] = 0.0
        args = (
            mass,
            inertia,
            r,
            kb_t,
            kb_r,
            kc_t,
            kc_r,
            n,
            10.0 ** rng.uniform(8, 10),
            rng.uniform(0, 5) * (trial % 3 > 0),
        )
        got = stiffness_time_step(*args)
        assert got == stiffness_time_step_reference(*args)
        seen.add(got[1])
    assert seen == {1, 2, 3}  # every limit was the answer somewhere
    assert stiffness_time_step(mass, inertia, r, kb_t, kb_r, kc_t, kc_r, 0, 1e9, 1.0) == (math.inf, 0)


def test_largest_speed_squared_of_the_owned_rows():
    v = np.array([[1.0, 2.0, 2.0], [0.0, 0.0, 5.0], [9.0, 0.0, 0.0]])
    assert largest_speed_squared(v, 2) == 25.0 and largest_speed_squared(v, 3) == 81.0
    assert largest_speed_squared(v, 0) == 0.0


def test_adaptive_run_gives_the_fixed_step_curve():
    fixed = compression.run(small("fixed"))
    adapt = compression.run(small("adaptive"))
    f, a = fixed.curve, adapt.curve
    g = np.interp(f["strain"], a["strain"], a["stress_Pa"])
    peak = f["stress_Pa"].max()
    assert np.max(np.abs(g - f["stress_Pa"])) < 0.02 * peak
    s = adapt.summary
    assert s["time_step_control"] == "adaptive" and s["dt_min_s"] <= s["dt_s"] <= s["dt_max_s"]
    # every step the run took is a rung of the ladder dt_ref 2^(j/16)
    sim = adapt.test.sim
    ref = sim.adaptive.dt_ref
    for _, dt, why in sim.adaptive.history:
        j = LADDER_STEPS * math.log2(dt / ref)
        assert abs(j - round(j)) < 1e-9 and why in ("bonds", "contacts", "impact")
    # the run ends at the end strain: the time is the sum of the steps
    assert a["strain"][-1] == pytest.approx(0.004, abs=2 * s["dt_max_s"] * 32e-3 / 4e-3)


def test_restart_under_adaptive_stepping_is_bit_identical(tmp_path):
    full = compression.run(small(), out=tmp_path / "full")
    case = small()
    test = compression.build(case)
    test.sim.add_timed("ctrl-c", 0.4 * test.t_end, lambda sim: (_ for _ in ()).throw(KeyboardInterrupt))
    with pytest.raises(KeyboardInterrupt):
        compression.run(case, out=tmp_path / "cut", test=test)
    res = compression.run(small(), out=tmp_path / "cut", restart=True)
    for k in ("time_s", "strain", "stress_Pa", "broken_bonds", "lateral_strain"):
        np.testing.assert_array_equal(res.curve[k], full.curve[k])
    assert res.summary["steps"] == full.summary["steps"]
    for name in ("curve.csv", "lateral.csv", "walls.csv", "timestep.csv"):
        assert (tmp_path / "cut" / name).read_bytes() == (tmp_path / "full" / name).read_bytes()


def test_bond_sums_are_kept_until_a_bond_breaks_or_the_arrays_change():
    """The adaptive step keeps the bonds' stiffness rows between estimates; a bond that breaks (in place)
    or a replaced array (restart, rebuild, migration) makes it compute them again."""
    from dataclasses import replace

    from icebond.micro.timestep import bond_stiffness_sums

    sim = compression.build(small()).sim
    ad, p, b = sim.adaptive, sim.p, sim.b

    def fresh(b):
        return bond_stiffness_sums(p.mass, p.inertia, b.pairs, b.L0, b.area, b.inertia, b.broken, ad.E, ad.G)

    first = ad.bond_sums(p, b)
    assert ad.bond_sums(p, b) is first  # nothing changed: the same rows
    k = int(b.pairs[0, 0])
    b.broken[0] = True  # breaks in place, as the kernel does it
    after = ad.bond_sums(p, b)
    assert after is not first and after[0][k] < first[0][k]
    for got, want in zip(after, fresh(b)):
        np.testing.assert_array_equal(got, want)
    b2 = replace(b, L0=b.L0 * 2.0)  # a new array, the same broken count
    for got, want in zip(ad.bond_sums(p, b2), fresh(b2)):
        np.testing.assert_array_equal(got, want)
    assert ad.bond_sums(p, b2)[0][k] < after[0][k]


def test_adaptive_refuses_a_fixed_time_step():
    from icebond.micro.case import CaseError

    with pytest.raises(
        CaseError,
        match=r"\[loading\] time_step = 1e-08: expected no time_step with "
        r"time_step_control = 'adaptive'",
    ):
        small(time_step=1e-8).validate("case")


def test_stop_after_peak_ends_the_run_below_that_fraction_of_the_peak():
    # the paper's polyethylene at scale 0.6 (44 particles: brittle near 4 % strain, in about 1 s; the full
    # specimen took 25 s for the same check)
    c = paper_case("polyethylene", "high", 100, end_strain=0.1, scale=0.6)
    c.output.progress = False
    c.output.vtk_frames = 0
    c.loading.time_step_control = "adaptive"
    c.loading.stop_after_peak = 0.5
    res = compression.run(c)
    s, st = res.summary, res.curve["stress_Pa"]
    assert s["stopped_after_peak"] and s["completed"] and s["failed"]
    assert st[-1] < 0.5 * st.max() <= st[-2]  # stopped at the first sample below half the peak
    assert res.curve["strain"][-1] < 0.06 and s["breakage_stress_Pa"] == st.max()
    assert s["n_fragments"] >= 1 and 0 < s["largest_fragment_fraction"] < 1


@pytest.mark.parametrize("unit,rate", [("MPa", 0.1), ("Pa", 0.1 * 1e6**0.1)])
def test_creep_stress_unit_sets_the_rate_at_one_megapascal(unit, rate):
    # A sigma^m with sigma in the case's unit: at 1 MPa the MPa reading creeps at A itself (1/s),
    # the Pa reading at A (10^6)^m
    c = paper_case("polyethylene", "low", 100)
    c.bond_material.creep_stress_unit = unit
    params = bond_params(c.validate("case"))
    E, L0, sigma = params.youngs_modulus, 1e-3, 1.0e6
    x = np.array([[0.0, 0.0, 0.0], [L0, 0.0, 0.0]])
    b = Bonds.create(x.copy(), [[0, 1]], 0.5e-3)
    dt, n = 1e-6, 2000
    zeros = np.zeros_like(x)
    for k in range(1, n + 1):
        # the strain along the constant-stress solution: the bond holds sigma and creeps at its rate
        x[1, 0] = L0 * (1 + sigma / E + rate * k * dt)
        creep_bond_forces(
            x,
            zeros,
            zeros,
            np.zeros_like(x),
            np.zeros_like(x),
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
    assert b.sigma_n[0] == pytest.approx(sigma, rel=1e-3)
    assert b.eps_cr[0] / (n * dt) == pytest.approx(rate, rel=1e-3)


def test_density_scaling_leaves_a_quasi_static_curve_unchanged():
    # inertial number ~1e-4: heavier particles (steps sqrt(10) longer) give the same curve; measured
    # 0.023 % of the peak to 1 % strain here, 0.025 % to 3 % (bench: sand low rate, x100: 0.09 %)
    runs = {}
    for f in (1.0, 10.0):
        c = small("adaptive", end_strain=0.01, density_scaling=f)
        runs[f] = compression.run(c)
    a, b = runs[1.0], runs[10.0]
    g = np.interp(a.curve["strain"], b.curve["strain"], b.curve["stress_Pa"])
    peak = a.curve["stress_Pa"].max()
    assert np.max(np.abs(g - a.curve["stress_Pa"])) < 0.01 * peak
    assert b.summary["steps"] < 0.5 * a.summary["steps"]
    assert b.summary["density_scaling"] == 10.0 and b.summary["inertial_number"] < 1e-3
    # I ~ sqrt(density / stress) at the same peak stress
    assert b.summary["inertial_number"] / a.summary["inertial_number"] == pytest.approx(math.sqrt(10), rel=0.01)


def test_campaign_density_scaling_keeps_the_inertial_number_across_rates():
    from icebond.micro.paper.campaign import campaign_case

    low = campaign_case("sand", "low", 100, scale=0.3, density_scaling=100.0)
    high = campaign_case("sand", "high", 100, scale=0.3, density_scaling=100.0)
    # I ~ punch speed x sqrt(density): 8x the speed at 1/64 the density scaling
    ratio = (
        high.loading.punch_velocity
        / low.loading.punch_velocity
        * math.sqrt(high.loading.density_scaling / low.loading.density_scaling)
    )
    assert low.loading.density_scaling == 100.0 and ratio == pytest.approx(1.0)
    assert campaign_case("sand", "high", 100, scale=0.3, density_scaling=10.0).loading.density_scaling == 1.0
