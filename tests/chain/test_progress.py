"""micro/progress.py: the ETA leaves out the first update (numba's compile), and a log gets lines."""

from __future__ import annotations

import io

import pytest

from icebond.micro import progress
from icebond.micro.progress import Progress


class Clock:
    def __init__(self):
        self.t = 1000.0

    def __call__(self):
        return self.t


def test_eta_counts_from_the_first_update_not_from_the_start(monkeypatch):
    clock = Clock()
    monkeypatch.setattr(progress.time, "monotonic", clock)
    p = Progress(100.0, "%", stream=io.StringIO(), tty=False)
    clock.t += 150.0  # 150 s of compile before the first chunk returns
    p.update(1.0)
    clock.t += 10.0
    p.update(11.0)  # 10 % in 10 s after the compile: 89 % left -> 89 s
    assert p.eta(11.0, clock.t) == pytest.approx(89.0)


def test_a_log_gets_one_line_a_minute_and_one_at_the_end(monkeypatch):
    clock = Clock()
    monkeypatch.setattr(progress.time, "monotonic", clock)
    out = io.StringIO()
    p = Progress(1600, "step", label="run", stream=out, tty=False)
    for k in range(1, 1601):
        clock.t += 0.125  # 8 steps a second (exact in binary), 200 s in all
        p.update(k)
    p.close()
    lines = out.getvalue().splitlines()
    assert len(lines) == 4  # at 60, 120, 180 s after the first update, and the end
    # 60 s after the first update (step 1): step 481; 1119 steps left at 8 a second: 139.9 s
    assert lines[0] == "run: 30.1 % (481/1600 step, 01:00 elapsed, about 02:20 left)"
    assert lines[-1] == "run: 100.0 % (1600/1600 step, 03:20 elapsed)"


def test_a_terminal_gets_a_tqdm_bar_started_at_the_first_update():
    out = io.StringIO()
    p = Progress(100.0, "%", stream=out, tty=True)
    p.update(5.0)
    assert p.bar is not None and p.bar.n == 5.0 and p.bar.initial == 5.0
    p.update(40.0)
    assert p.bar.n == 40.0
    p.close()
