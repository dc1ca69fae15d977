"""The explicit time loop: forces (bonds, contacts, walls), leapfrog integration, wall motion.

The loop knows no law: it calls the generic bond_forces, pair_forces and wall_forces on the laws'
bundles, and numba compiles in the kernel each bundle's law registered (micro/laws/interface.py).

Several steps run inside one numba call so the Python layer only wakes up for output, drivers and
Verlet-list rebuilds. The loop returns early when the list must be rebuilt (some particle moved more
than half the skin since the last build) or when the state blew up.
"""

from __future__ import annotations

import hashlib
import inspect
import math
import types
from pathlib import Path

from numba import njit

from .jit import LAW_OPTIONS, kernel
from .laws.hertz_mindlin import WALL_PLANE
from .laws.interface import bond_forces, pair_forces, registered_kernels, wall_forces

STATUS_DONE, STATUS_REBUILD, STATUS_BLOWUP = 0, 1, 2


@kernel
def leapfrog(x, v, w, f, t, roll, mass, inertia, gravity, dt, n_local, x_ref):
    """Symplectic Euler (leapfrog): v += a dt, x += v dt; spheres, so w += T / I dt, then the rolling
    friction: the spin loses roll dt / I along its direction, and stops if that is more than it has
    (roll = the particle's rolling-friction torque capacity, see laws/hertz_mindlin.py).

    Returns (max squared displacement since x_ref, max squared speed); NaN counts as inf.
    """
    dmax = 0.0
    vmax = 0.0
    for i in range(n_local):
        im = dt / mass[i]
        ii = dt / inertia[i]
        for c in range(3):
            v[i, c] += f[i, c] * im + gravity[c] * dt
            x[i, c] += v[i, c] * dt
            w[i, c] += t[i, c] * ii
        if roll[i] > 0.0:
            wm = math.sqrt(w[i, 0] ** 2 + w[i, 1] ** 2 + w[i, 2] ** 2)
            stop = roll[i] * ii
            s = 0.0 if wm <= stop else 1.0 - stop / wm
            w[i, 0] *= s
            w[i, 1] *= s
            w[i, 2] *= s
        d = (x[i, 0] - x_ref[i, 0]) ** 2 + (x[i, 1] - x_ref[i, 1]) ** 2 + (x[i, 2] - x_ref[i, 2]) ** 2
        s = v[i, 0] ** 2 + v[i, 1] ** 2 + v[i, 2] ** 2
        # NaN never compares greater, so keep it explicitly
        if d > dmax or d != d:
            dmax = d if d == d else math.inf
        if s > vmax or s != s:
            vmax = s if s == s else math.inf
    return dmax, vmax


@kernel
def compute_forces(P, B, C, W, n_local, dt):
    """All forces of one step into P.f, P.t, P.roll (zeroed here) and the wall forces W.force, from
    the bundles of the bond law (B), and of the contact law for pairs (C) and walls (W) (laws/interface.py).
    Returns the bonds broken now."""
    P.f[:] = 0.0
    P.t[:] = 0.0
    P.roll[:] = 0.0
    W.force[:] = 0.0
    nb = bond_forces(P, B, n_local, dt)
    pair_forces(P, C, n_local, dt)
    wall_forces(P, W, n_local, dt)
    return nb


@kernel
def move_walls(wall_kind, wall_geom, wall_vel, dt):
    for k in range(wall_kind.shape[0]):
        if wall_kind[k] == WALL_PLANE:
            for c in range(3):
                wall_geom[k, c] += wall_vel[k, c] * dt
        else:
            wall_geom[k, 0] += wall_vel[k, 0] * dt
            wall_geom[k, 1] += wall_vel[k, 1] * dt


@kernel
def run_steps(n_steps, dt, gravity, half_skin2, vlimit2, n_local, x_ref, P, B, C, W, wall_force_sum):
    """Advance up to n_steps (bundles as in compute_forces). Returns (steps done, status, bonds broken,
    max squared speed, max squared displacement since the last neighbour build)."""
    n_broke = 0
    vmax = 0.0
    dmax = 0.0
    for s in range(n_steps):
        n_broke += compute_forces(P, B, C, W, n_local, dt)
        wall_force_sum += W.force
        dmax, vmax = leapfrog(P.x, P.v, P.w, P.f, P.t, P.roll, P.mass, P.inertia, gravity, dt, n_local, x_ref)
        move_walls(W.kind, W.geom, W.vel, dt)
        if not vmax < vlimit2:
            return s + 1, STATUS_BLOWUP, n_broke, vmax, dmax
        if dmax > half_skin2:
            return s + 1, STATUS_REBUILD, n_broke, vmax, dmax
    return n_steps, STATUS_DONE, n_broke, vmax, dmax


def _copy(dispatcher, tag: str | None, **calls):
    """A copy of a kernel with the kernels it calls by name replaced: cached under its own name, the
    kernel's with `tag` appended (its own index file in numba's cache), or outside the cache (tag None)."""
    f = dispatcher.py_func
    g = types.FunctionType(f.__code__, dict(f.__globals__, **calls), f.__name__, f.__defaults__, f.__closure__)
    if tag is None:
        return njit(cache=False, **LAW_OPTIONS)(g)
    g.__qualname__ = f"{f.__qualname__}__{tag}"
    return njit(cache=True, **LAW_OPTIONS)(g)


def outside_tag(law) -> str | None:
    """The name an outside law's step loop is cached under: its bundle class and a digest of the source
    files of that class and of the kernels registered for it (laws/interface.py), so that an edited law
    file compiles anew; None (no cache) for a law without source files (defined interactively)."""
    try:
        files = {inspect.getfile(law.arrays)} | {inspect.getfile(k) for k in registered_kernels(law.arrays)}
        h = hashlib.sha256()
        for name in sorted(files):
            h.update(Path(name).read_bytes())
    except (TypeError, OSError):
        return None
    return f"{law.arrays.__name__}_{h.hexdigest()[:16]}"


_OUTSIDE: dict = {}


def loop_for(law) -> object:
    """The step loop (run_steps) for a bond law of micro/laws/__init__.py. A law from outside the package
    gets its own copy of the loop (with compute_forces), cached under its own name (outside_tag): numba's
    cache indexes a compiled loop by its bundles' classes, and a process that cannot import a user's
    module could not read an index that names its class, so the package's loop never sees one; the
    copy's index is read only by the processes that run that law. The digest in the name stands for the
    law's files: a kernel that calls functions of yet another module of the user's is not watched."""
    if law.in_package:
        return run_steps
    loop = _OUTSIDE.get(law.arrays)
    if loop is None:  # once per process (the Simulation asks at every call of the loop): the module in
        tag = outside_tag(law)  # memory is the code it runs, whatever happens to its file later
        loop = _OUTSIDE[law.arrays] = _copy(run_steps, tag, compute_forces=_copy(compute_forces, tag))
    return loop
