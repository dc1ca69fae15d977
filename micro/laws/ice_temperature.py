"""Temperature in the ice bond: the Arrhenius factor of the creep coefficient and an optional strength law.

The reference paper runs at -10 C and leaves temperature out. Ice, though, creeps one to two orders of
magnitude faster at 0 C than at -25 C. The bond's Norton coefficient `creep_A` is the value at the
reference temperature T_ref (default 263.15 K, the paper's -10 C); at temperature T

    A(T) = A exp(-Q/R (1/T - 1/T_ref)).

Ice has two regimes: above about -10 C grain-boundary processes (premelting) raise the apparent
activation energy. We use the values of Cuffey & Paterson, *The Physics of Glaciers*, 4th ed. (2010),
Sec. 3.4.6, Eq. 3.36 and Table 3.4: Q = 60 kJ/mol below T* = 263.15 K and Q = 115 kJ/mol above it
(their T* = 263 K; we put the switch at -10.00 C exactly so that the paper's temperature is the joint).
The factor is continuous at the switch: ln A is piecewise linear in 1/T with slopes -Q_cold/R and
-Q_warm/R. One number for `activation_energy` gives a single regime.

Bond strengths (optional, off by default): ice's strength rises as it gets colder, roughly linearly over
the range of frozen-ground design (Tsytovich's linear law for frozen soils, sigma = a + b |theta|;
Petrovic 2003 for ice). We use

    s(T) = s(T_ref) (1 + c (T_ref - T))      for normal_strength, shear_strength and yield_strength,

with `strength_temperature_coefficient` c in 1/K (0: strengths independent of T). At T = T_ref both
factors are exactly 1, so results are bit for bit those of a run without temperature.
"""

from __future__ import annotations

import math

from icebond.common.constants import GAS_CONSTANT  # J/(mol K)

# the defaults (reference 263.15 K, [6.0e4, 1.15e5] J/mol switching at 263.15 K, strength law off) are
# the case's: laws/creep_bond.py CreepBondMaterial


def activation_energies(value) -> tuple[float, float]:
    """(Q_cold, Q_warm) from a case's `activation_energy`: one number (one regime) or a pair."""
    if isinstance(value, (int, float)):
        return float(value), float(value)
    return float(value[0]), float(value[1])


def _log_a(temperature: float, q_cold: float, q_warm: float, switch: float) -> float:
    """ln A(T) - ln A(switch): piecewise linear in 1/T, continuous at the switch."""
    q = q_cold if temperature <= switch else q_warm
    return -q / GAS_CONSTANT * (1.0 / temperature - 1.0 / switch)


def creep_factor(temperature: float, reference: float, activation_energy, switch: float) -> float:
    """A(T) / A(T_ref) for the bond's Norton coefficient (exactly 1.0 at T = T_ref)."""
    if temperature == reference:
        return 1.0
    q_cold, q_warm = activation_energies(activation_energy)
    return math.exp(_log_a(temperature, q_cold, q_warm, switch) - _log_a(reference, q_cold, q_warm, switch))


def strength_factor(temperature: float, reference: float, coefficient: float) -> float:
    """s(T) / s(T_ref) of the linear strength law (exactly 1.0 at T = T_ref or for coefficient 0)."""
    if temperature == reference or coefficient == 0.0:
        return 1.0
    return 1.0 + coefficient * (reference - temperature)
