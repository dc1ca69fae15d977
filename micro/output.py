"""Result files, each written atomically (temporary file in the same folder, then os.replace):
curve CSV, summary JSON, and ParaView time series (.vtp frames + a .pvd collection)."""

from __future__ import annotations

from pathlib import Path
from xml.sax.saxutils import quoteattr

import numpy as np

from icebond.common.atomic import atomic_path, write_bytes
from icebond.common.atomic import write_csv as common_write_csv


def write_atomic(path, data: str | bytes) -> None:
    write_bytes(path, data)


def write_csv(path, header: list[str], columns: list) -> None:
    """Columns (sequences of equal length) under ``header``, every float digit kept."""
    common_write_csv(path, header, zip(*columns))


def write_json(path, data: dict) -> None:
    """Strict JSON (no bare NaN: null), atomically (icebond.common.atomic.write_json)."""
    from icebond.common.atomic import write_json as write

    write(path, data, default=str)


def write_pvd(path, entries: list[tuple[float, str]]) -> None:
    """ParaView collection: (time, file name relative to the .pvd) per frame."""
    lines = [
        '<?xml version="1.0"?>',
        '<VTKFile type="Collection" version="0.1" byte_order="LittleEndian">',
        "  <Collection>",
    ]
    lines += [f'    <DataSet timestep="{t!r}" group="" part="0" file={quoteattr(f)}/>' for t, f in entries]
    lines += ["  </Collection>", "</VTKFile>", ""]
    write_atomic(path, "\n".join(lines))


def _save_polydata(mesh, path: Path) -> None:
    with atomic_path(path, suffix=".vtp") as tmp:
        mesh.save(str(tmp), binary=True)


class VTKSeries:
    """Writes particles.pvd, bonds.pvd (the intact bonds) and broken_bonds.pvd over per-frame .vtp files.

    A broken bond carries nothing and its particles may have flown far apart, so bonds.pvd holds only
    the intact network (it opens readable without a filter); the broken ones, as lines with their bond
    id and no stress, are in broken_bonds.pvd."""

    def __init__(self, folder):
        self.folder = Path(folder)
        (self.folder / "vtk").mkdir(parents=True, exist_ok=True)
        self.frames: list[tuple[float, str, str]] = []

    @staticmethod
    def broken_file(bfile: str) -> str:
        return bfile.replace("vtk/bonds_", "vtk/broken_bonds_")

    def write(self, time: float, x, r, v, f, n_bonds, fragment, bond_pairs, bond_fields: dict, broken) -> None:
        """bond_pairs (particle rows), bond_fields (per bond) and broken (per bond) of every bond."""
        import pyvista as pv

        k = len(self.frames)
        pfile = f"vtk/particles_{k:05d}.vtp"
        bfile = f"vtk/bonds_{k:05d}.vtp"
        cloud = pv.PolyData(np.asarray(x, dtype=float))
        cloud.point_data["radius"] = np.asarray(r, dtype=float)
        cloud.point_data["velocity"] = np.asarray(v, dtype=float)
        cloud.point_data["force"] = np.asarray(f, dtype=float)
        cloud.point_data["intact_bonds"] = np.asarray(n_bonds, dtype=np.int32)
        # connected piece of the intact-bond network, largest first; -1: a particle with no bond left
        cloud.point_data["fragment"] = np.asarray(fragment, dtype=np.int32)
        _save_polydata(cloud, self.folder / pfile)
        pairs = np.asarray(bond_pairs, dtype=np.int64).reshape(-1, 2)
        broken = np.asarray(broken, dtype=bool)
        for keep, name, fields in ((~broken, bfile, bond_fields), (broken, self.broken_file(bfile), {})):
            sel = np.flatnonzero(keep)
            lines = np.column_stack([np.full(len(sel), 2), pairs[sel]]).ravel()
            net = pv.PolyData(np.asarray(x, dtype=float), lines=lines.astype(np.int64))  # no cells if none
            net.cell_data["bond_id"] = sel.astype(np.int64)
            for field, arr in fields.items():
                net.cell_data[field] = np.asarray(arr)[sel]
            _save_polydata(net, self.folder / name)
        self.frames.append((float(time), pfile, bfile))
        write_pvd(self.folder / "particles.pvd", [(t, p) for t, p, _ in self.frames])
        write_pvd(self.folder / "bonds.pvd", [(t, b) for t, _, b in self.frames])
        # frames restored from a checkpoint of an older version may have no broken-bond file
        write_pvd(
            self.folder / "broken_bonds.pvd",
            [(t, self.broken_file(b)) for t, _, b in self.frames if (self.folder / self.broken_file(b)).exists()],
        )
