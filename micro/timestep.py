"""Stable time step of the explicit scheme: Rayleigh time of the particles and bond stiffness.

* Rayleigh time t_R = pi r sqrt(rho/G) / (0.1631 nu + 0.8766): the time a Rayleigh wave needs to
  cross a particle; Hertz contacts are resolved with dt = 0.2 t_R (common DEM practice).
* Bonds are linear springs. The highest angular frequency of the bonded system is bounded by block
  Gershgorin on the mass-normalised stiffness M^-1/2 K M^-1/2 with 3x3 blocks (translation and
  rotation of each particle; the spectral norm of each block): per bond (k_n = E A/L, k_s = G A/L,
  the shear force acts at the bond centre, so it couples translation and rotation with c = k_s L/2,
  k_rr = k_s L^2/4, bending k_b = E I/L, torsion k_tor = 2 G I/L), the rows of particle i gather
      translation  kx (1/m_i + 1/sqrt(m_i m_j)) + c (1/sqrt(m_i I_i) + 1/sqrt(m_i I_j)),  kx = max(k_n, k_s)
      rotation     max(k_rr + k_b, k_tor)/I_i + max(|k_rr - k_b|, k_tor)/sqrt(I_i I_j)
                   + c (1/sqrt(I_i m_i) + 1/sqrt(I_i m_j))
  and omega_max^2 <= the largest row; leapfrog is stable for dt < 2/omega_max (the bond critical
  time). We take 0.3 of it. (Leaving out the coupling c, as an earlier version did, overstated the
  limit: 6.4 % above the exact one for two equal spheres, tests/micro/test_stepper.py.)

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


def bond_frequency_rows(
    mass, inertia, pairs, L0, area, inertia_b, broken, bond_youngs_modulus, bond_shear_modulus
) -> tuple[np.ndarray, np.ndarray]:
    """Per particle row: the translation and rotation rows of the block-Gershgorin bound on omega^2
    from its intact bonds (module docstring); zero for a particle without bonds."""
    n = len(mass)
    live = ~broken
    i, j = pairs[live, 0], pairs[live, 1]
    E, G = bond_youngs_modulus, bond_shear_modulus
    L, A, Ib = L0[live], area[live], inertia_b[live]
    kn, ks = E * A / L, G * A / L
    kx = np.maximum(kn, ks)
    c = 0.5 * ks * L
    krr, kb, ktor = 0.25 * ks * L * L, E * Ib / L, 2.0 * G * Ib / L
    self_r, cross_r = np.maximum(krr + kb, ktor), np.maximum(np.abs(krr - kb), ktor)
    m, I = np.asarray(mass, dtype=float), np.asarray(inertia, dtype=float)
    rows_t = np.zeros(n)
    rows_r = np.zeros(n)
    for a, b in ((i, j), (j, i)):  # each bond adds to both of its particles' rows
        np.add.at(
            rows_t,
            a,
            kx * (1.0 / m[a] + 1.0 / np.sqrt(m[a] * m[b]))
            + c * (1.0 / np.sqrt(m[a] * I[a]) + 1.0 / np.sqrt(m[a] * I[b])),
        )
        np.add.at(
            rows_r,
            a,
            self_r / I[a]
            + cross_r / np.sqrt(I[a] * I[b])
            + c * (1.0 / np.sqrt(I[a] * m[a]) + 1.0 / np.sqrt(I[a] * m[b])),
        )
    return rows_t, rows_r


def bond_critical_time(particles, bonds, bond_youngs_modulus, bond_poisson) -> float:
    """2 / omega_max of the bonds alone (a lower bound of the leapfrog limit; inf without bonds)."""
    if not (~bonds.broken).any():
        return math.inf
    G = bond_youngs_modulus / (2.0 * (1.0 + bond_poisson))
    rt, rr = bond_frequency_rows(
        particles.mass,
        particles.inertia,
        bonds.pairs,
        bonds.L0,
        bonds.area,
        bonds.inertia,
        bonds.broken,
        bond_youngs_modulus,
        G,
    )
    return float(2.0 / math.sqrt(max(rt.max(), rr.max())))


def propose_time_step(particles, bonds, density, youngs_modulus, poisson, bond_youngs_modulus, bond_poisson) -> dict:
    t_r = rayleigh_time(particles.r, density, youngs_modulus, poisson)
    t_b = bond_critical_time(particles, bonds, bond_youngs_modulus, bond_poisson)
    dt = min(RAYLEIGH_FRACTION * t_r, BOND_FRACTION * t_b)
    return {
        "rayleigh_time_s": t_r,
        "bond_critical_time_s": t_b,
        "proposed_time_step_s": dt,
        "limited_by": "rayleigh" if RAYLEIGH_FRACTION * t_r <= BOND_FRACTION * t_b else "bonds",
    }


def check_time_step(dt: float, proposal: dict) -> None:
    """Refuse a time step more than SAFETY_FACTOR above the proposal, naming the numbers."""
    dtp = proposal["proposed_time_step_s"]
    if not (dt > 0 and math.isfinite(dt)):
        raise ValueError(f"[loading] time_step = {dt!r}: expected a positive number of seconds")
    if dt > SAFETY_FACTOR * dtp:
        raise ValueError(
            f"[loading] time_step = {dt:.4g} s: expected at most {SAFETY_FACTOR:g} x the proposed stable "
            f"step {dtp:.4g} s (limited by {proposal['limited_by']}: Rayleigh time "
            f"{proposal['rayleigh_time_s']:.4g} s, bond critical time {proposal['bond_critical_time_s']:.4g} s)"
        )


# --- adaptive time step ---------------------------------------------------------------------------
#
# The fixed step must hold for the stiffest contact the whole run could see (Rayleigh bound of the
# particle material); the stiffness actually present is mostly far lower: a Hertz contact's normal
# stiffness is S_n = 2 E* sqrt(R* dn), small at the small overlaps of an agglomerate. The adaptive step
# re-evaluates, every ADAPT_EVERY steps, the same Gershgorin bound as the bonds' leapfrog limit above
# over all springs a particle has now:
#   translation  sqrt(2 m_i / sum_k k_ik),  k: the bonds' block-Gershgorin row (above) as m_i row / 2,
#                                            S_n (contacts, >= S_t)
#   rotation     sqrt(2 I_i / sum_k kr_ik), kr: the bonds' row as I_i row / 2, S_t r_i^2 (contacts)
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
ADAPT_EVERY = 20  # steps between evaluations (a multiple of the servo's period, see drivers)
LADDER_STEPS = 16
MAX_RUNGS_UP = 2
LIMITS = ("rayleigh", "bonds", "contacts", "impact")


@kernel
def contact_stiffness_sums(
    x,
    r,
    mat,
    n_local,
    pairs,
    pair_bond,
    bond_broken,
    table,
    contact_bonded,
    wall_kind,
    wall_geom,
    wall_mat,
    k_trans,
    k_rot,
):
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
                dn = r[i] - (
                    (x[i, 0] - wall_geom[k, 0]) * wall_geom[k, 3]
                    + (x[i, 1] - wall_geom[k, 1]) * wall_geom[k, 4]
                    + (x[i, 2] - wall_geom[k, 2]) * wall_geom[k, 5]
                )
            else:
                dn = (
                    r[i]
                    + math.sqrt((x[i, 0] - wall_geom[k, 0]) ** 2 + (x[i, 1] - wall_geom[k, 1]) ** 2)
                    - wall_geom[k, 2]
                )
            if dn <= 0.0:
                continue
            srd = math.sqrt(r[i] * dn)
            k_trans[i] += 2.0 * table[mat[i], wall_mat[k], C_ESTAR] * srd
            k_rot[i] += 8.0 * table[mat[i], wall_mat[k], C_GSTAR] * srd * r[i] * r[i]


def bond_stiffness_sums(mass, inertia, pairs, L0, area, inertia_b, broken, bond_youngs_modulus, bond_shear_modulus):
    """Per particle row: the bonds' translational and rotational stiffness as the adaptive step's sums
    take it, k = m_i row_t / 2 and I_i row_r / 2 (so sqrt(2 m_i / k) is 2 / sqrt(row): the bonds' block-
    Gershgorin bound of bond_frequency_rows, coupling of shear and rotation included)."""
    rt, rr = bond_frequency_rows(
        mass, inertia, pairs, L0, area, inertia_b, broken, bond_youngs_modulus, bond_shear_modulus
    )
    return 0.5 * np.asarray(mass) * rt, 0.5 * np.asarray(inertia) * rr


@kernel
def largest_speed_squared(v, n):
    """max |v_i|^2 over the first n rows (0 for none)."""
    best = 0.0
    for i in range(n):
        s = v[i, 0] * v[i, 0] + v[i, 1] * v[i, 1] + v[i, 2] * v[i, 2]
        if s > best:
            best = s
    return best


@kernel
def stiffness_time_step(mass, inertia, r, kb_t, kb_r, kc_t, kc_r, n, estar_max, v_max):
    """ADAPTIVE_SAFETY x the smallest Gershgorin leapfrog limit over the first n rows, and what limits it
    (an index into LIMITS): per row the bond and contact stiffness sums, plus the normal stiffness at
    the Hertz impact overlap of two equal particles meeting at 2 v_max (tangential and rotational
    rows alike; a row with no spring at all has no limit). (inf, 0) for no rows."""
    t_best, i_t = math.inf, -1
    r_best, i_r = math.inf, -1
    k_imp_t = k_imp_r = 0.0
    for i in range(n):
        mstar = 0.5 * mass[i]
        rstar = 0.5 * r[i]
        dn = (15.0 * mstar * (2.0 * v_max) ** 2 / (16.0 * estar_max * math.sqrt(rstar))) ** 0.4
        k_imp = 2.0 * estar_max * math.sqrt(rstar * dn)
        tt = math.sqrt(2.0 * mass[i] / (kb_t[i] + kc_t[i] + k_imp))
        tr = math.sqrt(2.0 * inertia[i] / (kb_r[i] + kc_r[i] + k_imp * r[i] * r[i]))
        if i_t < 0 or tt < t_best:
            t_best, i_t, k_imp_t = tt, i, k_imp
        if i_r < 0 or tr < r_best:
            r_best, i_r, k_imp_r = tr, i, k_imp
    if n == 0:
        return math.inf, 0
    if t_best <= r_best:
        parts = (kb_t[i_t], kc_t[i_t], k_imp_t)
        dt = t_best
    else:
        parts = (kb_r[i_r], kc_r[i_r], k_imp_r * (r[i_r] * r[i_r]))
        dt = r_best
    k = 0
    for j in range(1, 3):
        if parts[j] > parts[k]:
            k = j
    return ADAPTIVE_SAFETY * dt, 1 + k


class AdaptiveTimeStep:
    """The time step from the stiffness present (see the notes above), re-evaluated every ADAPT_EVERY
    steps by the Simulation; `history` lists (time, dt, limited_by) at every change."""

    def __init__(self, dt_ref: float, bond_youngs_modulus: float, bond_shear_modulus: float, table):
        self.dt_ref = float(dt_ref)
        self.E, self.G = float(bond_youngs_modulus), float(bond_shear_modulus)
        self.estar_max = float(np.max(table[:, :, C_ESTAR]))
        self.rung = None
        self.history: list[tuple[float, float, str]] = []
        self._bond_sums = None  # (the arrays they came from, broken count, (kb_t, kb_r))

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
        contact_stiffness_sums(
            p.x,
            p.r,
            p.mat,
            n,
            sim.pairs,
            sim.pair_bond,
            b.broken,
            sim.table,
            sim.contact_bonded,
            wl.kind,
            wl.geom,
            wl.mat,
            kc_t,
            kc_r,
        )
        kb_t, kb_r = self.bond_sums(p, b)
        dt, limit = stiffness_time_step(p.mass, p.inertia, p.r, kb_t, kb_r, kc_t, kc_r, n, self.estar_max, v_max)
        return dt, LIMITS[limit]

    def bond_sums(self, p, b) -> tuple[np.ndarray, np.ndarray]:
        """bond_stiffness_sums of these arrays, kept while they stay the same objects and no bond breaks:
        the bonds' rows change only then (lengths L0, sections and masses are fixed), and on full-size
        sand (65,363 bonds) they cost 12 ms, 3-6 % of the steps between two estimates. Migration and ghost
        exchange under MPI, a restart and a neighbour rebuild that replaces arrays make new objects."""
        arrays = (p.mass, p.inertia, b.pairs, b.L0, b.area, b.inertia, b.broken)
        n_broken = int(np.count_nonzero(b.broken))
        kept = self._bond_sums
        if kept is None or kept[1] != n_broken or any(x is not y for x, y in zip(kept[0], arrays)):
            sums = bond_stiffness_sums(*arrays, self.E, self.G)
            self._bond_sums = kept = (arrays, n_broken, sums)
        return kept[2]

    def choose(self, dt_est: float) -> int:
        """The rung for an estimate: the highest at or below it, at most MAX_RUNGS_UP above the last."""
        rung = self.rung_of(dt_est)
        if self.rung is not None:
            rung = min(rung, self.rung + MAX_RUNGS_UP)
        return rung

    def state(self) -> dict:
        h = self.history
        return {
            "adapt.rung": np.int64(self.rung if self.rung is not None else np.iinfo(np.int64).min),
            "adapt.time": np.array([t for t, _, _ in h]),
            "adapt.dt": np.array([d for _, d, _ in h]),
            "adapt.limit": np.array([LIMITS.index(w) for _, _, w in h], dtype=np.int64),
        }

    def restore(self, data) -> None:
        rung = int(data["adapt.rung"])
        self.rung = None if rung == np.iinfo(np.int64).min else rung
        self.history = [
            (float(t), float(d), LIMITS[int(w)])
            for t, d, w in zip(data["adapt.time"], data["adapt.dt"], data["adapt.limit"])
        ]
