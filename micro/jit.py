"""The one numba configuration every DEM kernel is compiled with; every jitted function of micro goes
through `kernel` (or, for a law's kernel behind a generic name, `LAW_OPTIONS`: laws/interface.py).

error_model="numpy": a float division by zero gives inf/nan instead of raising, which removes a branch
from every division in the hot loops (the loop checks for NaN/inf itself and stops with a message).
No fastmath: results must not depend on how the compiler reorders sums, so that 1 and K ranks agree
to the last bit and NaN checks stay valid.
"""

from numba import njit

LAW_OPTIONS = {"error_model": "numpy"}
kernel = njit(cache=True, **LAW_OPTIONS)
# for a small function that takes an array (a table): numba inlines it into its caller, where a call
# would count references to the array on every call (atomic increments in the hot loop)
inlined = njit(cache=True, inline="always", **LAW_OPTIONS)
