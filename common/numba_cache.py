"""Where numba keeps its compiled kernels, set up before any kernel of icebond is compiled.

numba re-validates a cached function against its own source file only, so a kernel that calls an
edited kernel of another module would silently keep the old machine code. :func:`configure` points
``NUMBA_CACHE_DIR`` at a folder keyed by the content of the *kernel* modules of micro and macro together
(the files that define or compile kernels): editing one of them recompiles every kernel, editing anything
else (a report, the command line) recompiles nothing. One key for both packages, whichever a process
imports first: with a key per package, a process that imported macro before micro looked for micro's
kernels in macro's folder and compiled them again. The folder is ``$XDG_CACHE_HOME/icebond/numba/<key>``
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
KERNEL_PACKAGES = ("micro", "macro")  # the packages whose kernels share one cache key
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


def kernel_packages() -> tuple[Path, ...]:
    """The folders of icebond's packages with kernels (micro, macro): the siblings of this package's folder,
    in an installed tree (icebond/common, icebond/micro) as in the checkout (common/, micro/)."""
    here = Path(__file__).resolve().parent.parent
    return tuple(here / name for name in KERNEL_PACKAGES)


def cache_key(*packages: Path) -> str:
    h = hashlib.sha256()
    for package in packages:
        for f in kernel_sources(package):
            h.update(f"{Path(package).name}/{f.relative_to(package).as_posix()}".encode())
            h.update(f.read_bytes())
    return h.hexdigest()[:16]


def configure(*packages: Path) -> str | None:
    """Set NUMBA_CACHE_DIR for the kernels of `packages` (default: :func:`kernel_packages`; module
    docstring); returns the folder, or None where the user set it or nothing is writable (numba then
    compiles without a cache of its own)."""
    if os.environ.get("NUMBA_CACHE_DIR"):
        return None
    key = cache_key(*(packages or kernel_packages()))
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


def kernel_stats(prefix: str) -> dict:
    """The numba kernels of the imported modules under `prefix` (e.g. "icebond.micro") that were used in
    this process: {"kernels": how many, "loaded": signatures read from the cache, "compiled": signatures
    compiled here, "signatures": every one used, as "module.function(argument types)", sorted}.
    Signatures of kernels compiled without the cache count as compiled."""
    from numba.core.dispatcher import Dispatcher

    seen, loaded, compiled, used = set(), 0, 0, set()
    for name, module in list(sys.modules.items()):
        if not (name == prefix or name.startswith(prefix + ".")) or module is None:
            continue
        for obj in list(vars(module).values()):
            if isinstance(obj, Dispatcher) and id(obj) not in seen and obj.signatures:
                seen.add(id(obj))
                hits = sum(obj.stats.cache_hits.values())
                loaded += hits
                compiled += max(0, len(obj.signatures) - hits)
                where = f"{obj.py_func.__module__}.{obj.py_func.__qualname__}"
                used.update(f"{where}({', '.join(map(str, sig))})" for sig in obj.signatures)
    return {"kernels": len(seen), "loaded": loaded, "compiled": compiled, "signatures": sorted(used)}
