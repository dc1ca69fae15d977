"""Struct-of-arrays state of a bonded-particle system: particles, bonds, walls."""

from __future__ import annotations

from dataclasses import dataclass, field, fields

import numpy as np

from .laws.creep_bond import bond_section
from .laws.hertz_mindlin import WALL_CYLINDER, WALL_PLANE


def _take(obj, idx):
    """The same struct-of-arrays with rows idx of every array."""
    return type(obj)(**{fl.name: getattr(obj, fl.name)[idx] for fl in fields(obj)})


@dataclass
class Particles:
    """Spheres. Rows [0, n_local) are owned by this process; rows after that are ghosts."""

    x: np.ndarray
    v: np.ndarray
    w: np.ndarray
    r: np.ndarray
    mass: np.ndarray
    inertia: np.ndarray
    mat: np.ndarray
    gid: np.ndarray
    f: np.ndarray = None
    t: np.ndarray = None
    roll: np.ndarray = None  # rolling-friction torque capacity of this step (laws/hertz_mindlin.py)

    def __post_init__(self):
        n = len(self.r)
        if self.f is None:
            self.f = np.zeros((n, 3))
        if self.t is None:
            self.t = np.zeros((n, 3))
        if self.roll is None:
            self.roll = np.zeros(n)

    @classmethod
    def spheres(cls, x, r, density, mat=None):
        x = np.ascontiguousarray(x, dtype=float)
        r = np.ascontiguousarray(r, dtype=float)
        n = len(r)
        mass = density * 4.0 / 3.0 * np.pi * r**3
        return cls(
            x=x,
            v=np.zeros((n, 3)),
            w=np.zeros((n, 3)),
            r=r,
            mass=mass,
            inertia=0.4 * mass * r**2,
            mat=np.zeros(n, dtype=np.int64) if mat is None else np.asarray(mat, dtype=np.int64),
            gid=np.arange(n, dtype=np.int64),
        )

    @property
    def n(self) -> int:
        return len(self.r)

    def take(self, idx) -> "Particles":
        return _take(self, idx)


# the per-bond arrays every law has besides pairs, ends and gid; its law adds its history (laws/__init__.py).
# A checkpoint stores, and a rank hands over with a bond, these and the history.
BOND_GEOMETRY = ("L0", "diameter", "area", "inertia", "radius", "broken")


@dataclass
class Bonds:
    """Solid bonds between particle rows pairs[k] = (i, j), i < j: their geometry, and their law's
    per-bond history (`history`, name -> array with one row per bond; read as attributes, b.eps_cr)."""

    pairs: np.ndarray
    L0: np.ndarray
    diameter: np.ndarray
    area: np.ndarray
    inertia: np.ndarray
    radius: np.ndarray
    broken: np.ndarray
    history: dict = field(default_factory=dict)
    gid: np.ndarray = field(default=None)
    ends: np.ndarray = field(default=None)  # global particle ids of the two ends (rows differ under MPI)

    def __post_init__(self):
        if self.gid is None:
            self.gid = np.arange(len(self.L0), dtype=np.int64)
        if self.ends is None:
            self.ends = self.pairs.copy()

    def __setattr__(self, name, value):
        # b.eps_cr = array replaces the history entry (an attribute beside it would hide it)
        hist = self.__dict__.get("history")
        if hist is not None and name in hist:
            hist[name] = value
        else:
            object.__setattr__(self, name, value)

    def __getattr__(self, name):
        # only called for names that are not fields: the law's history
        if name != "history" and "history" in self.__dict__ and name in self.__dict__["history"]:
            return self.__dict__["history"][name]
        raise AttributeError(f"{type(self).__name__!r} has no field or history {name!r}")

    @classmethod
    def create(cls, x, pairs, diameter, law="creep"):
        """Bonds for rows pairs of the particles at x, with the history of `law` (a name or a BondLaw) at bonding."""
        from .laws import bond_law

        law = bond_law(law) if isinstance(law, str) else law
        pairs = np.ascontiguousarray(pairs, dtype=np.int64).reshape(-1, 2)
        nb = len(pairs)
        d = np.broadcast_to(np.asarray(diameter, dtype=float), (nb,)).copy()
        b = x[pairs[:, 1]] - x[pairs[:, 0]]
        L0 = np.linalg.norm(b, axis=1)
        if nb and L0.min() <= 0.0:
            raise ValueError("bonding: two bonded particles sit at the same position")
        area, inertia, _ = bond_section(d)
        unit = b / np.where(L0 > 0, L0, 1.0)[:, None]
        return cls(
            pairs=pairs,
            L0=L0,
            diameter=d,
            area=area,
            inertia=inertia,
            radius=0.5 * d,
            broken=np.zeros(nb, dtype=np.bool_),
            history={k: init(nb, unit) for k, init in law.history.items()},
            gid=np.arange(nb, dtype=np.int64),
        )

    @classmethod
    def from_arrays(cls, pairs, arrays: dict, ends=None) -> "Bonds":
        """Bonds from per-bond arrays by name (BOND_GEOMETRY, gid, and the rest as the history)."""
        hist = {k: v for k, v in arrays.items() if k not in BOND_GEOMETRY and k != "gid"}
        return cls(pairs=pairs, **{k: arrays[k] for k in BOND_GEOMETRY}, history=hist, gid=arrays.get("gid"), ends=ends)

    @property
    def n(self) -> int:
        return len(self.L0)

    def arrays(self) -> dict:
        """Every per-bond array besides pairs, ends and gid, by name (geometry, then the history)."""
        return {**{k: getattr(self, k) for k in BOND_GEOMETRY}, **self.history}

    def take(self, idx) -> "Bonds":
        return type(self)(
            pairs=self.pairs[idx],
            **{k: getattr(self, k)[idx] for k in BOND_GEOMETRY},
            history={k: v[idx] for k, v in self.history.items()},
            gid=self.gid[idx],
            ends=self.ends[idx],
        )


@dataclass
class Walls:
    """Rigid walls with prescribed velocity: planes (point, inward normal) and z-axis cylinders."""

    names: list
    kind: np.ndarray
    geom: np.ndarray
    vel: np.ndarray
    mat: np.ndarray
    force: np.ndarray = None
    force_sum: np.ndarray = None

    def __post_init__(self):
        nw = len(self.names)
        # x, y, z of the force on the wall, then the sum of normal force magnitudes (a pressure)
        self.force = np.zeros((nw, 4)) if self.force is None else self.force
        self.force_sum = np.zeros((nw, 4)) if self.force_sum is None else self.force_sum

    @classmethod
    def build(cls, specs):
        """specs: list of dicts {name, kind: 'plane'|'cylinder', point/normal or center/radius, velocity, mat}."""
        kind = np.zeros(len(specs), dtype=np.int64)
        geom = np.zeros((len(specs), 6))
        vel = np.zeros((len(specs), 3))
        mat = np.zeros(len(specs), dtype=np.int64)
        for k, s in enumerate(specs):
            if s["kind"] == "plane":
                kind[k] = WALL_PLANE
                nrm = np.asarray(s["normal"], dtype=float)
                geom[k, :3] = s["point"]
                geom[k, 3:] = nrm / np.linalg.norm(nrm)
            elif s["kind"] == "cylinder":
                kind[k] = WALL_CYLINDER
                geom[k, 0:2] = s.get("center", (0.0, 0.0))
                geom[k, 2] = s["radius"]
            else:
                raise ValueError(f"wall {s['name']!r}: kind {s['kind']!r}: expected 'plane' or 'cylinder'")
            vel[k] = s.get("velocity", (0.0, 0.0, 0.0))
            mat[k] = s["mat"]
        return cls(names=[s["name"] for s in specs], kind=kind, geom=geom, vel=vel, mat=mat)

    def index(self, name: str) -> int:
        return self.names.index(name)
