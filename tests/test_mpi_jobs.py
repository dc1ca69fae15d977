"""Whole MPI jobs started from the serial pass: a failure on one rank ends the job, never a hang."""
import os
import subprocess
import sys
from pathlib import Path

from micro.case import case_to_toml
from micro.presets import paper_case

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
    r = subprocess.run([MPIEXEC, "-n", "2", sys.executable, "-m", "coupling.cli", "micro", "run",
                        str(_case(tmp_path)), "--out", str(out)], env=ENV, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    assert r.stdout.count("n_particles") == 1  # the summary line is printed once
    assert sorted(p.name for p in out.iterdir()) == ["bonds.pvd", "curve.csv", "lateral.csv", "particles.pvd", "summary.json",
                                                         "timestep.csv", "vtk", "walls.csv"]


def test_an_error_on_one_rank_aborts_the_whole_job(tmp_path):
    # only rank 0 writes outputs: an --out that is a file fails there alone while rank 1 has gone on
    # into the time loop's collectives; without the abort this job would hang
    blocker = tmp_path / "not_a_folder"
    blocker.write_text("")
    r = subprocess.run([MPIEXEC, "-n", "2", sys.executable, "-m", "coupling.cli", "micro", "run",
                        str(_case(tmp_path)), "--out", str(blocker)], env=ENV, capture_output=True, text=True,
                       timeout=120)
    assert r.returncode != 0
    assert "rank 0 of 2 failed" in r.stderr and "aborting all ranks" in r.stderr
