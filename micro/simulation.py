"""A `Simulation` runs the time loop and an ordered list of operations, each on its own trigger."""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Callable

import numpy as np

from . import laws, stepper
from .interrupt import Interrupted, deferred_interrupts, pending, raise_if_pending
from .laws.interface import ParticleArrays
from .neighbours import find_pairs
from .parallel import SerialDomain
from .state import BOND_GEOMETRY, Bonds, Particles, Walls
from .timestep import ADAPT_EVERY, largest_speed_squared

# under MPI the global rebuild/blow-up check runs at most this many steps apart
MAX_CHECK_EVERY = 50

# The neighbour list holds every pair closer than the Verlet skin, so it stays complete while no particle
# has moved more than half the skin since the build (two particles may close in from both sides). The
# one rebuild criterion of the serial and the parallel loop: see Simulation.rebuild_displacement.
REBUILD_SKIN_FRACTION = 0.5


class SimulationError(RuntimeError):
    """The run cannot go on (blown up, NaN); the message names the likely cause."""


@dataclass
class Operation:
    """action(sim) runs every `every` steps, or (with `interval`) at the first step at which the time
    has reached each multiple of interval; after the step. Returning True stops the run."""

    name: str
    every: int | None
    action: Callable[["Simulation"], bool | None]
    interval: float | None = None
    fired: int = 0  # timed: multiples of interval reached so far
    # the step it last ran at; None in a run not restored from a checkpoint (nothing to catch up on)
    last_step: int | None = None

    @property
    def next_time(self) -> float:
        return (self.fired + 1) * self.interval


# a timed operation fires when the time is within this fraction of a step of its moment (round-off
# of the accumulated time must not cost a whole extra step)
TIME_TOLERANCE = 1e-6
# the numba loop runs at most about this long between two returns to Python (Ctrl-C, progress)
CALL_SECONDS = 0.1
PARALLEL_CALL_STEPS = 4 * MAX_CHECK_EVERY  # under MPI: steps per _advance call, the same on every rank


def pair_keys(gid: np.ndarray, pairs: np.ndarray) -> np.ndarray:
    """Order-independent int64 key of each pair of particle rows, by global id."""
    return gid_keys(gid[pairs])


def gid_keys(ends: np.ndarray) -> np.ndarray:
    """Order-independent int64 key of each pair of global ids."""
    a = ends[:, 0]
    b = ends[:, 1]
    lo = np.minimum(a, b)
    hi = np.maximum(a, b)
    return lo * (np.int64(1) << 31) + hi


def remap_rows(old_keys: np.ndarray, new_keys: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """For each new key, the row of the same key among old_keys (or -1) and a found mask."""
    if len(old_keys) == 0:
        return np.full(len(new_keys), -1, dtype=np.int64), np.zeros(len(new_keys), dtype=bool)
    order = np.argsort(old_keys, kind="stable")
    sk = old_keys[order]
    pos = np.minimum(np.searchsorted(sk, new_keys), len(sk) - 1)
    found = sk[pos] == new_keys
    rows = np.where(found, order[pos], -1)
    return rows, found


class Simulation:
    def __init__(
        self,
        particles: Particles,
        bonds: Bonds,
        walls: Walls,
        contact_table: np.ndarray,
        bond_params: np.ndarray,
        dt: float,
        gravity=(0.0, 0.0, 0.0),
        contact_bonded: bool = True,
        skin: float | None = None,
        dt_proposed: float | None = None,
        domain=None,
        adaptive=None,
        bond_law: str = "creep",
        contact_law: str = "hertz_mindlin",
    ):
        """particles, bonds, walls: the whole system (on every rank under MPI: the domain keeps its part).

        adaptive: a timestep.AdaptiveTimeStep to re-evaluate dt from the stiffness present (None: dt fixed).
        bond_law, contact_law: names in the registry of micro/laws (they choose the kernels).
        """
        self.bond_law = laws.bond_law(bond_law)
        self.contact_law = laws.contact_law(contact_law)
        self.domain = domain if domain is not None else SerialDomain()
        self.p = particles
        self.b = bonds
        self.walls = walls
        self.table = np.ascontiguousarray(contact_table)
        self.bond_params = np.ascontiguousarray(bond_params, dtype=float)
        self.dt = float(dt)
        self.dt_proposed = dt_proposed
        self.gravity = np.asarray(gravity, dtype=float)
        self.contact_bonded = bool(contact_bonded)
        self.skin = float(skin) if skin is not None else 0.2 * float(np.mean(particles.r))
        self.step = 0
        # time = t_seg + (step - step_seg) dt: with a fixed step exactly step * dt, and the same
        # however the run was chunked or restarted
        self.t_seg = 0.0
        self.step_seg = 0
        self.adaptive = adaptive
        self.operations: list[Operation] = []
        self._steps_per_call = 16 if not self.domain.parallel else PARALLEL_CALL_STEPS
        self._interrupt_agreed = False
        self.between_calls = None  # called after each numba call (about every CALL_SECONDS of wall time)
        self._restored_fired: dict[str, int] = {}  # timed operations' counts from a checkpoint
        self._restored_last: dict[str, int] = {}  # the step each operation last ran at, from a checkpoint
        self.interrupted_cleanly = False  # the last run stopped on a signal at a consistent step
        self.whist = np.zeros((particles.n, len(walls.names), 3))
        self.pairs = np.zeros((0, 2), dtype=np.int64)
        self.uhist = np.zeros((0, 3))
        self.n_rebuilds = 0
        self.vmax = 0.0
        self._check_every = 1
        self._next_adapt = 0
        self._start(self.pairs, self.uhist)
        self.r_min = float(np.min(particles.r))
        if adaptive is not None:
            self._adapt()

    @property
    def vlimit(self) -> float:
        # a particle moving 5 % of the smallest radius in one step is no longer resolved
        return 0.05 * self.r_min / self.dt

    def _start(self, pairs_gid: np.ndarray, uhist: np.ndarray) -> None:
        """Hand the whole system to the domain; pairs_gid/uhist: contact histories by global id."""
        self.pairs = pairs_gid
        self.uhist = uhist
        self.domain.start(self)
        self._pending_keys = gid_keys(pairs_gid)
        self.rebuild_neighbours()

    # -- operations ---------------------------------------------------------------------------
    def add(self, name: str, every: int, action) -> "Simulation":
        if every < 1:
            raise ValueError(f"operation {name!r}: every = {every}: expected a positive number of steps")
        self.operations.append(Operation(name, int(every), action, last_step=self._restored_last.get(name)))
        return self

    def add_timed(self, name: str, interval: float, action) -> "Simulation":
        """action(sim) at the first step reaching each multiple of interval seconds (a restarted run
        picks up the count where its checkpoint left it)."""
        if not interval > 0:
            raise ValueError(f"operation {name!r}: interval = {interval}: expected a positive time")
        self.operations.append(
            Operation(
                name, None, action, float(interval), self._restored_fired.get(name, 0), self._restored_last.get(name)
            )
        )
        return self

    def _steps_to(self, t: float) -> int:
        """Steps until the time reaches t (at least 1)."""
        return max(1, math.ceil((t - self.time) / self.dt - TIME_TOLERANCE))

    def _due(self, op: Operation) -> bool:
        if op.interval is None:
            return self.step % op.every == 0
        return self.time >= op.next_time - TIME_TOLERANCE * self.dt

    def _steps_to_next(self, op: Operation) -> int:
        if op.interval is None:
            return op.every - self.step % op.every
        return self._steps_to(op.next_time)

    # -- neighbours ---------------------------------------------------------------------------
    @property
    def rebuild_displacement(self) -> float:
        """Displacement since the last build past which the neighbour list may miss a pair."""
        return REBUILD_SKIN_FRACTION * self.skin

    def rebuild_neighbours(self) -> None:
        p = self.p
        if self._pending_keys is not None:  # right after _start: histories are keyed by global id
            keys, self._pending_keys = self._pending_keys, None
        else:
            keys = pair_keys(p.gid, self.pairs)
        keys, hist = self.domain.redistribute(self, keys, self.uhist)
        p = self.p
        new_pairs = self.domain.local_pairs(p, find_pairs(p.x, p.r, self.skin), self.n_local)
        new_keys = pair_keys(p.gid, new_pairs)
        rows, found = remap_rows(keys, new_keys)
        uhist = np.zeros((len(new_pairs), 3))
        uhist[found] = hist[rows[found]]
        brows, bfound = remap_rows(gid_keys(self.b.ends), new_keys)
        self.pairs = np.ascontiguousarray(new_pairs)
        self.uhist = uhist
        self.pair_bond = np.where(bfound, brows, -1).astype(np.int64)
        self.x_ref = p.x[: self.n_local].copy()
        self.n_rebuilds += 1

    # -- the loop -----------------------------------------------------------------------------
    def bundles(self) -> tuple:
        """The arrays of this step as the laws' bundles (particles, bonds, pairs, walls): views of the
        state, rebuilt at each call because neighbour rebuilds and restarts replace arrays."""
        return (
            ParticleArrays.of(self.p),
            self.bond_law.arrays.of(self),
            self.contact_law.pairs.of(self),
            self.contact_law.walls.of(self),
        )

    def _kernel(self, n, half_skin2, vlimit2):
        loop = stepper.loop_for(self.bond_law)
        return loop(
            n,
            self.dt,
            self.gravity,
            half_skin2,
            vlimit2,
            self.n_local,
            self.x_ref,
            *self.bundles(),
            self.walls.force_sum,
        )

    def _advance(self, n: int) -> int:
        if not self.domain.parallel:
            done, status, _, vmax, _ = self._kernel(n, self.rebuild_displacement**2, self.vlimit**2)
        else:
            # one step at a time (ghosts are refreshed before each force evaluation); the rebuild and
            # blow-up decisions must be global, so every rank takes them together at a check. Checks
            # every few steps: the list is rebuilt at half the rebuild displacement, and the next check
            # comes before the fastest particle can have moved the other half
            inf = np.inf
            early = 0.5 * self.rebuild_displacement
            done = 0
            vmax = dmax = 0.0
            while done < n:
                k = min(n - done, self._check_every)
                for _ in range(k):
                    self.domain.exchange_ghosts(self.p)
                    _, _, _, v2, d2 = self._kernel(1, inf, inf)
                    vmax = max(vmax, v2) if v2 == v2 else inf
                    dmax = max(dmax, d2) if d2 == d2 else inf
                done += k
                # a signal on any rank stops every rank at this same step
                vmax, dmax, stop = self.domain.allreduce_max(np.array([vmax, dmax, float(pending())]))
                self._interrupt_agreed = stop > 0
                step_len = math.sqrt(vmax) * self.dt if vmax < inf else inf
                self._check_every = int(max(1, min(MAX_CHECK_EVERY, early / max(2.0 * step_len, 1e-300))))
                status = (
                    stepper.STATUS_BLOWUP
                    if not vmax < self.vlimit**2
                    else stepper.STATUS_REBUILD
                    if dmax > early**2
                    else stepper.STATUS_DONE
                )
                if status != stepper.STATUS_DONE or self._interrupt_agreed:
                    break
                vmax = dmax = 0.0
        self.step += done
        self.vmax = math.sqrt(vmax) if vmax == vmax else math.nan
        if status == stepper.STATUS_BLOWUP:
            self._blown_up()
        if status == stepper.STATUS_REBUILD:
            self.rebuild_neighbours()
        return done

    @property
    def time(self) -> float:
        return self.t_seg + (self.step - self.step_seg) * self.dt

    def set_dt(self, dt: float) -> None:
        """Go on with another time step from the present step (the time so far is kept)."""
        self.t_seg = self.time
        self.step_seg = self.step
        self.dt = float(dt)

    def _adapt(self) -> None:
        """Re-evaluate the adaptive step (every rank together; see timestep.AdaptiveTimeStep)."""
        ad = self.adaptive
        if self.domain.parallel:
            self.domain.exchange_ghosts(self.p)  # the ghosts' overlaps as of now
        nl = self.n_local
        v_max = math.sqrt(self.domain.allreduce_max(np.array([largest_speed_squared(self.p.v, nl)]))[0])
        dt_est, limit = ad.estimate(self, v_max)
        if self.domain.parallel:
            # the smallest estimate and its limit travel together: encode the limit in the rung order
            from .timestep import LIMITS

            best = -self.domain.allreduce_max(np.array([-dt_est]))[0]
            code = self.domain.allreduce_max(np.array([float(LIMITS.index(limit)) if dt_est == best else -1.0]))[0]
            dt_est, limit = best, LIMITS[int(code)]
        rung = ad.choose(dt_est)
        if rung != ad.rung:
            ad.rung = rung
            self.set_dt(ad.dt_of(rung))
            ad.history.append((self.time, self.dt, limit))
        self._next_adapt = self.step + ADAPT_EVERY

    def broken_bonds(self) -> int:
        """Number of broken bonds in the whole system (all ranks)."""
        return self.domain.count_broken(self)

    def _blown_up(self):
        nl = self.n_local
        bad = self.domain.allreduce_max(
            int(not (np.all(np.isfinite(self.p.x[:nl])) and np.all(np.isfinite(self.p.v[:nl]))))
        )
        what = (
            "positions or velocities became NaN/inf"
            if bad
            else (f"a particle reached {self.vmax:.3g} m/s, more than 5 % of the smallest radius per step")
        )
        hint = ""
        if self.dt_proposed is not None and self.dt > self.dt_proposed:
            hint = (
                f"; the time step {self.dt:.3g} s is above the proposed stable step "
                f"{self.dt_proposed:.3g} s: lower [loading] time_step"
            )
        else:
            hint = (
                "; likely causes: time step too large for the stiffest bond or contact, large initial "
                "overlaps, or a wall moving into the particles too fast"
            )
        raise SimulationError(f"simulation blew up at step {self.step} (t = {self.time:.6g} s): {what}{hint}")

    def run(self, n_steps: int | None = None, progress: bool = False, end_time: float | None = None) -> "Simulation":
        """Run n_steps more steps, or until the time reaches end_time, or until an operation returns True.

        SIGINT/SIGTERM raise `interrupt.Interrupted` only between whole steps with the operations of
        the last step done, so a checkpoint taken then restarts exactly (under MPI every rank stops
        at the same step).
        """
        if n_steps is None and end_time is None and not self.operations:
            raise ValueError("run: give n_steps, end_time or an operation that stops the run")
        end = None if n_steps is None else self.step + int(n_steps)
        bar = None
        if progress:
            from .progress import Progress

            # per cent of the simulated time, or steps
            bar = Progress(100.0, "%") if end_time is not None else Progress(n_steps, "step")
        step0 = self.step

        def left() -> int | None:
            ks = [self._steps_to_next(op) for op in self.operations]
            if end is not None:
                ks.append(end - self.step)
            if end_time is not None:
                ks.append(self._steps_to(end_time))
            if self.adaptive is not None:
                ks.append(max(1, self._next_adapt - self.step))
            return min(ks)

        def finished() -> bool:
            return (end is not None and self.step >= end) or (
                end_time is not None and self.time >= end_time - TIME_TOLERANCE * self.dt
            )

        try:
            with deferred_interrupts():
                # an operation whose moment has come but that did not run (an exception in an earlier
                # operation of that step ended the run before it) runs now, as it would have
                if self._fire(self._missed()):
                    return self
                while not finished():
                    if self.adaptive is not None and self.step >= self._next_adapt:
                        self._adapt()
                    chunk = left()
                    while chunk > 0:
                        t0 = time.perf_counter()
                        done = self._advance(min(chunk, self._steps_per_call))
                        if not self.domain.parallel:
                            # under MPI every rank must take the same steps per call (they meet in
                            # collectives inside): wall-time tuning, which differs by rank, would
                            # desynchronise them; there the checks bound a call anyway
                            self._tune_call_length(done, time.perf_counter() - t0)
                        if self.between_calls is not None:
                            self.between_calls()
                        chunk -= done
                        if bar is not None:
                            bar.update(100.0 * self.time / end_time if end_time is not None else self.step - step0)
                        if chunk > 0:  # between steps that no operation awaits: a consistent point
                            self._interrupt_point()
                    if self._fire(self.operations):
                        break
                    self._interrupt_point()
        finally:
            if bar is not None:
                bar.close()
        return self

    def _fire(self, ops) -> bool:
        """Run the operations that are due now; True if one of them stops the run."""
        stop = False
        for op in ops:
            if self._due(op):
                if op.interval is not None:
                    op.fired += 1
                op.last_step = self.step
                if op.action(self):
                    stop = True
        return stop

    def _missed(self) -> list[Operation]:
        """Operations a restored run owes its present step: timed ones whose moment came, and step ones due
        now that had not run at it when the checkpoint was taken (an exception in an earlier operation of
        that step ended the run before them)."""
        return [
            op
            for op in self.operations
            if op.interval is not None or (op.last_step is not None and op.last_step != self.step and self._due(op))
        ]

    def _interrupt_point(self) -> None:
        if self.domain.parallel:
            if self._interrupt_agreed:
                self._interrupt_agreed = False
                self.interrupted_cleanly = True
                raise_if_pending()
                raise Interrupted("signal on another rank")
        else:
            if pending():
                self.interrupted_cleanly = True
            raise_if_pending()

    def _tune_call_length(self, done: int, seconds: float) -> None:
        """Steps per numba call so that one call lasts about CALL_SECONDS (results do not depend on it)."""
        if done >= self._steps_per_call and seconds < 0.5 * CALL_SECONDS:
            self._steps_per_call = min(1 << 20, 2 * self._steps_per_call)
        elif seconds > 2.0 * CALL_SECONDS and self._steps_per_call > 1:
            self._steps_per_call = max(1, self._steps_per_call // 2)

    # -- checkpoints --------------------------------------------------------------------------
    P_FIELDS = ["x", "v", "w", "r", "mass", "inertia", "mat"]

    @property
    def bond_fields(self) -> tuple:
        """The per-bond arrays a checkpoint holds besides pairs and gid: the geometry and the law's history."""
        return BOND_GEOMETRY + self.bond_law.history_names

    def state_arrays(self) -> dict | None:
        """The whole system (gathered on rank 0; None elsewhere): everything the loop needs to go on
        exactly as if it had never stopped, on any number of ranks."""
        d = self.domain
        nl = self.n_local
        rows = {k: getattr(self.p, k) for k in self.P_FIELDS}
        rows["whist_flat"] = self.whist.reshape(len(self.whist), -1)
        parts = d.gather_rows(self, rows)
        bonds = d.gather_bonds(self, {k: getattr(self.b, k) for k in self.bond_fields})
        live = np.any(self.uhist != 0.0, axis=1) & (self.pairs[:, 0] < nl)
        hist = d.gather((pair_keys(self.p.gid, self.pairs[live]), self.uhist[live]))
        force_sum = d.allreduce_sum(self.walls.force_sum)
        if not d.is_root:
            return None
        keys = np.concatenate([h[0] for h in hist])
        uh = np.concatenate([h[1] for h in hist])
        keys, first = np.unique(keys, return_index=True)
        out = {
            "step": np.int64(self.step),
            "time": np.float64(self.time),
            "dt": np.float64(self.dt),
            "t_seg": np.float64(self.t_seg),
            "step_seg": np.int64(self.step_seg),
            "next_adapt": np.int64(self._next_adapt),
            "pairs_gid": np.stack([keys >> 31, keys & ((np.int64(1) << 31) - 1)], axis=1),
            "uhist": uh[first],
            "walls.geom": self.walls.geom,
            "walls.vel": self.walls.vel,
            "walls.force_sum": force_sum,
        }
        out |= {f"op.{op.name}.fired": np.int64(op.fired) for op in self.operations if op.interval is not None}
        out |= {
            f"op.{op.name}.last_step": np.int64(-1 if op.last_step is None else op.last_step) for op in self.operations
        }
        if self.adaptive is not None:
            out |= self.adaptive.state()
        out |= {f"p.{k}": v for k, v in parts.items()}
        out |= {f"b.{k}": v for k, v in bonds.items()}
        return out

    def load_state_arrays(self, data) -> None:
        """Go on from state_arrays() output (every rank passes the same data)."""
        n = len(data["p.gid"])
        if n != len(self.p.gid) and not self.domain.parallel:
            raise ValueError(f"checkpoint: {n} particles, this system {len(self.p.gid)}")
        self.step = int(data["step"])
        if "dt" in data:  # the step and the time bookkeeping as they were (adaptive runs change dt)
            self.dt = float(data["dt"])
            self.t_seg = float(data["t_seg"])
            self.step_seg = int(data["step_seg"])
            self._next_adapt = int(data["next_adapt"])
        self._restored_fired = {k[3:-6]: int(data[k]) for k in data if k.startswith("op.") and k.endswith(".fired")}
        self._restored_last = {k[3:-10]: int(data[k]) for k in data if k.startswith("op.") and k.endswith(".last_step")}
        for op in self.operations:
            if op.interval is not None:
                op.fired = self._restored_fired.get(op.name, 0)
            op.last_step = self._restored_last.get(op.name)
        if self.adaptive is not None:
            self.adaptive.restore(data)
        self.p = Particles(
            **{k: np.ascontiguousarray(data[f"p.{k}"]) for k in self.P_FIELDS}, gid=np.ascontiguousarray(data["p.gid"])
        )
        self.whist = np.ascontiguousarray(data["p.whist_flat"]).reshape(n, len(self.walls.names), 3)
        missing = [k for k in self.bond_fields if f"b.{k}" not in data]
        if missing:
            raise ValueError(
                f"checkpoint: no bond arrays {missing}: it was written by another bond law than "
                f"this case's (its history is {list(self.bond_law.history_names)})"
            )
        arrays = {k: np.ascontiguousarray(data[f"b.{k}"]) for k in self.bond_fields}
        self.b = Bonds.from_arrays(
            np.ascontiguousarray(data["b.pairs"], dtype=np.int64), arrays | {"gid": np.ascontiguousarray(data["b.gid"])}
        )
        self.walls.geom[:] = data["walls.geom"]
        self.walls.vel[:] = data["walls.vel"]
        self._start(np.ascontiguousarray(data["pairs_gid"], dtype=np.int64), np.ascontiguousarray(data["uhist"]))
        self.walls.force_sum[:] = self.on_wall_ranks(data["walls.force_sum"])

    def on_wall_ranks(self, per_wall) -> np.ndarray:
        """A restored per-wall running sum (one row per wall), kept on the one rank that adds to each wall's
        sum (domain.wall_ranks, known once the domain has started) and zero on the others."""
        mine = self.domain.wall_ranks(self.walls) == self.domain.rank
        return np.where(mine[:, None], np.asarray(per_wall), 0.0)

    # -- diagnostics --------------------------------------------------------------------------
    def kinetic_energy(self) -> float:
        p = self.p
        n = self.n_local
        return float(
            self.domain.allreduce_sum(
                0.5 * np.sum(p.mass[:n] * np.sum(p.v[:n] ** 2, axis=1))
                + 0.5 * np.sum(p.inertia[:n] * np.sum(p.w[:n] ** 2, axis=1))
            )
        )
