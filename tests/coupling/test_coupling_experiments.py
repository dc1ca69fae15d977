"""Virtual experiments: the quick set runs end to end and writes the format coupling.fit reads."""

import json

import numpy as np
import pytest

from icebond.coupling.experiments import EXPERIMENT_HEADER, run_experiments


def test_quick_experiment_set(quick_set, tmp_path):
    folder = quick_set.folder  # run_experiments(None, folder, quick=True, seeds=1): tests/conftest.py
    data = json.loads((folder / "experiments.json").read_text())
    assert data["failed"] == [] and data["seeds"] == [0]
    assert data["temperature_K"] == 263.15  # the default case: the bond's reference, the paper's -10 C
    kinds = [(e["kind"], e["confined"]) for e in data["experiments"]]
    assert kinds.count(("rate", False)) == 3 and kinds.count(("creep", False)) == 3
    assert kinds.count(("relaxation", False)) == 1 and kinds.count(("rate", True)) == 1
    rates = sorted(e["strain_rate"] for e in data["experiments"] if e["kind"] == "rate" and not e["confined"])
    assert rates[-1] / rates[0] > 10
    for e in data["experiments"]:
        lines = (folder / e["curve"]).read_text().splitlines()
        assert lines[0] == ",".join(EXPERIMENT_HEADER)
        c = np.genfromtxt(folder / e["curve"], delimiter=",", names=True)
        assert np.all(np.isfinite(c["axial_stress_Pa"])) and len(c) > 50
        if e["kind"] == "creep":
            hold = c["time_s"] > e["ramp_time_s"] * 1.3
            # servo-held: within 3 % of the level, and the specimen creeps
            assert abs(np.mean(c["axial_stress_Pa"][hold]) / e["stress_Pa"] - 1) < 0.03
            assert c["axial_strain"][-1] > c["axial_strain"][hold][0]
            assert e["stress_Pa"] < data["peak_stress_slowest_Pa"]
        if e["kind"] == "relaxation":
            held = c["time_s"] > e["ramp_time_s"] * 1.01
            assert np.allclose(c["axial_strain"][held], e["strain"], rtol=1e-9)
            s = c["axial_stress_Pa"][held]
            assert s[-1] < 0.9 * s[0]
        if e["confined"]:
            assert c["lateral_stress_Pa"][-1] > 0
    # a second call finds every run finished and only rebuilds the index, the same
    copy = quick_set.copy_to(tmp_path / "again", index=False)
    lines = []
    again = json.loads(run_experiments(None, copy, quick=True, seeds=1, progress=lines.append).read_text())
    for n in (3, 5):  # phase 1 (the rate tests), phase 2 (the rest)
        assert any(f"{n} of {n} cases finished in an earlier run: skipped" in line for line in lines), lines
    assert again["experiments"] == data["experiments"]


@pytest.mark.slow
def test_ctrl_c_ends_the_experiments_with_one_line_and_a_rerun_goes_on(quick_set, tmp_path):
    """Two rate tests left to run of a set another invocation half finished: a real SIGINT once the
    first is done ends the command in one line; the rerun finishes the second and skips the rest."""
    import os
    import signal
    import subprocess
    import sys
    import time

    env = {k: v for k, v in os.environ.items() if not k.startswith(("PMI_", "HYDRA_", "MPI"))}
    env.update(NUMBA_NUM_THREADS="1", OMP_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1")
    out = quick_set.copy_to(tmp_path / "exp", drop=quick_set.SLOW_RATE_RUNS, index=False)
    cmd = [
        sys.executable,
        "-m",
        "icebond.coupling.cli",
        "coupling",
        "experiments",
        "--quick",
        "--seeds",
        "1",
        "--out",
        str(out),
    ]
    p = subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    lines, t_end = [], time.monotonic() + 240
    while time.monotonic() < t_end:  # the first rate test left has finished, the next is under way
        line = p.stdout.readline()
        if not line:
            break
        lines.append(line)
        if line.startswith("[batch] 2 done"):  # the one finished before, and the first of this run
            break
    time.sleep(0.5)
    assert p.poll() is None, lines
    p.send_signal(signal.SIGINT)
    stdout, stderr = p.communicate(timeout=120)
    assert p.returncode == 130, stderr
    assert "Traceback" not in stderr and stderr.strip().count("\n") == 0
    assert "icebond coupling experiments: interrupted; finished runs and checkpoints are kept" in stderr
    assert not (out / "experiments.json").exists()
    r = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=400)
    assert r.returncode == 0, r.stderr
    assert "finished in an earlier run: skipped" in r.stdout and (out / "experiments.json").is_file()
