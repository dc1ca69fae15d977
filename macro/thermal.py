"""Temperature fields on the mesh, read at the quadrature points by the card's temperature law.

A field is given as one of

* a number (K): uniform;
* a Python callable ``T(x)`` of the coordinates ``x`` (dim, ...) returning K of the same point shape;
* :class:`SteadyConduction`: steady heat conduction div(k grad T) = 0 with uniform conductivity (so k
  drops out) and Dirichlet temperatures on named boundaries, the others insulated; solved by scikit-fem
  with the displacement's Lagrange element, in the plane (plane strain, 3D) or axisymmetric
  (div in cylindrical coordinates: the weak form carries r = x[0]).

:func:`point_temperature` turns it into a :class:`PointTemperature` (the temperature and the shift
factor a_T at every quadrature point); :class:`macro.solver.Problem` then hands the laws the reduced
time step a_T Δt.  A uniform field stays a number, so the laws take their scalar arithmetic.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import skfem
from skfem.helpers import dot, grad


@dataclass(frozen=True)
class SteadyConduction:
    """Dirichlet temperatures (K) by boundary name, e.g. {"inner": 248.15, "outer": 273.15}."""

    boundaries: dict

    def __post_init__(self):
        if len(self.boundaries) < 1:
            raise ValueError("steady conduction: expected a temperature on at least one boundary")
        for name, T in self.boundaries.items():
            if not (np.isfinite(T) and T > 0):
                raise ValueError(f"temperature on boundary {name!r} = {T!r}: expected an absolute temperature > 0 in K")


@dataclass(frozen=True)
class PointTemperature:
    kelvin: float | np.ndarray  # a number (uniform) or (nelems, nqp)
    shift: float | np.ndarray  # a_T at the same points
    at: object = None  # points (dim, npts) -> K there (the field itself, for the outputs)


def solve_conduction(disc, spec: SteadyConduction) -> np.ndarray:
    """Nodal temperatures (scalar DOFs of the displacement's element) of the steady conduction problem."""
    basis = skfem.Basis(disc.mesh, disc.scalar_element, intorder=disc.intorder)
    axisymmetric = disc.formulation == "axisymmetric"

    @skfem.BilinearForm
    def conduction(u, v, w):
        # in axisymmetry dΩ = 2π r dr dz; the constant 2π cancels
        weight = w.x[0] if axisymmetric else 1.0
        return dot(grad(u), grad(v)) * weight

    K = skfem.asm(conduction, basis)
    T = np.zeros(basis.N)
    fixed = []
    named = disc.mesh.boundaries or {}
    for name, value in spec.boundaries.items():
        if name not in named:
            known = ", ".join(sorted(named)) or "none"
            raise ValueError(f"temperature boundary {name!r}: expected one of the mesh's boundaries ({known})")
        dofs = basis.get_dofs(named[name]).all()
        T[dofs] = value
        fixed.append(dofs)
    T = skfem.solve(*skfem.condense(K, np.zeros(basis.N), x=T, D=np.unique(np.concatenate(fixed))))
    return T


def temperature_at_points(disc, field):
    """The temperature (K) at the quadrature points (nelems, nqp), or the number of a uniform field,
    and a function points (dim, npts) -> K there."""
    if isinstance(field, (int, float, np.floating)) and not isinstance(field, bool):
        return float(field), lambda pts: np.full(np.shape(pts)[1], float(field))
    if isinstance(field, SteadyConduction):
        basis = skfem.Basis(disc.mesh, disc.scalar_element, intorder=disc.intorder)
        nodal = solve_conduction(disc, field)
        return np.asarray(basis.interpolate(nodal)), lambda pts: basis.probes(np.asarray(pts)) @ nodal
    if callable(field):
        T = np.asarray(field(disc.x), dtype=float)
        if T.shape != disc.point_shape:
            T = np.broadcast_to(T, disc.point_shape).copy()
        return T, lambda pts: np.broadcast_to(np.asarray(field(np.asarray(pts)), dtype=float), np.shape(pts)[1:]).copy()
    raise ValueError(f"temperature field {field!r}: expected a number (K), a callable T(x) or SteadyConduction")


def point_temperature(card, disc, field) -> PointTemperature | None:
    """What the laws need from ``field`` with ``card``'s [temperature]; None when no field is given.
    A field with a card that has no temperature law is refused (its rates hold at an unknown temperature)."""
    if field is None:
        return None
    if card.temperature is None:
        raise ValueError(
            f"{card.source}: a temperature field is given but the card has no [temperature] "
            "table (its rates hold at one unknown temperature): add [temperature] or run "
            "without a temperature"
        )
    T, at = temperature_at_points(disc, field)
    if np.any(~np.isfinite(T) | (T <= 0)):
        bad = np.ravel(T)[np.flatnonzero(~np.isfinite(np.ravel(T)) | (np.ravel(T) <= 0))[0]]
        raise ValueError(
            f"temperature field: {float(bad)!r} K at a quadrature point: expected absolute temperatures > 0 in K"
        )
    return PointTemperature(T, card.temperature.shift_factor(T), at)
