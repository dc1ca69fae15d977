"""Under mpiexec every rank runs pytest: rank 0 reports for the job, the others only if they failed.

Without this the 2-rank pass printed its whole report, summary line included, once per rank. A rank
other than 0 writes its report into a buffer, shown on stderr only when that rank's session failed
(python -m mpi4py then aborts the job, so the failure is never lost).
"""

from __future__ import annotations

import io
import os
import shutil
import sys
from pathlib import Path

import pytest
from strict_json import bare_constants

_state = {"buffer": None, "status": 0}


def _rank() -> int:
    for key in ("PMI_RANK", "OMPI_COMM_WORLD_RANK"):
        if key in os.environ:
            return int(os.environ[key])
    return 0


@pytest.hookimpl(trylast=True)
def pytest_configure(config):
    if _rank() == 0:
        return
    reporter = config.pluginmanager.getplugin("terminalreporter")
    if reporter is not None:
        from _pytest._io import TerminalWriter

        _state["buffer"] = io.StringIO()
        reporter._tw = TerminalWriter(_state["buffer"])


def pytest_sessionfinish(session, exitstatus):
    _state["status"] = int(exitstatus)


def pytest_unconfigure(config):
    buf = _state["buffer"]
    if buf is not None and _state["status"] not in (0, 5):
        sys.stderr.write(f"--- pytest on rank {_rank()} ---\n{buf.getvalue()}")
        sys.stderr.flush()


def pytest_ignore_collect(collection_path, config):
    """The MPI pass (``-m mpi``) imports only the test modules that hold an MPI test: collecting all of
    them took each rank 5-10 s to deselect the other 1,100 tests. A module holds one where its text names
    the marker (``pytest.mark.mpi``, as ``pytestmark`` or on a test)."""
    if config.getoption("markexpr", "") != "mpi":
        return None
    if collection_path.suffix != ".py" or not collection_path.name.startswith("test_"):
        return None
    return True if "mark.mpi" not in collection_path.read_text(encoding="utf-8") else None


# fixtures that run micro experiments or a calibration before their tests (15-70 s each on this machine):
# every test that uses one is `slow` too
SLOW_FIXTURES = {"quick_set", "truth", "long_set"}


# session fixtures whose users share a pytest-xdist worker (the fixture then runs once)
SHARED_SESSION_FIXTURES = ("quick_set",)


def pytest_collection_modifyitems(config, items):
    for item in items:
        if SLOW_FIXTURES & set(getattr(item, "fixturenames", ())):
            item.add_marker(pytest.mark.slow)
    # with pytest-xdist (-n 2 --dist loadgroup) a group runs on one worker: a module's tests together (its
    # module fixtures run once), and every module with a user of a shared session fixture in that
    # fixture's group
    shared = {}
    for item in items:
        for name in SHARED_SESSION_FIXTURES:
            if name in getattr(item, "fixturenames", ()):
                shared.setdefault(item.path, name)
    for item in items:
        item.add_marker(pytest.mark.xdist_group(shared.get(item.path, str(item.path))))


class QuickSet:
    """A finished quick experiment set (`icebond coupling experiments --quick --seeds 1`)."""

    # the two slower rate tests, in the order the farm runs them (slowest first: about 5 and 1.5 s here)
    SLOW_RATE_RUNS = ("rate_0.8333_seed0", "rate_3.333_seed0")

    def __init__(self, folder: Path):
        self.folder = folder

    def copy_to(self, dst: Path, drop=(), index: bool = True) -> Path:
        """Its runs at dst, less the runs named in drop (and the index experiments.json unless index):
        a folder where an earlier invocation finished those runs, so a run of the same set skips them."""
        shutil.copytree(self.folder, dst)
        for name in drop:
            shutil.rmtree(dst / "runs" / name)
        if not index:
            (dst / "experiments.json").unlink()
        return dst


@pytest.fixture(scope="session")
def quick_set(tmp_path_factory) -> QuickSet:
    """The quick experiment set with one packing seed, run once for the whole session: the chain tests
    that run the same set (the experiments command, the pipeline, example 10) start from copies of its
    finished runs, which the task farm skips (a run is matched by its case's sha256), and run only the
    runs they drop."""
    from icebond.coupling.experiments import run_experiments

    out = tmp_path_factory.mktemp("quick_set") / "exp"
    run_experiments(None, out, quick=True, seeds=1, progress=lambda s: None)
    return QuickSet(out)


@pytest.fixture(scope="session", autouse=True)
def every_json_file_is_strict(tmp_path_factory):
    """After the session (of each pytest-xdist worker): every JSON file the tests wrote under its
    temporary folder is strict JSON, no bare NaN or Infinity (Python writes them; browsers' JSON.parse and
    jq refuse them). A failure is an error at the teardown of the session's last test."""
    yield
    base = tmp_path_factory.getbasetemp()
    files = [p for p in base.rglob("*.json") if p.is_file()]
    bad = bare_constants(files, base)
    assert not bad, f"{len(bad)} of {len(files)} JSON files are not strict: " + "; ".join(bad[:10])
