"""Fragments of a bonded specimen: connected components of the intact-bond network.

After a compression test the specimen is a set of fragments held together by the bonds that did not
break (paper Sec. 2.7: a broken bond is removed for good). A fragment is a connected component of the
graph whose nodes are the particles and whose edges are the intact bonds; only components of two or
more particles count as fragments, a particle with no intact bond is a "loose particle".

Labels are deterministic so that two runs (or 1 rank and N ranks) can be compared id by id: fragments
are numbered 0, 1, 2, ... by size, largest first, ties broken by the smallest particle index in the
fragment; loose particles get -1.
"""

from __future__ import annotations

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

__all__ = ["fragment_ids", "fragment_stats"]


def _as_int_array(name, value, ndim):
    a = np.asarray(value)
    if a.size == 0 and ndim == 2:
        a = a.reshape(0, 2)  # an empty list is a valid "no bonds"
    if a.dtype == bool or not (np.issubdtype(a.dtype, np.integer) or a.size == 0):
        raise ValueError(f"{name}: expected integer values, got dtype {a.dtype}")
    if a.ndim != ndim:
        raise ValueError(f"{name}: expected a {ndim}-D array, got shape {a.shape}")
    return a.astype(np.int64)


def fragment_ids(n_particles: int, bond_pairs, broken) -> np.ndarray:
    """Fragment id of every particle (int64, shape (n_particles,)); -1 for loose particles.

    ``bond_pairs`` (nb, 2) holds the particle indices of each bond, ``broken`` (nb,) bool says which
    bonds are broken. Duplicate pairs are allowed: a pair stays connected while any copy is intact.
    """
    if isinstance(n_particles, (bool, np.bool_)) or not isinstance(n_particles, (int, np.integer)):
        raise ValueError(f"n_particles: expected a non-negative integer, got {n_particles!r}")
    n = int(n_particles)
    if n < 0:
        raise ValueError(f"n_particles: expected a non-negative integer, got {n_particles!r}")
    pairs = _as_int_array("bond_pairs", bond_pairs, 2)
    if pairs.shape[1] != 2:
        raise ValueError(f"bond_pairs: expected shape (nb, 2), got {pairs.shape}")
    brk = np.asarray(broken)
    if brk.size == 0:
        brk = brk.reshape(0).astype(bool)
    if brk.dtype != bool:
        raise ValueError(f"broken: expected a boolean array, got dtype {brk.dtype}")
    if brk.shape != (pairs.shape[0],):
        raise ValueError(f"broken: expected shape ({pairs.shape[0]},) to match bond_pairs, got {brk.shape}")
    if pairs.size and (pairs.min() < 0 or pairs.max() >= n):
        raise ValueError(
            f"bond_pairs: expected particle indices in [0, {n - 1}], got values in [{pairs.min()}, {pairs.max()}]"
        )
    if np.any(pairs[:, 0] == pairs[:, 1]):
        raise ValueError("bond_pairs: expected each bond to join two different particles, got a pair (i, i)")
    if n == 0:
        return np.empty(0, dtype=np.int64)

    intact = pairs[~brk]
    graph = coo_matrix((np.ones(len(intact), dtype=np.int8), (intact[:, 0], intact[:, 1])), shape=(n, n))
    n_comp, labels = connected_components(graph, directed=False)
    sizes = np.bincount(labels, minlength=n_comp)
    first = np.full(n_comp, n, dtype=np.int64)
    np.minimum.at(first, labels, np.arange(n))
    # scipy's own component numbering is an implementation detail; reorder by (size desc, first index)
    order = np.lexsort((first, -sizes))
    order = order[sizes[order] >= 2]
    new_id = np.full(n_comp, -1, dtype=np.int64)
    new_id[order] = np.arange(len(order))
    return new_id[labels]


def fragment_stats(ids) -> dict:
    """Summary of ``fragment_ids`` output: plain ints/floats/lists, ready for JSON.

    Keys: ``n_fragments``, ``largest_fragment_fraction`` (particles in the largest fragment / all
    particles, 0.0 if there is none), ``loose_particles`` (count of -1), ``fragment_sizes`` (largest first).
    """
    a = _as_int_array("ids", ids, 1)
    if a.size and a.min() < -1:
        raise ValueError(f"ids: expected fragment ids >= -1, got {a.min()}")
    sizes = np.bincount(a[a >= 0]) if a.size else np.zeros(0, dtype=np.int64)
    sizes = np.sort(sizes[sizes > 0])[::-1]
    return {
        "n_fragments": int(len(sizes)),
        "largest_fragment_fraction": float(sizes[0] / a.size) if len(sizes) else 0.0,
        "loose_particles": int(np.count_nonzero(a == -1)),
        "fragment_sizes": [int(s) for s in sizes],
    }
