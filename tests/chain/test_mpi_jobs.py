"""Whole MPI jobs started from the serial pass: a failure on one rank ends the job, never a hang."""

import os
import subprocess
import sys
from pathlib import Path

import pytest

from icebond.micro.case import case_to_toml
from icebond.micro.paper.presets import paper_case

MPIEXEC = str(Path(sys.executable).parent / "mpiexec")
ENV = {k: v for k, v in os.environ.items() if not k.startswith(("PMI_", "HYDRA_", "MPI"))}
ENV.update(NUMBA_NUM_THREADS="1", OMP_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1")


def _case(tmp_path):
    c = paper_case("polyethylene", "high", 100, scale=0.6)
    c.loading.end_strain = 0.002
    c.output.progress = False
    p = tmp_path / "case.toml"
    p.write_text(case_to_toml(c))
    return p


def test_two_rank_cli_run_writes_one_set_of_outputs(tmp_path):
    out = tmp_path / "out"
    r = subprocess.run(
        [
            MPIEXEC,
            "-n",
            "2",
            sys.executable,
            "-m",
            "icebond.coupling.cli",
            "micro",
            "run",
            str(_case(tmp_path)),
            "--out",
            str(out),
        ],
        env=ENV,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert r.returncode == 0, r.stderr
    assert r.stdout.count("n_particles") == 1  # the summary line is printed once
    assert sorted(p.name for p in out.iterdir()) == [
        "bonds.pvd",
        "broken_bonds.pvd",
        "curve.csv",
        "lateral.csv",
        "particles.pvd",
        "summary.json",
        "timestep.csv",
        "vtk",
        "walls.csv",
    ]


def test_an_error_on_one_rank_aborts_the_whole_job(tmp_path):
    # only rank 0 writes outputs: a file where its vtk/ folder goes fails there alone while rank 1 has
    # gone on into the time loop's collectives; without the abort this job would hang
    out = tmp_path / "out"
    out.mkdir()
    (out / "vtk").write_text("")
    r = subprocess.run(
        [
            MPIEXEC,
            "-n",
            "2",
            sys.executable,
            "-m",
            "icebond.coupling.cli",
            "micro",
            "run",
            str(_case(tmp_path)),
            "--out",
            str(out),
        ],
        env=ENV,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert r.returncode != 0
    assert "rank 0 of 2 failed" in r.stderr and "aborting all ranks" in r.stderr


def test_an_existing_file_as_out_is_refused_on_every_rank_in_one_line(tmp_path):
    blocker = tmp_path / "not_a_folder"
    blocker.write_text("keep me")
    r = subprocess.run(
        [
            MPIEXEC,
            "-n",
            "2",
            sys.executable,
            "-m",
            "icebond.coupling.cli",
            "micro",
            "run",
            str(_case(tmp_path)),
            "--out",
            str(blocker),
        ],
        env=ENV,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert r.returncode == 2 and "Traceback" not in r.stderr
    assert r.stderr.count(f"--out {blocker}: expected a folder (made if missing), got an existing file") == 1
    assert blocker.read_text() == "keep me"


@pytest.mark.slow
def test_ctrl_c_on_a_two_rank_task_farm_ends_the_job_and_the_restart_finishes(tmp_path):
    # Ctrl-C reaches mpiexec, which passes it to both ranks; each stops its case at a consistent step
    # (checkpoint) or is between cases. A rank left waiting on the farm's shared counter or gather
    # must not keep the job alive: the interrupted ranks abort it after the grace period.
    import json
    import signal
    import time

    batch = tmp_path / "batch.toml"
    batch.write_text(
        '[sweep]\nmaterial = "sand"\nrate = "high"\nsaturation = [100, 75]\nseed = [0, 1, 2]\n'
        'scale = 0.25\n[overrides]\n"loading.end_strain" = 0.004\n"output.vtk_frames" = 2\n'
    )
    out = tmp_path / "out"
    cmd = [
        MPIEXEC,
        "-n",
        "2",
        sys.executable,
        "-m",
        "icebond.coupling.cli",
        "micro",
        "batch",
        str(batch),
        "--out",
        str(out),
    ]
    p = subprocess.Popen(cmd, env=ENV, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 120
    while not list(out.glob(".*.partial/vtk/particles_00000.vtp")) and time.monotonic() < deadline:
        time.sleep(0.05)
    time.sleep(1.0)
    p.send_signal(signal.SIGINT)
    _, err = p.communicate(timeout=90)  # never a hang
    assert p.returncode != 0, err
    assert "interrupted" in err
    done_before = {d.name for d in out.iterdir() if d.is_dir() and not d.name.startswith(".")}
    assert len(done_before) < 6  # it was stopped before the end
    r = subprocess.run(cmd, env=ENV, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    report = json.loads((out / "batch.json").read_text())
    assert report["done"] == 6 and not report["failed"]


def test_the_two_rank_pytest_pass_reports_once(tmp_path):
    # tests/conftest.py: rank 0 reports for the job; another rank only if it failed
    root = Path(__file__).resolve().parents[2]
    r = subprocess.run(
        [
            MPIEXEC,
            "-n",
            "2",
            sys.executable,
            "-m",
            "mpi4py",
            "-m",
            "pytest",
            "-q",
            "-p",
            "no:cacheprovider",
            "-m",
            "mpi",
            str(root / "tests" / "chain" / "test_mpi_setup.py"),
        ],
        env=ENV,
        capture_output=True,
        text=True,
        timeout=300,
        cwd=tmp_path,
    )
    assert r.returncode == 0, r.stdout + r.stderr
    assert (r.stdout + r.stderr).count("1 passed") == 1


def test_icebond_compile_under_mpiexec_compiles_on_rank_0_and_ends_every_rank():
    """Rank 0 compiles (its tiny specimen on its own, not on the job's two ranks: the others wait in
    the broadcast of its result), one line for the job, every rank exits 0."""
    r = subprocess.run(
        [MPIEXEC, "-n", "2", sys.executable, "-m", "icebond.coupling.cli", "compile"],
        env=ENV,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert r.returncode == 0, r.stderr
    lines = [ln for ln in r.stderr.splitlines() if ln.startswith("icebond compile:")]
    assert len(lines) == 1 and "loaded from the cache" in lines[0], r.stderr
