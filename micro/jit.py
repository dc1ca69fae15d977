"""The one numba configuration every DEM kernel is compiled with; every jitted function of micro goes
through `kernel` (or, for a law's kernel behind a generic name, `LAW_OPTIONS`: laws/interface.py).

error_model="numpy": a float division by zero gives inf/nan instead of raising, which removes a branch
from every division in the hot loops (the loop checks for NaN/inf itself and stops with a message).
No fastmath: results must not depend on how the compiler reorders sums, so that 1 and K ranks agree
to the last bit and NaN checks stay valid.
"""
from icebond.common.numba_cache import ensure_cache_dir

ensure_cache_dir(__file__)

from numba import njit  # noqa: E402  (after the cache folder is set up)

LAW_OPTIONS = {"error_model": "numpy"}
kernel = njit(cache=True, **LAW_OPTIONS)
