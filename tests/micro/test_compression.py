"""Uniaxial compression end to end: force-free start, CLI outputs (and the API's curve bit for bit), the
modulus against the bond network's affine estimate, external files, time-step guard, blow-up detection,
interrupted runs."""

import json
import math
import time
import xml.etree.ElementTree as ET

import numpy as np
import pytest

from icebond.micro import compression
from icebond.micro.case import CaseError, case_to_toml
from icebond.micro.cli import main as micro_main
from icebond.micro.laws.creep_bond import CreepBondParams
from icebond.micro.laws.hertz_mindlin import ContactMaterial, pair_table
from icebond.micro.paper.presets import paper_case
from icebond.micro.simulation import Simulation, SimulationError
from icebond.micro.state import Bonds, Particles, Walls


def small_case(**loading):
    c = paper_case("sand", "high", 100, scale=0.25)
    c.output.progress = False
    c.output.vtk_frames = 3
    c.output.curve_points = 50
    c.loading.end_strain = loading.pop("end_strain", 0.004)
    for k, v in loading.items():
        setattr(c.loading, k, v)
    return c


@pytest.mark.parametrize("contact_bonded", [True, False])
def test_fresh_specimen_starts_force_free(contact_bonded):
    case = small_case()
    case.bonding.contact_between_bonded = contact_bonded
    test = compression.build(case)
    sim = test.sim
    sim.walls.vel[:] = 0.0  # hold the punch: only what the generator left can act
    sim.run(1)
    bm = case.bond_material
    # what is left are Hertz forces of overlaps below max_overlap (1e-7 m, the reference code's
    # target): below 2 % of the force that breaks one bond, and nothing at all without contact
    breaking = bm.normal_strength * math.pi * bm.diameter**2 / 4
    fmax = np.abs(sim.p.f).max()
    assert fmax < 0.02 * breaking
    if not contact_bonded:
        assert fmax < 1e-12 * breaking
    assert sim.b.n > 0 and sim.broken_bonds() == 0


def _read_curve(path):
    lines = path.read_text().splitlines()
    return lines[0], np.array([[float(v) for v in ln.split(",")] for ln in lines[1:]])


def test_cli_run_writes_curve_summary_and_paraview_series(tmp_path):
    case = small_case()
    cfile = tmp_path / "case.toml"
    cfile.write_text(case_to_toml(case))
    out = tmp_path / "out"
    assert micro_main(["run", str(cfile), "--out", str(out), "--no-progress"]) == 0
    header, data = _read_curve(out / "curve.csv")
    assert header == "time_s,strain,stress_Pa,broken_bonds"
    # strain is the punch displacement over the initial height: v t / H0
    np.testing.assert_allclose(
        data[:, 1], data[:, 0] * case.loading.punch_velocity / case.packing.specimen_height, rtol=1e-9
    )
    assert data[-1, 1] == pytest.approx(case.loading.end_strain, rel=0.01)
    assert data[-1, 2] > 0  # compression positive
    s = json.loads((out / "summary.json").read_text())
    for k in (
        "n_particles",
        "n_bonds",
        "n_broken_bonds",
        "youngs_modulus_Pa",
        "breakage_stress_Pa",
        "breakage_strain",
        "steps",
        "dt_s",
        "wall_seconds",
    ):
        assert k in s
    assert s["peak_stress_Pa"] == pytest.approx(data[:, 2].max())
    # 0.4 % strain, still rising, no bond broken: it has not failed, so there is no breakage stress
    assert s["failed"] is False and s["breakage_stress_Pa"] is None and s["breakage_strain"] is None
    import pyvista as pv

    for name, field in (("particles", "intact_bonds"), ("bonds", "normal_stress_Pa")):
        root = ET.parse(out / f"{name}.pvd").getroot()
        sets = root.findall("./Collection/DataSet")
        assert len(sets) == 4  # the initial frame and three more
        times = [float(d.get("timestep")) for d in sets]
        assert times == sorted(times) and times[0] == 0.0
        mesh = pv.read(out / sets[-1].get("file"))
        assert field in mesh.array_names
    walls = np.genfromtxt(out / "walls.csv", delimiter=",", names=True)
    assert walls.dtype.names == (
        "time_s",
        "base_fx_N",
        "base_fy_N",
        "base_fz_N",
        "punch_fx_N",
        "punch_fy_N",
        "punch_fz_N",
    )
    # quasi-static: the base carries what the punch pushes (inertia is small), once loaded
    late = slice(len(walls) // 2, None)
    assert np.mean(walls["punch_fz_N"][late] + walls["base_fz_N"][late]) < 0.05 * np.mean(walls["punch_fz_N"][late])
    np.testing.assert_allclose(
        walls["punch_fz_N"] / (math.pi * case.packing.specimen_diameter**2 / 4), data[:, 2], rtol=1e-12
    )
    bonds = pv.read(out / sets[-1].get("file"))
    assert s["n_broken_bonds"] == 0 and bonds.n_cells == s["n_bonds"]
    assert {"creep_strain", "bond_id"} <= set(bonds.array_names)


def test_modulus_of_the_bond_network_is_its_affine_estimate_and_contacts_stiffen_sand():
    """Young's modulus of the curve against the affine (Voigt) estimate of the bond network computed
    from the packing alone (tests/reference/affine_modulus.py).  Without contact forces between bonded particles
    the bonds alone carry the load (no other pair touches at 0.4 % strain): the affine estimate is
    their upper bound up to the end layers ((H/(H-2r))^2 = 1.31 at most here), non-affine relaxation
    and the little bond creep at 8 1/s lower it; measured E / E_aff = 0.978, 0.944, 0.984 for seeds
    0, 1, 2.  The band 0.85-1.05 catches any factor error in the bond springs, the stress or the strain.
    With contacts (the default) the quartz grains, 200x stiffer than the ice, carry most of it:
    measured 2.7-2.8 E_aff (seeds 0-2)."""
    from affine_modulus import affine_youngs_modulus

    case = small_case()
    case.output.vtk_frames = 0
    case.bonding.contact_between_bonded = False
    test = compression.build(case)
    e_aff = affine_youngs_modulus(test)
    off = compression.run(case, test=test).summary
    assert off["n_broken_bonds"] == 0
    assert 0.85 < off["youngs_modulus_Pa"] / e_aff < 1.05, off["youngs_modulus_Pa"] / e_aff
    case.bonding.contact_between_bonded = True
    on = compression.run(case).summary
    assert on["youngs_modulus_Pa"] > 2.0 * e_aff


def test_python_api_gives_the_cli_curve(tmp_path):
    """`icebond micro run case.toml --out DIR` (the installed command's entry point) and
    compression.run(case) give the same curve bit for bit: the case survives the TOML round trip exactly
    and curve.csv prints repr(float), which parses back to the same double (micro/output.py)."""
    from icebond.coupling.cli import main as icebond_main

    case = small_case()
    res = compression.run(case)
    cfile = tmp_path / "case.toml"
    cfile.write_text(case_to_toml(small_case()))
    out = tmp_path / "o"
    assert icebond_main(["micro", "run", str(cfile), "--out", str(out), "--no-progress"]) == 0
    header, data = _read_curve(out / "curve.csv")
    assert header.split(",") == ["time_s", "strain", "stress_Pa", "broken_bonds"]
    assert data.shape == (len(res.curve["time_s"]), 4) and data.shape[0] > 40
    for col, key in enumerate(header.split(",")):
        np.testing.assert_array_equal(data[:, col], res.curve[key], err_msg=key)
    s = json.loads((out / "summary.json").read_text())
    for key in ("n_particles", "n_bonds", "steps", "dt_s", "youngs_modulus_Pa", "peak_stress_Pa"):
        assert s[key] == res.summary[key], key
    assert res.summary["n_bonds"] > 0 and res.curve["stress_Pa"].max() > 0


def test_external_packing_and_bond_files(tmp_path):
    rng = np.random.default_rng(0)
    # a 2x2x4 column of touching spheres, bonded along the column
    r = 0.9e-3
    x = np.array([[i, j, k] for k in range(4) for j in range(2) for i in range(2)], float) * 2 * r + r
    x[:, :2] -= 2 * r
    x += rng.normal(0, 1e-9, x.shape)
    np.savetxt(
        tmp_path / "p.csv", np.column_stack([x, np.full(len(x), r)]), delimiter=",", header="x,y,z,r", comments=""
    )
    bonds = np.array([[a, a + 4] for a in range(12)])
    np.savetxt(tmp_path / "b.csv", bonds, delimiter=",", header="i,j", comments="", fmt="%d")
    case = small_case()
    case.packing.file = "p.csv"
    case.bonding.file = "b.csv"
    case.base_dir = str(tmp_path)
    text = case_to_toml(case)
    (tmp_path / "case.toml").write_text(text)
    from icebond.micro.case import load_case

    loaded = load_case(tmp_path / "case.toml")
    test = compression.build(loaded)
    assert test.sim.p.n == 16 and test.sim.b.n == 12
    assert test.specimen.z_top == pytest.approx(x[:, 2].max() + r)
    assert test.sim.walls.geom[test.punch, 2] == pytest.approx(test.specimen.z_top)
    (tmp_path / "b.csv").write_text("i,j\n0,99\n")
    with pytest.raises(CaseError, match="bond index out of range"):
        compression.build(load_case(tmp_path / "case.toml"))
    (tmp_path / "p.csv").write_text("x,y,r\n0,0,1\n")
    with pytest.raises(CaseError, match="expected columns x,y,z,r"):
        compression.build(load_case(tmp_path / "case.toml"))


def test_too_large_time_step_is_refused_with_the_proposal():
    case = small_case()
    test = compression.build(case)
    dtp = test.time_step["proposed_time_step_s"]
    case.loading.time_step = 10 * dtp
    with pytest.raises(CaseError, match=r"\[loading\] time_step = .* expected at most 2.5 x the proposed"):
        compression.build(case)
    case.loading.time_step = 2 * dtp  # within the safety factor: accepted
    assert compression.build(case).sim.dt == 2 * dtp


def test_blow_up_stops_with_a_message():
    x = np.array([[0.0, 0.0, 0.0], [1.0e-3, 0.0, 0.0]])
    p = Particles.spheres(x, np.array([0.5e-3, 0.5e-3]), 1000.0)
    b = Bonds.create(p.x, [[0, 1]], 0.5e-3)
    p.x[1, 0] *= 1.05  # stretched bond, and a time step far above its critical step
    sim = Simulation(
        p,
        b,
        Walls.build([]),
        pair_table([ContactMaterial(1e9, 0.3, 0.3, 0.0, 0.5)], []),
        CreepBondParams(3.5e8, 0.31).packed(),
        dt=1e-4,
        dt_proposed=1e-7,
    )
    with pytest.raises(SimulationError, match=r"blew up at step \d+ .*time step 0.0001 s is above the proposed"):
        sim.run(1000)


def test_interrupted_run_still_writes_results(tmp_path):
    case = small_case(end_strain=0.01)
    test = compression.build(case)

    def interrupt(sim):
        raise KeyboardInterrupt

    test.sim.add("ctrl-c", 300, interrupt)
    with pytest.raises(KeyboardInterrupt):
        compression.run(case, out=tmp_path, test=test)
    s = json.loads((tmp_path / "summary.json").read_text())
    assert s["completed"] is False and s["steps"] == 300
    _, data = _read_curve(tmp_path / "curve.csv")
    assert data[-1, 0] == pytest.approx(300 * s["dt_s"])  # the curve reaches the moment of the interrupt
    assert not list(tmp_path.glob(".*.tmp"))


def test_restart_from_checkpoint_reproduces_the_uninterrupted_run(tmp_path):
    full = compression.run(small_case(end_strain=0.004))
    case = small_case(end_strain=0.004)
    test = compression.build(case)
    test.sim.add("slow", 650, lambda sim: time.sleep(0.6) if sim.step == 650 else None)
    test.sim.add("ctrl-c", 700, lambda sim: (_ for _ in ()).throw(KeyboardInterrupt))
    with pytest.raises(KeyboardInterrupt):
        compression.run(case, out=tmp_path, test=test)
    assert (tmp_path / "checkpoint.npz").is_file()
    res = compression.run(small_case(end_strain=0.004), out=tmp_path, restart=True)
    assert res.summary["completed"] and res.summary["steps"] == full.summary["steps"]
    # the wall time counts the interrupted segment too (it slept 0.6 s), not only the last process
    assert res.summary["restarts"] == 1
    assert res.summary["wall_seconds"] >= res.summary["wall_seconds_this_segment"] + 0.6
    for k in ("time_s", "strain", "stress_Pa", "broken_bonds"):
        np.testing.assert_array_equal(res.curve[k], full.curve[k])
    assert not (tmp_path / "checkpoint.npz").exists()  # a finished run leaves no checkpoint
    other = small_case(end_strain=0.004)
    other.bond_material.normal_strength *= 2
    test = compression.build(other)
    test.sim.add("ctrl-c", 100, lambda sim: (_ for _ in ()).throw(KeyboardInterrupt))
    with pytest.raises(KeyboardInterrupt):
        compression.run(other, out=tmp_path, test=test)
    with pytest.raises(CaseError, match="checkpoint of another case"):
        compression.run(small_case(end_strain=0.004), out=tmp_path, restart=True)


def test_lateral_strain_is_undefined_once_the_specimen_has_come_apart(tmp_path):
    """After failure the fragments fly off (the issue saw 342 % "lateral strain"): lateral.csv carries
    NaN from the first sample after the peak below 80 % of it on, measured values before."""
    from icebond.micro.compression import run

    c = paper_case("polyethylene", "high", 100, scale=0.7)  # 73 particles, breaks at ~4 % strain
    c.loading.end_strain = 0.06
    c.output.progress = False
    c.output.vtk_frames = 2
    res = run(c, out=tmp_path)
    assert res.summary["failed"]
    stress = np.asarray(res.curve["stress_Pa"])
    lat_raw = np.asarray(res.test.curve["lateral_strain"])  # as measured
    ip = int(np.argmax(stress))
    k = ip + int(np.flatnonzero(stress[ip:] < 0.8 * stress[ip])[0])
    rows = np.genfromtxt(tmp_path / "lateral.csv", delimiter=",", names=True)
    assert np.isnan(rows["lateral_strain"][k:]).all() and np.isfinite(rows["lateral_strain"][:k]).all()
    assert np.array_equal(rows["lateral_strain"][:k], lat_raw[:k])
    assert np.isfinite(lat_raw[k:]).all()  # measured all along; only the reported value is withdrawn
    # the VTK bonds of the last frame: the intact network in bonds.pvd, the broken bonds apart, stress-free
    import pyvista as pv

    last = {
        name: pv.read(
            tmp_path / ET.parse(tmp_path / f"{name}.pvd").getroot().findall("./Collection/DataSet")[-1].get("file")
        )
        for name in ("bonds", "broken_bonds")
    }
    n_broken = res.summary["n_broken_bonds"]
    assert n_broken > 0 and last["broken_bonds"].n_cells == n_broken
    assert last["bonds"].n_cells == res.summary["n_bonds"] - n_broken
    assert (
        "normal_stress_Pa" in last["bonds"].array_names and "normal_stress_Pa" not in last["broken_bonds"].array_names
    )
    ids = np.concatenate([last["bonds"]["bond_id"], last["broken_bonds"]["bond_id"]])
    assert np.array_equal(np.sort(ids), np.arange(res.summary["n_bonds"]))


def test_plane_capacity_counts_the_bonds_across_the_weakest_plane():
    """Two layers of 3 x 3 particles, the 9 vertical bonds between them cross every plane between the
    layers: capacity = 9 sigma_max pi d^2 / 4 / area there; a plane that only the 4 bonds of a third,
    sparser layer cross is the weakest."""
    from icebond.micro.compression import plane_capacity

    xy = np.array([(i, j) for i in range(3) for j in range(3)], dtype=float) * 1e-3
    x = np.vstack([np.c_[xy, np.zeros(9)], np.c_[xy, np.full(9, 1e-3)], np.c_[xy[:4], np.full(4, 2e-3)]])
    pairs = np.array([(k, k + 9) for k in range(9)] + [(9 + k, 18 + k) for k in range(4)])
    d, sigma, area = np.full(len(pairs), 0.5e-3), 3.5e6, 1.0e-5
    got = plane_capacity(x, pairs, d, sigma, area, 0.0, 1e-3)  # planes inside the first gap only
    assert got["plane_capacity_bonds"] == 9
    assert got["plane_capacity_Pa"] == pytest.approx(9 * sigma * np.pi * 0.25e-6 / 4 / area, rel=1e-12)
    got = plane_capacity(x, pairs, d, sigma, area, 0.0, 2.1e-3)  # planes across both gaps
    assert got["plane_capacity_bonds"] == 4
    assert plane_capacity(x, pairs, d, np.inf, area, 0.0, 1e-3)["plane_capacity_Pa"] is None


def test_the_creep_diagnostic_says_when_the_bonds_relax_within_the_loading():
    """The 44-particle polyethylene specimen at the low rate: with the paper's A (sigma in Pa) the creep
    rate of the RMS bond stress at the peak stays below the loading rate; with A x 100 the bonds relax
    within the loading (the ratio above 1) and carry far less; elastic bonds do not creep at all."""
    from icebond.micro.compression import run
    from icebond.micro.paper.presets import paper_case

    out = {}
    for label, A, law in (("paper", 0.1, "creep"), ("fast", 10.0, "creep"), ("elastic", 0.0, "elastic")):
        case = paper_case("polyethylene", "low", 100, scale=0.6, end_strain=0.005)
        case.bond_material.creep_A, case.bond_material.law = A, law
        case.output.vtk_frames = 0
        out[label] = run(case, progress=False).summary
    assert out["paper"]["bonds_relaxed"] is False and 0.0 < out["paper"]["creep_to_loading_rate_at_peak"] < 1.0
    assert out["fast"]["bonds_relaxed"] is True and out["fast"]["creep_to_loading_rate_at_peak"] > 1.0
    assert out["fast"]["bond_stress_rms_at_peak_Pa"] < 0.1 * out["paper"]["bond_stress_rms_at_peak_Pa"]
    assert out["elastic"]["bond_creep_rate_at_peak_per_s"] == 0.0 and out["elastic"]["bonds_relaxed"] is False
    assert out["paper"]["loading_rate_per_s"] == pytest.approx(4.0e-3 / (0.016 * 0.6), rel=1e-12)
