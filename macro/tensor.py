"""Symmetric second-order tensors in Mandel notation, component axis first.

A symmetric tensor is stored as six numbers ``[t11, t22, t33, √2 t23, √2 t13, √2 t12]`` so that the
double contraction ``a : b`` is the plain dot product and fourth-order tangents are symmetric 6×6
matrices.  Every array has the component axis (or the two axes of a 6×6 tangent) first and any number
of trailing point axes, typically ``(nelems, nqp)`` as scikit-fem uses them; the constitutive laws are
written once for all formulations this way.

In plane strain and axisymmetry the out-of-plane normal component is index 2 (zz resp. θθ) and the
transverse shears (indices 3, 4) stay zero by symmetry.
"""

from __future__ import annotations

import numpy as np

SQRT2 = np.sqrt(2.0)
SQRT3_2 = np.sqrt(1.5)

#: the identity tensor 1 and the deviatoric projector P = I - 1⊗1/3 (6×6)
ONE = np.array([1.0, 1.0, 1.0, 0.0, 0.0, 0.0])
IDENTITY4 = np.eye(6)
VOLUMETRIC4 = np.outer(ONE, ONE) / 3.0
DEVIATORIC4 = IDENTITY4 - VOLUMETRIC4


def zeros(shape) -> np.ndarray:
    """A field of symmetric tensors (6, *shape)."""
    return np.zeros((6, *np.atleast_1d(shape)))


def trace(t: np.ndarray) -> np.ndarray:
    return t[0] + t[1] + t[2]


def deviator(t: np.ndarray) -> np.ndarray:
    d = t.copy()
    m = trace(t) / 3.0
    d[0] -= m
    d[1] -= m
    d[2] -= m
    return d


def norm(t: np.ndarray) -> np.ndarray:
    """Frobenius norm sqrt(t : t)."""
    return np.sqrt(np.einsum("i...,i...->...", t, t))


def von_mises(sigma: np.ndarray) -> np.ndarray:
    """Equivalent stress q = sqrt(3/2 s : s)."""
    return SQRT3_2 * norm(deviator(sigma))


def mean_stress(sigma: np.ndarray) -> np.ndarray:
    """Mean stress tr(σ)/3 (compression negative)."""
    return trace(sigma) / 3.0


def equivalent_strain(e: np.ndarray) -> np.ndarray:
    """Work-conjugate equivalent of a deviatoric strain: sqrt(2/3 e : e)."""
    return np.sqrt(2.0 / 3.0) * norm(deviator(e))


def isotropic_tangent(bulk, shear, shape=()) -> np.ndarray:
    """3K 1⊗1/3 + 2G P as a field (6, 6, *shape); ``bulk``/``shear`` may be arrays of that shape."""
    bulk = np.asarray(bulk, dtype=float)
    shear = np.asarray(shear, dtype=float)
    return (
        3.0 * VOLUMETRIC4.reshape(6, 6, *([1] * len(shape))) * bulk
        + 2.0 * DEVIATORIC4.reshape(6, 6, *([1] * len(shape))) * shear
    ) * np.ones(shape)


def contract(c: np.ndarray, t: np.ndarray) -> np.ndarray:
    """C : t for a tangent field (6, 6, ...) and a tensor field (6, ...)."""
    return np.einsum("ij...,j...->i...", c, t)


def to_matrix(t: np.ndarray) -> np.ndarray:
    """Mandel vector(s) (6, ...) -> ordinary 3×3 matrices (..., 3, 3)."""
    t = np.moveaxis(np.asarray(t), 0, -1)
    m = np.empty((*t.shape[:-1], 3, 3))
    m[..., 0, 0], m[..., 1, 1], m[..., 2, 2] = t[..., 0], t[..., 1], t[..., 2]
    m[..., 1, 2] = m[..., 2, 1] = t[..., 3] / SQRT2
    m[..., 0, 2] = m[..., 2, 0] = t[..., 4] / SQRT2
    m[..., 0, 1] = m[..., 1, 0] = t[..., 5] / SQRT2
    return m


def from_matrix(m: np.ndarray) -> np.ndarray:
    """3×3 matrices (..., 3, 3) -> Mandel vectors (6, ...)."""
    m = np.asarray(m)
    return np.stack(
        [m[..., 0, 0], m[..., 1, 1], m[..., 2, 2], SQRT2 * m[..., 1, 2], SQRT2 * m[..., 0, 2], SQRT2 * m[..., 0, 1]]
    )
