"""micro/laws: a bond law is one file plus one registry line, from the Python API and from case files.

The law of tests/spring_law.py lives outside the package: an axial bar with its own case table, its own
per-bond history (`age`) and its kernel. Registered by an entry point, the `icebond` command runs it
from a TOML case: two spheres on the bar between base and punch, whose curve is the closed form of a
bar in series with two Hertz contacts. Its history goes through a checkpoint bit for bit and is shown
in the ParaView frames. tests/micro/test_mpi_micro.py runs it on 2 ranks. The registry of the package's own
laws and the Python-side guard of the generic names are checked too.
"""

from __future__ import annotations

import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import spring_law as S
from scipy.optimize import brentq

from icebond.micro import compression, laws, stepper
from icebond.micro.case import CaseError, load_case
from icebond.micro.laws.creep_bond import CreepBondArrays
from icebond.micro.laws.hertz_mindlin import HertzMindlinPairs, HertzMindlinWalls
from icebond.micro.laws.interface import bond_forces

TESTS = Path(__file__).resolve().parents[1]  # tests/: spring_law.py


def bar_and_contacts_stress(strain: np.ndarray) -> np.ndarray:
    """Closed form of the spring_law case: the punch travel u = strain H is the bar's shortening F / k
    (k = E A_b / L0) plus the two Hertz overlaps of a sphere on a plane, delta = (3 F / (4 E* sqrt(R)))^(2/3)
    with 1/E* = (1 - nu_p^2) / E_p + (1 - nu_w^2) / E_w; stress F / (pi D^2 / 4) for the specimen of D = 2 R."""
    k = S.BOND_E * math.pi / 4 * S.BOND_D**2 / (2 * S.R + S.GAP)
    e_star = 1.0 / ((1 - S.PARTICLE_NU**2) / S.PARTICLE_E + (1 - S.WALL_NU**2) / S.WALL_E)

    def force(u):
        return brentq(
            lambda f: f / k + 2 * (3 * f / (4 * e_star * math.sqrt(S.R))) ** (2 / 3) - u,
            0.0,
            k * u,
            xtol=1e-16,
            rtol=1e-13,
        )

    return np.array([force(e * S.HEIGHT) for e in strain]) / (math.pi * S.R**2)


def assert_bar_curve(curve: dict) -> None:
    """The curve's stress is the mean wall force over each sampling interval (a linear ramp: the force
    at the interval's middle strain); from the third sample on, past the punch's first touch, within
    1e-4 (measured: 4e-6). Leaving the contacts out would be off by 1-2 %."""
    e, s = np.asarray(curve["strain"]), np.asarray(curve["stress_Pa"])
    # to the end time, or the step after it (one step of about 3e5)
    assert len(e) > 40 and e[-1] == pytest.approx(S.PUNCH_V * S.END_TIME / S.HEIGHT, rel=1e-5)
    mid = 0.5 * (e[1:] + e[:-1])
    expect = bar_and_contacts_stress(mid[1:])
    np.testing.assert_allclose(s[2:], expect, rtol=1e-4)


def _plugin_path(tmp_path: Path) -> str:
    """A folder that installs spring_law as an `icebond.bond_laws` entry point (a distribution's
    metadata, as pip would write it) on PYTHONPATH beside tests/."""
    info = tmp_path / "plugins" / "spring_law_plugin-1.0.dist-info"
    info.mkdir(parents=True)
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: spring-law-plugin\nVersion: 1.0\n")
    (info / "entry_points.txt").write_text(f"[{laws.ENTRY_POINTS}]\nspring = spring_law\n")
    return os.pathsep.join([str(tmp_path / "plugins"), str(TESTS)])


def test_an_outside_law_runs_from_a_toml_case_by_the_icebond_command(tmp_path):
    import json

    import pyvista

    case = S.write_case(tmp_path, vtk_frames=2)
    icebond = Path(sys.executable).parent / "icebond"
    env = dict(os.environ, PYTHONPATH=_plugin_path(tmp_path))
    r = subprocess.run(
        [str(icebond), "micro", "run", str(case), "--out", str(tmp_path / "out")],
        cwd=tmp_path,
        env=env,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert r.returncode == 0, r.stderr[-3000:]
    out = tmp_path / "out"
    summary = json.loads((out / "summary.json").read_text())
    assert summary["bond_law"] == "spring" and summary["completed"] and summary["n_bonds"] == 1
    import csv

    with open(out / "curve.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert_bar_curve({k: np.array([float(row[k]) for row in rows]) for k in ("strain", "stress_Pa")})
    # the law's history, shown by its own name in the last frame: the time the bond has been carried
    last = sorted((out / "vtk").glob("bonds_*.vtp"))[-1]
    age = pyvista.read(last).cell_data["age_s"]
    assert age[0] == pytest.approx(summary["simulated_time_s"], rel=1e-9)


def test_an_outside_laws_history_goes_through_a_checkpoint_bit_for_bit(tmp_path):
    case = load_case(S.write_case(tmp_path))
    whole = compression.build(case)
    n = whole.n_end
    whole.sim.run(n)
    half = compression.build(case)
    half.sim.run(n // 2)
    state = half.sim.state_arrays()
    assert "b.age" in state and "b.eps_cr" not in state  # the fields of this law, not the creep law's
    again = compression.build(case)
    again.sim.load_state_arrays(state)
    again.sim.run(n - n // 2)
    assert again.sim.step == whole.sim.step
    for k in ("x", "v", "w"):
        np.testing.assert_array_equal(getattr(again.sim.p, k), getattr(whole.sim.p, k))
    np.testing.assert_array_equal(again.sim.b.age, whole.sim.b.age)
    assert whole.sim.b.age[0] == pytest.approx(whole.sim.time, rel=1e-9)
    # and the creep law's checkpoint is refused in one line, not a KeyError
    creep_state = dict(state)
    creep_state["b.eps_cr"] = creep_state.pop("b.age")
    with pytest.raises(ValueError, match=r"no bond arrays \['age'\].*another bond law"):
        again.sim.load_state_arrays(creep_state)
    assert_bar_curve(compression.run(case, test=compression.build(case)).curve)


def test_an_outside_law_steps_in_a_copy_of_the_loop_cached_under_its_own_name():
    """numba's cache indexes the compiled loop by the bundles' classes: a user's class must stay out of the
    package loop's index, so the law gets a copy with its own index file, named by its bundle and files."""
    assert stepper.loop_for(laws.bond_law("creep")) is stepper.run_steps
    outside = stepper.loop_for(laws.bond_law("spring"))
    tag = stepper.outside_tag(laws.bond_law("spring"))
    assert outside is not stepper.run_steps and tag.startswith("SpringArrays_")
    assert type(outside._cache).__name__ == "FunctionCache" and outside.py_func.__qualname__ == f"run_steps__{tag}"
    assert outside._cache._cache_file._index_name != stepper.run_steps._cache._cache_file._index_name


GLUE_BUNDLE = """
from typing import NamedTuple
import numpy as np

class GlueArrays(NamedTuple):
    pairs: np.ndarray
    params: np.ndarray
"""
GLUE_KERNEL = """
from glue_bundle import GlueArrays
from icebond.micro.jit import kernel
from icebond.micro.laws.interface import bond_forces, implements

@implements(bond_forces, GlueArrays)
@kernel
def glue_step(P, B, n_local, dt):
    return 0
"""


def test_the_cache_name_of_an_outside_loop_follows_the_law_files(tmp_path, monkeypatch):
    """The name is a digest of the file of the law's bundle class and of the files of the kernels
    registered for it, read when the loop is asked for: an edited kernel file or bundle file gets another
    name (so no machine code of the old file is loaded), another file of the folder does not; a bundle
    without a source file gets a loop outside the cache."""
    from typing import NamedTuple

    (tmp_path / "glue_bundle.py").write_text(GLUE_BUNDLE)
    (tmp_path / "glue_kernel.py").write_text(GLUE_KERNEL)
    (tmp_path / "notes.py").write_text("# not the law's\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    import glue_bundle
    import glue_kernel  # noqa: F401  (registers glue_step for GlueArrays)

    law = laws.BondLaw(S.SpringMaterial, glue_bundle.GlueArrays, history={})
    first = stepper.outside_tag(law)
    assert first.startswith("GlueArrays_") and stepper.outside_tag(law) == first
    (tmp_path / "notes.py").write_text("# edited\n")
    assert stepper.outside_tag(law) == first
    (tmp_path / "glue_kernel.py").write_text(GLUE_KERNEL.replace("return 0", "return 1"))
    kernel_edited = stepper.outside_tag(law)
    (tmp_path / "glue_bundle.py").write_text(GLUE_BUNDLE + "# edited\n")
    both_edited = stepper.outside_tag(law)
    assert len({first, kernel_edited, both_edited}) == 3
    nowhere = NamedTuple("Nowhere", [("pairs", np.ndarray)])
    nowhere.__module__ = "a_module_nobody_imported"
    loose = laws.BondLaw(S.SpringMaterial, nowhere, history={})
    assert stepper.outside_tag(loose) is None
    assert type(stepper.loop_for(loose)._cache).__name__ == "NullCache"


LOADS_FROM_CACHE = """
import json, sys
sys.path.insert(0, {tests!r})
import spring_law as S
from icebond.micro import compression, laws, stepper
from icebond.micro.case import load_case
case = load_case(S.write_case({out!r}))
r = compression.run(case, test=compression.build(case))
loop = stepper.loop_for(laws.bond_law("spring"))
print(json.dumps({{"hits": len(loop.stats.cache_hits), "misses": len(loop.stats.cache_misses),
                  "stress": [float(v) for v in r.curve["stress_Pa"]]}}))
"""


def test_a_second_process_loads_an_outside_laws_loop_from_the_cache(tmp_path):
    """The first process of the law may compile its loop (about 20 s here, unless an earlier test
    did); the next loads it, and steps to the same curve."""
    import json

    got = []
    for k in range(2):
        (tmp_path / str(k)).mkdir()
        code = LOADS_FROM_CACHE.format(tests=str(TESTS), out=str(tmp_path / str(k)))
        r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=600)
        assert r.returncode == 0, r.stderr[-3000:]
        got.append(json.loads(r.stdout.strip().splitlines()[-1]))
    assert got[1]["misses"] == 0 and got[1]["hits"] == 1
    assert got[1]["stress"] == got[0]["stress"]


def test_a_bond_table_without_the_keys_the_engine_reads_is_refused():
    from dataclasses import dataclass

    @dataclass
    class Glue:
        youngs_modulus: float
        poisson: float
        law: str = "glue"

    with pytest.raises(ValueError, match="bond law 'glue': its table Glue has no key 'diameter'"):
        laws.register_bond_law("glue", laws.BondLaw(Glue, S.SpringArrays, history={}))
    with pytest.raises(ValueError, match="bond law 'spring' is registered already"):
        laws.register_bond_law("spring", laws.BondLaw(S.SpringMaterial, S.SpringArrays, history={}))


def test_a_case_with_a_law_nobody_registered_names_the_known_ones(tmp_path):
    path = S.write_case(tmp_path)
    path.write_text(path.read_text().replace('law = "spring"', 'law = "sprung"'))
    with pytest.raises(CaseError, match=r"\[bond_material\] law = 'sprung': expected one of \[.*'creep'.*'spring'"):
        load_case(path)
    path.write_text(path.read_text().replace('law = "sprung"', 'law = "spring"\ncreep_A = 1.0'))
    with pytest.raises(CaseError, match=r"\[bond_material\] unknown key 'creep_A'"):
        load_case(path)


def test_registry_names_the_package_laws_and_refuses_unknown_ones():
    assert laws.bond_law("creep").arrays is CreepBondArrays and laws.bond_law("elastic").arrays is CreepBondArrays
    hm = laws.contact_law("hertz_mindlin")
    assert (hm.pairs, hm.walls) == (HertzMindlinPairs, HertzMindlinWalls)
    with pytest.raises(ValueError, match="bond law 'glue': expected one of"):
        laws.bond_law("glue")
    with pytest.raises(ValueError, match="contact law 'jkr': expected one of"):
        laws.contact_law("jkr")


def test_the_generic_names_run_inside_kernels_only():
    with pytest.raises(TypeError, match="compiled into numba kernels"):
        bond_forces(None, None, 0, 0.0)
