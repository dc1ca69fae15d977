"""Progress of a long run: a tqdm bar on a terminal, a plain line now and then in a log.

Two things the bare tqdm bar got wrong: its first ETA counted numba's compile (or cache load) in the
rate (2 h 40 min shown for a 27 s run), and redirected to a file it wrote an update every half second.
So the bar starts counting at the first update (tqdm's `initial`: the rate leaves out what was done
before), and when stderr is not a terminal a line is printed at most every LINE_SECONDS, with the
same ETA, plus one at the end.
"""

from __future__ import annotations

import sys
import time

LINE_SECONDS = 60.0


def _clock(seconds: float) -> str:
    s = int(round(seconds))
    return f"{s // 3600}:{s // 60 % 60:02d}:{s % 60:02d}" if s >= 3600 else f"{s // 60:02d}:{s % 60:02d}"


class Progress:
    """`update(done)` with the absolute amount done (steps, or per cent of the simulated time)."""

    def __init__(self, total: float, unit: str, label: str = "run", stream=None, tty: bool | None = None):
        self.total = float(total)
        self.unit = unit
        self.label = label
        self.stream = stream if stream is not None else sys.stderr
        self.tty = self.stream.isatty() if tty is None else tty
        self.bar = None
        self.t0 = None  # when the first update came (the compile is before it)
        self.n0 = 0.0  # what was done by then
        self.n = 0.0
        self.last_line = 0.0

    def update(self, done: float) -> None:
        done = min(float(done), self.total)
        now = time.monotonic()
        if self.t0 is None:
            self.t0, self.n0, self.last_line = now, done, now
            if self.tty:
                from tqdm import tqdm

                fmt = "{l_bar}{bar}| {n:.1f}/100 % [{elapsed}<{remaining}]" if self.unit == "%" else None
                self.bar = tqdm(
                    total=self.total,
                    initial=done,
                    unit=self.unit,
                    dynamic_ncols=True,
                    mininterval=0.5,
                    file=self.stream,
                    bar_format=fmt,
                )
        elif self.bar is not None:
            self.bar.update(done - self.n)
        elif now - self.last_line >= LINE_SECONDS:
            self.last_line = now
            self.stream.write(self.line(done, now) + "\n")
            self.stream.flush()
        self.n = done

    def eta(self, done: float, now: float) -> float | None:
        """Seconds left at the rate since the first update (None before there is a rate)."""
        if self.t0 is None or done <= self.n0 or now <= self.t0:
            return None
        return (self.total - done) * (now - self.t0) / (done - self.n0)

    def line(self, done: float, now: float) -> str:
        pct = 100.0 * done / self.total if self.total > 0 else 100.0
        eta = self.eta(done, now)
        left = f", about {_clock(eta)} left" if eta is not None and done < self.total else ""
        amount = f"{done:.0f}/{self.total:.0f} {self.unit}, " if self.unit != "%" else ""
        return f"{self.label}: {pct:.1f} % ({amount}{_clock(now - (self.t0 or now))} elapsed{left})"

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()
        elif self.t0 is not None:
            self.stream.write(self.line(self.n, time.monotonic()) + "\n")
            self.stream.flush()
