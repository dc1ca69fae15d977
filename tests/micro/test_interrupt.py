"""Ctrl-C (SIGINT) and SIGTERM sent to a real run, then a restart.

The time loop advances the state in place inside numba; a KeyboardInterrupt raised by Python's
default handler right after the kernel returned (before the step counter and the wall-force sums
caught up) left a checkpoint ahead of its own counter, and the restarted curve differed.
micro/interrupt.py defers the signals to consistent points of the loop. The tests in
test_compression.py raise KeyboardInterrupt from inside an operation, i.e. always at a consistent
point, so they cannot see that bug: here a real signal lands wherever the run happens to be (almost
always inside a numba call, which is where the old handler did the damage), and the restarted run
must reproduce the uninterrupted one bit for bit.

The scenarios run in this process: a thread sends the real signal to the process while the main
thread steps (the handler runs in the main thread, wherever it is when the signal comes). One
scenario sends them to a real `icebond micro run` process, for what only a process shows: the exit
code, the one line on stderr, a second Ctrl-C landing in the interpreter's shutdown.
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

# sand at a quarter of the paper's size, high rate: 148 particles, ~6k steps to 0.25 % strain, about
# 1 s of stepping on one core of the test machine (fixed and adaptive step alike); the signals are sent
# when a frame appears, so a shorter run only shortens the waits
END_STRAIN = 0.0025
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
        assert _wait_pending()  # recorded, nothing raised
        time.sleep(0.01)  # more bytecodes: still nothing raised
        assert pending()
        with deferred_interrupts():  # a nested block shares the record and installs nothing
            assert pending()
        assert pending()
        with pytest.raises(Interrupted, match="SIGINT"):
            raise_if_pending()
        assert not pending()  # taken up: the block ends without raising again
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


# -- runs, in this process and in a real `icebond micro run` process -------------------------------


def _env() -> dict:
    env = dict(os.environ)
    # the tree this test file belongs to (the editable install points there too)
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT)] + [p for p in [env.get("PYTHONPATH")] if p])
    return env


def _start(case: Path, out: Path, restart: bool = False) -> subprocess.Popen:
    cmd = CLI + [str(case), "--out", str(out), "--no-progress"] + (["--restart"] if restart else [])
    return subprocess.Popen(cmd, cwd=out.parent, env=_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _wait(proc: subprocess.Popen, what: str) -> tuple[int, str, str]:
    try:
        stdout, stderr = proc.communicate(timeout=HANG_S)
    except subprocess.TimeoutExpired:
        proc.kill()
        stdout, stderr = proc.communicate()
        pytest.fail(f"{what}: still running after {HANG_S:.0f} s (hang); stderr:\n{stderr[-3000:]}")
    return proc.returncode, stdout, stderr


def _wait_frame(running, out: Path, k: int, what: str) -> float:
    """monotonic time at which VTK frame k appeared (written atomically: there means complete).
    Frame 0 is written at step 0, right before the stepping starts. running() is False once the run ended."""
    path = out / "vtk" / f"particles_{k:05d}.vtp"
    t_end = time.monotonic() + HANG_S
    while not path.exists():
        if not running():
            raise RuntimeError(f"{what}: ended before writing {path.name}")
        if time.monotonic() > t_end:
            raise RuntimeError(f"{what}: no {path.name} after {HANG_S:.0f} s")
        time.sleep(0.002)
    return time.monotonic()


def _summary(out: Path) -> dict:
    return json.loads((out / "summary.json").read_text())


def _write_case(path: Path, control: str) -> Path:
    from icebond.micro.case import case_to_toml
    from icebond.micro.paper.presets import paper_case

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
    def __init__(self, control: str, case: Path, out: Path, steps: int, sources: str):
        self.control, self.case, self.out, self.steps, self.sources = control, case, out, steps, sources


def _sources_digest() -> str:
    """Digest of the solver's sources: a reference made from other code than the run compares nothing."""
    import hashlib

    h = hashlib.sha256()
    for path in sorted((ROOT / "micro").rglob("*.py")) + [ROOT / "coupling" / "cli.py"]:
        h.update(str(path.relative_to(ROOT)).encode() + b"\0" + path.read_bytes())
    return h.hexdigest()


@pytest.fixture(scope="module")
def references(tmp_path_factory):
    """control -> the uninterrupted run of the case (made on first use, once per module, in this process)."""
    made: dict[str, Reference] = {}

    def get(control: str) -> Reference:
        if control not in made:
            made[control] = _reference(control, tmp_path_factory.mktemp(f"interrupt_{control}"))
        return made[control]

    return get


def _run_here(case_path: Path, out: Path, restart: bool = False):
    from icebond.micro import compression
    from icebond.micro.case import load_case

    return compression.run(load_case(case_path), out=out, progress=False, restart=restart)


def _reference(control: str, base: Path) -> Reference:
    case = _write_case(base / "case.toml", control)
    out = base / "ref"
    sources = _sources_digest()
    _run_here(case, out)
    s = _summary(out)
    assert s["completed"] is True and not (out / "checkpoint.npz").exists()
    assert s["time_step_control"] == control
    return Reference(control, case, out, s["steps"], sources)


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
                    f"vtk/{name}: {kind}[{key!r}] differs from the reference (first differing row {_first_diff(x, y)})"
                )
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
            pytest.fail(
                f"{name}: line {k + 1} (data row {k}) differs from the uninterrupted run:\n"
                f"  reference: {ra}\n  restarted: {rb}\n({len(a)} vs {len(b)} lines)"
            )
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
    # both inside one numba call (each lasts up to CALL_SECONDS = 0.25 s), or sent together by the thread
    # of this process: one record, one Interrupted
    "double-sigint-35%": ([signal.SIGINT, signal.SIGINT], 0.002, 0.35),
    # as a person presses it: the second one comes after the run has wound down and written its files
    "double-sigint-slow-55%": ([signal.SIGINT, signal.SIGINT], 0.25, 0.55),
    "sigterm-65%": ([signal.SIGTERM], 0.0, 0.65),
}
# the adaptive step: three moments too, one per kind of signal
ADAPTIVE_SCENARIOS = ["sigint-25%", "double-sigint-35%", "sigterm-65%"]
# sent to a real process: a second Ctrl-C after the run has ended needs an interpreter to shut down
PROCESS_SCENARIO = "double-sigint-slow-55%"


def _send_at(running, send, out: Path, fraction: float, signals: list, gap: float, what: str) -> dict:
    """Send the signals when the run is `fraction` through its steps: the VTK frames (FRAMES over the
    run, frame k at k/FRAMES of the steps) tell how far it is and how fast it goes now, so a machine
    busier or idler than during the reference run still gets the signal well inside the run."""
    t0 = _wait_frame(running, out, 0, what)
    k = max(1, int(fraction * FRAMES))
    tk = _wait_frame(running, out, k, what)
    per_frame = (tk - t0) / k
    time.sleep(max(0.0, tk + (fraction * FRAMES - k) * per_frame - time.monotonic()))
    alive = running()
    sent = []
    for j, s in enumerate(signals):
        if j and gap >= 0.01:
            # a gap below 10 ms is sent without one: this thread keeps the interpreter, so the main thread
            # takes up both signals at once, as a process does after a numba call they both fell into
            time.sleep(gap)
        if running():
            send(s)
            sent.append(signal.Signals(s).name)
    return {"alive": alive, "sent": sent, "at_s": time.monotonic() - t0, "stepping_s": (tk - t0) / (k / FRAMES)}


def _interrupt_here(case: Path, out: Path, signals: list, gap: float, fraction: float, what: str) -> dict:
    """Run the case in this process while a thread sends it the real signals; returns what was sent."""
    import threading

    done = threading.Event()
    got: dict = {}

    def sender():
        try:
            got.update(
                _send_at(
                    lambda: not done.is_set(), lambda s: os.kill(os.getpid(), s), out, fraction, signals, gap, what
                )
            )
        except RuntimeError as exc:
            got["error"] = str(exc)

    thread = threading.Thread(target=sender)
    # the whole run inside one deferred block: a signal that came after the run's own block ended is
    # recorded here too, never pytest's KeyboardInterrupt
    with deferred_interrupts():
        thread.start()
        try:
            _run_here(case, out)
            got["raised"] = None
        except Interrupted as exc:
            got["raised"] = str(exc)
        finally:
            done.set()
            thread.join()
        got["late"] = pending()
        if got["late"]:  # forget it: the test fails on it, the session goes on
            with pytest.raises(Interrupted):
                raise_if_pending()
    return got


def _check_interrupted_then_restarted(ref: Reference, out: Path, fraction: float, how: str, restart) -> None:
    assert (out / "checkpoint.npz").is_file(), f"no checkpoint.npz after the signal: {how}"
    s = _summary(out)
    assert s["completed"] is False, how
    assert 0 < s["steps"] < ref.steps, (s["steps"], ref.steps, how)
    # the frames written so far: a restart that goes on from the checkpoint leaves them alone (one that
    # started afresh would write frame 0 again, and would reproduce the reference without resuming)
    before = {p.name: (p.stat().st_ino, p.stat().st_mtime_ns) for p in (out / "vtk").glob("*.vtp")}
    assert f"particles_{int(fraction * FRAMES):05d}.vtp" in before
    restart()
    assert not (out / "checkpoint.npz").exists()
    assert _summary(out)["completed"] is True
    rewritten = [
        n for n, v in before.items() if ((out / "vtk" / n).stat().st_ino, (out / "vtk" / n).stat().st_mtime_ns) != v
    ]
    assert not rewritten, f"--restart rewrote {rewritten} of the interrupted run: it did not go on from checkpoint.npz"
    for name in CSV_FILES:
        _assert_same_csv(ref.out, out, name)
    _assert_same_summary(ref.out, out)
    _assert_same_vtk(ref.out, out)


@pytest.mark.parametrize(
    "control,scenario",
    [("fixed", k) for k in SCENARIOS if k != PROCESS_SCENARIO] + [("adaptive", k) for k in ADAPTIVE_SCENARIOS],
)
def test_a_real_signal_then_restart_reproduces_the_uninterrupted_run(references, control, scenario, tmp_path):
    signals, gap, fraction = SCENARIOS[scenario]
    ref = references(control)
    out = tmp_path / "run"
    got = _interrupt_here(ref.case, out, signals, gap, fraction, f"{scenario}: run")
    how = (
        f"{scenario}: {got.get('sent')} at {got.get('at_s', 0):.2f} s after the first frame (this run's "
        f"stepping ~{got.get('stepping_s', 0):.2f} s); raised {got.get('raised')!r}; {got.get('error', '')}"
    )
    # a signal that came too late must not let the test pass on an uninterrupted run
    assert "error" not in got and got["alive"] and got["sent"] and not got["late"], f"the run had ended: {how}"
    assert len(got["sent"]) == len(signals), how
    # both signals of a double press inside one numba call are one record: one Interrupted, of the first
    assert got["raised"] == f"signal {got['sent'][0]}", how
    _check_interrupted_then_restarted(ref, out, fraction, how, lambda: _run_here(ref.case, out, restart=True))


def test_ctrl_c_twice_on_a_real_process_then_restart_reproduces_the_uninterrupted_run(references, tmp_path):
    """As a person presses it: the second Ctrl-C comes after the run has wound down and written its files."""
    signals, gap, fraction = SCENARIOS[PROCESS_SCENARIO]
    ref = references("fixed")
    out = tmp_path / "run"
    proc = _start(ref.case, out)
    try:
        sent = _send_at(lambda: proc.poll() is None, proc.send_signal, out, fraction, signals, gap, "run")
    except RuntimeError as exc:
        _, stderr = proc.communicate()
        pytest.fail(f"{exc} (exit code {proc.returncode}):\n{stderr[-3000:]}")
    rc, stdout, stderr = _wait(proc, "interrupted run")
    how = (
        f"{sent['sent']} at {sent['at_s']:.2f} s after the first frame (stepping ~{sent['stepping_s']:.2f} s); "
        f"exit code {rc}\nstdout:\n{stdout[-2000:]}\nstderr:\n{stderr[-3000:]}"
    )
    assert sent["alive"] and sent["sent"], f"the run had ended before the signal: {how}"
    # the run has stopped, written its files and returned 130 before the second Ctrl-C, which then lands
    # in the interpreter's shutdown (default handlers again) and ends the process by SIGINT: a shell
    # shows $? = 130 for both
    assert rc in {EXIT_INTERRUPTED, -signal.SIGINT}, how
    assert "icebond micro: interrupted; results so far are written" in stderr, how
    assert "Traceback" not in stderr, how

    def restart():
        rc, _, stderr = _wait(_start(ref.case, out, restart=True), "restarted run")
        assert rc == 0, f"restart failed ({rc}):\n{stderr[-3000:]}"
        if _sources_digest() != ref.sources:
            pytest.fail(
                "micro/ changed while this test ran (an edit elsewhere in the tree): the reference run "
                "and this one ran different code, so the comparison means nothing; run the test again"
            )

    _check_interrupted_then_restarted(ref, out, fraction, how, restart)
