"""micro/laws/interface.py: a law is its file plus a registry line, and the step loop runs its kernel.

A bond law defined here, outside the package (a plain axial spring), is registered for its own bundle
and run by the unchanged step loop: two particles on the spring oscillate at omega = sqrt(2 k / m),
as the closed form of the two-body oscillator says. The registry of the package's own laws and the
Python-side guard of the generic names are checked too.
"""
from __future__ import annotations

import numpy as np
import pytest

from icebond.micro import laws
from icebond.micro.laws.creep_bond import CreepBondArrays
from icebond.micro.laws.hertz_mindlin import HertzMindlinPairs, HertzMindlinWalls
from icebond.micro.laws.interface import bond_forces


LAW_FILE = '"""A bond law from outside the package: a plain axial spring, for tests/test_law_interface.py."""\nimport math\nfrom typing import NamedTuple\n\nimport numpy as np\n\nfrom icebond.micro.jit import kernel\nfrom icebond.micro.laws.interface import bond_forces, implements\n\n\nclass SpringArrays(NamedTuple):\n    pairs: np.ndarray\n    L0: np.ndarray\n    k: float\n\n    @classmethod\n    def of(cls, sim):\n        return cls(sim.b.pairs, sim.b.L0, float(sim.bond_params[0]))\n\n\n@implements(bond_forces, SpringArrays)\n@kernel\ndef spring_step(P, B, n_local, dt):\n    for q in range(B.pairs.shape[0]):\n        i, j = B.pairs[q, 0], B.pairs[q, 1]\n        d = P.x[j] - P.x[i]\n        L = math.sqrt(d[0] ** 2 + d[1] ** 2 + d[2] ** 2)\n        s = B.k * (L - B.L0[q]) / L\n        for c in range(3):\n            P.f[i, c] += s * d[c]\n            P.f[j, c] -= s * d[c]\n    return 0\n'

RUN = 'import json, math, sys\nimport numpy as np\nfrom icebond.micro import laws\nfrom icebond.micro.laws.creep_bond import CreepBondParams\nfrom icebond.micro.laws.hertz_mindlin import ContactMaterial, pair_table\nfrom icebond.micro.simulation import Simulation\nfrom icebond.micro.state import Bonds, Particles, Walls\nfrom spring_law import SpringArrays\n\nlaws.BOND_LAWS["spring"] = laws.BondLaw(CreepBondParams, SpringArrays)  # the one registry line\nr, rho, k, gap0, amp = 0.5e-3, 2500.0, 2.0e3, 1.5e-3, 1.0e-5\np = Particles.spheres(np.array([[0.0, 0.0, 0.0], [gap0, 0.0, 0.0]]), np.full(2, r), rho)\nb = Bonds.create(p.x, np.array([[0, 1]]), 0.5e-3)\np.x[1, 0] += amp  # stretched by amp, at rest; far apart, so no contact\nomega = math.sqrt(2.0 * k / p.mass[0])\ndt = 0.01 / omega\nsim = Simulation(p, b, Walls.build([]), pair_table([ContactMaterial(7e10, 0.22, 0.0, 0.0, 1.0)], []),\n                 np.array([k]), dt, bond_law="spring")\nstretch = []\nfor _ in range(round(2.25 * math.pi / omega / dt)):  # a period and a quarter\n    sim.run(1)\n    stretch.append(p.x[1, 0] - p.x[0, 0] - gap0)\njson.dump({"omega": omega, "dt": dt, "amp": amp, "stretch": stretch}, sys.stdout)\n'


def test_a_law_from_outside_runs_in_the_step_loop_at_the_closed_form_frequency(tmp_path):
    """In a child with a copy of the kernel cache: numba's cache indexes the compiled loop by the
    bundle's class, and a class from a temporary module must not land in the cache every run reads."""
    import json
    import os
    import shutil
    import subprocess
    import sys

    (tmp_path / "spring_law.py").write_text(LAW_FILE)
    cache = tmp_path / "numba_cache"
    shutil.copytree(os.environ["NUMBA_CACHE_DIR"], cache)  # the package's kernels stay compiled
    env = dict(os.environ, NUMBA_CACHE_DIR=str(cache), PYTHONPATH=str(tmp_path))
    r = subprocess.run([sys.executable, "-c", RUN], cwd=tmp_path, env=env, capture_output=True, text=True,
                       timeout=600)
    assert r.returncode == 0, r.stderr[-3000:]
    out = json.loads(r.stdout)
    omega, dt, amp = out["omega"], out["dt"], out["amp"]
    stretch = np.array(out["stretch"])
    t = dt * np.arange(1, len(stretch) + 1)
    # two bodies on a spring: stretch = amp cos(omega t), omega = sqrt(2 k / m). Leapfrog (symplectic
    # Euler) follows it to O(omega dt) = 1 % in amplitude, with a phase error O((omega dt)^2)
    expect = amp * np.cos(omega * t)
    assert np.max(np.abs(stretch - expect)) < 0.02 * amp
    # and at the spring's frequency, not another: a 5 % different one is far outside that band
    assert np.max(np.abs(amp * np.cos(1.05 * omega * t) - expect)) > 0.2 * amp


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
