"""Coupling: micro virtual experiments -> homogenised viscoelastic law -> material card."""
# micro chooses numba's cache folder (keyed by the kernel sources, outside the checkout); coupling's
# kernels share it
import icebond.micro  # noqa: F401
