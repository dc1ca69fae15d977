"""Plain NumPy twins of icebond.micro.timestep's kernels, for the tests (moved out of the library: the kernels are the code)."""

import numpy as np

from icebond.micro.timestep import C_ESTAR, C_GSTAR, WALL_PLANE


def contact_stiffness_sums_reference(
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


def stiffness_time_step_reference(mass, inertia, r, kb_t, kb_r, kc_t, kc_r, n, estar_max, v_max):
    """NumPy twin of :func:`stiffness_time_step` (the library's code before the kernel: the impact
    stiffness of every row, then the smallest limit and the largest part of its row)."""
    from icebond.micro.timestep import ADAPTIVE_SAFETY

    mass, inertia, r = mass[:n], inertia[:n], r[:n]
    kb_t, kb_r, kc_t, kc_r = kb_t[:n], kb_r[:n], kc_t[:n], kc_r[:n]
    mstar, rstar = 0.5 * mass, 0.5 * r
    dn = (15.0 * mstar * (2.0 * v_max) ** 2 / (16.0 * estar_max * np.sqrt(rstar))) ** 0.4
    k_imp = 2.0 * estar_max * np.sqrt(rstar * dn)
    with np.errstate(divide="ignore"):
        t_t = np.sqrt(2.0 * mass / (kb_t + kc_t + k_imp))
        t_r = np.sqrt(2.0 * inertia / (kb_r + kc_r + k_imp * r * r))
    i_t, i_r = int(np.argmin(t_t)), int(np.argmin(t_r))
    i, rot = (i_t, False) if t_t[i_t] <= t_r[i_r] else (i_r, True)
    parts = (kb_r[i], kc_r[i], k_imp[i] * r[i] ** 2) if rot else (kb_t[i], kc_t[i], k_imp[i])
    return ADAPTIVE_SAFETY * float(min(t_t[i_t], t_r[i_r])), 1 + int(np.argmax(parts))
