"""Hertz-Mindlin contact with restitution damping, Mindlin tangential history, Coulomb limit and
constant-torque rolling friction (particle-particle and particle-wall).

With overlap dn, R* and m* effective, E* = 1/((1-v1^2)/E1 + (1-v2^2)/E2),
G* = 1/((2-v1)/G1 + (2-v2)/G2), beta = -ln e / sqrt(ln^2 e + pi^2) (positive here):

    F_n = 4/3 E* sqrt(R*) dn^1.5 + 2 sqrt(5/6) beta sqrt(S_n m*) d(dn)/dt,   S_n = 2 E* sqrt(R* dn)
    F_t = -S_t u_t - 2 sqrt(5/6) beta sqrt(S_t m*) v_t,                   S_t = 8 G* sqrt(R* dn)
    |F_t| <= mu |F_n| (u_t reset to the capped spring force),  M_roll = -mu_r |F_n| r w/|w|

The normal force is deliberately not clipped at zero: with the small attraction the damper gives at
the very end of a contact, the measured restitution coefficient equals e exactly for this damper
(the contact ODE is scale-free, so e does not depend on impact speed); clipping would raise it (to
0.25 for e = 0.1). The tangential history is projected into the current tangent plane each step with
its length kept (the usual rotation of the Mindlin spring).

Rolling friction is a constant torque of magnitude mu_r |F_n| r against the particle's spin. The
kernels only add up each particle's capacity M_r = sum over its contacts of mu_r |F_n| r (array
`roll`); the integrator applies it (stepper.leapfrog) against the spin the other torques of the step
would give, and stops the spin exactly when M_r can: a particle whose other torques stay below M_r
does not roll at all, for any time step. An earlier per-contact cap (at most I |w| / dt, to stop
chatter) let such a particle creep-roll at a rate proportional to dt, which made the curves of stiff
agglomerates depend on the step to first order (glass, high rate: peak stress +13 % for dt/2, +20 % in
the limit); with M_r applied in the integrator they agree to 0.1 %.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from ..jit import kernel
from .interface import implements, pair_forces, wall_forces
from .scatter import add_pair_force

SQ56 = 2.0 * math.sqrt(5.0 / 6.0)
# Columns of the per-material-pair table (materials: particle materials first, then wall materials).
C_ESTAR, C_GSTAR, C_BETA, C_MU, C_MUR = range(5)
N_COLS = 5


@dataclass(frozen=True)
class ContactMaterial:
    youngs_modulus: float
    poisson: float
    sliding_friction: float
    rolling_friction: float
    restitution: float

    @property
    def shear_modulus(self) -> float:
        return self.youngs_modulus / (2.0 * (1.0 + self.poisson))


def damping_ratio(e: float) -> float:
    """beta (positive) of the Hertz-Mindlin damper for restitution coefficient e in (0, 1]."""
    if e >= 1.0:
        return 0.0
    le = math.log(e)
    return -le / math.sqrt(le * le + math.pi**2)


def pair_table(particle_materials: list[ContactMaterial], wall_materials: list[ContactMaterial]) -> np.ndarray:
    """(M, M, N_COLS) table of contact parameters; material ids: particle materials, then walls.

    Stiffness mixes both bodies (E*, G*). Friction and restitution: a particle pair takes the mean of
    its two materials; a particle-wall pair takes the wall material's values, which is how the case
    file (and the paper's Table 3) states particle-wall friction.
    """
    mats = list(particle_materials) + list(wall_materials)
    npm = len(particle_materials)
    tab = np.zeros((len(mats), len(mats), N_COLS))
    for a, ma in enumerate(mats):
        for b, mb in enumerate(mats):
            tab[a, b, C_ESTAR] = 1.0 / (
                (1 - ma.poisson**2) / ma.youngs_modulus + (1 - mb.poisson**2) / mb.youngs_modulus
            )
            tab[a, b, C_GSTAR] = 1.0 / ((2 - ma.poisson) / ma.shear_modulus + (2 - mb.poisson) / mb.shear_modulus)
            if a >= npm or b >= npm:
                src = ma if a >= npm else mb
                e, mu, mur = src.restitution, src.sliding_friction, src.rolling_friction
            else:
                e = 0.5 * (ma.restitution + mb.restitution)
                mu = 0.5 * (ma.sliding_friction + mb.sliding_friction)
                mur = 0.5 * (ma.rolling_friction + mb.rolling_friction)
            tab[a, b, C_BETA] = damping_ratio(e)
            tab[a, b, C_MU] = mu
            tab[a, b, C_MUR] = mur
    return tab


@kernel
def _hertz_mindlin(nx, ny, nz, dn, rstar, mstar, vrx, vry, vrz, ux, uy, uz, estar, gstar, beta, mu, dt):
    """Force on the second body (along +n pushes it away) and the updated tangential history.

    n points from the first body to the second; vr is the second's velocity relative to the first at
    the contact point. Returns fx, fy, fz, |F_n|, ux, uy, uz.
    """
    vn = vrx * nx + vry * ny + vrz * nz
    vtx = vrx - vn * nx
    vty = vry - vn * ny
    vtz = vrz - vn * nz
    srd = math.sqrt(rstar * dn)
    sn = 2.0 * estar * srd
    st = 8.0 * gstar * srd
    fn = 2.0 / 3.0 * sn * dn - SQ56 * beta * math.sqrt(sn * mstar) * vn
    # carry the spring into the current tangent plane, keeping its length
    u2 = ux * ux + uy * uy + uz * uz
    if u2 > 0.0:
        d = ux * nx + uy * ny + uz * nz
        ux -= d * nx
        uy -= d * ny
        uz -= d * nz
        p2 = ux * ux + uy * uy + uz * uz
        if p2 > 0.0:
            s = math.sqrt(u2 / p2)
            ux *= s
            uy *= s
            uz *= s
    ux += vtx * dt
    uy += vty * dt
    uz += vtz * dt
    cd = SQ56 * beta * math.sqrt(st * mstar)
    ftx = -st * ux - cd * vtx
    fty = -st * uy - cd * vty
    ftz = -st * uz - cd * vtz
    ft = math.sqrt(ftx * ftx + fty * fty + ftz * ftz)
    cap = mu * abs(fn)
    if ft > cap:
        s = cap / ft
        ftx *= s
        fty *= s
        ftz *= s
        ux = -ftx / st
        uy = -fty / st
        uz = -ftz / st
    return fn * nx + ftx, fn * ny + fty, fn * nz + ftz, abs(fn), ux, uy, uz


@kernel
def pair_contact_forces(
    x, v, w, f, t, roll, r, mass, inertia, mat, pairs, pair_bond, bond_broken, uhist, table, contact_bonded, dt
):
    """Hertz-Mindlin forces of every overlapping pair of the Verlet list (pairs i < j).

    pair_bond[p] is the bond joining the pair (or -1); unless contact_bonded, intact bonded pairs feel
    no contact force. uhist (P,3) is the tangential history, reset when the contact opens. Adds each
    contact's rolling-friction capacity mu_r |F_n| r to roll. Returns the number of touching pairs.
    """
    n_touch = 0
    for p in range(pairs.shape[0]):
        i = pairs[p, 0]
        j = pairs[p, 1]
        bx = x[j, 0] - x[i, 0]
        by = x[j, 1] - x[i, 1]
        bz = x[j, 2] - x[i, 2]
        L2 = bx * bx + by * by + bz * bz
        rs = r[i] + r[j]
        b = pair_bond[p]
        if L2 >= rs * rs or (not contact_bonded and b >= 0 and not bond_broken[b]):
            uhist[p, 0] = 0.0
            uhist[p, 1] = 0.0
            uhist[p, 2] = 0.0
            continue
        L = math.sqrt(L2)
        dn = rs - L
        n_touch += 1
        nx = bx / L
        ny = by / L
        nz = bz / L
        ai = r[i] - 0.5 * dn
        aj = r[j] - 0.5 * dn
        # v_rel = v_j + w_j x (-aj n) - v_i - w_i x (ai n)
        cwx = aj * w[j, 0] + ai * w[i, 0]
        cwy = aj * w[j, 1] + ai * w[i, 1]
        cwz = aj * w[j, 2] + ai * w[i, 2]
        vrx = v[j, 0] - v[i, 0] - (cwy * nz - cwz * ny)
        vry = v[j, 1] - v[i, 1] - (cwz * nx - cwx * nz)
        vrz = v[j, 2] - v[i, 2] - (cwx * ny - cwy * nx)
        a = mat[i]
        c = mat[j]
        rstar = r[i] * r[j] / (r[i] + r[j])
        mstar = mass[i] * mass[j] / (mass[i] + mass[j])
        fx, fy, fz, fn, ux, uy, uz = _hertz_mindlin(
            nx,
            ny,
            nz,
            dn,
            rstar,
            mstar,
            vrx,
            vry,
            vrz,
            uhist[p, 0],
            uhist[p, 1],
            uhist[p, 2],
            table[a, c, C_ESTAR],
            table[a, c, C_GSTAR],
            table[a, c, C_BETA],
            table[a, c, C_MU],
            dt,
        )
        uhist[p, 0] = ux
        uhist[p, 1] = uy
        uhist[p, 2] = uz
        add_pair_force(f, i, f, j, fx, fy, fz)
        # tangential part only makes torque: t_i = ai n x (-F), t_j = -aj n x F
        tx = ny * fz - nz * fy
        ty = nz * fx - nx * fz
        tz = nx * fy - ny * fx
        t[i, 0] -= ai * tx
        t[i, 1] -= ai * ty
        t[i, 2] -= ai * tz
        t[j, 0] -= aj * tx
        t[j, 1] -= aj * ty
        t[j, 2] -= aj * tz
        mur = table[a, c, C_MUR]
        roll[i] += mur * fn * r[i]
        roll[j] += mur * fn * r[j]
    return n_touch


# wall kinds in the wall table
WALL_PLANE, WALL_CYLINDER = 0, 1


@kernel
def wall_contact_forces(
    x,
    v,
    w,
    f,
    t,
    roll,
    r,
    mass,
    inertia,
    mat,
    n_local,
    wall_kind,
    wall_geom,
    wall_vel,
    wall_mat,
    whist,
    wall_force,
    table,
    dt,
):
    """Hertz-Mindlin forces between the first n_local particles and every wall; adds to wall_force.

    wall_force (nwalls, 4): the force on the wall (x, y, z) and, in column 3, the sum of the normal
    force magnitudes pushing on it (for a cylinder the vector sum cancels; this gives its pressure).

    Plane: geom = (point, inward normal). Cylinder (axis along z): geom = (cx, cy, radius, ...),
    particles inside. The wall is the first body (infinite mass, no spin); whist (N, nwalls, 3).
    """
    for k in range(wall_kind.shape[0]):
        kind = wall_kind[k]
        wm = wall_mat[k]
        for i in range(n_local):
            if kind == WALL_PLANE:
                # n from the wall to the particle is the wall's inward normal
                nx = wall_geom[k, 3]
                ny = wall_geom[k, 4]
                nz = wall_geom[k, 5]
                dist = (
                    (x[i, 0] - wall_geom[k, 0]) * nx
                    + (x[i, 1] - wall_geom[k, 1]) * ny
                    + (x[i, 2] - wall_geom[k, 2]) * nz
                )
                dn = r[i] - dist
            else:
                dx = x[i, 0] - wall_geom[k, 0]
                dy = x[i, 1] - wall_geom[k, 1]
                rho = math.sqrt(dx * dx + dy * dy)
                dn = r[i] + rho - wall_geom[k, 2]
                if dn > 0.0:
                    nx = -dx / rho
                    ny = -dy / rho
                    nz = 0.0
            if dn <= 0.0:
                whist[i, k, 0] = 0.0
                whist[i, k, 1] = 0.0
                whist[i, k, 2] = 0.0
                continue
            ai = r[i] - dn  # from the particle centre to the wall surface
            # particle velocity at the contact point (point at -ai n from its centre) minus the wall's
            vrx = v[i, 0] - ai * (w[i, 1] * nz - w[i, 2] * ny) - wall_vel[k, 0]
            vry = v[i, 1] - ai * (w[i, 2] * nx - w[i, 0] * nz) - wall_vel[k, 1]
            vrz = v[i, 2] - ai * (w[i, 0] * ny - w[i, 1] * nx) - wall_vel[k, 2]
            a = mat[i]
            fx, fy, fz, fn, ux, uy, uz = _hertz_mindlin(
                nx,
                ny,
                nz,
                dn,
                r[i],
                mass[i],
                vrx,
                vry,
                vrz,
                whist[i, k, 0],
                whist[i, k, 1],
                whist[i, k, 2],
                table[a, wm, C_ESTAR],
                table[a, wm, C_GSTAR],
                table[a, wm, C_BETA],
                table[a, wm, C_MU],
                dt,
            )
            whist[i, k, 0] = ux
            whist[i, k, 1] = uy
            whist[i, k, 2] = uz
            add_pair_force(wall_force, k, f, i, fx, fy, fz)
            wall_force[k, 3] += fx * nx + fy * ny + fz * nz
            # torque on the particle: (-ai n) x F
            t[i, 0] -= ai * (ny * fz - nz * fy)
            t[i, 1] -= ai * (nz * fx - nx * fz)
            t[i, 2] -= ai * (nx * fy - ny * fx)
            roll[i] += table[a, wm, C_MUR] * fn * r[i]


class HertzMindlinPairs(NamedTuple):
    """The law's bundle for particle pairs: the neighbour list, each pair's bond (or -1) and the bonds'
    broken flags, the tangential history, the material-pair table, whether bonded pairs touch too."""

    pairs: np.ndarray
    pair_bond: np.ndarray
    bond_broken: np.ndarray
    uhist: np.ndarray
    table: np.ndarray
    contact_bonded: bool

    @classmethod
    def of(cls, sim) -> "HertzMindlinPairs":
        """The bundle of a Simulation's neighbour list (views, no copies)."""
        return cls(sim.pairs, sim.pair_bond, sim.b.broken, sim.uhist, sim.table, sim.contact_bonded)


class HertzMindlinWalls(NamedTuple):
    """The law's bundle for walls: their geometry, motion and material, each particle's tangential
    history against each wall, the force on each wall (micro/state.py Walls) and the table."""

    kind: np.ndarray
    geom: np.ndarray
    vel: np.ndarray
    mat: np.ndarray
    whist: np.ndarray
    force: np.ndarray
    table: np.ndarray

    @classmethod
    def of(cls, sim) -> "HertzMindlinWalls":
        wl = sim.walls
        return cls(wl.kind, wl.geom, wl.vel, wl.mat, sim.whist, wl.force, sim.table)


@implements(pair_forces, HertzMindlinPairs)
@kernel
def hertz_mindlin_pair_step(P, C, n_local, dt):
    return pair_contact_forces(
        P.x,
        P.v,
        P.w,
        P.f,
        P.t,
        P.roll,
        P.r,
        P.mass,
        P.inertia,
        P.mat,
        C.pairs,
        C.pair_bond,
        C.bond_broken,
        C.uhist,
        C.table,
        C.contact_bonded,
        dt,
    )


@implements(wall_forces, HertzMindlinWalls)
@kernel
def hertz_mindlin_wall_step(P, W, n_local, dt):
    return wall_contact_forces(
        P.x,
        P.v,
        P.w,
        P.f,
        P.t,
        P.roll,
        P.r,
        P.mass,
        P.inertia,
        P.mat,
        n_local,
        W.kind,
        W.geom,
        W.vel,
        W.mat,
        W.whist,
        W.force,
        W.table,
        dt,
    )
