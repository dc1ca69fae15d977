"""The domain a `Simulation` runs on: one process, or slabs over many ranks (MPI through micro/mpi.py).

Slab decomposition along z, the loading axis. Why slabs: the specimen is a column (H/D = 1.6) loaded
along z, so slabs cut it into pieces of equal particle count with the smallest number of neighbours per
rank, and fragments that fly apart after failure move mostly sideways (within their slab). Slabs
thinner than the ghost layer are allowed: a particle is sent to every rank whose slab, widened by the
ghost width, contains it.

Every rank evaluates every bond and contact that has at least one end it owns, so a bond across a slab
boundary is computed on both sides from bitwise identical inputs (ghosts are exact copies): both sides
take the same broken/not-broken decision without talking, and no force is sent back. Bonds and pairs are
oriented and ordered by global particle id, so each particle sums its forces in the same order on any
number of ranks: 1 rank and K ranks give the same trajectory to the last bit.

Rebuilds (decided globally at checks a few steps apart, once some particle has moved a quarter of the
Verlet skin, so that none can have moved the half that keeps the list complete before the next check:
``Simulation._advance``) migrate particles
to their slab's owner with their wall history, the bonds and contact histories attached to them, and
re-balance the slab boundaries by particle count when the imbalance exceeds IMBALANCE_LIMIT.
"""

from __future__ import annotations

import time

import numpy as np

from .mpi import ranks
from .state import WALL_PLANE, Bonds, Particles

IMBALANCE_LIMIT = 1.10


def make_domain(comm=None):
    r = ranks(comm)
    return SlabDomain(r) if r.parallel else SerialDomain()


class SerialDomain:
    """One process: owns everything, nothing to exchange."""

    parallel = False
    rank = 0
    size = 1
    is_root = True
    # the counters of SlabDomain, always zero here
    bytes_per_step = 0
    rebuild_seconds = 0.0
    comm_seconds = 0.0

    def on_root(self, fn):
        return fn()

    def allreduce_sum(self, x):
        return x

    def allreduce_max(self, x):
        return x

    def start(self, sim) -> None:
        sim.n_local = sim.p.n

    def redistribute(self, sim, keys, hist):
        return keys, hist

    def local_pairs(self, p, pairs, n_local):
        return pairs

    def exchange_ghosts(self, p) -> None:
        pass

    def gather(self, obj) -> list:
        return [obj]

    def gather_rows(self, sim, arrays: dict) -> dict:
        return dict(arrays, gid=sim.p.gid)

    def gather_bonds(self, sim, arrays: dict) -> dict:
        return dict(arrays, gid=sim.b.gid, pairs=sim.b.pairs)

    def count_broken(self, sim) -> int:
        return int(sim.b.broken.sum())

    def wall_ranks(self, walls) -> np.ndarray:
        return np.zeros(len(walls.names), dtype=np.int64)

    def stats(self) -> dict:
        return {}


class SlabDomain:
    """Slabs along z over the ranks of `comm` (see the module docstring)."""

    parallel = True

    def __init__(self, comm, axis: int = 2):
        self.ranks = ranks(comm)
        if not self.ranks.parallel:
            raise ValueError("SlabDomain: expected several ranks; one process runs on a SerialDomain")
        self.rank = self.ranks.rank
        self.size = self.ranks.size
        self.is_root = self.ranks.is_root
        self.axis = axis
        self.bounds = None  # inner slab boundaries, size - 1 values
        self.bytes_per_step = 0
        self.rebuild_seconds = 0.0  # rebuilds: migration, balancing, ghost set-up
        self.comm_seconds = 0.0  # ghost refresh and every collective (global decisions and sums)
        self.n_rebalances = 0
        self.n_migrated = 0

    # -- collectives ------------------------------------------------------------------------
    def on_root(self, fn):
        """Run fn on rank 0 and give every rank its result (or raise its exception everywhere)."""
        return self.ranks.on_root(fn)

    def allreduce_sum(self, x):
        t0 = time.perf_counter()
        out = self.ranks.allreduce_sum(x)
        self.comm_seconds += time.perf_counter() - t0
        return out

    def allreduce_max(self, x):
        t0 = time.perf_counter()
        out = self.ranks.allreduce_max(x)
        self.comm_seconds += time.perf_counter() - t0
        return out

    # -- decomposition ----------------------------------------------------------------------
    def _balanced_bounds(self, z_owned: np.ndarray) -> np.ndarray:
        z = np.sort(np.concatenate(self.ranks.allgather(z_owned)))
        n = len(z)
        if n == 0:
            return np.zeros(self.size - 1)
        cuts = [(k * n) // self.size for k in range(1, self.size)]
        # a boundary between two particles so that each rank gets its share
        return np.array([0.5 * (z[max(c - 1, 0)] + z[min(c, n - 1)]) for c in cuts])

    def owner(self, z: np.ndarray) -> np.ndarray:
        return np.searchsorted(self.bounds, z, side="right").astype(np.int64)

    def wall_ranks(self, walls) -> np.ndarray:
        """The rank that keeps each wall's running force sum when a checkpoint is restored (after start):
        a plane across the slabs (the punch, the bottom plate) touches only the particles of the slab it
        lies in, so that rank alone adds to its sum, as in the run that wrote the checkpoint, and the
        restarted run's wall forces are that run's to the bit; any other wall (the mould), rank 0."""
        out = np.zeros(len(walls.names), dtype=np.int64)
        across = (walls.kind == WALL_PLANE) & (np.abs(walls.geom[:, 3 + self.axis]) > 0.5)
        out[across] = self.owner(walls.geom[across, self.axis])
        return out

    def start(self, sim) -> None:
        """Every rank holds the same global system: keep what this rank owns (no ghosts yet)."""
        p = sim.p
        self.bounds = self._balanced_bounds(p.x[:, self.axis] if self.is_root else np.zeros(0))
        mine = np.nonzero(self.owner(p.x[:, self.axis]) == self.rank)[0]
        sim.p = p.take(mine)
        sim.whist = sim.whist[mine]
        keep = np.isin(sim.b.ends, sim.p.gid).any(axis=1)
        self._bond_lengths = np.linalg.norm(p.x[sim.b.pairs[keep, 1]] - p.x[sim.b.pairs[keep, 0]], axis=1)
        sim.b = sim.b.take(np.nonzero(keep)[0])
        sim.n_local = sim.p.n
        self._ghost_plan = None

    def redistribute(self, sim, keys, hist):
        """Migrate owned particles (and their bonds and contact histories), re-balance, build ghosts."""
        t0 = time.perf_counter()
        nl = sim.n_local
        p = sim.p.take(np.arange(nl))
        whist = sim.whist[:nl]
        b = sim.b
        ends = b.ends
        if self._ghost_plan is None:  # right after start(): the rows still index the global system
            lengths = self._bond_lengths
        else:
            lengths = np.linalg.norm(sim.p.x[b.pairs[:, 1]] - sim.p.x[b.pairs[:, 0]], axis=1)
        lengths = lengths[~b.broken]
        z = p.x[:, self.axis]
        counts = np.array(self.ranks.allgather(nl))
        if counts.max() > IMBALANCE_LIMIT * max(counts.mean(), 1.0):
            self.bounds = self._balanced_bounds(z)
            self.n_rebalances += 1
        dest = self.owner(z)
        # contact histories worth keeping: touching pairs (non-zero spring) only
        live = np.any(hist != 0.0, axis=1)
        keys, hist = keys[live], hist[live]
        lo, hi = keys >> 31, keys & ((np.int64(1) << 31) - 1)
        order = np.argsort(p.gid)
        sorted_gid = p.gid[order]

        def dest_of(g):
            pos = np.minimum(np.searchsorted(sorted_gid, g), max(len(sorted_gid) - 1, 0))
            found = (sorted_gid[pos] == g) if len(sorted_gid) else np.zeros(len(g), bool)
            return np.where(found, dest[order[pos]] if len(order) else -1, -1)

        bond_dest = (
            np.stack([dest_of(ends[:, 0]), dest_of(ends[:, 1])], axis=1) if len(ends) else np.zeros((0, 2), np.int64)
        )
        pair_dest = np.stack([dest_of(lo), dest_of(hi)], axis=1) if len(keys) else np.zeros((0, 2), np.int64)
        outgoing = []
        for q in range(self.size):
            if q == self.rank:
                outgoing.append(None)
                continue
            sel = dest == q
            bsel = np.any(bond_dest == q, axis=1)
            psel = np.any(pair_dest == q, axis=1)
            outgoing.append(
                {
                    "p": {k: getattr(p, k)[sel] for k in ("x", "v", "w", "r", "mass", "inertia", "mat", "gid")},
                    "whist": whist[sel],
                    "b": _bond_fields(b, np.nonzero(bsel)[0]),
                    "ends": ends[bsel],
                    "keys": keys[psel],
                    "hist": hist[psel],
                }
            )
        incoming = self.ranks.alltoall(outgoing)
        stay = dest == self.rank
        self.n_migrated += int((~stay).sum())
        parts = [{k: getattr(p, k)[stay] for k in ("x", "v", "w", "r", "mass", "inertia", "mat", "gid")}]
        whs = [whist[stay]]
        bparts = [_bond_fields(b, np.arange(b.n))]
        eparts = [ends]
        kparts, hparts = [keys], [hist]
        for msg in incoming:
            if msg is None:
                continue
            parts.append(msg["p"])
            whs.append(msg["whist"])
            bparts.append(msg["b"])
            eparts.append(msg["ends"])
            kparts.append(msg["keys"])
            hparts.append(msg["hist"])
        own = {k: np.concatenate([d[k] for d in parts]) for k in parts[0]}
        o = np.argsort(own["gid"], kind="stable")
        own = {k: v[o] for k, v in own.items()}
        whist = np.concatenate(whs)[o]
        n_own = len(own["gid"])
        # bonds: union by bond id, keep those with an owned end
        bf = {k: np.concatenate([d[k] for d in bparts]) for k in bparts[0]}
        ends = np.concatenate(eparts)
        bgid, first = np.unique(bf["gid"], return_index=True)
        bf = {k: v[first] for k, v in bf.items()}
        ends = ends[first]
        keep = np.isin(ends, own["gid"]).any(axis=1)
        bf = {k: v[keep] for k, v in bf.items()}
        ends = ends[keep]
        keys = np.concatenate(kparts)
        hist = np.concatenate(hparts)
        keys, first = np.unique(keys, return_index=True)
        hist = hist[first]
        # ghosts: every owned particle within the ghost width of another rank's slab
        width = self._ghost_width(sim, own, lengths)
        self._ghost_plan, ghosts = self._exchange_ghost_setup(own, width)
        allp = {k: np.concatenate([own[k], ghosts[k]]) for k in own}
        sim.p = Particles(**allp)
        sim.n_local = n_own
        sim.whist = np.concatenate([whist, np.zeros((len(ghosts["gid"]),) + whist.shape[1:])])
        sim.b = _bonds_local(bf, ends, sim.p.gid)
        self.rebuild_seconds += time.perf_counter() - t0
        return keys, hist

    def _ghost_width(self, sim, own, lengths) -> float:
        """Widest reach of a contact (2 r_max) or an intact bond, plus the skin (motion until the next
        rebuild): every partner of an owned particle is then present as owned or ghost."""
        r_max = float(own["r"].max()) if len(own["r"]) else 0.0
        return self.allreduce_max(max(2.0 * r_max, float(np.max(lengths, initial=0.0)))) + sim.skin

    def _exchange_ghost_setup(self, own, width):
        z = own["x"][:, self.axis]
        lo = np.concatenate([[-np.inf], self.bounds]) - width
        hi = np.concatenate([self.bounds, [np.inf]]) + width
        send = {}
        outgoing = []
        for q in range(self.size):
            if q == self.rank:
                outgoing.append(None)
                continue
            idx = np.nonzero((z >= lo[q]) & (z < hi[q]))[0]
            send[q] = idx
            outgoing.append({k: v[idx] for k, v in own.items()})
        incoming = self.ranks.alltoall(outgoing)
        recv = {}
        chunks = []
        row = len(own["gid"])
        for q, msg in enumerate(incoming):
            if msg is None or len(msg["gid"]) == 0:
                continue
            recv[q] = (row, row + len(msg["gid"]))
            row += len(msg["gid"])
            chunks.append(msg)
        send = {q: i for q, i in send.items() if len(i)}
        if chunks:
            ghosts = {k: np.concatenate([c[k] for c in chunks]) for k in own}
        else:
            ghosts = {k: v[:0] for k, v in own.items()}
        return {"send": send, "recv": recv}, ghosts

    def exchange_ghosts(self, p) -> None:
        """Copy position, velocity and spin of every ghost from its owner (each step)."""
        t0 = time.perf_counter()
        plan = self._ghost_plan
        recvs = {q: np.empty((b - a, 9)) for q, (a, b) in plan["recv"].items()}
        sends = {q: np.concatenate([p.x[idx], p.v[idx], p.w[idx]], axis=1) for q, idx in plan["send"].items()}
        self.ranks.exchange(sends, recvs, tag=7)
        for q, (a, b) in plan["recv"].items():
            buf = recvs[q]
            p.x[a:b] = buf[:, 0:3]
            p.v[a:b] = buf[:, 3:6]
            p.w[a:b] = buf[:, 6:9]
        self.bytes_per_step = sum(buf.nbytes for buf in sends.values())
        self.comm_seconds += time.perf_counter() - t0

    def local_pairs(self, p, pairs, n_local):
        """Pairs with an owned end, oriented and ordered by global id (the serial order)."""
        keep = (pairs[:, 0] < n_local) | (pairs[:, 1] < n_local)
        pairs = pairs[keep]
        g = p.gid[pairs]
        swap = g[:, 0] > g[:, 1]
        pairs[swap] = pairs[swap][:, ::-1]
        g[swap] = g[swap][:, ::-1]
        order = np.lexsort((g[:, 1], g[:, 0]))
        return np.ascontiguousarray(pairs[order])

    # -- output -----------------------------------------------------------------------------
    def gather(self, obj) -> list | None:
        return self.ranks.gather(obj)

    def gather_rows(self, sim, arrays: dict) -> dict | None:
        """Per-particle arrays (rows of sim.p) of the owned particles of all ranks, on rank 0, in
        global id order (None elsewhere); "gid" is added."""
        nl = sim.n_local
        mine = {n: a[:nl] for n, a in arrays.items()} | {"gid": sim.p.gid[:nl]}
        got = self.ranks.gather(mine)
        if not self.is_root:
            return None
        allf = {n: np.concatenate([g[n] for g in got]) for n in mine}
        o = np.argsort(allf["gid"])
        return {n: v[o] for n, v in allf.items()}

    def gather_bonds(self, sim, arrays: dict) -> dict | None:
        """Per-bond arrays on rank 0, each bond once (from the rank owning its first end), in bond id
        order; "gid" and "pairs" (as global particle ids) are added."""
        first_owned = self._first_end_owned(sim)
        b = sim.b
        mine = {n: a[first_owned] for n, a in arrays.items()}
        mine |= {"gid": b.gid[first_owned], "pairs": b.ends[first_owned]}
        got = self.ranks.gather(mine)
        if not self.is_root:
            return None
        allb = {n: np.concatenate([g[n] for g in got]) for n in mine}
        o = np.argsort(allb["gid"])
        return {n: v[o] for n, v in allb.items()}

    @staticmethod
    def _first_end_owned(sim) -> np.ndarray:
        return np.isin(sim.b.ends[:, 0], sim.p.gid[: sim.n_local])

    def count_broken(self, sim) -> int:
        return int(self.allreduce_sum(int(np.sum(sim.b.broken & self._first_end_owned(sim)))))

    def stats(self) -> dict:
        return {
            "ranks": self.size,
            "slab_bounds_m": list(map(float, self.bounds)),
            "rebalances": self.n_rebalances,
            "migrated_particles": self.n_migrated,
            "ghost_bytes_per_step": self.bytes_per_step,
            "comm_seconds": self.comm_seconds,
            "rebuild_seconds": self.rebuild_seconds,
        }


def _bond_fields(b: Bonds, idx) -> dict:
    """Rows idx of every per-bond array (the geometry, the law's history and gid) by name."""
    return {k: v[idx] for k, v in b.arrays().items()} | {"gid": b.gid[idx]}


def _bonds_local(bf: dict, ends: np.ndarray, gid: np.ndarray) -> Bonds:
    """Bonds in local rows, ordered by bond id (= global (i, j) order).

    A broken bond's far end may be anywhere (fragments fly apart): it is never evaluated again, so its
    missing end points at the present one.
    """
    o = np.argsort(bf["gid"], kind="stable")
    bf = {k: v[o] for k, v in bf.items()}
    ends = ends[o]
    order = np.argsort(gid, kind="stable")
    sg = gid[order]
    if len(ends) == 0:
        return Bonds.from_arrays(
            np.zeros((0, 2), np.int64), {k: np.ascontiguousarray(v) for k, v in bf.items()}, ends=ends.reshape(0, 2)
        )
    pos = np.minimum(np.searchsorted(sg, ends), len(sg) - 1)
    found = sg[pos] == ends
    rows = order[pos]
    missing = ~found.all(axis=1)
    if np.any(missing & ~bf["broken"]):
        raise RuntimeError(
            "domain decomposition: an intact bond's partner is missing from the ghost layer "
            "(ghost width too small); please report this with the case file"
        )
    rows[missing] = np.where(found[missing], rows[missing], rows[missing][:, ::-1])
    return Bonds.from_arrays(
        np.ascontiguousarray(rows, dtype=np.int64),
        {k: np.ascontiguousarray(v) for k, v in bf.items()},
        ends=np.ascontiguousarray(ends),
    )
