"""Boundary conditions and loads: prescribed displacement, pressure, gravity; time amplitudes.

Loads are linear in their amplitude, so each one is assembled once (scikit-fem linear forms on the
cell or facet basis) and scaled in time: f_ext(t) = Σ a_i(t) F_i.  Pressure acts along the reference
normal (small strain) and may vary linearly in space, p(x) = value + gradient · x, which is how earth
pressure grows with depth.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import skfem
from skfem.helpers import dot

COMPONENTS = {"x": 0, "y": 1, "z": 2, "r": 0}


class LoadError(ValueError):
    """A boundary condition names a boundary or component the mesh does not have."""


@dataclass(frozen=True)
class Amplitude:
    """Piecewise-linear factor a(t) through the points (t_k, a_k); constant outside; default 1."""

    points: tuple = ((0.0, 1.0),)

    def __post_init__(self):
        pts = np.asarray(self.points, dtype=float)
        if pts.ndim != 2 or pts.shape[1] != 2 or pts.shape[0] < 1 or np.any(np.diff(pts[:, 0]) <= 0):
            raise LoadError(f"amplitude {self.points!r}: expected [[t0, a0], [t1, a1], ...] with increasing times")

    def __call__(self, t: float) -> float:
        pts = np.asarray(self.points, dtype=float)
        return float(np.interp(t, pts[:, 0], pts[:, 1]))

    @property
    def breakpoints(self) -> np.ndarray:
        return np.asarray(self.points, dtype=float)[:, 0]


CONSTANT = Amplitude()


@dataclass(frozen=True)
class Dirichlet:
    """u_c = value · a(t) on a boundary for each listed component (names x, y, z; r = x)."""

    boundary: str
    components: tuple = ("x", "y")
    value: float = 0.0
    amplitude: Amplitude = CONSTANT


@dataclass(frozen=True)
class Pressure:
    """Normal pressure p(x) a(t) on a boundary (positive pushes on the body, compression)."""

    boundary: str
    value: float
    gradient: tuple | None = None
    amplitude: Amplitude = CONSTANT


@dataclass(frozen=True)
class Gravity:
    """Body force ρ g a(t)."""

    density: float
    acceleration: tuple = (0.0, -9.81)
    amplitude: Amplitude = CONSTANT


def boundary_facets(mesh, name: str) -> np.ndarray:
    boundaries = mesh.boundaries or {}
    if name not in boundaries:
        known = ", ".join(sorted(boundaries)) or "none"
        raise LoadError(f"boundary {name!r} is not in the mesh (it has: {known})")
    return boundaries[name]


def component_index(name: str, dim: int, formulation: str) -> int:
    if formulation == "axisymmetric" and name == "z":
        return 1
    if name not in COMPONENTS or COMPONENTS[name] >= dim or (name == "r" and formulation != "axisymmetric"):
        allowed = "r, z" if formulation == "axisymmetric" else ", ".join("xyz"[:dim])
        raise LoadError(f"displacement component {name!r}: expected one of {allowed}")
    return COMPONENTS[name]


def dirichlet_dofs(disc, bc: Dirichlet) -> np.ndarray:
    dofs = disc.basis.get_dofs(boundary_facets(disc.mesh, bc.boundary))
    comps = [component_index(c, disc.dim, disc.formulation) for c in bc.components]
    return np.unique(np.concatenate([dofs.all(f"u^{c + 1}") for c in comps]))


def _facet_basis(disc, facets):
    return skfem.FacetBasis(disc.mesh, disc.basis.elem, facets=facets, intorder=disc.intorder + 1)


def _ring(disc, x):
    return 2.0 * np.pi * x[0] if disc.formulation == "axisymmetric" else 1.0


def pressure_vector(disc, load: Pressure) -> np.ndarray:
    fb = _facet_basis(disc, boundary_facets(disc.mesh, load.boundary))
    grad = np.zeros(disc.dim) if load.gradient is None else np.asarray(load.gradient, dtype=float)
    if grad.shape != (disc.dim,):
        raise LoadError(f"pressure gradient {load.gradient!r}: expected {disc.dim} numbers (Pa/m)")

    @skfem.LinearForm
    def form(v, w):
        p = load.value + sum(grad[i] * w.x[i] for i in range(disc.dim))
        return -p * dot(w.n, v) * _ring(disc, w.x)

    return form.assemble(fb)


def gravity_vector(disc, load: Gravity) -> np.ndarray:
    g = np.asarray(load.acceleration, dtype=float)
    if g.shape != (disc.dim,):
        raise LoadError(f"gravity acceleration {load.acceleration!r}: expected {disc.dim} numbers")

    @skfem.LinearForm
    def form(v, w):
        return load.density * sum(g[i] * v[i] for i in range(disc.dim)) * _ring(disc, w.x)

    return form.assemble(disc.basis)


@dataclass
class LoadSet:
    """The assembled loads of a model: fixed DOFs and their values, and f_ext(t)."""

    disc: object
    dirichlet: list = field(default_factory=list)
    loads: list = field(default_factory=list)

    def __post_init__(self):
        self._dofs = [dirichlet_dofs(self.disc, bc) for bc in self.dirichlet]
        self._vectors = []
        for load in self.loads:
            if isinstance(load, Pressure):
                self._vectors.append(pressure_vector(self.disc, load))
            elif isinstance(load, Gravity):
                self._vectors.append(gravity_vector(self.disc, load))
            else:
                raise LoadError(f"unknown load {load!r}")

    @property
    def constrained(self) -> np.ndarray:
        return np.unique(np.concatenate(self._dofs)) if self._dofs else np.zeros(0, dtype=np.int64)

    def prescribed(self, t: float):
        """(dofs, values) of the displacement prescribed at time t (later conditions win)."""
        dofs, vals = [], []
        for bc, d in zip(self.dirichlet, self._dofs):
            dofs.append(d)
            vals.append(np.full(d.size, bc.value * bc.amplitude(t)))
        if not dofs:
            return np.zeros(0, dtype=np.int64), np.zeros(0)
        return np.concatenate(dofs), np.concatenate(vals)

    def external_force(self, t: float) -> np.ndarray:
        f = np.zeros(self.disc.ndofs)
        for load, vec in zip(self.loads, self._vectors):
            f += load.amplitude(t) * vec
        return f

    def breakpoints(self) -> np.ndarray:
        pts = [bc.amplitude.breakpoints for bc in self.dirichlet] + [ld.amplitude.breakpoints for ld in self.loads]
        return np.unique(np.concatenate(pts)) if pts else np.zeros(0)
