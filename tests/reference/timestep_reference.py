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
