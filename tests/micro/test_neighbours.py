"""Cell-list pair search: kernel == brute-force twin, output format, sparse boxes, bad input."""

import numpy as np
import pytest
from neighbours_reference import find_pairs_reference

from icebond.micro.neighbours import find_pairs


def _check_format(p, n):
    assert p.dtype == np.int64 and p.ndim == 2 and p.shape[1] == 2
    if len(p):
        assert np.all(p[:, 0] < p[:, 1])
        assert p.min() >= 0 and p.max() < n
        order = np.lexsort((p[:, 1], p[:, 0]))
        assert np.array_equal(order, np.arange(len(p))), "rows not sorted lexicographically"
        assert len(np.unique(p, axis=0)) == len(p), "duplicate pairs"


@pytest.mark.parametrize("seed", range(4))
@pytest.mark.parametrize("margin", [0.0, 0.3e-3])
def test_matches_reference_random(seed, margin):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(200, 1500))
    x = rng.random((n, 3)) * [10e-3, 8e-3, 16e-3]
    r = 0.25e-3 * (1.0 + 0.5 * (rng.random(n) - 0.5))
    p = find_pairs(x, r, margin)
    _check_format(p, n)
    assert np.array_equal(p, find_pairs_reference(x, r, margin))
    assert len(p) > 0


def test_matches_reference_polydisperse_and_clustered():
    rng = np.random.default_rng(7)
    # A few big spheres set the cell size; a tight cluster gives crowded cells; duplicates too.
    x = np.concatenate([rng.random((300, 3)), 0.5 + 1e-3 * rng.random((200, 3)), np.full((3, 3), 0.25)])
    r = np.concatenate([0.01 * rng.random(298), [0.2, 0.15], 1e-4 * rng.random(200), [0.0, 0.0, 1e-3]])
    p = find_pairs(x, r, 0.01)
    _check_format(p, len(r))
    assert np.array_equal(p, find_pairs_reference(x, r, 0.01))


@pytest.mark.parametrize("far", [1e3, 1e9, 1e15])
def test_sparse_bounding_box_uses_bounded_memory_and_stays_exact(far):
    # Fragments far away: a dense grid over this box would need ~(far/h)^3 cells.
    rng = np.random.default_rng(3)
    n = 1200
    x = rng.random((n, 3)) * 5e-3
    x[::50] += far * rng.standard_normal((len(x[::50]), 3))
    x[[0, 50, 100]] = far  # three at the same far corner: they overlap each other
    x[2] = x[1] + [1e-4, 0.0, 0.0]  # a close pair near the origin
    r = np.full(n, 0.25e-3)
    p = find_pairs(x, r, 0.05e-3)
    _check_format(p, n)
    assert np.array_equal(p, find_pairs_reference(x, r, 0.05e-3))
    found = p.tolist()
    assert [1, 2] in found and [0, 50] in found and [50, 100] in found


def test_lattice_boundary_cases_match_reference():
    # Centre distances exactly equal to r_i + r_j + margin are excluded (strict '<').
    g = np.arange(6, dtype=np.float64)
    x = np.stack(np.meshgrid(g, g, g, indexing="ij"), axis=-1).reshape(-1, 3)
    r = np.full(len(x), 0.5)
    assert len(find_pairs(x, r, 0.0)) == 0
    p = find_pairs(x, r, 1e-9)
    assert len(p) == 3 * 5 * 36  # nearest neighbours of a 6^3 lattice
    assert np.array_equal(p, find_pairs_reference(x, r, 1e-9))


@pytest.mark.parametrize("n", [0, 1, 2])
def test_tiny_inputs(n):
    x = np.zeros((n, 3))
    r = np.full(n, 1.0)
    p = find_pairs(x, r, 0.0)
    _check_format(p, n)
    assert len(p) == (1 if n == 2 else 0)


def test_zero_radii_and_zero_margin_give_no_pairs():
    x = np.zeros((5, 3))
    assert find_pairs(x, np.zeros(5), 0.0).shape == (0, 2)
    assert len(find_pairs(x, np.zeros(5), 1.0)) == 10


def test_accepts_non_contiguous_and_float32():
    rng = np.random.default_rng(0)
    big = rng.random((400, 6))
    x = big[:, ::2]
    r = (0.05 * rng.random(400)).astype(np.float32)
    assert np.array_equal(find_pairs(x, r, 0.01), find_pairs_reference(np.ascontiguousarray(x), r, 0.01))


@pytest.mark.parametrize(
    "x, r, margin, name",
    [
        (np.zeros((3, 2)), np.ones(3), 0.0, "x"),
        (np.zeros((3, 3)), np.ones(4), 0.0, "r"),
        (np.zeros((3, 3)), -np.ones(3), 0.0, "r"),
        (np.zeros((3, 3)), np.ones(3), -1e-3, "margin"),
        (np.zeros((3, 3)), np.ones(3), float("nan"), "margin"),
        (np.full((3, 3), np.nan), np.ones(3), 0.0, "x"),
    ],
)
def test_bad_input_raises_value_error_naming_argument(x, r, margin, name):
    with pytest.raises(ValueError, match=rf"^{name}:"):
        find_pairs(x, r, margin)
