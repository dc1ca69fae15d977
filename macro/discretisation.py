"""Displacement discretisation on a scikit-fem mesh: strain operators, internal force, tangent assembly.

scikit-fem provides the mesh, the (vector) element, the quadrature and the DOF numbering; the small-
strain operator B is built once from its basis functions, so that per Newton iteration

    ε_q = B_q u_e,   f_int = Σ_e Σ_q B_qᵀ σ_q dΩ_q,   K = Σ_e Σ_q B_qᵀ C_q B_q dΩ_q

are a handful of batched NumPy products (the forms are the usual ones; computing them this way avoids
one Python call per pair of local basis functions, which dominates at 10⁴–10⁵ DOFs).  The tangent is
scattered into a CSR matrix of the *free* DOFs whose sparsity pattern and scatter map are computed once.

Formulations (Mandel components active in B):

* ``plane-strain``  (x, y):   ε_xx, ε_yy, √2 ε_xy           (ε_zz = 0, σ_zz from the law)
* ``axisymmetric``  (r, z):   ε_rr, ε_zz, ε_θθ = u_r/r, √2 ε_rz, dΩ = 2π r dr dz (whole ring)
* ``3d``:                      all six
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp
import skfem

from . import tensor

FORMULATIONS = ("plane-strain", "axisymmetric", "3d")
# Mandel index of each row of B; out-of-plane normal strain is index 2 (zero in plane strain)
ACTIVE = {"plane-strain": (0, 1, 5), "axisymmetric": (0, 1, 2, 5), "3d": (0, 1, 2, 3, 4, 5)}

_ELEMENTS = {  # mesh type -> {order: (element, quadrature order plane, quadrature order axisymmetric)}
    skfem.MeshTri1: {1: (skfem.ElementTriP1, 1, 2), 2: (skfem.ElementTriP2, 2, 4)},
    skfem.MeshQuad1: {1: (skfem.ElementQuad1, 2, 3), 2: (skfem.ElementQuad2, 4, 5)},
    skfem.MeshTet1: {1: (skfem.ElementTetP1, 1, 1), 2: (skfem.ElementTetP2, 2, 2)},
    skfem.MeshHex1: {1: (skfem.ElementHex1, 2, 2), 2: (skfem.ElementHex2, 4, 4)},
}
_SCALAR_P1 = {
    skfem.MeshTri1: skfem.ElementTriP1,
    skfem.MeshQuad1: skfem.ElementQuad1,
    skfem.MeshTet1: skfem.ElementTetP1,
    skfem.MeshHex1: skfem.ElementHex1,
}


class DiscretisationError(ValueError):
    """The mesh, formulation and element order do not fit together."""


def element_for(mesh, order: int, formulation: str):
    for mtype, table in _ELEMENTS.items():
        if type(mesh) is mtype:
            if order not in table:
                raise DiscretisationError(f"element order {order!r}: expected 1 or 2")
            elem, q_plane, q_axi = table[order]
            return elem(), (q_axi if formulation == "axisymmetric" else q_plane)
    raise DiscretisationError(
        f"mesh type {type(mesh).__name__}: expected triangles, quadrilaterals "
        "(2D) or tetrahedra, hexahedra (3D) of first order"
    )


@dataclass
class Discretisation:
    mesh: skfem.Mesh
    formulation: str = "plane-strain"
    order: int = 2
    basis: skfem.CellBasis = field(init=False)

    def __post_init__(self):
        if self.formulation not in FORMULATIONS:
            raise DiscretisationError(f"formulation {self.formulation!r}: expected one of {', '.join(FORMULATIONS)}")
        dim = self.mesh.dim()
        if (dim == 3) != (self.formulation == "3d"):
            raise DiscretisationError(
                f"formulation {self.formulation!r} needs a "
                f"{'3D' if self.formulation == '3d' else '2D'} mesh, got {dim}D"
            )
        if self.formulation == "axisymmetric" and self.mesh.p[0].min() < -1e-12 * np.ptp(self.mesh.p[0]):
            raise DiscretisationError(
                "axisymmetric mesh has points with r = x < 0: the radius is the first coordinate and must be >= 0"
            )
        elem, self.intorder = element_for(self.mesh, self.order, self.formulation)
        self.dim = dim
        self.basis = skfem.Basis(self.mesh, skfem.ElementVector(elem, dim), intorder=self.intorder)
        self.scalar_element = elem
        self.active = ACTIVE[self.formulation]
        self.nelems, self.nqp = self.basis.nelems, self.basis.X.shape[1]
        self.ndofs = self.basis.N
        self.element_dofs = np.ascontiguousarray(self.basis.element_dofs.T)  # (ne, nbf)
        self.x = np.asarray(self.basis.global_coordinates())  # (dim, ne, nq)
        self.dx = self.basis.dx * (2.0 * np.pi * self.x[0] if self.formulation == "axisymmetric" else 1.0)
        self.B = self._strain_operator()

    # -- geometry ----------------------------------------------------------------------------------
    @property
    def point_shape(self):
        return (self.nelems, self.nqp)

    def _strain_operator(self) -> np.ndarray:
        """B with shape (ne, nq, nactive, nbf): Mandel strain rows per local basis function."""
        nb = self.basis.Nbfun
        B = np.zeros((self.nelems, self.nqp, len(self.active), nb))
        s = 1.0 / tensor.SQRT2  # √2 ε_ij = (g_ij + g_ji)/√2
        for k in range(nb):
            phi = self.basis.basis[k][0]
            g, v = phi.grad, np.asarray(phi)
            if self.formulation == "3d":
                rows = (
                    g[0, 0],
                    g[1, 1],
                    g[2, 2],
                    s * (g[1, 2] + g[2, 1]),
                    s * (g[0, 2] + g[2, 0]),
                    s * (g[0, 1] + g[1, 0]),
                )
            elif self.formulation == "axisymmetric":
                rows = (g[0, 0], g[1, 1], v[0] / self.x[0], s * (g[0, 1] + g[1, 0]))
            else:
                rows = (g[0, 0], g[1, 1], s * (g[0, 1] + g[1, 0]))
            for a, row in enumerate(rows):
                B[:, :, a, k] = row
        return B

    def volume(self) -> float:
        return float(self.dx.sum())

    def node_blocksize(self) -> int:
        """``dim`` when the DOFs are numbered node by node (u_x, u_y[, u_z] of one location in a row,
        as scikit-fem numbers vector Lagrange elements), else 1; the AMG aggregates such blocks."""
        idx = self.basis.split_indices()
        ok = all(np.array_equal(i, np.arange(c, self.ndofs, self.dim)) for c, i in enumerate(idx))
        return self.dim if ok else 1

    def rigid_body_modes(self) -> np.ndarray:
        """Near-null space (ndofs, k) of the stiffness for algebraic multigrid: the displacement fields
        of zero (or, axisymmetric, low) strain energy, interpolated at the DOF locations (exact for the
        nodal Lagrange elements used here).

        3D: three translations and three rotations; plane strain: two translations and the in-plane
        rotation; axisymmetric: u_z = const (zero energy) and u_r = const (strain u_r/r only, small next
        to the element-scale gradients the multigrid hierarchy has to separate from it)."""
        x = np.asarray(self.basis.doflocs)
        comp = np.empty(self.ndofs, dtype=np.int64)
        for c, i in enumerate(self.basis.split_indices()):
            comp[i] = c
        modes = [(comp == c).astype(float) for c in range(self.dim)]
        if self.formulation != "axisymmetric":
            # rotation about axis k moves component i by -x_j and component j by +x_i
            axes = ((0, 1),) if self.dim == 2 else ((0, 1), (1, 2), (2, 0))
            for i, j in axes:
                m = np.zeros(self.ndofs)
                m[comp == i] = -x[j, comp == i]
                m[comp == j] = x[i, comp == j]
                modes.append(m)
        return np.column_stack(modes)

    # -- fields ------------------------------------------------------------------------------------
    def strain(self, u: np.ndarray) -> np.ndarray:
        """Mandel strain (6, ne, nq) of the displacement DOF vector u."""
        act = np.einsum("eqai,ei->aeq", self.B, u[self.element_dofs], optimize=True)
        eps = np.zeros((6, self.nelems, self.nqp))
        eps[list(self.active)] = act
        return eps

    def internal_force(self, stress: np.ndarray) -> np.ndarray:
        sig = stress[list(self.active)] * self.dx
        fe = np.einsum("eqai,aeq->ei", self.B, sig, optimize=True)
        return np.bincount(self.element_dofs.ravel(), fe.ravel(), minlength=self.ndofs)

    def element_tangents(self, tangent: np.ndarray, elems: slice) -> np.ndarray:
        """Element matrices (ne_chunk, nbf, nbf) for the tangent field (6, 6, ne, nq)."""
        act = list(self.active)
        c = np.ascontiguousarray(np.moveaxis(tangent[np.ix_(act, act)][:, :, elems], (0, 1), (2, 3)))
        B = self.B[elems]
        cb = c @ B  # (e, q, a, j)
        bw = B * self.dx[elems][:, :, None, None]
        ne, nq, na, nb = B.shape
        return np.transpose(bw.reshape(ne, nq * na, nb), (0, 2, 1)) @ cb.reshape(ne, nq * na, nb)


def _unique(a: np.ndarray) -> np.ndarray:
    """Sorted unique values by sorting: numpy 2.4's np.unique hashes integer arrays first, which took
    3.4 s for 4·10⁶ keys where sorting takes 0.05 s (FreeSystem of 200,000 3D DOFs: 65 s)."""
    a = np.sort(a)
    return a[np.concatenate(([True], a[1:] != a[:-1]))] if a.size else a


class FreeSystem:
    """CSR structure of the stiffness restricted to the free (non-Dirichlet) DOFs, with the map that
    scatters element matrices into it; built once per set of constrained DOFs."""

    def __init__(self, disc: Discretisation, constrained: np.ndarray):
        self.disc = disc
        n = disc.ndofs
        self.constrained = np.unique(np.asarray(constrained, dtype=np.int64))
        free_mask = np.ones(n, dtype=bool)
        free_mask[self.constrained] = False
        self.free = np.flatnonzero(free_mask)
        self.nfree = self.free.size
        local = -np.ones(n, dtype=np.int64)
        local[self.free] = np.arange(self.nfree)
        self.local = local
        nb = disc.element_dofs.shape[1]
        # entries of chunks of elements; chunk size bounds the temporary element-matrix memory
        self.chunk = max(1, int(4e6 // (nb * nb)))
        self.maps = []
        keys_all = []
        for start in range(0, disc.nelems, self.chunk):
            ed = local[disc.element_dofs[start : start + self.chunk]]
            rows = np.repeat(ed, nb, axis=1).ravel()
            cols = np.tile(ed, (1, nb)).ravel()
            keys = np.where((rows >= 0) & (cols >= 0), rows * self.nfree + cols, -1)
            keys_all.append(_unique(keys[keys >= 0]))
        self.keys = _unique(np.concatenate(keys_all)) if keys_all else np.zeros(0, dtype=np.int64)
        self.nnz = self.keys.size
        for start in range(0, disc.nelems, self.chunk):
            ed = local[disc.element_dofs[start : start + self.chunk]]
            rows = np.repeat(ed, nb, axis=1).ravel()
            cols = np.tile(ed, (1, nb)).ravel()
            valid = (rows >= 0) & (cols >= 0)
            idx = np.full(rows.size, self.nnz, dtype=np.int64)  # slot nnz collects constrained entries
            idx[valid] = np.searchsorted(self.keys, rows[valid] * self.nfree + cols[valid])
            self.maps.append(idx.astype(np.int32) if self.nnz < 2**31 - 1 else idx)
        rows = self.keys // max(self.nfree, 1)
        self.indices = (self.keys % max(self.nfree, 1)).astype(np.int32)
        self.indptr = np.searchsorted(rows, np.arange(self.nfree + 1)).astype(np.int32)

    def assemble(self, tangent: np.ndarray, extra=()) -> sp.csr_matrix:
        """Free-DOF tangent; ``extra`` holds (scatter map, matrices) pairs from :meth:`scatter_pairs`."""
        data = np.zeros(self.nnz + 1)
        for k, start in enumerate(range(0, self.disc.nelems, self.chunk)):
            ke = self.disc.element_tangents(tangent, slice(start, start + self.chunk))
            data += np.bincount(self.maps[k], ke.ravel(), minlength=self.nnz + 1)
        for idx, mats in extra:
            data += np.bincount(idx, mats.ravel(), minlength=self.nnz + 1)
        return sp.csr_matrix((data[:-1], self.indices, self.indptr), shape=(self.nfree, self.nfree))

    def scatter_pairs(self, dofs: np.ndarray):
        """Positions in the CSR data of all (i, j) pairs of each row of ``dofs`` (nitems, nb) — for
        adding element-like matrices (e.g. the wall interface) whose DOFs lie inside one element."""
        ed = self.local[dofs]
        nb = dofs.shape[1]
        rows = np.repeat(ed, nb, axis=1).ravel()
        cols = np.tile(ed, (1, nb)).ravel()
        valid = (rows >= 0) & (cols >= 0)
        idx = np.full(rows.size, self.nnz, dtype=np.int64)
        pos = np.searchsorted(self.keys, rows[valid] * self.nfree + cols[valid])
        if np.any(self.keys[np.minimum(pos, self.nnz - 1)] != rows[valid] * self.nfree + cols[valid]):
            raise DiscretisationError("interface DOFs are not coupled by one element")
        idx[valid] = pos
        return idx
