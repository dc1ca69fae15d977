"""Punch drivers and probes: stress servo (creep), strain hold (relaxation), lateral strain, confinement."""

import numpy as np
import pytest

from icebond.micro import compression
from icebond.micro.drivers import BAND, LateralProbe
from icebond.micro.paper.presets import paper_case


def small(**loading):
    c = paper_case("polyethylene", "high", 100, scale=0.6)
    c.output.progress = False
    c.output.curve_points = 400
    c.loading.end_strain = None
    for k, v in loading.items():
        setattr(c.loading, k, v)
    return c


def test_stress_servo_holds_the_target_while_the_specimen_creeps():
    target = 1.0e6
    res = compression.run(small(control="stress", target_stress=target, ramp_time=4e-3, end_time=10e-3))
    c = res.curve
    hold = c["time_s"] > 6e-3
    assert np.mean(c["stress_Pa"][hold]) == pytest.approx(target, rel=0.01)
    assert np.std(c["stress_Pa"][hold]) < 0.03 * target
    # and the specimen creeps under the constant load (the bonds' Norton law)
    e = c["strain"][hold]
    assert e[-1] > e[0] * 1.01


def test_stress_servo_holds_a_low_load_on_heavy_particles_without_a_limit_cycle():
    """0.1 MPa with x 100 masses: the loop's time constant (BAND H strain / v_max) is far shorter than
    a wave transit of the heavy specimen; with BAND the servo swings the punch between +-v_max and the
    mean load misses the target (measured before the bound: 37 % low, the punch at v_max throughout
    the hold). With the band widened to TAU_WAVES wave transits (8.6 x BAND here) it holds the target
    from 10 ms on within 1 % on average (measured 0.50 %), 1.5 % at most (0.91 %), the punch below
    0.2 v_max (0.095): creeping, not cycling."""
    target = 1.0e5
    case = small(control="stress", target_stress=target, ramp_time=1e-3, end_time=20e-3, density_scaling=100.0)
    test = compression.build(case)
    speeds = []
    test.sim.add("speed", 10, lambda s: speeds.append((s.time, abs(s.walls.vel[test.punch, 2]))))
    c = compression.run(case, test=test).curve
    assert test.servo.band > 2.0 * BAND
    hold = c["time_s"] > 10e-3
    assert np.mean(c["stress_Pa"][hold]) == pytest.approx(target, rel=1e-2)
    assert np.max(np.abs(c["stress_Pa"][hold] - target)) < 0.015 * target
    assert max(v for t, v in speeds if t > 10e-3) < 0.2 * case.loading.punch_velocity


def test_stress_servo_keeps_its_band_where_the_loop_is_slow_enough(monkeypatch):
    """Above the bound the band stays BAND: the curve is bit for bit the one without the bound."""
    from icebond.micro import drivers

    case = dict(control="stress", target_stress=1.0e6, ramp_time=4e-3, end_time=6e-3)
    test = compression.build(small(**case))
    bounded = compression.run(small(**case), test=test).curve
    assert test.servo.band == BAND
    monkeypatch.setattr(drivers, "TAU_WAVES", 0.0)
    free = compression.run(small(**case)).curve
    for k in ("stress_Pa", "strain"):
        np.testing.assert_array_equal(bounded[k], free[k])


def test_a_widened_servo_band_survives_a_restart(tmp_path):
    """The band is fixed once, at half the load: a run cut after that and restarted from its checkpoint
    must go on with the same band (restored at BAND it would cycle again; t_i is restored, so the band
    is not computed a second time)."""
    c = small(control="stress", target_stress=1.0e5, ramp_time=1e-3, end_time=6e-3, density_scaling=100.0)
    test = compression.build(c)
    test.sim.add_timed("ctrl-c", 0.5 * test.t_end, lambda sim: (_ for _ in ()).throw(KeyboardInterrupt))
    with pytest.raises(KeyboardInterrupt):
        compression.run(c, out=tmp_path / "cut", test=test)
    assert test.servo.band > 2.0 * BAND  # widened before the cut
    res = compression.run(
        small(control="stress", target_stress=1.0e5, ramp_time=1e-3, end_time=6e-3, density_scaling=100.0),
        out=tmp_path / "cut",
        restart=True,
    )
    assert res.test.servo.band == test.servo.band


def test_restart_of_a_density_scaled_run_is_bit_identical(tmp_path):
    """x 100 masses, fixed step: the cut falls on a step at which the curve is sampled too; the exception
    ended that step before its sample, and the restart catches the sample up (Operation.last_step in the
    checkpoint) instead of losing it (it lost it: 0.24 % of the peak after the cut)."""
    compression.run(small(end_time=6e-3, density_scaling=100.0), out=tmp_path / "full")
    c = small(end_time=6e-3, density_scaling=100.0)
    test = compression.build(c)
    test.sim.add_timed("ctrl-c", 0.5 * test.t_end, lambda sim: (_ for _ in ()).throw(KeyboardInterrupt))
    with pytest.raises(KeyboardInterrupt):
        compression.run(c, out=tmp_path / "cut", test=test)
    compression.run(small(end_time=6e-3, density_scaling=100.0), out=tmp_path / "cut", restart=True)
    assert (tmp_path / "cut" / "curve.csv").read_bytes() == (tmp_path / "full" / "curve.csv").read_bytes()


def test_end_strain_stops_a_creep_test():
    res = compression.run(
        small(control="stress", target_stress=1.0e6, ramp_time=4e-3, end_time=50e-3, end_strain=0.012)
    )
    assert res.curve["strain"][-1] == pytest.approx(0.012, abs=5e-4)
    assert res.curve["time_s"][-1] < 49e-3


def test_strain_hold_keeps_the_strain_and_the_stress_relaxes_only_with_creep():
    creep = compression.run(small(hold_strain=0.008, end_time=10e-3)).curve
    case = small(hold_strain=0.008, end_time=10e-3)
    case.bond_material.law, case.bond_material.creep_A = "elastic", 0.0
    elastic = compression.run(case).curve
    for c in (creep, elastic):
        held = c["strain"] >= 0.008 - 1e-12
        assert np.allclose(c["strain"][held], 0.008, rtol=0, atol=1e-12)
    h = creep["time_s"] > 5e-3
    s = creep["stress_Pa"][h]
    assert s[-1] < 0.8 * s[0]  # Norton relaxation of the bonds
    s = elastic["stress_Pa"][elastic["time_s"] > 5e-3]
    assert abs(s[-1] - s[0]) < 0.03 * s[0]  # no creep: the held specimen keeps its stress


def test_lateral_probe_measures_a_homogeneous_radial_strain():
    test = compression.build(small(end_time=1e-5))
    sim = test.sim
    probe = LateralProbe(sim.p.x.copy(), test.specimen)
    assert probe.selected.sum() > 5
    sim.p.x[:, :2] *= 1.0 + 2.5e-3
    assert probe.lateral_strain(sim) == pytest.approx(2.5e-3, rel=1e-9)


def test_confined_compression_has_lateral_stress_and_no_lateral_strain(tmp_path):
    case = small(end_strain=0.006, lateral_wall=True)
    free = compression.run(small(end_strain=0.006)).curve
    conf = compression.run(case, out=tmp_path).curve
    # the wall holds the specimen through Hertz contacts, which start with zero stiffness: at small
    # strains the confinement is compliant, so the lateral strain is reduced, not suppressed
    ls = conf["lateral_stress_Pa"]
    assert ls[-1] > 0.01 * conf["stress_Pa"][-1] and np.all(np.diff(ls[len(ls) // 4 :]) > -0.05 * ls[-1])
    assert abs(conf["lateral_strain"][-1]) < 0.95 * abs(free["lateral_strain"][-1])
    assert conf["stress_Pa"][-1] > free["stress_Pa"][-1]  # confinement stiffens
    header = (tmp_path / "lateral.csv").read_text().splitlines()[0]
    assert header == "time_s,lateral_strain,lateral_stress_Pa"


def test_lateral_probe_uses_the_axis_of_an_imported_packing(tmp_path):
    test = compression.build(small(end_time=1e-5))
    x, r = test.sim.p.x.copy(), test.sim.p.r.copy()
    x[:, 0] += 7e-3  # the same specimen, off the origin
    np.savetxt(tmp_path / "p.csv", np.column_stack([x, r]), delimiter=",", header="x,y,z,r", comments="")
    case = small(end_time=1e-5, lateral_wall=True)
    case.packing.file = str(tmp_path / "p.csv")
    moved = compression.build(case)
    assert moved.specimen.axis_xy[0] == pytest.approx(7e-3, abs=2e-4)
    k = moved.sim.walls.index("lateral")
    assert moved.sim.walls.geom[k, 0] == pytest.approx(moved.specimen.axis_xy[0])
    sim = moved.sim
    ax = np.array(moved.specimen.axis_xy)
    sim.p.x[:, :2] = ax + (sim.p.x[:, :2] - ax) * (1.0 + 1.5e-3)
    assert moved.probe.lateral_strain(sim) == pytest.approx(1.5e-3, rel=1e-9)
