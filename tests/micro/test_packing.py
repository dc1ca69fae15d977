"""Packing generator: kernel == NumPy twin, paper particle counts, overlap/containment, seeds, shapes."""

import math
from functools import lru_cache

import numpy as np
import pytest
from packing_reference import relax_step_reference

from icebond.micro.neighbours import find_pairs
from icebond.micro.packing import _FIRE, Box, Cylinder, Sphere, _relax_step, fire_state, generate_packing

SPECIMEN = Cylinder(diameter=10e-3, height=16e-3)  # paper Sec. 3.2
TOL = 1e-7


@lru_cache(maxsize=None)
def packed(d, porosity, seed):
    return generate_packing(SPECIMEN, d, porosity, seed)


def max_pair_overlap(x, r):
    p = find_pairs(x, r, 0.0)
    dist = np.linalg.norm(x[p[:, 1]] - x[p[:, 0]], axis=1)
    return float(np.max(r[p[:, 0]] + r[p[:, 1]] - dist, initial=0.0))


# ---- kernel == reference ---------------------------------------------------------------------


def _crowded(volume, n, radius, seed):
    """Centres anywhere in the volume (not shrunk): overlaps with each other and with the walls."""
    rng = np.random.default_rng(seed)
    r = radius * (0.8 + 0.4 * rng.random(n))
    x = np.ascontiguousarray(volume._sample_centres(rng, np.zeros(n)))
    return x, r


@pytest.mark.parametrize("volume", [SPECIMEN, Box(4e-3, 5e-3, 6e-3), Sphere(6e-3)], ids=["cylinder", "box", "sphere"])
def test_relax_step_kernel_matches_reference(volume):
    x, r = _crowded(volume, 150, 0.5e-3, seed=11)
    kind, gp = volume._code()
    pairs = find_pairs(x, r, 0.2e-3)
    xk, vk, sk = x.copy(), np.zeros_like(x), fire_state()
    xr, vr, sr = x.copy(), np.zeros_like(x), fire_state()
    f = np.empty_like(x)
    branches = set()
    for _ in range(15):
        npos_before = sk[2]
        ov_k, w_k, f_k = _relax_step(xk, vk, r, pairs, kind, gp, sk, _FIRE, TOL, f)
        xr, vr, sr, ov_r, w_r, f_r = relax_step_reference(xr, vr, r, pairs, volume, sr, TOL)
        branches.add("downhill" if sk[2] > npos_before else "uphill")
        np.testing.assert_allclose(xk, xr, rtol=1e-12, atol=1e-18)
        np.testing.assert_allclose(vk, vr, rtol=1e-9, atol=1e-18)
        np.testing.assert_allclose(sk, sr, rtol=1e-12)
        np.testing.assert_allclose([ov_k, w_k, f_k], [ov_r, w_r, f_r], rtol=1e-9)
    assert branches == {"downhill", "uphill"}
    assert sk[0] != fire_state()[0], "time step never adapted"


def test_relax_step_does_not_move_a_converged_packing():
    x, r = packed(1.8e-3, 0.44, 0)
    x = x.copy()
    kind, gp = SPECIMEN._code()
    pairs = find_pairs(x, r, 0.1e-3)
    v = np.ones_like(x)
    before = x.copy()
    ov, w, _ = _relax_step(x, v, r, pairs, kind, gp, fire_state(), _FIRE, TOL, np.empty_like(x))
    assert ov < TOL and w < TOL
    assert np.array_equal(x, before)
    xr, _, _, ov_r, w_r, _ = relax_step_reference(before, v, r, pairs, SPECIMEN, fire_state(), TOL)
    assert np.array_equal(xr, before) and ov_r < TOL and w_r < TOL


# ---- paper counts (Table 3) and packing quality ----------------------------------------------


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_polyethylene_size_230_particles(seed):
    x, r = packed(1.8e-3, 0.44, seed)
    assert abs(len(r) - 230) <= 0.05 * 230
    assert max_pair_overlap(x, r) < TOL
    assert SPECIMEN.protrusion(x, r).max() < TOL
    assert SPECIMEN.contains(x, r, tol=TOL).all()


def test_sand_size_11200_particles():
    x, r = packed(0.5e-3, 0.42, 0)
    assert abs(len(r) - 11200) <= 0.05 * 11200
    assert max_pair_overlap(x, r) < TOL
    assert SPECIMEN.protrusion(x, r).max() < TOL
    # The porosity really is the requested one (the particle count is the only knob).
    assert 1.0 - np.sum(4.0 / 3.0 * np.pi * r**3) / SPECIMEN.volume == pytest.approx(0.42, abs=2e-3)


def test_particle_count_formula():
    d, por = 1.8e-3, 0.44
    x, r = packed(d, por, 0)
    assert len(r) == round((1 - por) * SPECIMEN.volume / (math.pi / 6 * d**3))
    assert np.all(r == 0.9e-3) and x.shape == (len(r), 3) and x.dtype == np.float64


def test_tighter_and_looser_overlap_targets_are_met():
    for tol in (1e-9, 1e-5):
        x, r = generate_packing(SPECIMEN, 1.8e-3, 0.46, 4, max_overlap=tol)
        assert max_pair_overlap(x, r) < tol
        assert SPECIMEN.protrusion(x, r).max() < tol


# ---- reproducibility -------------------------------------------------------------------------


def test_same_seed_is_bit_identical_and_other_seed_differs():
    x1, r1 = generate_packing(SPECIMEN, 1.8e-3, 0.44, 0)
    x2, r2 = generate_packing(SPECIMEN, 1.8e-3, 0.44, 0)
    assert np.array_equal(x1, x2) and np.array_equal(r1, r2)
    assert x1.tobytes() == x2.tobytes()
    x3, _ = packed(1.8e-3, 0.44, 1)
    assert not np.allclose(x1, x3)


# ---- shapes, size spread -----------------------------------------------------------------------


def test_box_packing():
    box = Box(lx=6e-3, ly=5e-3, lz=8e-3)
    assert box.volume == pytest.approx(240e-9)
    x, r = generate_packing(box, 1.0e-3, 0.45, 3)
    assert len(r) == round(0.55 * box.volume / (math.pi / 6 * 1e-9))
    assert box.protrusion(x, r).max() < TOL and box.contains(x, r, tol=TOL).all()
    assert max_pair_overlap(x, r) < TOL
    lo, hi = (x - r[:, None]).min(axis=0), (x + r[:, None]).max(axis=0)
    assert np.all(lo > -TOL) and np.all(hi < np.array([6e-3, 5e-3, 8e-3]) + TOL)


def test_sphere_container():
    sph = Sphere(diameter=8e-3)
    x, r = generate_packing(sph, 1.0e-3, 0.5, 0)
    assert np.linalg.norm(x, axis=1).max() + r.max() < 4e-3 + TOL
    assert max_pair_overlap(x, r) < TOL


def test_size_spread():
    d, s = 1.0e-3, 0.2
    box = Box(6e-3, 6e-3, 6e-3)
    x, r = generate_packing(box, d, 0.5, 5, size_spread=s)
    assert r.min() >= 0.5 * d * (1 - s) and r.max() <= 0.5 * d * (1 + s)
    assert r.std() > 0.05 * 0.5 * d
    assert len(r) == round(0.5 * box.volume / (math.pi / 6 * d**3 * (1 + s**2)))
    assert max_pair_overlap(x, r) < TOL and box.protrusion(x, r).max() < TOL


def test_container_helpers():
    c = Cylinder(2.0, 3.0)
    assert c.volume == pytest.approx(math.pi * 3.0)
    x = np.array([[0.0, 0.0, 1.5], [0.95, 0.0, 1.5], [0.0, 0.0, 0.05]])
    r = np.array([0.1, 0.1, 0.1])
    assert c.contains(x, r).tolist() == [True, False, False]
    np.testing.assert_allclose(c.protrusion(x, r), [-0.9, 0.05, 0.05])
    assert Box(1, 2, 3).volume == 6 and Sphere(2.0).volume == pytest.approx(4 / 3 * math.pi)


# ---- failure modes -----------------------------------------------------------------------------


def test_too_low_porosity_raises_runtime_error():
    with pytest.raises(RuntimeError, match="porosity 0.3 is probably too low"):
        generate_packing(Cylinder(5e-3, 5e-3), 1.0e-3, 0.3, 0, max_iterations=20_000)


@pytest.mark.parametrize(
    "kwargs, name",
    [
        (dict(porosity=0.0), "porosity"),
        (dict(porosity=1.0), "porosity"),
        (dict(porosity=-0.2), "porosity"),
        (dict(porosity="dense"), "porosity"),
        (dict(particle_diameter=-1e-3), "particle_diameter"),
        (dict(particle_diameter=0.0), "particle_diameter"),
        (dict(particle_diameter=20e-3), "particle_diameter"),
        (dict(max_overlap=0.0), "max_overlap"),
        (dict(size_spread=-0.1), "size_spread"),
        (dict(size_spread=1.0), "size_spread"),
        (dict(max_iterations=0), "max_iterations"),
        (dict(max_iterations=1.5), "max_iterations"),
        (dict(seed=-1), "seed"),
        (dict(seed=1.5), "seed"),
        (dict(volume="cylinder"), "volume"),
    ],
)
def test_bad_arguments_raise_value_error_naming_argument(kwargs, name):
    args = dict(volume=SPECIMEN, particle_diameter=1.8e-3, porosity=0.44, seed=0)
    args.update(kwargs)
    with pytest.raises(ValueError, match=rf"^{name}:"):
        generate_packing(**args)


@pytest.mark.parametrize(
    "make, name",
    [
        (lambda: Cylinder(-1.0, 1.0), "diameter"),
        (lambda: Cylinder(1.0, 0.0), "height"),
        (lambda: Box(1.0, float("inf"), 1.0), "ly"),
        (lambda: Sphere(-2.0), "diameter"),
    ],
)
def test_bad_container_raises_value_error(make, name):
    with pytest.raises(ValueError, match=rf"^{name}:"):
        make()
