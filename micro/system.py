"""The particle system of a case: its packing and bonds (generated, or read from CSV files), the contact
table, the bond law's kernel parameters, and the Simulation that steps them with a time step proposed from
the system's stiffnesses (or the case's, checked against that proposal). What an experiment adds (walls,
loading, what it samples) lives with the experiment (micro/compression.py)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .bonding import generate_bonds
from .case import Case, CaseError
from .laws.hertz_mindlin import ContactMaterial, pair_table
from .packing import Box, Cylinder, generate_packing
from .simulation import Simulation
from .state import Bonds, Particles, Walls
from .timestep import AdaptiveTimeStep, check_time_step, propose_time_step


def read_table_csv(path: Path, columns: list[str], what: str) -> np.ndarray:
    """A CSV with a header line naming at least `columns`; returns those columns as floats."""
    import csv

    with open(path, newline="") as fh:
        rows = list(csv.reader(fh))
    if not rows:
        raise CaseError(f"{path}: empty {what} file: expected a header line {','.join(columns)}")
    header = [h.strip() for h in rows[0]]
    missing = [c for c in columns if c not in header]
    if missing:
        raise CaseError(f"{path}: {what} header {rows[0]}: expected columns {','.join(columns)}")
    idx = [header.index(c) for c in columns]
    try:
        data = np.array([[float(row[k]) for k in idx] for row in rows[1:] if row], dtype=float)
    except (ValueError, IndexError) as exc:
        raise CaseError(f"{path}: {what} row is not numeric ({exc}): expected numbers in {','.join(columns)}") from None
    if data.size == 0:
        raise CaseError(f"{path}: {what} file has no rows")
    if not np.all(np.isfinite(data)):
        raise CaseError(f"{path}: {what} file has a non-finite value")
    return data.reshape(-1, len(columns))


def spatial_order(x: np.ndarray, cell: float) -> np.ndarray:
    """Row order by cell (z, then y, then x): neighbours end up close in memory, which keeps the
    force loops in cache (the generator's random order costs a cache miss per bond end)."""
    c = np.floor((x - x.min(axis=0)) / cell).astype(np.int64)
    return np.lexsort((c[:, 0], c[:, 1], c[:, 2]))


def make_packing(case: Case) -> tuple[np.ndarray, np.ndarray]:
    pk = case.packing
    if pk.file is not None:
        data = read_table_csv(case.resolve(pk.file), ["x", "y", "z", "r"], "packing")
        if np.any(data[:, 3] <= 0):
            raise CaseError(f"{case.resolve(pk.file)}: packing radius r must be positive")
        return np.ascontiguousarray(data[:, :3]), np.ascontiguousarray(data[:, 3])
    vol = (
        Cylinder(pk.specimen_diameter, pk.specimen_height)
        if pk.shape == "cylinder"
        else Box(pk.specimen_diameter, pk.specimen_diameter, pk.specimen_height)
    )
    try:
        x, r = generate_packing(
            vol, pk.particle_diameter, pk.porosity, pk.seed, max_overlap=pk.max_overlap, size_spread=pk.size_spread
        )
    except (ValueError, RuntimeError) as exc:
        raise CaseError(f"[packing]: {exc}") from None
    # an imported packing keeps its rows (bond files and users refer to them); a generated one is
    # ordered for speed
    o = spatial_order(x, 2.0 * float(r.max()))
    return np.ascontiguousarray(x[o]), np.ascontiguousarray(r[o])


def make_bonds(case: Case, x: np.ndarray, r: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    bd = case.bonding
    db = case.bond_material.diameter
    if bd.file is not None:
        path = case.resolve(bd.file)
        data = read_table_csv(path, ["i", "j"], "bonding")
        if np.any(data != np.round(data)):
            raise CaseError(f"{path}: bond rows i,j must be integers (0-based rows of the packing)")
        ij = data.astype(np.int64)
        n = len(r)
        if ij.min() < 0 or ij.max() >= n:
            raise CaseError(f"{path}: bond index out of range: expected 0 <= i, j < {n} (packing rows)")
        if np.any(ij[:, 0] == ij[:, 1]):
            raise CaseError(f"{path}: a bond joins a particle to itself")
        ij = np.sort(ij, axis=1)
        ij = np.unique(ij, axis=0)
        diam = np.minimum(db, 2.0 * np.minimum(r[ij[:, 0]], r[ij[:, 1]]))
        return ij, diam
    try:
        lo = -case.packing.max_overlap if bd.lgen_min is None else bd.lgen_min
        return generate_bonds(x, r, lo, bd.lgen_max, db)
    except ValueError as exc:
        raise CaseError(f"[bonding]: {exc}") from None


def bond_params(case: Case):
    """The bond law's kernel parameters for the case, at its temperature (an object with .packed())."""
    return case.bond_material.kernel_params(case.temperature)


def contact_table(case: Case) -> np.ndarray:
    pm, wm = case.particle_material, case.wall_material
    part = ContactMaterial(pm.youngs_modulus, pm.poisson, pm.sliding_friction, pm.rolling_friction, pm.restitution)
    wall = ContactMaterial(
        wm.youngs_modulus,
        wm.poisson,
        wm.sliding_friction,
        wm.rolling_friction,
        pm.restitution if wm.restitution is None else wm.restitution,
    )
    return pair_table([part], [wall])


def make_simulation(
    case: Case, x: np.ndarray, r: np.ndarray, bond_pairs: np.ndarray, bond_diameters: np.ndarray, walls: Walls, domain
) -> tuple[Simulation, Bonds, dict]:
    """The Simulation of a case's particles, bonds and the given walls, decomposed over `domain`; with the
    bonds as built (the whole system, before any decomposition) and the time step: the proposal's dict
    plus ``time_step_s``, the step the run starts from (an adaptive step re-evaluates it at once)."""
    pm = case.particle_material
    ld = case.loading
    # density scaling: heavier particles allow a larger step (all limits scale with sqrt(mass)) and
    # leave a quasi-static test unchanged while its inertial number stays small (summary: inertial_number)
    density = pm.density * ld.density_scaling
    particles = Particles.spheres(x, r, density)
    bonds = Bonds.create(particles.x, bond_pairs, bond_diameters, law=case.bond_material.law)
    bm = case.bond_material
    proposal = propose_time_step(
        particles, bonds, density, pm.youngs_modulus, pm.poisson, bm.youngs_modulus, bm.poisson
    )
    table = contact_table(case)
    adaptive = None
    if ld.time_step_control == "adaptive":
        adaptive = AdaptiveTimeStep(
            proposal["proposed_time_step_s"],
            bm.youngs_modulus,
            bm.youngs_modulus / (2.0 * (1.0 + bm.poisson)),
            table,
        )
    if ld.time_step is None:
        dt = proposal["proposed_time_step_s"]
    else:
        try:
            check_time_step(ld.time_step, proposal)
        except ValueError as exc:
            raise CaseError(f"{case.name}: {exc}") from None
        dt = ld.time_step
    sim = Simulation(
        particles,
        bonds,
        walls,
        table,
        bond_params(case).packed(),
        dt,
        gravity=ld.gravity,
        contact_bonded=case.bonding.contact_between_bonded,
        skin=ld.skin,
        dt_proposed=proposal["proposed_time_step_s"],
        domain=domain,
        adaptive=adaptive,
        bond_law=case.bond_material.law,
        contact_law=case.particle_material.law,
    )
    return sim, bonds, proposal | {"time_step_s": dt}
