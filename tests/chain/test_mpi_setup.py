"""The MPI pass really runs on 2 ranks (the README's test command starts it under mpiexec -n 2)."""

import pytest

pytestmark = pytest.mark.mpi


def test_two_ranks_and_a_working_allreduce():
    from mpi4py import MPI

    comm = MPI.COMM_WORLD
    assert comm.Get_size() == 2, "the MPI tests must run under 'mpiexec -n 2 python -m mpi4py -m pytest -m mpi'"
    assert comm.allreduce(comm.Get_rank() + 1) == 3
