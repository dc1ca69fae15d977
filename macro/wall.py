"""Frictional contact of the body with a rigid wall along a boundary (penalty + Coulomb friction).

At each facet quadrature point, with the outward normal n of the body (pointing into the wall) and the
wall at the reference position of the boundary:

* normal: gap closure g = u·n; traction t_n = -k_n <g>₊ n (no tension: the body may separate);
* tangential: elastic stick t_t = -k_t (u_t - s) with the slip s as history, limited by Coulomb,
  |t_t| <= μ k_n <g>₊; beyond it the return t_t = μ k_n <g>₊ m, m = t_trial/|t_trial|, and the slip
  is updated so that the stick relation holds with the limited traction.

The consistent tangent dt/du is non-symmetric while sliding (the friction limit depends on the normal
closure), which is why a model with a wall is solved with a non-symmetric linear solver.  The penalty
stiffnesses default to ``penalty`` × E / h (h: the element size along the wall): large enough that the
penetration is a small fraction of the displacements, small enough to keep the conditioning moderate.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import skfem

from .loads import boundary_facets


@dataclass(frozen=True)
class CoulombWall:
    boundary: str
    friction: float
    normal_stiffness: float | None = None  # Pa/m
    tangential_stiffness: float | None = None  # Pa/m
    penalty: float = 100.0


class WallInterface:
    """The discretised wall: facet quadrature data, traction, tangent and slip history."""

    def __init__(self, disc, wall: CoulombWall, youngs_modulus: float):
        if not wall.friction >= 0:
            raise ValueError(f"wall friction {wall.friction!r}: expected a coefficient >= 0")
        self.disc, self.wall = disc, wall
        facets = boundary_facets(disc.mesh, wall.boundary)
        fb = skfem.FacetBasis(disc.mesh, disc.basis.elem, facets=facets, intorder=disc.intorder + 1)
        self.dofs = np.ascontiguousarray(fb.element_dofs.T)  # (nf, nb)
        self.phi = np.stack([np.asarray(fb.basis[k][0]) for k in range(fb.Nbfun)], axis=1)  # (dim, nb, nf, nq)
        self.n = fb.normals  # (dim, nf, nq)
        x = np.asarray(fb.global_coordinates())
        ring = 2.0 * np.pi * x[0] if disc.formulation == "axisymmetric" else 1.0
        self.dA = fb.dx * ring
        self.x = x
        h = np.sqrt(fb.dx.sum(axis=1).mean()) if disc.dim == 3 else fb.dx.sum(axis=1).mean()
        self.kn = wall.normal_stiffness or wall.penalty * youngs_modulus / h
        self.kt = wall.tangential_stiffness or self.kn
        self.shape = fb.dx.shape

    def init_history(self) -> np.ndarray:
        return np.zeros((self.disc.dim, *self.shape))  # tangential slip vector s

    def displacement(self, u):
        return np.einsum("dkfq,fk->dfq", self.phi, u[self.dofs])

    def update(self, u, slip):
        """Traction on the body (dim, nf, nq), its derivative dt/du (dim, dim, nf, nq), new slip."""
        uq = self.displacement(u)
        n = self.n
        g = np.einsum("dfq,dfq->fq", uq, n)
        closed = g > 0
        tn = -self.kn * np.where(closed, g, 0.0)
        ut = uq - g * n
        t_trial = -self.kt * (ut - slip)
        t_trial -= np.einsum("dfq,dfq->fq", t_trial, n) * n  # keep it tangential
        tt_norm = np.sqrt(np.einsum("dfq,dfq->fq", t_trial, t_trial))
        limit = self.wall.friction * (-tn)
        sliding = tt_norm > limit
        m = t_trial / np.where(tt_norm > 0, tt_norm, 1.0)
        tt = np.where(sliding, limit * m, t_trial)
        new_slip = ut + tt / self.kt
        dim = self.disc.dim
        eye = np.eye(dim)[:, :, None, None]
        nn = np.einsum("ifq,jfq->ijfq", n, n)
        proj = eye - nn
        D = -self.kn * closed * nn  # normal part
        stick_t = -self.kt * proj
        mm = np.einsum("ifq,jfq->ijfq", m, m)
        ratio = limit / np.where(tt_norm > 0, tt_norm, 1.0)
        slide_t = -self.kt * ratio * (proj - mm) + self.wall.friction * self.kn * closed * np.einsum(
            "ifq,jfq->ijfq", m, n
        )
        D = D + np.where(sliding, slide_t, stick_t)
        traction = tn * n + tt
        return traction, D, new_slip

    def force(self, traction) -> np.ndarray:
        fe = np.einsum("dkfq,dfq,fq->fk", self.phi, traction, self.dA)
        return np.bincount(self.dofs.ravel(), fe.ravel(), minlength=self.disc.ndofs)

    def element_matrices(self, D) -> np.ndarray:
        """-∫ φ_kᵀ (dt/du) φ_l dA per facet (the wall's contribution to the Newton matrix)."""
        return -np.einsum("ikfq,ijfq,jlfq,fq->fkl", self.phi, D, self.phi, self.dA, optimize=True)

    def normal_pressure(self, traction) -> np.ndarray:
        """Contact pressure on the wall (positive in compression) at the facet points."""
        return -np.einsum("dfq,dfq->fq", traction, self.n)

    def shear_traction(self, traction) -> np.ndarray:
        """Friction traction on the body along the tangent (-n_y, n_x) in 2D (up for a wall at r=R)."""
        t = np.stack([-self.n[1], self.n[0]]) if self.disc.dim == 2 else None
        return np.einsum("dfq,dfq->fq", traction, t) if t is not None else None
