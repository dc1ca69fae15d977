"""Under mpiexec every rank runs pytest: rank 0 reports for the job, the others only if they failed.

Without this the 2-rank pass printed its whole report, summary line included, once per rank. A rank
other than 0 writes its report into a buffer, shown on stderr only when that rank's session failed
(python -m mpi4py then aborts the job, so the failure is never lost).
"""
from __future__ import annotations

import io
import os
import sys

import pytest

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


def pytest_collection_modifyitems(config, items):
    # tests/chain/test_strict_json.py reads every JSON file the other tests wrote: it runs last
    items.sort(key=lambda item: item.path.name == "test_strict_json.py")
