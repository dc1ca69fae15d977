"""Stable time step of the explicit scheme: Rayleigh time of the particles and bond stiffness.

* Rayleigh time t_R = pi r sqrt(rho/G) / (0.1631 nu + 0.8766): the time a Rayleigh wave needs to
  cross a particle; Hertz contacts are resolved with dt = 0.2 t_R (common DEM practice).
* Bonds are linear springs: by Gershgorin the highest angular frequency of particle i is below
  sqrt(2 sum_k k_ik / m_i), so leapfrog is stable for dt < sqrt(2 m_i / sum_k k_ik) (translation,
  normal and shear springs) and sqrt(2 I_i / sum_k (k_rot + k_t (L/2)^2)) (rotation). We take 0.3 of
  the smallest of those.

The proposal is the smaller of the two; a user time step more than SAFETY_FACTOR above it is refused.
"""
from __future__ import annotations

import math

import numpy as np

from .jit import kernel
from .laws.hertz_mindlin import C_ESTAR, C_GSTAR, WALL_PLANE

SAFETY_FACTOR = 2.5
RAYLEIGH_FRACTION = 0.2
BOND_FRACTION = 0.3


def rayleigh_time(radius, density, youngs_modulus, poisson) -> float:
    g = youngs_modulus / (2.0 * (1.0 + poisson))
    return float(np.min(math.pi * np.asarray(radius) * math.sqrt(density / g) / (0.1631 * poisson + 0.8766)))


def bond_critical_time(particles, bonds, bond_youngs_modulus, bond_poisson) -> float:
    """Smallest leapfrog stability limit over particles from their bond springs (inf without bonds)."""
    live = ~bonds.broken
    if not live.any():
        return math.inf
    pairs = bonds.pairs[live]
    E = bond_youngs_modulus
    G = E / (2.0 * (1.0 + bond_poisson))
    L0, A, I = bonds.L0[live], bonds.area[live], bonds.inertia[live]
    k_trans = np.maximum(E, G) * A / L0
    k_rot = np.maximum(E * I, 2.0 * G * I) / L0 + G * A / L0 * (0.5 * L0) ** 2
    n = particles.n
    sum_t = np.bincount(pairs.ravel(), weights=np.repeat(k_trans, 2), minlength=n)
    sum_r = np.bincount(pairs.ravel(), weights=np.repeat(k_rot, 2), minlength=n)
    has = sum_t > 0
    t_t = np.sqrt(2.0 * particles.mass[has] / sum_t[has])
    t_r = np.sqrt(2.0 * particles.inertia[has] / sum_r[has])
    return float(min(t_t.min(), t_r.min()))


def propose_time_step(particles, bonds, density, youngs_modulus, poisson, bond_youngs_modulus,
                      bond_poisson) -> dict:
    t_r = rayleigh_time(particles.r, density, youngs_modulus, poisson)
    t_b = bond_critical_time(particles, bonds, bond_youngs_modulus, bond_poisson)
    dt = min(RAYLEIGH_FRACTION * t_r, BOND_FRACTION * t_b)
    return {"rayleigh_time_s": t_r, "bond_critical_time_s": t_b, "proposed_time_step_s": dt,
            "limited_by": "rayleigh" if RAYLEIGH_FRACTION * t_r <= BOND_FRACTION * t_b else "bonds"}


def check_time_step(dt: float, proposal: dict) -> None:
    """Refuse a time step more than SAFETY_FACTOR above the proposal, naming the numbers."""
    dtp = proposal["proposed_time_step_s"]
    if not (dt > 0 and math.isfinite(dt)):
        raise ValueError(f"[loading] time_step = {dt!r}: expected a positive number of seconds")
    if dt > SAFETY_FACTOR * dtp:
        raise ValueError(
            f"[loading] time_step = {dt:.4g} s: expected at most {SAFETY_FACTOR:g} x the proposed stable "
            f"step {dtp:.4g} s (limited by {proposal['limited_by']}: Rayleigh time "
            f"{proposal['rayleigh_time_s']:.4g} s, bond critical time {proposal['bond_critical_time_s']:.4g} s)")


# --- adaptive time step ---------------------------------------------------------------------------
#
# The fixed step must hold for the stiffest contact the whole run could see (Rayleigh bound of the
# particle material); the stiffness actually present is mostly far lower: a Hertz contact's normal
# stiffness is S_n = 2 E* sqrt(R* dn), small at the small overlaps of an agglomerate. The adaptive step
# re-evaluates, every ADAPT_EVERY steps, the same Gershgorin bound as the bonds' leapfrog limit above
# over all springs a particle has now:
#   translation  sqrt(2 m_i / sum_k k_ik),  k = E A / L0 (bonds), S_n (contacts, >= S_t)
#   rotation     sqrt(2 I_i / sum_k kr_ik), kr = bond bending/shear as above, S_t r_i^2 (contacts)
# and takes ADAPTIVE_SAFETY of the smallest. The safety covers what the bound leaves out: the contact
# damping (restitution 0.1 gives a damping ratio ~0.54, which lowers the leapfrog limit to ~0.6 of the
# undamped one) and the Hertz stiffening between two evaluations; the Gershgorin sum itself
# overestimates the highest frequency of a particle with many contacts. Measured against the fixed
# step (benchmarks/bench_adaptive_step.py): 0.5 gives the fixed-step curve to 0.1 % of the peak up to
# the peak (glass, high rate, 100 %) and to 0.5 % (sand scaled 0.3, low rate, 100 %). A contact that has not formed yet is
# covered by an impact term: a particle meeting another at twice the fastest speed of the system
# reaches the Hertz impact overlap dn = (15 m* v^2 / (16 E* sqrt(R*)))^(2/5), whose stiffness is added
# to every particle's sum.
# The step is taken from the ladder dt_ref * 2^(j / LADDER_STEPS) (j integer, dt_ref the fixed
# proposal): the same rung on any number of ranks even where the sums differ in their last bit (1 and
# K ranks stay bit-identical), and only rung changes make a new step. It grows by at most
# MAX_RUNGS_UP rungs per evaluation and falls at once.
ADAPTIVE_SAFETY = 0.5
ADAPT_EVERY = 20       # steps between evaluations (a multiple of the servo's period, see drivers)
LADDER_STEPS = 16
MAX_RUNGS_UP = 2
LIMITS = ("rayleigh", "bonds", "contacts", "impact")


@kernel
def contact_stiffness_sums(x, r, mat, n_local, pairs, pair_bond, bond_broken, table, contact_bonded,
                           wall_kind, wall_geom, wall_mat, k_trans, k_rot):
    """Add the current Hertz-Mindlin stiffness of every touching pair and wall contact to the rows of
    its particles: S_n to k_trans, S_t r_i^2 to k_rot (the tangential spring acts at lever arm r_i)."""
    for p in range(pairs.shape[0]):
        i = pairs[p, 0]
        j = pairs[p, 1]
        bx = x[j, 0] - x[i, 0]
        by = x[j, 1] - x[i, 1]
        bz = x[j, 2] - x[i, 2]
        rs = r[i] + r[j]
        L2 = bx * bx + by * by + bz * bz
        b = pair_bond[p]
        if L2 >= rs * rs or (not contact_bonded and b >= 0 and not bond_broken[b]):
            continue
        srd = math.sqrt(r[i] * r[j] / rs * (rs - math.sqrt(L2)))
        sn = 2.0 * table[mat[i], mat[j], C_ESTAR] * srd
        st = 8.0 * table[mat[i], mat[j], C_GSTAR] * srd
        k_trans[i] += sn
        k_trans[j] += sn
        k_rot[i] += st * r[i] * r[i]
        k_rot[j] += st * r[j] * r[j]
    for k in range(wall_kind.shape[0]):
        for i in range(n_local):
            if wall_kind[k] == WALL_PLANE:
                dn = r[i] - ((x[i, 0] - wall_geom[k, 0]) * wall_geom[k, 3] + (x[i, 1] - wall_geom[k, 1])
                             * wall_geom[k, 4] + (x[i, 2] - wall_geom[k, 2]) * wall_geom[k, 5])
            else:
                dn = r[i] + math.sqrt((x[i, 0] - wall_geom[k, 0]) ** 2 + (x[i, 1] - wall_geom[k, 1]) ** 2) - wall_geom[k, 2]
            if dn <= 0.0:
                continue
            srd = math.sqrt(r[i] * dn)
            k_trans[i] += 2.0 * table[mat[i], wall_mat[k], C_ESTAR] * srd
            k_rot[i] += 8.0 * table[mat[i], wall_mat[k], C_GSTAR] * srd * r[i] * r[i]


def contact_stiffness_sums_reference(x, r, mat, n_local, pairs, pair_bond, bond_broken, table, contact_bonded,
                                     wall_kind, wall_geom, wall_mat, k_trans, k_rot):
    """NumPy twin of :func:`contact_stiffness_sums`."""
    i, j = pairs[:, 0], pairs[:, 1]
    rs = r[i] + r[j]
    dn = rs - np.linalg.norm(x[j] - x[i], axis=1)
    bonded = (pair_bond >= 0) & ~bond_broken[np.maximum(pair_bond, 0)]
    act = (dn > 0) & (contact_bonded | ~bonded)
    i, j, rs, dn = i[act], j[act], rs[act], dn[act]
    srd = np.sqrt(r[i] * r[j] / rs * dn)
    tab = table[mat[i], mat[j]]
    np.add.at(k_trans, i, 2 * tab[:, C_ESTAR] * srd)
    np.add.at(k_trans, j, 2 * tab[:, C_ESTAR] * srd)
    np.add.at(k_rot, i, 8 * tab[:, C_GSTAR] * srd * r[i] ** 2)
    np.add.at(k_rot, j, 8 * tab[:, C_GSTAR] * srd * r[j] ** 2)
    own = np.arange(n_local)
    for k in range(len(wall_kind)):
        if wall_kind[k] == WALL_PLANE:
            dn = r[own] - (x[own] - wall_geom[k, :3]) @ wall_geom[k, 3:6]
        else:
            dn = r[own] + np.linalg.norm(x[own, :2] - wall_geom[k, :2], axis=1) - wall_geom[k, 2]
        on = own[dn > 0]
        srd = np.sqrt(r[on] * dn[dn > 0])
        tab = table[mat[on], wall_mat[k]]
        k_trans[on] += 2 * tab[:, C_ESTAR] * srd
        k_rot[on] += 8 * tab[:, C_GSTAR] * srd * r[on] ** 2


def bond_stiffness_sums(n, pairs, L0, area, inertia, broken, bond_youngs_modulus, bond_shear_modulus):
    """Per particle row: the summed translational and rotational stiffness of its intact bonds."""
    live = ~broken
    E, G = bond_youngs_modulus, bond_shear_modulus
    L0, A, I = L0[live], area[live], inertia[live]
    k_t = max(E, G) * A / L0
    k_r = max(E, 2.0 * G) * I / L0 + G * A / L0 * (0.5 * L0) ** 2
    ends = pairs[live].ravel()
    return (np.bincount(ends, weights=np.repeat(k_t, 2), minlength=n)[:n],
            np.bincount(ends, weights=np.repeat(k_r, 2), minlength=n)[:n])


def impact_stiffness(mass, r, estar_max, v_max):
    """Normal stiffness at the Hertz impact overlap of equal particles meeting at 2 v_max."""
    mstar, rstar = 0.5 * mass, 0.5 * r
    dn = (15.0 * mstar * (2.0 * v_max) ** 2 / (16.0 * estar_max * np.sqrt(rstar))) ** 0.4
    return 2.0 * estar_max * np.sqrt(rstar * dn)


def stiffness_time_step(mass, inertia, r, kb_t, kb_r, kc_t, kc_r, k_imp) -> tuple[float, str]:
    """ADAPTIVE_SAFETY x the smallest Gershgorin leapfrog limit over the rows, and what limits it."""
    with np.errstate(divide="ignore"):  # a row with no spring at all has no limit (inf)
        t_t = np.sqrt(2.0 * mass / (kb_t + kc_t + k_imp))
        t_r = np.sqrt(2.0 * inertia / (kb_r + kc_r + k_imp * r * r))
    i_t, i_r = int(np.argmin(t_t)), int(np.argmin(t_r))
    i, rot = (i_t, False) if t_t[i_t] <= t_r[i_r] else (i_r, True)
    parts = (kb_r[i], kc_r[i], k_imp[i] * r[i] ** 2) if rot else (kb_t[i], kc_t[i], k_imp[i])
    limited_by = LIMITS[1 + int(np.argmax(parts))]
    return ADAPTIVE_SAFETY * float(min(t_t[i_t], t_r[i_r])), limited_by


class AdaptiveTimeStep:
    """The time step from the stiffness present (see the notes above), re-evaluated every ADAPT_EVERY
    steps by the Simulation; `history` lists (time, dt, limited_by) at every change."""

    def __init__(self, dt_ref: float, bond_youngs_modulus: float, bond_shear_modulus: float, table):
        self.dt_ref = float(dt_ref)
        self.E, self.G = float(bond_youngs_modulus), float(bond_shear_modulus)
        self.estar_max = float(np.max(table[:, :, C_ESTAR]))
        self.rung = None
        self.history: list[tuple[float, float, str]] = []

    def rung_of(self, dt: float) -> int:
        return math.floor(LADDER_STEPS * math.log2(dt / self.dt_ref) + 1e-9)

    def dt_of(self, rung: int) -> float:
        return self.dt_ref * 2.0 ** (rung / LADDER_STEPS)

    def estimate(self, sim, v_max: float) -> tuple[float, str]:
        """This rank's estimate for its owned particles (sim's arrays as they are now; v_max the
        fastest particle speed of the whole system)."""
        p, b, wl = sim.p, sim.b, sim.walls
        n = sim.n_local
        kc_t = np.zeros(p.n)
        kc_r = np.zeros(p.n)
        contact_stiffness_sums(p.x, p.r, p.mat, n, sim.pairs, sim.pair_bond, b.broken, sim.table,
                               sim.contact_bonded, wl.kind, wl.geom, wl.mat, kc_t, kc_r)
        kb_t, kb_r = bond_stiffness_sums(p.n, b.pairs, b.L0, b.area, b.inertia, b.broken, self.E, self.G)
        k_imp = impact_stiffness(p.mass[:n], p.r[:n], self.estar_max, v_max)
        return stiffness_time_step(p.mass[:n], p.inertia[:n], p.r[:n], kb_t[:n], kb_r[:n], kc_t[:n],
                                   kc_r[:n], k_imp)

    def choose(self, dt_est: float) -> int:
        """The rung for an estimate: the highest at or below it, at most MAX_RUNGS_UP above the last."""
        rung = self.rung_of(dt_est)
        if self.rung is not None:
            rung = min(rung, self.rung + MAX_RUNGS_UP)
        return rung

    def state(self) -> dict:
        h = self.history
        return {"adapt.rung": np.int64(self.rung if self.rung is not None else np.iinfo(np.int64).min),
                "adapt.time": np.array([t for t, _, _ in h]), "adapt.dt": np.array([d for _, d, _ in h]),
                "adapt.limit": np.array([LIMITS.index(w) for _, _, w in h], dtype=np.int64)}

    def restore(self, data) -> None:
        rung = int(data["adapt.rung"])
        self.rung = None if rung == np.iinfo(np.int64).min else rung
        self.history = [(float(t), float(d), LIMITS[int(w)]) for t, d, w in
                        zip(data["adapt.time"], data["adapt.dt"], data["adapt.limit"])]
