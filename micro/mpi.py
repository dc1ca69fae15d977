"""MPI in one module: the only file of icebond that imports mpi4py.

Every layer talks to "the ranks of this job" through a :class:`Ranks` object: the world of an mpiexec
launch, a group split off it, or :data:`SERIAL`, the one-process stand-in with the same methods, so
callers never branch on whether MPI is there. What the layers need, and nothing else:

* who: ``rank``, ``size``, ``is_root``, ``parallel``;
* decide on rank 0: ``on_root(fn)`` runs fn there and hands its result (or its exception) to every rank;
* ``barrier()`` (it, ``on_root`` and ``gather`` wait idle, not spinning), collectives on Python objects
  (``bcast``, ``gather``, ``allgather``, ``alltoall``) and on arrays
  (``allreduce_sum``, ``allreduce_max``, element-wise), point-to-point array exchange (``exchange``) for ghost layers;
* ``split(color)`` into groups (a task farm's ranks per case), ``counter(n)`` a shared atomic counter
  (one-sided fetch-and-add on rank 0), ``poke()`` to let MPI progress such requests;
* leaving: ``leave_together(grace_s)`` (an interrupted job's ranks meet, or give up after grace_s) and
  ``abort(rc, message)`` (one line on stderr, then every rank of the job ends with rc).

mpi4py is imported only when the process was launched by mpiexec with several ranks, or when the
caller already imported it (the MPI test pass), so serial runs never pay for MPI_Init.
"""

from __future__ import annotations

import os
import sys
import time

import numpy as np

SPIN_S = 0.02  # seconds a rank waiting for the others polls before it sleeps between polls (MPIRanks._meet_idle)
ABORT_GRACE_S = 0.5  # seconds between a rank's last words and MPI_Abort (mpiexec may drop them otherwise)


def _launched_with_several_ranks() -> bool:
    return any(os.environ.get(k, "1") not in ("", "1") for k in ("PMI_SIZE", "OMPI_COMM_WORLD_SIZE"))


def world() -> "Ranks":
    """The job's ranks: MPI's world when there are several, else :data:`SERIAL`."""
    if not _launched_with_several_ranks() and "mpi4py.MPI" not in sys.modules:
        return SERIAL
    from mpi4py import MPI

    return MPIRanks(MPI.COMM_WORLD) if MPI.COMM_WORLD.Get_size() > 1 else SERIAL


def ranks(comm=None) -> "Ranks":
    """Normalise what a caller passes as ``comm``: None (the world), a Ranks, or an mpi4py communicator."""
    if comm is None:
        return world()
    if isinstance(comm, (SerialRanks, MPIRanks)):
        return comm
    return MPIRanks(comm) if comm.Get_size() > 1 else SERIAL


class SerialRanks:
    """One process, no MPI: every collective is the identity."""

    parallel = False
    rank = 0
    size = 1
    is_root = True

    def on_root(self, fn):
        return fn()

    def bcast(self, obj):
        return obj

    def gather(self, obj) -> list:
        return [obj]

    def allgather(self, obj) -> list:
        return [obj]

    def alltoall(self, objs: list) -> list:
        return list(objs)

    def allreduce_sum(self, x):
        return x

    def allreduce_max(self, x):
        return x

    def barrier(self) -> None:
        pass

    def exchange(self, sends: dict, recvs: dict, tag: int = 0) -> None:
        if sends or recvs:
            raise ValueError("exchange: a single process has no peers to exchange with")

    def split(self, color: int) -> "SerialRanks":
        return self

    def counter(self, n_slots: int) -> "SharedCounter":
        return SharedCounter(None, n_slots)

    def poke(self) -> None:
        pass

    def leave_together(self, grace_s: float) -> bool:
        return True

    def abort(self, rc: int, message: str) -> None:
        print(message, file=sys.stderr, flush=True)
        sys.exit(rc)

    def free(self) -> None:
        pass


SERIAL = SerialRanks()


class MPIRanks:
    """The ranks of an mpi4py communicator (more than one)."""

    parallel = True

    def __init__(self, comm):
        self.comm = comm
        self.rank = comm.Get_rank()
        self.size = comm.Get_size()
        self.is_root = self.rank == 0

    def on_root(self, fn):
        """fn() on rank 0; its result, or the exception it raised, on every rank (none waits forever)."""
        result = err = None
        if self.is_root:
            try:
                result = fn()
            except Exception as exc:
                err = exc
        self._meet_idle()
        result, err = self.comm.bcast((result, err), root=0)
        if err is not None:
            raise err
        return result

    def bcast(self, obj):
        return self.comm.bcast(obj, root=0)

    def gather(self, obj) -> list | None:
        """Every rank's obj, in rank order, on rank 0 (None elsewhere)."""
        self._meet_idle()
        return self.comm.gather(obj, root=0)

    def allgather(self, obj) -> list:
        return self.comm.allgather(obj)

    def alltoall(self, objs: list) -> list:
        return self.comm.alltoall(objs)

    def _allreduce(self, x, op):
        if isinstance(x, np.ndarray):  # buffer reduction, element by element, dtype kept
            x = np.ascontiguousarray(x)
            out = np.empty_like(x)
            self.comm.Allreduce(x, out, op=op)
            return out
        return self.comm.allreduce(x, op=op)

    def allreduce_sum(self, x):
        from mpi4py import MPI

        return self._allreduce(x, MPI.SUM)

    def allreduce_max(self, x):
        from mpi4py import MPI

        return self._allreduce(x, MPI.MAX)

    def barrier(self) -> None:
        self._meet_idle()

    def _meet_idle(self) -> None:
        """Wait for the other ranks without spinning through a long wait. MPICH's blocking collectives
        poll at full speed, so a rank waiting in on_root, gather or barrier for another's fit, shaft or
        last farm case burnt a core for the whole wait (on a 2-core machine: the other rank's, or the next
        job's). A non-blocking barrier is polled for SPIN_S (the short waits of ranks stepping one specimen
        together, per output sample, so that a sleep of up to 5 ms is not added to each: a precaution, no
        slowdown was measured without it once the machine's own slowness was taken out), then tested at
        falling frequency (0.1 ms up to 5 ms) between sleeps; its tests keep MPI progressing (the farm's
        one-sided counter on rank 0)."""
        req = self.comm.Ibarrier()
        spin_until = time.perf_counter() + SPIN_S
        pause = 1e-4
        while not req.Test():
            if time.perf_counter() < spin_until:
                continue
            time.sleep(pause)
            pause = min(2.0 * pause, 5e-3)

    def exchange(self, sends: dict, recvs: dict, tag: int = 0) -> None:
        """Send each array sends[q] to rank q and fill recvs[q] (preallocated, right size) from rank q."""
        from mpi4py import MPI

        reqs = [self.comm.Irecv(buf, source=q, tag=tag) for q, buf in recvs.items()]
        reqs += [self.comm.Isend(buf, dest=q, tag=tag) for q, buf in sends.items()]
        MPI.Request.Waitall(reqs)

    def split(self, color: int) -> "Ranks":
        """The ranks of this job with the same color, ordered as here (SERIAL for a group of one)."""
        sub = self.comm.Split(color, self.rank)
        if sub.Get_size() == 1:
            sub.Free()
            return SERIAL
        return MPIRanks(sub)

    def counter(self, n_slots: int) -> "SharedCounter":
        return SharedCounter(self.comm, n_slots)

    def poke(self) -> None:
        # MPICH serves one-sided requests on rank 0's memory only while rank 0 is inside MPI
        self.comm.Iprobe()

    def leave_together(self, grace_s: float) -> bool:
        """Meet the other ranks (a non-blocking barrier); False if they did not come within grace_s.

        Testing the barrier keeps MPI progressing, so a peer's one-sided request on this rank completes."""
        req = self.comm.Ibarrier()
        t_end = time.monotonic() + grace_s
        while not req.Test():
            if time.monotonic() > t_end:
                return False
            time.sleep(0.01)
        return True

    def abort(self, rc: int, message: str) -> None:
        """One line on stderr, a moment for mpiexec to forward it, then every rank ends with rc."""
        print(message, file=sys.stderr, flush=True)
        sys.stderr.flush()
        time.sleep(ABORT_GRACE_S)
        self.comm.Abort(rc)

    def free(self) -> None:
        from mpi4py import MPI

        if self.comm not in (MPI.COMM_WORLD, MPI.COMM_SELF):
            self.comm.Free()


Ranks = SerialRanks | MPIRanks


class SharedCounter:
    """Integer counters every rank can fetch-and-add atomically (one-sided on rank 0; plain ints alone)."""

    def __init__(self, comm, n_slots: int):
        self.comm = comm
        self.local = [0] * n_slots
        if comm is not None:
            from mpi4py import MPI

            self.buf = np.zeros(n_slots, dtype="i8") if comm.Get_rank() == 0 else None
            self.win = MPI.Win.Create(self.buf, disp_unit=8, comm=comm)

    def fetch_add(self, slot: int, add: int = 1) -> int:
        """Add `add` to counter `slot`; returns the value before."""
        if self.comm is None:
            self.local[slot] += add
            return self.local[slot] - add
        from mpi4py import MPI

        old = np.zeros(1, dtype="i8")
        self.win.Lock(0, MPI.LOCK_SHARED)
        self.win.Fetch_and_op(np.full(1, add, dtype="i8"), old, 0, target_disp=slot, op=MPI.SUM)
        self.win.Unlock(0)
        return int(old[0])

    def free(self) -> None:
        if self.comm is not None:
            self.win.Free()
