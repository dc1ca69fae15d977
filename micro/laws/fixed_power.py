"""s**c for a fixed exponent c, from tables built once per exponent: the creep bond's pow.

Why: a creep bond evaluates |sigma|^(m-1) for its normal and its tangential stress every step, on
the chain of dependent operations that bounds the bond's cost, and libm's pow is long on a chain
(benchmarks/README.md, "What the creep bond's time is"). With c fixed, s = 2^e (1 + f) splits into

    s^c = T_e[e] * T_m[j] * (1 + r)^c,   r = (1 + f - z_j) / z_j,  z_j = 1 + (j + 1/2) / 2^BITS,

where j is the top BITS bits of the mantissa f, T_e[e] = (2^e)^c and T_m[j] = z_j^c come from libm
(once, when the table is built), and (1 + r)^c, |r| < 2^-(BITS+1), is its binomial series to
r^DEGREE, used where its first omitted term stays below SERIES_ERROR (-4 <= c <= 10 at least). The result is within a few ulp of
libm's pow (tests/micro/test_fixed_power.py): far inside what the creep step needs, whose relative
creep x only scales a correction of at most 1e-3 of the stress in the split, and whose loaded step
is accurate to 1e-8. Zero, subnormal, negative, inf and NaN arguments, results near over- or
underflow, and exponents outside that range go to libm.

The table is one float array (it travels inside the bond law's packed parameters):
[c, usable, T_e (2048, by the biased exponent), z (2^BITS), 1/z (2^BITS), T_m (2^BITS), binomial
coefficients (DEGREE + 1)].
"""

from __future__ import annotations

import numpy as np

from ..jit import inlined, kernel

BITS = 8
DEGREE = 6  # fixed_power's sum is written out to this degree
SERIES_ERROR = 2e-17  # the series' first omitted term, |binom(c, DEGREE + 1)| |r|^(DEGREE + 1), at most
_NM = 1 << BITS
_O_E = 2
_O_Z = _O_E + 2048
_O_IZ = _O_Z + _NM
_O_M = _O_IZ + _NM
_O_C = _O_M + _NM
TABLE_SIZE = _O_C + DEGREE + 1
_MANTISSA = (1 << 52) - 1
_ONE = 1023 << 52


def power_table(c: float) -> np.ndarray:
    """The table of s**c (module docstring); a c the series does not cover gives one that defers to libm."""
    tab = np.zeros(TABLE_SIZE)
    tab[0] = c
    coef = np.ones(DEGREE + 2)
    for k in range(1, DEGREE + 2):
        coef[k] = coef[k - 1] * (c - k + 1) / k
    if not (np.isfinite(c) and abs(coef[-1]) * 2.0 ** (-(BITS + 1) * (DEGREE + 1)) < SERIES_ERROR):
        return tab
    tab[1] = 1.0
    with np.errstate(over="ignore", under="ignore"):
        # (2^e)^c, not 2^(e c): the product e c would round before the power
        te = np.power(np.ldexp(1.0, np.arange(2048) - 1023), c)
        # near over- and underflow the product may leave the normal range where s**c does not: libm
        span = np.power(np.array([1.0, 2.0]), c)
        tiny, huge = np.finfo(float).tiny, np.finfo(float).max
        te[~((te * span.min() > 4.0 * tiny) & (te * span.max() < 0.25 * huge))] = np.nan
        tab[_O_E:_O_Z] = te
        z = 1.0 + (np.arange(_NM) + 0.5) / _NM
        tab[_O_Z:_O_IZ] = z
        tab[_O_IZ:_O_M] = 1.0 / z
        tab[_O_M:_O_C] = np.power(z, c)
    tab[_O_C:] = coef[:-1]
    return tab


@kernel
def libm_table(c):
    """The shortest table fixed_power takes: [c, 0], whose zero usable flag sends every power to libm."""
    tab = np.zeros(2)
    tab[0] = c
    return tab


@inlined
def fixed_power(s, tab):
    """s**tab's exponent (tab from power_table); libm's pow where the table does not apply."""
    b = np.float64(s).view(np.int64)
    e = b >> 52  # the biased exponent; the sign bit makes a negative s's e negative
    if tab[1] == 0.0 or e <= 0 or e >= 2047:  # zero, subnormal, inf, NaN, negative; or no table
        return s ** tab[0]
    j = (b >> (52 - BITS)) & (_NM - 1)
    mant = np.int64((b & _MANTISSA) | _ONE).view(np.float64)
    r = (mant - tab[_O_Z + j]) * tab[_O_IZ + j]
    k = _O_C
    # Estrin's scheme, not Horner's: half the chain of dependent operations, the small terms summed first
    r2 = r * r
    hi = (tab[k + 4] + r * tab[k + 5] + r2 * tab[k + 6]) * (r2 * r2)
    ser = 1.0 + (r * tab[k + 1] + (r2 * (tab[k + 2] + r * tab[k + 3]) + hi))
    te = tab[_O_E + e]
    if te != te:
        return s ** tab[0]
    return te * (tab[_O_M + j] * ser)
