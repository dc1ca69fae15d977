"""icebond.common: the bottom layer that micro, macro and coupling may all import.

It imports nothing of icebond: typed TOML reading with one error type (:mod:`.schema`) and the guard
that keeps a command from overwriting its inputs or files it did not write (:mod:`.outputs`).
"""
