"""The hand-written material card the macro tests share: a Norton solid (TOML text)."""

NORTON_CARD = """law = "norton"
[elastic]
youngs_modulus = 3.0e8
poisson = 0.3
[norton]
A = 1.0e-26
n = 3.0
"""
