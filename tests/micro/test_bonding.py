"""Bond generation: brute-force twin, window edges, diameters, and the paper's bond counts.

Counts (paper Tables 3 and 5, specimen D = 10 mm, H = 16 mm):
  d = 1.8 mm, porosity 0.44: ~1100 bonds at L_max = 0.7 mm, ~550 at L_max = 0.01 mm;
  sand d = 0.5 mm, porosity 0.42: ~66,000 bonds at L_max = 0.2 mm, ~34,000 at L_max = 0.01 mm.
L_min = -max_overlap: the relaxation leaves touching pairs overlapping by less than max_overlap
(see micro.packing), and the paper sets L_min negative for exactly this reason.

Band for the 75 %/100 % ratio: the paper's ratios are 0.50 and 0.52 and our seed-to-seed scatter
is about +-0.02, so 0.35-0.65 leaves room for protocol details but fails on the two errors that
matter: losing the touching contacts (lgen_min = 0 gives 0.04-0.12) or a relaxation that leaves the
particles apart instead of touching (a slowly shrinking force-bias schedule gave 0.24-0.29).
"""

from functools import lru_cache

import numpy as np
import pytest

from icebond.micro.bonding import generate_bonds
from icebond.micro.packing import Cylinder, generate_packing

SPECIMEN = Cylinder(diameter=10e-3, height=16e-3)
TOL = 1e-7
LMIN = -TOL


@lru_cache(maxsize=None)
def packed(d, porosity, seed):
    return generate_packing(SPECIMEN, d, porosity, seed, max_overlap=TOL)


def bonds_reference(x, r, lo, hi, db):
    i, j = np.triu_indices(len(r), 1)
    gap = np.linalg.norm(x[j] - x[i], axis=1) - r[i] - r[j]
    keep = (gap >= lo) & (gap <= hi)
    pairs = np.column_stack([i[keep], j[keep]]).astype(np.int64)
    return pairs, np.minimum(db, 2 * np.minimum(r[pairs[:, 0]], r[pairs[:, 1]]))


# ---- correctness ------------------------------------------------------------------------------


@pytest.mark.parametrize("lo, hi", [(-1e-4, 0.2e-3), (0.0, 0.05e-3), (-0.3e-3, -0.1e-3), (0.1e-3, 0.1e-3)])
def test_matches_brute_force_on_random_polydisperse_spheres(lo, hi):
    rng = np.random.default_rng(1)
    n = 800
    x = rng.random((n, 3)) * 6e-3
    r = 0.25e-3 * (0.6 + 0.8 * rng.random(n))
    pairs, diam = generate_bonds(x, r, lo, hi, 0.3e-3)
    ref_pairs, ref_diam = bonds_reference(x, r, lo, hi, 0.3e-3)
    assert pairs.dtype == np.int64 and pairs.shape[1] == 2 and diam.dtype == np.float64
    assert np.array_equal(pairs, ref_pairs)
    np.testing.assert_array_equal(diam, ref_diam)
    if len(pairs) > 1:
        assert np.all(pairs[:, 0] < pairs[:, 1])
        assert np.array_equal(np.lexsort((pairs[:, 1], pairs[:, 0])), np.arange(len(pairs)))


def test_window_is_closed_at_both_ends():
    # Gaps exactly representable: 0.25 and -0.25 (x and r are dyadic numbers).
    x = np.array([[0.0, 0, 0], [1.25, 0, 0], [10.0, 0, 0], [10.75, 0, 0], [20.0, 0, 0], [21.3, 0, 0]])
    r = np.full(6, 0.5)
    pairs, _ = generate_bonds(x, r, -0.25, 0.25, 0.1)
    assert pairs.tolist() == [[0, 1], [2, 3]]
    assert generate_bonds(x, r, -0.25, 0.2499, 0.1)[0].tolist() == [[2, 3]]
    assert generate_bonds(x, r, -0.2499, 0.25, 0.1)[0].tolist() == [[0, 1]]


def test_bond_diameter_is_capped_by_the_smaller_sphere():
    x = np.array([[0.0, 0, 0], [0.5e-3, 0, 0], [2e-3, 0, 0], [3.0e-3, 0, 0]])
    r = np.array([0.1e-3, 0.4e-3, 0.5e-3, 0.5e-3])
    pairs, diam = generate_bonds(x, r, -1e-9, 1e-4, 0.6e-3)
    assert pairs.tolist() == [[0, 1], [2, 3]]
    np.testing.assert_allclose(diam, [0.2e-3, 0.6e-3])


def test_empty_and_single_particle():
    for n in (0, 1):
        pairs, diam = generate_bonds(np.zeros((n, 3)), np.full(n, 1e-3), 0.0, 1e-3, 1e-3)
        assert pairs.shape == (0, 2) and pairs.dtype == np.int64 and diam.shape == (0,)


@pytest.mark.parametrize(
    "args, name",
    [
        ((1e-4, 0.0, 1e-3), "lgen_min"),
        ((float("nan"), 1e-4, 1e-3), "lgen_min"),
        ((0.0, float("inf"), 1e-3), "lgen_max"),
        ((0.0, 1e-4, 0.0), "bond_diameter"),
        ((0.0, 1e-4, -1e-3), "bond_diameter"),
        ((0.0, "big", 1e-3), "lgen_max"),
    ],
)
def test_bad_arguments_raise_value_error_naming_argument(args, name):
    x = np.zeros((2, 3))
    r = np.ones(2)
    with pytest.raises(ValueError, match=rf"^{name}:"):
        generate_bonds(x, r, *args)
    with pytest.raises(ValueError, match=r"^r:"):
        generate_bonds(x, -r, 0.0, 1e-4, 1e-3)


# ---- paper counts ----------------------------------------------------------------------------


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_polyethylene_bond_counts(seed):
    x, r = packed(1.8e-3, 0.44, seed)
    full, diam = generate_bonds(x, r, LMIN, 0.7e-3, 1.0e-3)  # Table 3
    part, _ = generate_bonds(x, r, LMIN, 0.01e-3, 0.75e-3)  # Table 5 (75 % saturation)
    assert abs(len(full) - 1100) <= 0.15 * 1100
    assert 0.35 <= len(part) / len(full) <= 0.65
    assert np.all(diam == 1.0e-3)
    # Every 75 % bond is also a 100 % bond (same packing, narrower window).
    assert set(map(tuple, part.tolist())) <= set(map(tuple, full.tolist()))


def test_sand_bond_counts():
    x, r = packed(0.5e-3, 0.42, 0)
    full, _ = generate_bonds(x, r, LMIN, 0.2e-3, 0.3e-3)
    part, _ = generate_bonds(x, r, LMIN, 0.01e-3, 0.22e-3)
    assert abs(len(full) - 66_000) <= 0.15 * 66_000
    assert 0.35 <= len(part) / len(full) <= 0.65


def test_zero_lgen_min_misses_the_contacts_the_relaxation_leaves_barely_overlapping():
    # Documents why LMIN must be negative: most touching pairs end with 0 < overlap < max_overlap.
    x, r = packed(1.8e-3, 0.44, 0)
    with_contacts, _ = generate_bonds(x, r, LMIN, 0.01e-3, 0.75e-3)
    without, _ = generate_bonds(x, r, 0.0, 0.01e-3, 0.75e-3)
    assert len(without) < 0.5 * len(with_contacts)
