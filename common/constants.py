"""Physical constants, one definition each."""

GAS_CONSTANT = 8.314462618  # J/(mol K): CODATA 2018, exact since the 2019 SI (R = N_A k_B)
MELTING_POINT = 273.15  # K: ice melts above it (0 C); bonds and frozen walls exist below
