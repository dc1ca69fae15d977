"""Ctrl-C (SIGINT) and SIGTERM sent to a real `icebond micro run` process, then `--restart`.

The time loop advances the state in place inside numba; a KeyboardInterrupt raised by Python's
default handler right after the kernel returned (before the step counter and the wall-force sums
caught up) left a checkpoint ahead of its own counter, and the restarted curve differed.
micro/interrupt.py defers the signals to consistent points of the loop. The tests in
test_compression.py raise KeyboardInterrupt from inside an operation, i.e. always at a consistent
point, so they cannot see that bug: here a real signal lands wherever the process happens to be
(almost always inside a numba call, which is where the old handler did the damage), and the
restarted run must reproduce the uninterrupted one bit for bit.
"""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from icebond.micro.interrupt import SIGNALS, Interrupted, deferred_interrupts, pending, raise_if_pending

ROOT = Path(__file__).resolve().parents[2]

# `icebond = "icebond.coupling.cli:main"` in pyproject.toml; coupling/cli.py ends in sys.exit(main())
CLI = [sys.executable, "-m", "icebond.coupling.cli", "micro", "run"]

# micro/cli.py: KeyboardInterrupt (interrupt.Interrupted is one, for SIGINT and SIGTERM alike) -> 130
EXIT_INTERRUPTED = 130

# sand at a quarter of the paper's size, high rate: 148 particles, ~24k steps to 1 % strain, about
# 3.5-4 s of stepping on one core of the test machine (fixed and adaptive step alike)
END_STRAIN = 0.01
FRAMES = 10  # VTK frames over the run: frame 0 at step 0, frame k at k/FRAMES of the steps

# summary.json keys that may differ between an uninterrupted and an interrupted+restarted run:
# wall_seconds (wall-clock time of the last process) and neighbour_rebuilds (the neighbour-list
# builds of the last process: a restart builds the list afresh from the checkpoint, and the count is
# not carried over), wall_seconds_this_segment and restarts (the interrupted run has one restart).
# decomposition is {} in a serial run, so it is compared like everything else.
SUMMARY_RUN_SPECIFIC = {"wall_seconds", "neighbour_rebuilds", "wall_seconds_this_segment", "restarts"}

CSV_FILES = ["curve.csv", "lateral.csv", "walls.csv", "timestep.csv"]
HANG_S = 120.0  # a run (or the wind-down after a signal) that takes longer than this hangs


# -- the unit: deferred_interrupts with a real signal ---------------------------------------------

def _wait_pending(timeout=2.0) -> bool:
    """The Python-level handler runs at the next bytecode check after the C handler: give it a moment."""
    t_end = time.monotonic() + timeout
    while not pending():
        if time.monotonic() > t_end:
            return False
        time.sleep(0.001)
    return True


def test_deferred_interrupts_records_a_real_signal_and_raises_only_when_asked():
    before = {s: signal.getsignal(s) for s in SIGNALS}
    assert issubclass(Interrupted, KeyboardInterrupt)
    assert not pending()
    with deferred_interrupts():
        assert all(signal.getsignal(s) is not before[s] for s in SIGNALS)
        os.kill(os.getpid(), signal.SIGINT)
        assert _wait_pending()       # recorded, nothing raised
        time.sleep(0.01)             # more bytecodes: still nothing raised
        assert pending()
        with deferred_interrupts():  # a nested block shares the record and installs nothing
            assert pending()
        assert pending()
        with pytest.raises(Interrupted, match="SIGINT"):
            raise_if_pending()
        assert not pending()         # taken up: the block ends without raising again
        raise_if_pending()
    assert {s: signal.getsignal(s) for s in SIGNALS} == before
    assert not pending()


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM])
def test_deferred_interrupts_raises_a_signal_left_pending_at_the_end_of_the_block(signum):
    before = {s: signal.getsignal(s) for s in SIGNALS}
    with pytest.raises(Interrupted, match=signal.Signals(signum).name):
        with deferred_interrupts():
            os.kill(os.getpid(), signum)
            assert _wait_pending()
            os.kill(os.getpid(), signum)  # twice: still one record, one Interrupted
            time.sleep(0.01)
    assert {s: signal.getsignal(s) for s in SIGNALS} == before
    assert not pending()


def test_handlers_are_restored_after_the_block_also_on_an_exception():
    before = {s: signal.getsignal(s) for s in SIGNALS}
    with pytest.raises(ValueError):
        with deferred_interrupts():
            os.kill(os.getpid(), signal.SIGINT)
            assert _wait_pending()
            raise ValueError("boom")  # goes on as it is; the recorded signal does not replace it
    assert {s: signal.getsignal(s) for s in SIGNALS} == before
    if before[signal.SIGINT] is signal.default_int_handler:
        # after the block a real Ctrl-C is Python's plain KeyboardInterrupt again
        with pytest.raises(KeyboardInterrupt) as exc:
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(1.0)
        assert type(exc.value) is KeyboardInterrupt


# -- a real `icebond micro run` process ---------------------------------------------------------

def _env() -> dict:
    env = dict(os.environ)
    # the tree this test file belongs to (the editable install points there too)
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT)] + [p for p in [env.get("PYTHONPATH")] if p])
    return env


def _start(case: Path, out: Path, restart: bool = False) -> subprocess.Popen:
    cmd = CLI + [str(case), "--out", str(out), "--no-progress"] + (["--restart"] if restart else [])
    return subprocess.Popen(cmd, cwd=out.parent, env=_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)


def _wait(proc: subprocess.Popen, what: str) -> tuple[int, str, str]:
    try:
        stdout, stderr = proc.communicate(timeout=HANG_S)
    except subprocess.TimeoutExpired:
        proc.kill()
        stdout, stderr = proc.communicate()
        pytest.fail(f"{what}: still running after {HANG_S:.0f} s (hang); stderr:\n{stderr[-3000:]}")
    return proc.returncode, stdout, stderr


def _wait_frame(proc: subprocess.Popen, out: Path, k: int, what: str) -> float:
    """monotonic time at which VTK frame k appeared (written atomically: there means complete).
    Frame 0 is written at step 0, right before the stepping starts."""
    path = out / "vtk" / f"particles_{k:05d}.vtp"
    t_end = time.monotonic() + HANG_S
    while not path.exists():
        if proc.poll() is not None:
            _, stderr = proc.communicate()
            pytest.fail(f"{what}: exited with {proc.returncode} before writing {path.name}:\n{stderr[-3000:]}")
        if time.monotonic() > t_end:
            proc.kill()
            pytest.fail(f"{what}: no {path.name} after {HANG_S:.0f} s")
        time.sleep(0.002)
    return time.monotonic()


def _summary(out: Path) -> dict:
    return json.loads((out / "summary.json").read_text())


def _write_case(path: Path, control: str) -> Path:
    from icebond.micro.case import case_to_toml
    from icebond.micro.presets import paper_case

    case = paper_case("sand", "high", scale=0.25, end_strain=END_STRAIN)
    case.loading.time_step_control = control
    case.output.checkpoints = 2
    case.output.vtk_frames = FRAMES
    case.output.curve_points = 200
    case.output.progress = False
    case.validate("interrupt test case")
    path.write_text(case_to_toml(case))
    return path


class Reference:
    def __init__(self, control: str, case: Path, out: Path, stepping_s: float, steps: int, sources: str):
        self.control, self.case, self.out, self.stepping_s, self.steps = control, case, out, stepping_s, steps
        self.sources = sources


def _sources_digest() -> str:
    """Digest of the solver's sources: a reference made from other code than the run compares nothing."""
    import hashlib

    h = hashlib.sha256()
    for path in sorted((ROOT / "micro").rglob("*.py")) + [ROOT / "coupling" / "cli.py"]:
        h.update(str(path.relative_to(ROOT)).encode() + b"\0" + path.read_bytes())
    return h.hexdigest()


@pytest.fixture(scope="module")
def references(tmp_path_factory):
    """control -> the uninterrupted run of the case (made on first use, once per module)."""
    made: dict[str, Reference] = {}

    def get(control: str) -> Reference:
        if control not in made:
            made[control] = _reference(control, tmp_path_factory.mktemp(f"interrupt_{control}"))
        return made[control]

    return get


def _reference(control: str, base: Path) -> Reference:
    """The uninterrupted run, and how long its stepping took (first frame to exit)."""
    from icebond.micro.case import CaseError

    try:
        case = _write_case(base / "case.toml", control)
    except (CaseError, AttributeError, TypeError) as exc:  # a tree without the adaptive step
        if control == "adaptive":
            pytest.skip(f"[loading] time_step_control = 'adaptive' not accepted by this tree: {exc}")
        raise
    out = base / "ref"
    sources = _sources_digest()
    proc = _start(case, out)
    t0 = _wait_frame(proc, out, 0, "reference run")
    rc, _, stderr = _wait(proc, "reference run")
    stepping = time.monotonic() - t0
    assert rc == 0, f"reference run failed ({rc}):\n{stderr[-3000:]}"
    s = _summary(out)
    assert s["completed"] is True and not (out / "checkpoint.npz").exists()
    assert s["time_step_control"] == control
    return Reference(control, case, out, stepping, s["steps"], sources)


def _frames(out: Path) -> list[str]:
    return sorted(p.name for p in (out / "vtk").glob("*.vtp"))


def _assert_same_vtk(ref: Path, out: Path) -> None:
    import pyvista as pv

    names = _frames(ref)
    assert names == _frames(out), "the restarted run wrote other VTK frames than the reference"
    assert len(names) == 3 * (FRAMES + 1), names  # particles, bonds, broken bonds
    for pvd in ("particles.pvd", "bonds.pvd", "broken_bonds.pvd"):
        assert (out / pvd).read_bytes() == (ref / pvd).read_bytes(), f"{pvd} differs"
    for name in names:
        a, b = pv.read(ref / "vtk" / name), pv.read(out / "vtk" / name)
        assert np.array_equal(a.points, b.points), f"vtk/{name}: points differ"
        for kind in ("point_data", "cell_data"):
            da, db = getattr(a, kind), getattr(b, kind)
            assert sorted(da.keys()) == sorted(db.keys()), f"vtk/{name}: {kind} arrays differ"
            for key in da.keys():
                x, y = np.asarray(da[key]), np.asarray(db[key])
                assert x.dtype == y.dtype and np.array_equal(x, y), (
                    f"vtk/{name}: {kind}[{key!r}] differs from the reference "
                    f"(first differing row {_first_diff(x, y)})")
        if name.startswith("bonds_"):
            assert np.array_equal(a.lines, b.lines), f"vtk/{name}: bond lines differ"


def _first_diff(x: np.ndarray, y: np.ndarray):
    if x.shape != y.shape:
        return f"shapes {x.shape} vs {y.shape}"
    rows = np.nonzero(np.any((x != y).reshape(len(x), -1), axis=1))[0]
    return int(rows[0]) if len(rows) else None


def _assert_same_csv(ref: Path, out: Path, name: str) -> None:
    if not (ref / name).exists():
        assert not (out / name).exists()
        return
    a = (ref / name).read_text().splitlines()
    b = (out / name).read_text().splitlines()
    if a == b:
        return
    for k, (ra, rb) in enumerate(zip(a, b)):
        if ra != rb:
            pytest.fail(f"{name}: line {k + 1} (data row {k}) differs from the uninterrupted run:\n"
                        f"  reference: {ra}\n  restarted: {rb}\n({len(a)} vs {len(b)} lines)")
    pytest.fail(f"{name}: {len(b)} lines, the uninterrupted run {len(a)}")


def _assert_same_summary(ref: Path, out: Path) -> None:
    a, b = _summary(ref), _summary(out)
    assert set(a) == set(b)
    diff = {k: (a[k], b[k]) for k in a if k not in SUMMARY_RUN_SPECIFIC and a[k] != b[k]}
    assert not diff, f"summary.json differs from the uninterrupted run: {diff}"


# name: (signals, seconds between them, fraction of the run's steps at which the first one is sent)
SCENARIOS = {
    "sigint-25%": ([signal.SIGINT], 0.0, 0.25),
    "sigint-45%": ([signal.SIGINT], 0.0, 0.45),
    "sigint-75%": ([signal.SIGINT], 0.0, 0.75),
    # both inside one numba call (each lasts up to CALL_SECONDS = 0.25 s): one record, one Interrupted
    "double-sigint-35%": ([signal.SIGINT, signal.SIGINT], 0.002, 0.35),
    # as a person presses it: the second one comes after the run has wound down and written its files
    "double-sigint-slow-55%": ([signal.SIGINT, signal.SIGINT], 0.25, 0.55),
    "sigterm-65%": ([signal.SIGTERM], 0.0, 0.65),
}
# the adaptive step: three moments too, one per kind of signal (the ~90 s budget of this file)
ADAPTIVE_SCENARIOS = ["sigint-25%", "double-sigint-35%", "sigterm-65%"]


def _send_at(proc: subprocess.Popen, out: Path, fraction: float, signals: list, gap: float, what: str) -> dict:
    """Send the signals when the run is `fraction` through its steps: the VTK frames (FRAMES over the
    run, frame k at k/FRAMES of the steps) tell how far it is and how fast it goes now, so a machine
    busier or idler than during the reference run still gets the signal well inside the run."""
    t0 = _wait_frame(proc, out, 0, what)
    k = max(1, int(fraction * FRAMES))
    tk = _wait_frame(proc, out, k, what)
    per_frame = (tk - t0) / k
    time.sleep(max(0.0, tk + (fraction * FRAMES - k) * per_frame - time.monotonic()))
    alive = proc.poll() is None
    sent = []
    for j, s in enumerate(signals):
        if j:
            time.sleep(gap)
        if proc.poll() is None:
            proc.send_signal(s)
            sent.append(signal.Signals(s).name)
    return {"alive": alive, "sent": sent, "at_s": time.monotonic() - t0,
            "stepping_s": (tk - t0) / (k / FRAMES)}


@pytest.mark.parametrize("control,scenario", [("fixed", k) for k in SCENARIOS]
                         + [("adaptive", k) for k in ADAPTIVE_SCENARIOS])
def test_a_real_signal_then_restart_reproduces_the_uninterrupted_run(references, control, scenario, tmp_path):
    signals, gap, fraction = SCENARIOS[scenario]
    ref = references(control)
    out = tmp_path / "run"
    proc = _start(ref.case, out)
    sent = _send_at(proc, out, fraction, signals, gap, f"{scenario}: run")
    rc, stdout, stderr = _wait(proc, f"{scenario}: interrupted run")
    how = (f"{scenario}: {sent['sent']} at {sent['at_s']:.2f} s after the first frame (this run's stepping "
           f"~{sent['stepping_s']:.2f} s, the reference's {ref.stepping_s:.2f} s); exit code {rc}\n"
           f"stdout:\n{stdout[-2000:]}\nstderr:\n{stderr[-3000:]}")
    # a signal that came too late must not let the test pass on an uninterrupted run
    assert sent["alive"] and sent["sent"], f"the run had ended before the signal: {how}"
    if gap < 0.1:
        assert len(sent["sent"]) == len(signals), how
    expected = {EXIT_INTERRUPTED}
    if gap >= 0.1:
        # the run has stopped, written its files and returned 130 before the second Ctrl-C, which
        # then lands in the interpreter's shutdown (default handlers again) and ends the process by
        # SIGINT: a shell shows $? = 130 for both
        expected.add(-signal.SIGINT)
    assert rc in expected, f"expected exit code {sorted(expected)}: {how}"
    assert "icebond micro: interrupted; results so far are written" in stderr, how
    assert "Traceback" not in stderr, how
    assert (out / "checkpoint.npz").is_file(), f"no checkpoint.npz after the signal: {how}"
    s = _summary(out)
    assert s["completed"] is False, how
    assert 0 < s["steps"] < ref.steps, (s["steps"], ref.steps, how)
    # the frames written so far: a restart that goes on from the checkpoint leaves them alone (one that
    # started afresh would write frame 0 again, and would reproduce the reference without resuming)
    before = {p.name: (p.stat().st_ino, p.stat().st_mtime_ns) for p in (out / "vtk").glob("*.vtp")}
    assert f"particles_{int(fraction * FRAMES):05d}.vtp" in before

    proc = _start(ref.case, out, restart=True)
    rc, stdout, stderr = _wait(proc, f"{scenario}: restarted run")
    assert rc == 0, f"{scenario}: restart failed ({rc}):\n{stderr[-3000:]}"
    assert not (out / "checkpoint.npz").exists()
    assert _summary(out)["completed"] is True
    rewritten = [n for n, v in before.items()
                 if ((out / "vtk" / n).stat().st_ino, (out / "vtk" / n).stat().st_mtime_ns) != v]
    assert not rewritten, (f"{scenario}: --restart rewrote {rewritten} of the interrupted run: it did not go on "
                           "from checkpoint.npz")
    if _sources_digest() != ref.sources:
        pytest.fail("micro/ changed while this test ran (an edit elsewhere in the tree): the reference run "
                    "and this one ran different code, so the comparison means nothing; run the test again")
    for name in CSV_FILES:
        _assert_same_csv(ref.out, out, name)
    _assert_same_summary(ref.out, out)
    _assert_same_vtk(ref.out, out)
