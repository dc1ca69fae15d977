"""Physical constants, one definition each."""

GAS_CONSTANT = 8.314462618   # J/(mol K): CODATA 2018, exact since the 2019 SI (R = N_A k_B)
