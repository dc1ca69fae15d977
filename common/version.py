"""The installed icebond's version, for provenance (experiments, cards, stage hashes)."""

from __future__ import annotations


def icebond_version() -> str:
    """The version of the installed distribution; "unknown" when icebond runs from a source tree that was
    not installed (then nothing can say which code ran)."""
    try:
        from importlib.metadata import PackageNotFoundError, version
    except ImportError:  # pragma: no cover - Python < 3.8
        return "unknown"
    try:
        return version("icebond")
    except PackageNotFoundError:
        return "unknown"
