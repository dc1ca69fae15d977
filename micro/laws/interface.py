"""What a law hands the step loop: its arrays as one named bundle, and a kernel that takes it.

A bundle is a NamedTuple (numba types it by its class, field by field). The step loop
(micro/stepper.py) calls the generic functions below on bundles; when numba compiles the loop it
picks, from each bundle's class, the kernel that law registered with `implements`. So the loop names
bundles, never a law's arrays, and a new bond or contact law is one file (its case table, its history,
its bundle, its kernel registered here) plus one line in laws/__init__.py's registry.

A law from outside the package (laws/__init__.py register_bond_law) works the same way; its step loop
is a copy cached under its own name (micro/stepper.py loop_for): numba's cache indexes a compiled loop
by its bundles' classes, and an index naming a class from a user's module could not be read by runs
that cannot import it, so only the runs of that law read the copy's index.

Every generic has the signature (particles, state, n_local, dt): the forces of one law on the
particles (a ParticleArrays; the first n_local are owned by this rank, the rest are ghosts), with
`state` the law's bundle, updated in place. bond_forces returns the number of bonds broken in this
call (the loop counts them); what the contact generics return is not used.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import types
from numba.extending import overload

from ..jit import LAW_OPTIONS


class ParticleArrays(NamedTuple):
    """Per-particle rows every law reads (x, v, w, r, mass, inertia, mat) or adds to (f, t, roll)."""

    x: np.ndarray
    v: np.ndarray
    w: np.ndarray
    f: np.ndarray
    t: np.ndarray
    roll: np.ndarray
    r: np.ndarray
    mass: np.ndarray
    inertia: np.ndarray
    mat: np.ndarray

    @classmethod
    def of(cls, p) -> "ParticleArrays":
        return cls(p.x, p.v, p.w, p.f, p.t, p.roll, p.r, p.mass, p.inertia, p.mat)


def bond_forces(particles, state, n_local, dt):
    """Forces and moments of every intact bond; returns the number of bonds broken in this call."""
    raise TypeError("bond_forces is compiled into numba kernels; call a law's own kernel from Python")


def pair_forces(particles, state, n_local, dt):
    """Contact forces of the particle pairs of the neighbour list."""
    raise TypeError("pair_forces is compiled into numba kernels; call a law's own kernel from Python")


def wall_forces(particles, state, n_local, dt):
    """Contact forces between the owned particles and the walls (and the force on each wall)."""
    raise TypeError("wall_forces is compiled into numba kernels; call a law's own kernel from Python")


_KERNELS: dict = {}  # bundle class -> the Python functions of the kernels registered for it


def registered_kernels(bundle: type) -> list:
    """The Python functions of the kernels `implements` registered for this bundle class."""
    return list(_KERNELS.get(bundle, ()))


def implements(generic, bundle: type):
    """Decorator: the kernel `k(particles, state, n_local, dt)` is `generic` for states of class bundle."""

    def register(kernel):
        _KERNELS.setdefault(bundle, []).append(getattr(kernel, "py_func", kernel))

        @overload(generic, jit_options=LAW_OPTIONS)
        def _typed(particles, state, n_local, dt):
            if isinstance(state, types.BaseNamedTuple) and state.instance_class is bundle:
                return lambda particles, state, n_local, dt: kernel(particles, state, n_local, dt)
            return None

        return kernel

    return register
