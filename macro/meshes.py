"""Meshes from scikit-fem generators (with named boundaries) and from files through meshio.

Generated meshes name their boundaries so that models refer to them by name:

* ``rectangle``: left, right, bottom, top (x = r in axisymmetry, so left/right are inner/outer faces)
* ``quarter_annulus``: inner, outer, x_axis (y = 0), y_axis (x = 0)
* ``box``: xmin, xmax, ymin, ymax, zmin, zmax
* ``annular_sector_3d``: inner, outer, x_axis, y_axis, bottom, top (quarter of a thick cylinder)

Files (Gmsh .msh and anything meshio reads) keep their physical groups as boundary names.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import skfem


class MeshError(ValueError):
    pass


def _graded(x0, x1, n, ratio):
    """n intervals from x0 to x1 whose lengths grow geometrically by 'ratio' overall."""
    if n < 1:
        raise MeshError(f"number of elements {n!r}: expected >= 1")
    if ratio == 1:
        return np.linspace(x0, x1, n + 1)
    q = ratio ** (1.0 / max(n - 1, 1))
    w = q ** np.arange(n)
    return x0 + (x1 - x0) * np.concatenate([[0.0], np.cumsum(w) / w.sum()])


def rectangle(x0, x1, y0, y1, nx, ny, grading_x=1.0, quads=False):
    xs, ys = _graded(x0, x1, nx, grading_x), np.linspace(y0, y1, ny + 1)
    cls = skfem.MeshQuad if quads else skfem.MeshTri
    m = cls.init_tensor(xs, ys)
    tol = 1e-9 * max(x1 - x0, y1 - y0)
    return m.with_boundaries(
        {
            "left": lambda x: np.abs(x[0] - x0) < tol,
            "right": lambda x: np.abs(x[0] - x1) < tol,
            "bottom": lambda x: np.abs(x[1] - y0) < tol,
            "top": lambda x: np.abs(x[1] - y1) < tol,
        }
    )


def quarter_annulus(a, b, nr, ntheta, grading=1.0):
    """Quarter of the ring a <= r <= b in the first quadrant; radial sizes grow by 'grading'."""
    if not 0 < a < b:
        raise MeshError(f"radii a = {a!r}, b = {b!r}: expected 0 < a < b")
    rs = _graded(a, b, nr, grading)
    m = skfem.MeshTri.init_tensor(rs, np.linspace(0, np.pi / 2, ntheta + 1))
    r, th = m.p
    p = np.vstack([r * np.cos(th), r * np.sin(th)])
    p[:, np.isclose(th, np.pi / 2)] = np.vstack([np.zeros_like(r), r])[:, np.isclose(th, np.pi / 2)]
    m = skfem.MeshTri(p, m.t)
    tol = 1e-9 * b
    # facet midpoints of the curved faces lie on chords, inside the circle: select by half a layer
    t_in, t_out = 0.5 * (rs[1] - rs[0]), 0.5 * (rs[-1] - rs[-2])
    rad = lambda x: np.sqrt(x[0] ** 2 + x[1] ** 2)  # noqa: E731
    return m.with_boundaries(
        {
            "inner": lambda x: rad(x) < a + t_in,
            "outer": lambda x: rad(x) > b - t_out,
            "x_axis": lambda x: np.abs(x[1]) < tol,
            "y_axis": lambda x: np.abs(x[0]) < tol,
        }
    )


def box(lengths, n, origin=(0.0, 0.0, 0.0)):
    o = np.asarray(origin, dtype=float)
    axes = [np.linspace(o[i], o[i] + lengths[i], n[i] + 1) for i in range(3)]
    m = skfem.MeshTet.init_tensor(*axes)
    tol = 1e-9 * max(lengths)
    b = {}
    for i, name in enumerate("xyz"):
        b[f"{name}min"] = (lambda i: lambda x: np.abs(x[i] - o[i]) < tol)(i)
        b[f"{name}max"] = (lambda i: lambda x: np.abs(x[i] - o[i] - lengths[i]) < tol)(i)
    return m.with_boundaries(b)


def annular_sector_3d(a, b, height, nr, ntheta, nz, grading=1.0):
    """Quarter thick cylinder, tetrahedra (6 per hexahedron of the (r, θ, z) grid)."""
    m = skfem.MeshTet.init_tensor(
        _graded(a, b, nr, grading), np.linspace(0, np.pi / 2, ntheta + 1), np.linspace(0, height, nz + 1)
    )
    r, th, z = m.p
    m = skfem.MeshTet(np.vstack([r * np.cos(th), r * np.sin(th), z]), m.t)
    tol = 1e-9 * max(b, height)
    rs = _graded(a, b, nr, grading)
    t_in, t_out = 0.5 * (rs[1] - rs[0]), 0.5 * (rs[-1] - rs[-2])
    rad = lambda x: np.sqrt(x[0] ** 2 + x[1] ** 2)  # noqa: E731
    return m.with_boundaries(
        {
            "inner": lambda x: rad(x) < a + t_in,
            "outer": lambda x: rad(x) > b - t_out,
            "x_axis": lambda x: np.abs(x[1]) < tol,
            "y_axis": lambda x: np.abs(x[0]) < tol,
            "bottom": lambda x: np.abs(x[2]) < tol,
            "top": lambda x: np.abs(x[2] - height) < tol,
        }
    )


def load_mesh(path):
    """Read a mesh file with meshio (Gmsh .msh, .vtu, ...); physical groups become boundary names."""
    path = Path(path)
    if not path.is_file():
        raise MeshError(f"mesh file {str(path)!r} does not exist")
    try:
        m = skfem.Mesh.load(str(path))
    except Exception as exc:  # meshio raises many types; the user needs the file and the reason
        raise MeshError(f"cannot read mesh {str(path)!r}: {exc}") from None
    return m
