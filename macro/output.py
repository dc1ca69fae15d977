"""Results on disk: ParaView time series (.vtu + .pvd), CSV tables and PNG plots, all written atomically.

Quadrature fields are written twice: as cell data (the element average, exactly what the solver
computed) and as point data (L2 projection onto continuous linear functions, solved with a mass matrix
factorised once).  The element average also filters the quadrature-point pressure oscillation that
displacement elements show when creep makes the material nearly incompressible (see macro/README.md).
P2 meshes are written on their linear cells with vertex values.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import scipy.sparse.linalg as sla
import skfem

from icebond.common.atomic import atomic_path, write_text
from icebond.common.atomic import write_csv as common_write_csv

from . import tensor

_VTK_CELL = {skfem.MeshTri1: 5, skfem.MeshQuad1: 9, skfem.MeshTet1: 10, skfem.MeshHex1: 12}


def element_average(disc, field: np.ndarray) -> np.ndarray:
    """dΩ-weighted element average of a quadrature field (..., ne, nq) -> (..., ne)."""
    w = disc.basis.dx
    return (field * w).sum(-1) / w.sum(-1)


class Projector:
    """L2 projection of quadrature fields onto continuous P1/Q1 functions on the mesh vertices."""

    def __init__(self, disc):
        from skfem.models.poisson import mass

        from .discretisation import _SCALAR_P1

        self.disc = disc
        self.basis = skfem.Basis(disc.mesh, _SCALAR_P1[type(disc.mesh)](), intorder=disc.intorder)
        if self.basis.X.shape[1] != disc.nqp:  # pragma: no cover - same rule, same points
            raise RuntimeError("projection basis has a different quadrature")
        self.lu = sla.splu(skfem.asm(mass, self.basis).tocsc())
        phi = np.stack([np.asarray(self.basis.basis[k][0]) for k in range(self.basis.Nbfun)])  # (nb, ne, nq)
        self.phi_dx = phi * self.basis.dx
        self.dofs = self.basis.element_dofs

    def __call__(self, field: np.ndarray) -> np.ndarray:
        """(..., ne, nq) -> (..., nvertices)."""
        lead = field.shape[:-2]
        flat = field.reshape(-1, *field.shape[-2:])
        out = np.empty((flat.shape[0], self.basis.N))
        for i, f in enumerate(flat):
            b = np.bincount(self.dofs.ravel(), (self.phi_dx * f).sum(-1).ravel(), minlength=self.basis.N)
            out[i] = self.lu.solve(b)
        return out.reshape(*lead, self.basis.N)

    def probe(self, nodal: np.ndarray, points: np.ndarray) -> np.ndarray:
        """Values of projected fields (..., N) at points (dim, npts)."""
        P = self.basis.probes(points)
        lead = nodal.shape[:-1]
        return (P @ nodal.reshape(-1, nodal.shape[-1]).T).T.reshape(*lead, points.shape[1])


def vertex_displacement(disc, u: np.ndarray) -> np.ndarray:
    """(nvertices, 3) displacement at the mesh vertices (zero-padded to 3 components)."""
    nod = disc.basis.nodal_dofs  # (dim, nvertices)
    out = np.zeros((disc.mesh.nvertices, 3))
    out[:, : disc.dim] = u[nod].T
    return out


def _tensor9(t):
    return tensor.to_matrix(t).reshape(*t.shape[1:], 9)


class VTKSeries:
    """Writes ``name_NNNN.vtu`` per call and keeps ``name.pvd`` (the ParaView collection) current."""

    def __init__(self, directory, name: str = "fields", meta: dict | None = None, validity=None):
        """meta: the card (field data "card" of every file); validity: a macro.validity.ValidityReport,
        whose state at each frame goes into field data "validity" (warnings so far)."""
        self.dir = Path(directory)
        self.name = name
        self.entries: list[tuple[float, str]] = []
        self.meta = meta or {}
        self.validity = validity
        self.projector = None

    def __call__(self, problem, state):
        import pyvista as pv

        disc = problem.disc
        if self.projector is None:
            self.projector = Projector(disc)
        mesh = disc.mesh
        cells = mesh.t.T
        ncell = cells.shape[1]
        vtk_cells = np.hstack([np.full((cells.shape[0], 1), ncell), cells]).ravel()
        pts = np.zeros((mesh.nvertices, 3))
        pts[:, : disc.dim] = mesh.p.T
        grid = pv.UnstructuredGrid(vtk_cells, np.full(cells.shape[0], _VTK_CELL[type(mesh)], np.uint8), pts)
        grid.point_data["displacement"] = vertex_displacement(disc, state.u)
        for key, f in problem.fields(state).items():
            cell = element_average(disc, f)
            node = self.projector(f)[..., : mesh.nvertices]
            if f.ndim == 3:  # Mandel tensor field
                grid.cell_data[key] = _tensor9(cell)
                grid.point_data[key] = _tensor9(node)
            else:
                grid.cell_data[key] = cell
                grid.point_data[key] = node
        temp = getattr(problem, "temperature", None)
        if temp is not None and temp.at is not None:
            # the field itself at the vertices: a projection of its point values would overshoot at the faces
            grid.point_data["temperature"] = temp.at(mesh.p)
        grid.field_data["time"] = np.array([state.t])
        if self.meta:
            grid.field_data["card"] = np.array([json.dumps(self.meta)])
        if self.validity is not None:
            grid.field_data["validity"] = np.array([json.dumps(self.validity.as_dict())])
        fname = f"{self.name}_{len(self.entries):04d}.vtu"
        with atomic_path(self.dir / fname) as tmp:
            grid.save(str(tmp))
        self.entries.append((state.t, fname))
        self._write_pvd()

    def _write_pvd(self):
        rows = "\n".join(f'    <DataSet timestep="{t:.12g}" group="" part="0" file="{f}"/>' for t, f in self.entries)
        xml = (
            '<?xml version="1.0"?>\n<VTKFile type="Collection" version="0.1" byte_order="LittleEndian">\n'
            f"  <Collection>\n{rows}\n  </Collection>\n</VTKFile>\n"
        )
        write_text(self.dir / f"{self.name}.pvd", xml)


def write_csv(path, header: list[str], rows) -> Path:
    """Rows under ``header``, floats to 10 significant digits (the macro tables)."""
    return common_write_csv(path, header, rows, float_format=lambda v: f"{v:.10g}")


def plot_curves(path, curves, xlabel: str, ylabel: str, title: str = "", logx: bool = False) -> Path:
    """Line plot of [(x, y, label, style), ...] to a PNG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.4, 4.2), dpi=110)
    for x, y, label, style in curves:
        ax.plot(x, y, style, label=label)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    if logx:
        ax.set_xscale("log")
    if title:
        ax.set_title(title)
    ax.grid(True, alpha=0.3)
    if any(c[2] for c in curves):
        ax.legend()
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png")
    plt.close(fig)
    return Path(path)
