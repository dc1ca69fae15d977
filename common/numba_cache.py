"""Where numba keeps its compiled kernels, set up before any kernel of icebond is compiled.

numba caches a kernel beside its source file (``__pycache__``) or, where that folder cannot be written
(an install in a read-only location), in the user's cache folder. With neither writable (``HOME`` unset
or read-only) it stops with "cannot cache function". :func:`ensure_cache_dir` then points
``NUMBA_CACHE_DIR`` at a writable folder (``$XDG_CACHE_HOME/icebond/numba``, else the system's temporary
folder) and says so once; a ``NUMBA_CACHE_DIR`` the user set is left alone.
"""
from __future__ import annotations

import os
import sys
import tempfile
from pathlib import Path

_done = False


def _writable(folder: Path) -> bool:
    try:
        folder.mkdir(parents=True, exist_ok=True)
        probe = tempfile.NamedTemporaryFile(dir=folder, prefix=".icebond-probe-", delete=True)
        probe.close()
        return True
    except OSError:
        return False


def ensure_cache_dir(source: str | Path) -> str | None:
    """Make numba's cache writable for kernels defined in `source` (a module file); returns the folder
    set as NUMBA_CACHE_DIR, or None where numba's own choice works."""
    global _done
    if _done or os.environ.get("NUMBA_CACHE_DIR"):
        return None
    _done = True
    if _writable(Path(source).resolve().parent / "__pycache__"):
        return None
    home = os.environ.get("HOME")
    user = Path(os.environ.get("XDG_CACHE_HOME") or (Path(home) / ".cache" if home else Path("/nonexistent")))
    if _writable(user / "numba"):   # numba's own fallback works
        return None
    for folder in (user / "icebond" / "numba", Path(tempfile.gettempdir()) / f"icebond-numba-{os.getuid()}"):
        if _writable(folder):
            os.environ["NUMBA_CACHE_DIR"] = str(folder)
            if "numba" in sys.modules:
                from numba.core import config

                config.reload_config()
            print(f"icebond: note: the kernels' folder and the user cache are not writable; numba's cache is "
                  f"{folder} (set NUMBA_CACHE_DIR to choose another)", file=sys.stderr)
            return str(folder)
    print("icebond: note: no writable folder for numba's cache (the kernels' folder, the user cache and the "
          "temporary folder are all read-only): set NUMBA_CACHE_DIR to a writable folder", file=sys.stderr)
    return None
