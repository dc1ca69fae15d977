"""Central-difference tangent of a macro law's stress update (shared by the law tests)."""

import numpy as np


def central_difference_tangent(law, eps, history, dt, h):
    """d stress / d eps by central differences with step h, shaped like LawUpdate.tangent."""
    out = np.zeros((6, *eps.shape))
    for j in range(6):
        d = np.zeros_like(eps)
        d[j] = h
        out[:, j] = (law.update(eps + d, history, dt).stress - law.update(eps - d, history, dt).stress) / (2 * h)
    return out
