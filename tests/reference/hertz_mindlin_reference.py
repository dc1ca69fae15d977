"""Plain NumPy twins of icebond.micro.laws.hertz_mindlin's kernels, for the tests (moved out of the library: the kernels are the code)."""

import numpy as np

from icebond.micro.laws.hertz_mindlin import C_BETA, C_ESTAR, C_GSTAR, C_MU, C_MUR, SQ56, WALL_PLANE


def _hm_reference(n, dn, rstar, mstar, vr, u, estar, gstar, beta, mu, dt):
    """Vectorised twin of _hertz_mindlin over rows."""
    vn = np.einsum("ij,ij->i", vr, n)
    vt = vr - vn[:, None] * n
    srd = np.sqrt(rstar * dn)
    sn, st = 2 * estar * srd, 8 * gstar * srd
    fn = 2.0 / 3.0 * sn * dn - SQ56 * beta * np.sqrt(sn * mstar) * vn
    u2 = np.einsum("ij,ij->i", u, u)
    up = u - np.einsum("ij,ij->i", u, n)[:, None] * n
    p2 = np.einsum("ij,ij->i", up, up)
    with np.errstate(invalid="ignore", divide="ignore"):
        s = np.where((u2 > 0) & (p2 > 0), np.sqrt(u2 / np.where(p2 > 0, p2, 1)), 1.0)
    u = np.where((u2 > 0)[:, None], up * s[:, None], u) + vt * dt
    ft = -st[:, None] * u - (SQ56 * beta * np.sqrt(st * mstar))[:, None] * vt
    ftm = np.linalg.norm(ft, axis=1)
    cap = mu * np.abs(fn)
    over = ftm > cap
    ft[over] *= (cap[over] / ftm[over])[:, None]
    u[over] = -ft[over] / st[over, None]
    return fn[:, None] * n + ft, np.abs(fn), u


def pair_contact_forces_reference(
    x, v, w, f, t, roll, r, mass, inertia, mat, pairs, pair_bond, bond_broken, uhist, table, contact_bonded, dt
):
    """NumPy twin of :func:`pair_contact_forces`."""
    i, j = pairs[:, 0], pairs[:, 1]
    b = x[j] - x[i]
    L = np.linalg.norm(b, axis=1)
    dn = r[i] + r[j] - L
    bonded = (pair_bond >= 0) & ~bond_broken[np.maximum(pair_bond, 0)]
    act = (dn > 0) & (contact_bonded | ~bonded)
    uhist[~act] = 0.0
    k = np.nonzero(act)[0]
    i, j, L, dn = i[k], j[k], L[k], dn[k]
    n = b[k] / L[:, None]
    ai, aj = r[i] - 0.5 * dn, r[j] - 0.5 * dn
    vr = v[j] - v[i] - np.cross(aj[:, None] * w[j] + ai[:, None] * w[i], n)
    tab = table[mat[i], mat[j]]
    F, fn, u = _hm_reference(
        n,
        dn,
        r[i] * r[j] / (r[i] + r[j]),
        mass[i] * mass[j] / (mass[i] + mass[j]),
        vr,
        uhist[k].copy(),
        tab[:, C_ESTAR],
        tab[:, C_GSTAR],
        tab[:, C_BETA],
        tab[:, C_MU],
        dt,
    )
    uhist[k] = u
    nxF = np.cross(n, F)
    for q in range(len(k)):
        f[j[q]] += F[q]
        f[i[q]] -= F[q]
        t[i[q]] -= ai[q] * nxF[q]
        t[j[q]] -= aj[q] * nxF[q]
    np.add.at(roll, i, tab[:, C_MUR] * fn * r[i])
    np.add.at(roll, j, tab[:, C_MUR] * fn * r[j])
    return len(k)


def wall_contact_forces_reference(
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
    """NumPy twin of :func:`wall_contact_forces`."""
    idx = np.arange(n_local)
    for k in range(len(wall_kind)):
        xs = x[idx]
        if wall_kind[k] == WALL_PLANE:
            nrm = wall_geom[k, 3:6]
            dn = r[idx] - (xs - wall_geom[k, :3]) @ nrm
            n = np.broadcast_to(nrm, xs.shape).copy()
        else:
            d = xs[:, :2] - wall_geom[k, :2]
            rho = np.linalg.norm(d, axis=1)
            dn = r[idx] + rho - wall_geom[k, 2]
            n = np.zeros_like(xs)
            with np.errstate(invalid="ignore", divide="ignore"):
                n[:, :2] = -d / rho[:, None]
        act = dn > 0
        whist[idx[~act], k] = 0.0
        i = idx[act]
        n, dn = n[act], dn[act]
        ai = r[i] - dn
        vr = v[i] - ai[:, None] * np.cross(w[i], n) - wall_vel[k]
        tab = table[mat[i], wall_mat[k]]
        F, fn, u = _hm_reference(
            n,
            dn,
            r[i],
            mass[i],
            vr,
            whist[i, k].copy(),
            tab[:, C_ESTAR],
            tab[:, C_GSTAR],
            tab[:, C_BETA],
            tab[:, C_MU],
            dt,
        )
        whist[i, k] = u
        f[i] += F
        wall_force[k, :3] -= F.sum(axis=0)
        wall_force[k, 3] += np.einsum("ij,ij->", F, n)
        t[i] -= ai[:, None] * np.cross(n, F)
        roll[i] += tab[:, C_MUR] * fn * r[i]
