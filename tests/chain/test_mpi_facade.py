"""micro/mpi.py, the one MPI module: the serial stand-in behaves like a job of one rank, and no other
file of icebond imports mpi4py. (Its MPI side runs in every 2-rank test: farm, slabs, interrupts.)"""

from __future__ import annotations

import ast
from pathlib import Path

import numpy as np
import pytest

from icebond.micro.mpi import SERIAL, ranks, world

ROOT = Path(__file__).resolve().parents[2]


def test_serial_stand_in_is_a_job_of_one_rank():
    job = world()
    assert job is SERIAL and ranks(None) is SERIAL and ranks(SERIAL) is SERIAL
    assert (job.rank, job.size, job.is_root, job.parallel) == (0, 1, True, False)
    x = np.array([1.5, -2.0])
    assert job.allreduce_max(x) is x and job.allreduce_sum(3) == 3
    assert job.gather("a") == ["a"] and job.allgather(1) == [1] and job.alltoall([7]) == [7]
    assert job.split(5) is job and job.leave_together(0.0)


def test_on_root_passes_the_exception_on():
    def boom():
        raise ValueError("from rank 0")

    with pytest.raises(ValueError, match="from rank 0"):
        SERIAL.on_root(boom)


def test_serial_counter_counts_per_slot():
    c = SERIAL.counter(2)
    assert [c.fetch_add(0), c.fetch_add(0), c.fetch_add(1, 5), c.fetch_add(1), c.fetch_add(0)] == [0, 1, 0, 5, 2]
    c.free()


def test_serial_exchange_refuses_peers():
    with pytest.raises(ValueError, match="no peers"):
        SERIAL.exchange({1: np.zeros(3)}, {})


def test_serial_abort_exits_with_the_code(capsys):
    with pytest.raises(SystemExit) as exc:
        SERIAL.abort(3, "icebond: stopping")
    assert exc.value.code == 3 and capsys.readouterr().err == "icebond: stopping\n"


def test_no_other_file_imports_mpi4py():
    offenders = []
    for d in ("micro", "macro", "coupling"):
        for f in (ROOT / d).rglob("*.py"):
            for node in ast.walk(ast.parse(f.read_text())):
                mods = (
                    [a.name for a in node.names]
                    if isinstance(node, ast.Import)
                    else [node.module or ""]
                    if isinstance(node, ast.ImportFrom)
                    else []
                )
                if any(m.split(".")[0] == "mpi4py" for m in mods):
                    offenders.append(str(f.relative_to(ROOT)))
    assert sorted(set(offenders)) == ["micro/mpi.py"]
