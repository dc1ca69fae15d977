"""Fragments: hand-built graphs with known components, edge cases, and a union-find twin."""

import json

import numpy as np
import pytest

from icebond.micro.fragments import fragment_ids, fragment_stats


def union_find_components(n, pairs, broken):
    """Independent plain-Python reference: the partition of range(n) by intact bonds."""
    parent = list(range(n))

    def find(a):
        while parent[a] != a:
            parent[a] = parent[parent[a]]
            a = parent[a]
        return a

    for (i, j), b in zip(pairs, broken):
        if not b:
            ri, rj = find(int(i)), find(int(j))
            if ri != rj:
                parent[ri] = rj
    groups = {}
    for k in range(n):
        groups.setdefault(find(k), set()).add(k)
    return [g for g in groups.values() if len(g) >= 2]


def partition(ids):
    groups = {}
    for k, f in enumerate(ids):
        if f >= 0:
            groups.setdefault(int(f), set()).add(k)
    return groups


def test_hand_built_graph():
    # particles 0..12:
    #   chain 0-1-2-3-4 with 2-3 broken  -> {0,1,2} and {3,4}
    #   triangle 5-6-7                    -> {5,6,7}
    #   chain 8-9-10-11, 9-10 duplicated: one copy broken, the other intact -> {8,9,10,11}
    #   pair 12-0 broken twice (duplicate)  -> 12 loose
    pairs = [
        (0, 1),
        (1, 2),
        (2, 3),
        (3, 4),
        (5, 6),
        (6, 7),
        (7, 5),
        (8, 9),
        (9, 10),
        (10, 9),
        (10, 11),
        (12, 0),
        (0, 12),
    ]
    broken = [False, False, True, False, False, False, False, False, True, False, False, True, True]
    ids = fragment_ids(13, np.array(pairs), np.array(broken))
    assert ids.dtype == np.int64 and ids.shape == (13,)
    # size 4 first, then the two size-3 fragments ordered by smallest index (0 before 5), then size 2
    expected = [1, 1, 1, 3, 3, 2, 2, 2, 0, 0, 0, 0, -1]
    assert ids.tolist() == expected
    stats = fragment_stats(ids)
    assert stats == {
        "n_fragments": 4,
        "largest_fragment_fraction": 4 / 13,
        "loose_particles": 1,
        "fragment_sizes": [4, 3, 3, 2],
    }
    json.dumps(stats)


def test_pair_broken_twice_over_duplicates_splits():
    ids = fragment_ids(3, np.array([(0, 1), (1, 0), (1, 2)]), np.array([True, True, False]))
    assert ids.tolist() == [-1, 0, 0]


def test_isolated_particle_without_any_bond():
    ids = fragment_ids(4, np.array([(1, 2), (2, 3)]), np.array([False, False]))
    assert ids.tolist() == [-1, 0, 0, 0]


def test_empty_graph():
    ids = fragment_ids(5, np.zeros((0, 2), dtype=int), np.zeros(0, dtype=bool))
    assert ids.tolist() == [-1] * 5
    assert fragment_stats(ids) == {
        "n_fragments": 0,
        "largest_fragment_fraction": 0.0,
        "loose_particles": 5,
        "fragment_sizes": [],
    }
    assert fragment_ids(3, [], []).tolist() == [-1, -1, -1]
    assert fragment_ids(0, [], []).shape == (0,)
    assert fragment_stats(np.zeros(0, dtype=np.int64))["largest_fragment_fraction"] == 0.0


def test_all_bonds_broken():
    pairs = np.array([(0, 1), (1, 2), (2, 3), (3, 0)])
    ids = fragment_ids(4, pairs, np.ones(4, dtype=bool))
    assert ids.tolist() == [-1] * 4
    assert fragment_stats(ids)["n_fragments"] == 0


def test_single_fragment():
    pairs = np.array([(0, 1), (1, 2), (2, 3)])
    ids = fragment_ids(4, pairs, np.zeros(3, dtype=bool))
    assert ids.tolist() == [0, 0, 0, 0]
    assert fragment_stats(ids)["largest_fragment_fraction"] == 1.0


def test_random_graph_matches_union_find():
    rng = np.random.default_rng(12345)
    n, nb = 200, 170  # sparse enough to give many fragments of different sizes and loose particles
    i = rng.integers(0, n, nb)
    j = (i + rng.integers(1, n, nb)) % n  # never i == j
    pairs = np.stack([i, j], axis=1)
    pairs = np.concatenate([pairs, pairs[:20, ::-1]])  # some duplicate (reversed) pairs
    broken = rng.random(len(pairs)) < 0.3
    ids = fragment_ids(n, pairs, broken)

    ref = union_find_components(n, pairs.tolist(), broken.tolist())
    got = partition(ids)
    assert sorted(map(sorted, got.values())) == sorted(map(sorted, ref))
    assert len(got) > 5 and np.count_nonzero(ids == -1) > 0  # the graph is not trivial
    # ordering rule: ids 0, 1, ... by (size desc, smallest index asc)
    expected_order = sorted(ref, key=lambda g: (-len(g), min(g)))
    assert [got[k] for k in range(len(got))] == expected_order
    loose = set(range(n)) - set().union(*ref)
    assert {k for k in range(n) if ids[k] == -1} == loose

    stats = fragment_stats(ids)
    assert stats["fragment_sizes"] == [len(g) for g in expected_order]
    assert stats["n_fragments"] == len(ref)
    assert stats["loose_particles"] == len(loose)
    assert stats["largest_fragment_fraction"] == len(expected_order[0]) / n


@pytest.mark.parametrize(
    "n, pairs, broken, arg",
    [
        (3, [(0, 3)], [False], "bond_pairs"),  # index out of range
        (3, [(-1, 2)], [False], "bond_pairs"),  # negative index
        (3, [(0, 1, 2)], [False], "bond_pairs"),  # not (nb, 2)
        (3, [0, 1], [False], "bond_pairs"),  # 1-D
        (3, [(1, 1)], [False], "bond_pairs"),  # self bond
        (3, [(0.0, 1.0)], [False], "bond_pairs"),  # float indices
        (3, [(0, 1)], [False, True], "broken"),  # length mismatch
        (3, [(0, 1)], [0], "broken"),  # not bool
        (-1, [], [], "n_particles"),
        (2.0, [(0, 1)], [False], "n_particles"),
    ],
)
def test_invalid_input_names_the_argument(n, pairs, broken, arg):
    with pytest.raises(ValueError, match=arg):
        fragment_ids(n, np.array(pairs), np.array(broken))


def test_stats_rejects_bad_ids():
    with pytest.raises(ValueError, match="ids"):
        fragment_stats(np.array([0, -2]))
    with pytest.raises(ValueError, match="ids"):
        fragment_stats(np.array([[0, 1]]))
