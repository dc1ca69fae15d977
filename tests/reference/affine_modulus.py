"""Affine (Voigt) estimate of the Young's modulus of a bonded packing, for the tests.

Every particle is moved with a homogeneous strain eps (no rotation). A bond with branch vector L n then
has normal displacement L n.eps.n and tangential displacement L (eps n - (n.eps.n) n) at its centre, so
with the code's bond springs k_n = E_b A_b / L0 and k_t = G_b A_b / L0 the stored energy per volume V
is 1/2 eps:C:eps with

    C_ijkl = 1/V sum_bonds [(k_n - k_t) L^2 n_i n_j n_k n_l + k_t L^2 delta_ik n_j n_l]   (symmetrised),

and bending/torsion do not work (no relative rotation).  E_aff = 1 / S_zzzz, S = C^-1, is the modulus
under uniaxial stress along z with the lateral strains free.  By the principle of minimum potential
energy a homogeneous field stores at least the energy of the true equilibrium, so the quasi-static
modulus of the bond network alone is at most E_aff, up to the end layers: the homogeneous field also
compresses the particle-platen contacts, while a field stretched over the centre span H - 2r leaves
them alone, which bounds the modulus by E_aff (H / (H - 2 r))^2.  Non-affine relaxation makes the true
modulus lower, Hertz contacts between bonded neighbours make it higher.  The estimate shares no code
with the solver: only the packing and the bond parameters are taken from the built test.
"""

from __future__ import annotations

import numpy as np


def affine_youngs_modulus(test) -> float:
    """E_aff (Pa) of the intact bonds of a built ``icebond.micro.compression`` test."""
    sim, spec, bm = test.sim, test.specimen, test.case.bond_material
    Eb = bm.youngs_modulus
    Gb = Eb / (2.0 * (1.0 + bm.poisson))
    b = sim.b
    live = ~b.broken
    pairs = b.pairs[live]
    branch = sim.p.x[pairs[:, 1]] - sim.p.x[pairs[:, 0]]
    L = np.linalg.norm(branch, axis=1)
    n = branch / L[:, None]
    kn = Eb * b.area[live] / b.L0[live]
    kt = Gb * b.area[live] / b.L0[live]
    C = np.einsum("b,bi,bj,bk,bl->ijkl", (kn - kt) * L**2, n, n, n, n) + np.einsum(
        "b,bj,bl,ik->ijkl", kt * L**2, n, n, np.eye(3)
    )
    C = 0.25 * (C + C.transpose(1, 0, 2, 3) + C.transpose(0, 1, 3, 2) + C.transpose(1, 0, 3, 2))
    C /= spec.area * spec.height
    voigt = [(0, 0), (1, 1), (2, 2), (1, 2), (0, 2), (0, 1)]
    M = np.array([[C[i, j, k, l] for (k, l) in voigt] for (i, j) in voigt])  # sigma = M gamma (engineering shear)
    return float(1.0 / np.linalg.inv(M)[2, 2])
