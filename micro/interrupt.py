"""Ctrl-C (SIGINT) and SIGTERM that land only where the state is consistent.

The time loop advances the state arrays in place inside numba; Python's default handler raises
KeyboardInterrupt at whatever bytecode runs next, which may sit between the kernel's return and the
bookkeeping of the same steps (the step counter, the force sums, half of a curve sample). A checkpoint
taken then is ahead of its own counter, and a restart repeats steps. While `deferred_interrupts()` is
active the signal is only recorded; the loop asks `pending()` at points where the state is whole and
raises `Interrupted` there. A signal still pending when the block ends is raised then, so Ctrl-C is
never lost.
"""

from __future__ import annotations

import signal
import threading
from contextlib import contextmanager

SIGNALS = (signal.SIGINT, signal.SIGTERM)


class Interrupted(KeyboardInterrupt):
    """Raised at a consistent point of the run after SIGINT/SIGTERM."""


class _Recorder:
    def __init__(self):
        self.signum = None

    def __call__(self, signum, frame):
        self.signum = signum


_active: _Recorder | None = None


@contextmanager
def deferred_interrupts():
    """Record SIGINT/SIGTERM instead of raising (main thread only; nested blocks share one record)."""
    global _active
    if _active is not None or threading.current_thread() is not threading.main_thread():
        yield
        return
    rec = _Recorder()
    old = {s: signal.signal(s, rec) for s in SIGNALS}
    _active = rec
    try:
        yield
    finally:
        _active = None
        for s, h in old.items():
            signal.signal(s, h)
    # the block ended normally with a signal nobody took up: deliver it now
    if rec.signum is not None:
        raise Interrupted(f"signal {signal.Signals(rec.signum).name}")


def pending() -> bool:
    """A signal arrived while interrupts are deferred."""
    return _active is not None and _active.signum is not None


def raise_if_pending() -> None:
    """At a consistent point: turn a recorded signal into `Interrupted` (and forget it)."""
    if pending():
        signum, _active.signum = _active.signum, None
        raise Interrupted(f"signal {signal.Signals(signum).name}")
