"""Domain decomposition and task farm on 2 ranks (run by the MPI pass: mpiexec -n 2 ... -m mpi)."""

import numpy as np
import pytest

from icebond.micro import compression
from icebond.micro.batch import run_batch
from icebond.micro.laws.creep_bond import CreepBondParams
from icebond.micro.laws.hertz_mindlin import ContactMaterial, pair_table
from icebond.micro.paper.presets import paper_case
from icebond.micro.parallel import SerialDomain, SlabDomain
from icebond.micro.simulation import Simulation
from icebond.micro.state import Bonds, Particles, Walls

pytestmark = pytest.mark.mpi


@pytest.fixture(scope="module")
def comm():
    from mpi4py import MPI

    c = MPI.COMM_WORLD
    assert c.Get_size() == 2
    return c


def _past_peak_case():
    c = paper_case("polyethylene", "high", 100, scale=0.7)  # 73 particles, breaks at ~4 % strain
    c.loading.end_strain = 0.05
    c.output.progress = False
    return c


def _shared_dir(comm, tmp_path_factory, name):
    """One temporary folder for every rank (made on rank 0)."""
    from pathlib import Path

    return Path(comm.bcast(str(tmp_path_factory.mktemp(name)) if comm.Get_rank() == 0 else None, root=0))


def _run_farm(comm, base, batch_toml):
    """Write base/batch.toml on rank 0 and run it on every rank into base/out."""
    if comm.Get_rank() == 0:
        (base / "batch.toml").write_text(batch_toml)
    comm.Barrier()
    return run_batch(base / "batch.toml", base / "out", comm=comm, progress=lambda s: None)


def _broken_sets(test):
    """Record the set of broken bond ids at every curve sample."""
    sets = []

    def record(sim):
        got = sim.domain.gather_bonds(sim, {"broken": sim.b.broken})
        got = sim.domain.on_root(lambda: got)  # the same on every rank
        sets.append(frozenset(got["gid"][got["broken"]].tolist()))

    test.sim.add("broken", max(1, test.n_end // test.case.output.curve_points), record)
    return sets


def test_two_ranks_give_the_serial_curve_and_broken_bonds_past_the_peak(comm):
    serial_test = compression.build(_past_peak_case(), domain=SerialDomain())
    s_sets = _broken_sets(serial_test)
    serial = compression.run(serial_test.case, test=serial_test)
    par_test = compression.build(_past_peak_case(), domain=SlabDomain(comm))
    p_sets = _broken_sets(par_test)
    par = compression.run(par_test.case, test=par_test)
    s, p = serial.curve, par.curve
    ip = int(np.argmax(s["stress_Pa"]))
    assert 0 < ip < len(s["stress_Pa"]) - 5 and s["stress_Pa"][-1] < 0.5 * s["stress_Pa"][ip]  # past the peak
    assert s["broken_bonds"][ip] > 0
    # micro/parallel.py: "1 rank and K ranks give the same trajectory to the last bit": every sample of
    # the whole curve, before and after the peak, and the same broken bonds (by global id) at every one
    for k in ("time_s", "strain", "stress_Pa", "broken_bonds"):
        assert len(p[k]) == len(s[k]), k
        diff = np.nonzero(p[k] != s[k])[0]
        assert diff.size == 0, (
            f"{k}: first differing row {diff[0]} of {len(s[k])} (peak at {ip}): "
            f"1 rank {s[k][diff[0]]!r}, 2 ranks {p[k][diff[0]]!r}"
        )
    assert len(p_sets) == len(s_sets) > 10
    differ = [i for i, (a, b) in enumerate(zip(s_sets, p_sets)) if a != b]
    assert not differ, (
        f"broken-bond sets first differ at record {differ[0]}: only serial "
        f"{sorted(s_sets[differ[0]] - p_sets[differ[0]])}, only 2 ranks "
        f"{sorted(p_sets[differ[0]] - s_sets[differ[0]])}"
    )
    assert len(s_sets[ip]) == s["broken_bonds"][ip] and len(s_sets[-1]) > len(s_sets[ip])
    # the lateral strain (lateral.csv) is a sum over each rank's particles reduced over the ranks, in
    # another order than the serial sum: equal to round-off, not bit for bit (measured: 608 of 1022 rows
    # differ, by at most 6e-16 (1 + |strain|)); bound: ~N eps for N ~ 20 probed particles, with margin
    lat_s, lat_p = s["lateral_strain"], p["lateral_strain"]
    # NaN once the specimen has come apart (micro/compression.py), at the same sample on both
    assert np.array_equal(np.isnan(lat_s), np.isnan(lat_p)) and np.isnan(lat_s[-1])
    ok = ~np.isnan(lat_s)
    assert np.all(np.abs(lat_p[ok] - lat_s[ok]) <= 1e-13 * (1 + np.abs(lat_s[ok])))
    np.testing.assert_array_equal(p["lateral_stress_Pa"], s["lateral_stress_Pa"])
    # the decomposition really did something: both ranks owned particles, boundaries moved
    stats = par.summary["decomposition"]
    assert stats["ranks"] == 2 and stats["ghost_bytes_per_step"] > 0
    assert par.summary["n_particles"] == serial.summary["n_particles"]


def _cloud(n=60, seed=1):
    rng = np.random.default_rng(seed)
    r = 0.5e-3
    # loose cloud above the base, falling and flowing through the slab boundary
    x = np.column_stack([rng.uniform(-2e-3, 2e-3, n), rng.uniform(-2e-3, 2e-3, n), rng.uniform(1e-3, 12e-3, n)])
    keep = [0]
    for k in range(1, n):
        if np.min(np.linalg.norm(x[keep] - x[k], axis=1)) > 2.05 * r:
            keep.append(k)
    x = x[keep]
    p = Particles.spheres(x, np.full(len(x), r), 2500.0)
    p.v[:] = rng.normal(0, 0.05, p.v.shape)
    p.v[:, 2] -= 0.3
    walls = Walls.build(
        [
            {"name": "base", "kind": "plane", "point": (0, 0, 0), "normal": (0, 0, 1), "mat": 1},
            {"name": "side", "kind": "cylinder", "radius": 3.5e-3, "mat": 1},
        ]
    )
    mat = ContactMaterial(1e8, 0.3, 0.4, 0.05, 0.3)
    return p, walls, pair_table([mat], [mat])


def test_ghosts_and_migration_with_particles_crossing_the_boundary(comm):
    results = []
    for domain in (SerialDomain(), SlabDomain(comm)):
        p, walls, table = _cloud()
        bonds = Bonds.create(p.x, np.zeros((0, 2), np.int64), 1e-4)
        sim = Simulation(
            p, bonds, walls, table, CreepBondParams(3.5e8, 0.31).packed(), dt=2e-7, gravity=(0, 0, -9.81), domain=domain
        )
        sim.run(20000)
        got = domain.gather_rows(sim, {"x": sim.p.x, "v": sim.p.v, "w": sim.p.w})
        got = domain.on_root(lambda: got)
        results.append((got, sim))
    (s, _), (p, psim) = results
    stats = psim.domain.stats()
    assert stats["migrated_particles"] > 5 and psim.n_rebuilds > 3
    np.testing.assert_array_equal(p["gid"], s["gid"])
    for k in ("x", "v", "w"):  # the same trajectory to the last bit (micro/parallel.py)
        np.testing.assert_array_equal(p[k], s[k], err_msg=k)
    assert s["x"][:, 2].min() < 4e-3  # it has fallen onto the base


def test_bond_across_the_boundary_breaks_once_and_on_both_sides(comm):
    steps = []
    for domain in (SerialDomain(), SlabDomain(comm)):
        x = np.array([[0.0, 0.0, -0.5e-3], [0.0, 0.0, 0.5e-3]])
        p = Particles.spheres(x, np.full(2, 0.45e-3), 2500.0)
        p.v[0, 2], p.v[1, 2] = -2.0, 2.0  # enough kinetic energy to break the bond
        b = Bonds.create(p.x, [[0, 1]], 0.4e-3)
        params = CreepBondParams(3.5e8, 0.31, normal_strength=1.0e6)
        mat = ContactMaterial(1e8, 0.3, 0.4, 0.0, 0.5)
        sim = Simulation(p, b, Walls.build([]), pair_table([mat], []), params.packed(), dt=1e-7, domain=domain)
        first = None
        for k in range(400):
            sim.run(10)
            if first is None and sim.broken_bonds():
                first = sim.step
        steps.append((first, sim.broken_bonds()))
        if domain.parallel:
            # each rank owns one end, both evaluated the bond and both marked it broken
            assert sim.n_local == 1 and sim.b.n == 1 and bool(sim.b.broken[0])
            assert comm.allgather(bool(sim.b.broken[0])) == [True, True]
    assert steps[0] == steps[1] and steps[0][0] is not None and steps[0][1] == 1


def test_task_farm_reports_a_failing_case_and_finishes_the_others(comm, tmp_path_factory):
    base = _shared_dir(comm, tmp_path_factory, "farm")
    if comm.Get_rank() == 0:
        # a valid case that fails when it runs: no random packing reaches a porosity of 0.2
        from icebond.micro.case import case_to_toml

        bad = paper_case("polyethylene", scale=0.7)
        bad.packing.porosity = 0.2
        (base / "bad.toml").write_text(case_to_toml(bad))
    report = _run_farm(
        comm,
        base,
        '[[cases]]\nname = "broken_case"\nfile = "bad.toml"\n'
        '[sweep]\nmaterial = ["polyethylene"]\nscale = 0.6\nseed = [0, 1, 2]\n'
        '[overrides]\n"loading.end_strain" = 0.002\n"output.vtk_frames" = 0\n',
    )
    assert report["failed"] == ["broken_case"] and report["done"] == 3
    if comm.Get_rank() == 0:
        for seed in range(3):
            assert (base / "out" / f"polyethylene_scale0.6_seed{seed}" / "summary.json").is_file()
        assert (
            "could not" in (base / "out" / "broken_case.error.txt").read_text()
            or "did not converge" in (base / "out" / "broken_case.error.txt").read_text()
        )
        assert not list((base / "out").glob(".*.partial"))
    # a restarted batch skips the finished cases and retries the failed one
    report = run_batch(base / "batch.toml", base / "out", comm=comm, progress=lambda s: None)
    assert report["skipped_as_finished"] == 3 and report["failed"] == ["broken_case"]


def test_task_farm_with_two_ranks_per_case_matches_the_serial_run(comm, tmp_path_factory):
    base = _shared_dir(comm, tmp_path_factory, "farm2")
    report = _run_farm(
        comm,
        base,
        "[batch]\nranks_per_case = 2\n"
        '[[cases]]\nname = "pe"\npaper = { material = "polyethylene", scale = 0.7 }\n'
        '[overrides]\n"loading.end_strain" = 0.01\n"output.vtk_frames" = 1\n',
    )
    assert report["done"] == 1 and report["ranks_per_case"] == 2
    case = paper_case("polyethylene", "high", 100, scale=0.7)
    case.loading.end_strain = 0.01
    case.output.progress = False
    serial = compression.run(case, test=compression.build(case, domain=SerialDomain()))
    if comm.Get_rank() == 0:
        import json

        s = json.loads((base / "out" / "pe" / "summary.json").read_text())
        assert s["ranks"] == 2
        assert s["peak_stress_Pa"] == serial.summary["peak_stress_Pa"]  # bit for bit, through JSON
        assert s["youngs_modulus_Pa"] == serial.summary["youngs_modulus_Pa"]
        assert (base / "out" / "pe" / "particles.pvd").is_file()


def test_checkpoint_of_a_serial_run_restarts_on_two_ranks(comm, tmp_path_factory):
    out = _shared_dir(comm, tmp_path_factory, "restart")
    case = _past_peak_case()
    case.loading.end_strain = 0.045
    full = compression.run(case, test=compression.build(case, domain=SerialDomain()))
    if comm.Get_rank() == 0:
        test = compression.build(case, domain=SerialDomain())
        test.sim.add("ctrl-c", 20000, lambda sim: (_ for _ in ()).throw(KeyboardInterrupt))
        with pytest.raises(KeyboardInterrupt):
            compression.run(case, out=out, test=test)
    comm.Barrier()
    full_state = {k: getattr(full.test.sim.p, k)[np.argsort(full.test.sim.p.gid)] for k in ("x", "v", "w")}
    test = compression.build(case, domain=SlabDomain(comm))
    res = compression.run(case, out=out, test=test, restart=True)
    assert res.summary["completed"] and res.summary["steps"] == full.summary["steps"]
    # the trajectory goes on bit for bit (micro/simulation.py: "a checkpoint ... restarts exactly")
    got = test.sim.domain.gather_rows(test.sim, {"x": test.sim.p.x, "v": test.sim.p.v, "w": test.sim.p.w})
    got = test.sim.domain.on_root(lambda: got)
    for k in ("x", "v", "w"):
        np.testing.assert_array_equal(got[k][np.argsort(got["gid"])], full_state[k], err_msg=k)
    for k in ("time_s", "strain", "broken_bonds"):
        np.testing.assert_array_equal(res.curve[k], full.curve[k], err_msg=k)
    # and the punch stress too: a curve sample is the mean of the wall-force running sum since the previous
    # sample, and the restart puts each wall's sum on the rank that adds to it (the punch: the top slab's;
    # micro/parallel.py wall_ranks). It used to go to rank 0, and from the first sample after the
    # checkpoint 362 of 1025 rows differed by up to 1.8e-12 relative
    np.testing.assert_array_equal(res.curve["stress_Pa"], full.curve["stress_Pa"])


def test_farm_counter_answers_while_rank_0_is_running_a_case(comm):
    # the shared counter lives on rank 0; MPICH serves its one-sided requests only while rank 0 is inside
    # MPI. The farm pokes MPI between the numba calls of a run (Simulation.between_calls): rank 1 gets
    # its next case index within a few calls, not when rank 0's case is over.
    import time

    from icebond.micro.mpi import ranks

    job = ranks(comm)
    counter = job.counter(2)
    comm.Barrier()
    if comm.Get_rank() == 0:
        test = compression.build(_past_peak_case(), domain=SerialDomain())
        test.sim.between_calls = job.poke
        t0 = time.perf_counter()
        test.sim.run(end_time=test.t_end)  # about 1.5 s of stepping
        ran = time.perf_counter() - t0
        waited = None
    else:
        t0 = time.perf_counter()
        counter.fetch_add(0)
        waited = time.perf_counter() - t0
        ran = None
    ran, waited = comm.allreduce(ran or 0.0, op=max_op()), comm.allreduce(waited or 0.0, op=max_op())
    counter.free()
    # without the poke rank 1 waits as long as rank 0 runs; ran > 0.3 s leaves that contrast on a machine
    # 5x faster than this one (1.5 s here)
    assert ran > 0.3 and waited < 0.25 * ran, (ran, waited)


def test_a_rank_waiting_for_rank_0_sleeps_instead_of_spinning(comm):
    """on_root, gather and barrier wait in a non-blocking barrier, polled for 20 ms and then tested at
    falling frequency: while rank 0 works for 1 s, rank 1 uses a few tens of ms of CPU (MPICH's blocking
    bcast polls: the whole second, 0.5 s of CPU measured with the machine shared)."""
    import time

    from icebond.micro.mpi import ranks

    job = ranks(comm)

    def work():
        t_end = time.perf_counter() + 1.0
        while time.perf_counter() < t_end:  # rank 0 busy (a fit, a shaft, a last farm case)
            pass
        return "done"

    for name, wait in (
        ("on_root", lambda: job.on_root(work)),
        ("barrier", lambda: (job.is_root and work(), job.barrier())),
    ):
        comm.Barrier()
        cpu0, t0 = time.process_time(), time.perf_counter()
        wait()
        cpu1, wall1 = comm.allgather((time.process_time() - cpu0, time.perf_counter() - t0))[1]
        assert wall1 > 0.9 and cpu1 < 0.2 * wall1, (name, cpu1, wall1)
    assert job.on_root(lambda: 7) == 7 and job.gather(job.rank) == ([0, 1] if job.is_root else None)


def max_op():
    from mpi4py import MPI

    return MPI.MAX


def _watchdog(comm, seconds):
    """Abort the whole job if the block has not finished in time: a deadlock fails instead of hanging."""
    import threading

    t = threading.Timer(
        seconds, lambda: (print(f"watchdog: no progress in {seconds} s, aborting", flush=True), comm.Abort(3))
    )
    t.daemon = True
    t.start()
    return t


def test_adaptive_two_ranks_take_the_serial_steps(comm):
    # the adaptive step is a rung of one ladder agreed over the ranks, and under MPI the steps per numba
    # call do not depend on a rank's wall time (the ranks meet in collectives inside a call; a run that
    # tuned them by wall time deadlocked): 1 and 2 ranks take the same steps, bit for bit
    def case():
        c = _past_peak_case()
        c.loading.time_step_control = "adaptive"
        c.loading.end_strain = 0.01
        c.output.curve_points = 20  # long chunks between samples
        return c

    serial = compression.run(case(), test=compression.build(case(), domain=SerialDomain()))
    dog = _watchdog(comm, 120)
    par_test = compression.build(case(), domain=SlabDomain(comm))
    par = compression.run(par_test.case, test=par_test)
    dog.cancel()
    for k in ("time_s", "strain", "stress_Pa", "broken_bonds"):
        np.testing.assert_array_equal(par.curve[k], serial.curve[k])
    assert par_test.sim.adaptive.history == serial.test.sim.adaptive.history
    assert len(serial.test.sim.adaptive.history) > 3


def test_an_outside_law_from_its_case_file_gives_the_serial_run_on_two_ranks(comm, tmp_path_factory):
    """tests/spring_law.py on 2 ranks: the two spheres sit in two slabs, so the bond and its history
    (`age`) cross the boundary and go with the ghosts and the migration the law's declaration names."""
    import spring_law

    from icebond.micro.case import load_case

    base = _shared_dir(comm, tmp_path_factory, "spring")
    if comm.Get_rank() == 0:
        spring_law.write_case(base)
    comm.Barrier()
    case = load_case(base / "case.toml")
    serial = compression.run(case, test=compression.build(case, domain=SerialDomain()))
    par_test = compression.build(case, domain=SlabDomain(comm))
    par = compression.run(case, test=par_test)
    stats = par.summary["decomposition"]
    assert stats["ranks"] == 2 and stats["ghost_bytes_per_step"] > 0  # one sphere per slab: the bond crosses
    for k in ("time_s", "strain", "stress_Pa"):
        np.testing.assert_array_equal(par.curve[k], serial.curve[k])
    got = par_test.sim.domain.gather_bonds(par_test.sim, {"age": par_test.sim.b.age})
    got = par_test.sim.domain.on_root(lambda: got)
    np.testing.assert_array_equal(got["age"], serial.test.sim.b.age)
