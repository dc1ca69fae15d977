"""Where numba keeps its compiled kernels, set up before any kernel of icebond is compiled.

numba re-validates a cached function against its own source file only, so a kernel that calls an
edited kernel of another module would silently keep the old machine code. :func:`configure` points
``NUMBA_CACHE_DIR`` at a folder keyed by the content of the package's *kernel* modules (the files that
define or compile kernels): editing one of them recompiles every kernel, editing anything else (a
report, the command line) recompiles nothing. The folder is ``$XDG_CACHE_HOME/icebond/numba/<key>``
(``~/.cache`` without XDG_CACHE_HOME); where that cannot be written (``HOME`` unset or read-only) the
system's temporary folder, said once. A ``NUMBA_CACHE_DIR`` the user set is left alone.
"""

from __future__ import annotations

import hashlib
import os
import sys
import tempfile
from pathlib import Path

# text that marks a module whose functions numba compiles (micro.jit's decorator, numba's own, overloads)
KERNEL_MARKERS = ("@kernel", "@njit", "@overload", "from numba import", "from .jit import", "from ..jit import")


def _writable(folder: Path) -> bool:
    try:
        folder.mkdir(parents=True, exist_ok=True)
        probe = tempfile.NamedTemporaryFile(dir=folder, prefix=".icebond-probe-", delete=True)
        probe.close()
        return True
    except OSError:
        return False


def kernel_sources(package: Path) -> list[Path]:
    """The package's modules (and its sub-packages') that define or compile numba kernels."""
    files = sorted(p for p in Path(package).rglob("*.py") if "__pycache__" not in p.parts)
    return [p for p in files if any(m in p.read_text(encoding="utf-8") for m in KERNEL_MARKERS)]


def cache_key(package: Path) -> str:
    h = hashlib.sha256()
    for f in kernel_sources(package):
        h.update(f.relative_to(package).as_posix().encode())
        h.update(f.read_bytes())
    return h.hexdigest()[:16]


def configure(package: Path) -> str | None:
    """Set NUMBA_CACHE_DIR for the kernels of `package` (module docstring); returns the folder, or None
    where the user set it or nothing is writable (numba then compiles without a cache of its own)."""
    if os.environ.get("NUMBA_CACHE_DIR"):
        return None
    key = cache_key(package)
    home = os.environ.get("HOME")
    user = Path(os.environ.get("XDG_CACHE_HOME") or (Path(home) / ".cache" if home else Path("/nonexistent")))
    temp = Path(tempfile.gettempdir()) / f"icebond-numba-{os.getuid()}"
    for base in (user / "icebond" / "numba", temp):
        folder = base / key
        if _writable(folder):
            os.environ["NUMBA_CACHE_DIR"] = str(folder)
            if "numba" in sys.modules:  # imported before us: its config has been read already
                from numba.core import config

                config.reload_config()
            if base == temp:
                print(
                    f"icebond: note: the user cache folder {user} is not writable; numba's cache is {folder} "
                    "(set NUMBA_CACHE_DIR to choose another)",
                    file=sys.stderr,
                )
            return str(folder)
    print(
        "icebond: note: no writable folder for numba's cache (the user cache and the temporary folder are "
        "read-only): set NUMBA_CACHE_DIR to a writable folder",
        file=sys.stderr,
    )
    return None
