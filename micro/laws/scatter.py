"""Accumulation shared by the contact and bond laws: a pair force F adds to the second body and
subtracts from the first (rows i of fa, j of fb; fa is fb for particle pairs, the wall forces for walls)."""

from ..jit import kernel


@kernel
def add_pair_force(fa, i, fb, j, fx, fy, fz):
    fb[j, 0] += fx
    fb[j, 1] += fy
    fb[j, 2] += fz
    fa[i, 0] -= fx
    fa[i, 1] -= fy
    fa[i, 2] -= fz
