"""The creep bond's table power (micro/laws/fixed_power.py) against libm's pow (numpy.power)."""

import numpy as np
import pytest
from numba import njit
from random_bonds import random_bonds  # tests/random_bonds.py

from icebond.micro.laws.creep_bond import N_PARAMS, CreepBondParams, creep_bond_forces
from icebond.micro.laws.fixed_power import fixed_power, libm_table, power_table


@njit(cache=True)
def _powers(s, tab):
    out = np.empty_like(s)
    for k in range(s.shape[0]):
        out[k] = fixed_power(s[k], tab)
    return out


def _ulps(got, want):
    return np.abs(got - want) / np.spacing(np.abs(want))


@pytest.mark.parametrize("c", [-4.0, -0.9, -0.5, 0.0, 0.1, 0.5, 1.0 / 0.9, 2.0, 3.7, 10.0])
def test_within_four_ulp_of_libm_over_the_whole_normal_range(c):
    """Random arguments over every binade the table covers (2^-1022 to 2^1023): within 4 ulp of libm
    (measured: at most 3, mean 0.3-0.6). An exponent table built as 2^(e c), where e c rounds before
    the power, is 90 ulp off at e = 500, c = -0.9; a mantissa index off by one, 1e11 ulp."""
    rng = np.random.default_rng(3)
    s = np.ldexp(rng.uniform(1.0, 2.0, 200_000), rng.integers(-1022, 1024, 200_000))
    with np.errstate(over="ignore", under="ignore"):
        want = np.power(s, c)
    finite = np.isfinite(want) & (np.abs(want) >= np.finfo(float).tiny)
    assert finite.mean() > 0.05
    tab = power_table(c)
    assert tab[1] == 1.0  # the table itself is used for these exponents, not libm behind it
    got = _powers(s, tab)
    assert _ulps(got[finite], want[finite]).max() <= 4.0
    # where the result over- or underflows, libm decides: the same bits
    np.testing.assert_array_equal(got[~finite], want[~finite])


def test_arguments_off_the_table_take_libm_bit_for_bit():
    """Zero, subnormals, negatives, inf and NaN go to libm's pow; the results are its own."""
    s = np.array([0.0, -0.0, 5e-324, 2.0e-310, -1.0, -3.5, np.inf, -np.inf, np.nan])
    for c in (-0.9, 0.1, 2.0):
        with np.errstate(all="ignore"):
            want = np.power(s, c)
        np.testing.assert_array_equal(_powers(s, power_table(c)), want)


@pytest.mark.parametrize("c", [-5.0, 11.0, 40.0, np.nan, np.inf])
def test_an_exponent_the_series_does_not_cover_defers_to_libm(c):
    """Beyond the exponents where the series' first omitted term stays below 2e-17 (or no exponent at
    all), the table says so and every power is libm's, bit for bit."""
    tab = power_table(c)
    assert tab[1] == 0.0
    s = np.ldexp(np.random.default_rng(5).uniform(1.0, 2.0, 1000), np.arange(-500, 500))
    with np.errstate(all="ignore"):
        want = np.power(s, c)
    np.testing.assert_array_equal(_powers(s, tab), want)
    np.testing.assert_array_equal(_powers(s, libm_table(c)), want)  # the two-entry table creep_relax takes


def test_the_creep_kernel_refuses_a_parameter_vector_without_its_tables():
    xs, b, _, v, w = random_bonds(0)
    params = CreepBondParams(1e9, 0.3, creep_A=0.1, creep_m=0.1).packed()
    f, t = np.zeros_like(xs), np.zeros_like(xs)
    args = (b.pairs, b.L0, b.area, b.inertia, b.radius, b.eps_cr, b.sigma_n, b.ut, b.mt, b.mb, b.n_prev, b.broken)
    with pytest.raises(ValueError, match="CreepBondParams.packed"):
        creep_bond_forces(xs, v, w, f, t, *args, params[:N_PARAMS].copy(), 1e-7)
