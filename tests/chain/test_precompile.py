"""`icebond compile`: after it, a new process runs a micro specimen and macro's 1D laws and fits without
compiling anything; both packages share one cache folder whichever is imported first."""

import json
import os
import subprocess
import sys

# a different specimen than the one icebond compile runs (sand at 75 %, low rate, fixed step), the 1D paths of
# the card laws through the public API, and the fits' response kernels through coupling
NEW_PROCESS = """
import json, numpy as np
from icebond.micro.paper.presets import paper_case
from icebond.micro.compression import run
from icebond.macro.card import MaterialCard, uniaxial_response
from icebond.coupling.card_response import branch_responses, unit_responses
from icebond.common.numba_cache import kernel_stats
c = paper_case("sand", "low", 75, scale=0.25)
c.output.progress = False
c.output.vtk_frames = 0
c.loading.end_strain = 2e-4
c.loading.time_step_control = "fixed"
run(c)
el = {"youngs_modulus": 1e8, "poisson": 0.2}
for card in ({"law": "norton", "norton": {"A": 1e-20, "n": 2.0}}, {"law": "prony", "prony": {"shear_weights": [0.3, 0.2], "times": [0.1, 2.0]}},
             {"law": "norton-branches", "branches": {"weights": [0.4, 0.2], "rates": [1.0, 0.1], "n": [0.5, 0.6]}}):
    card = MaterialCard.from_dict({**card, "elastic": el})
    t = np.linspace(0, 5, 30)
    uniaxial_response(card, t, strain=2e-3 * np.minimum(t, 1.0))
    uniaxial_response(card, t, stress=np.full(30, 1e5))
unit_responses(np.linspace(0, 1, 9), np.linspace(0, 1e-3, 9), [0.1, 1.0])
branch_responses(np.linspace(0, 1, 9), np.linspace(0, 1e-3, 9), [1.0, 0.1], 0.5, 0.2, substeps=2)
print(json.dumps({p: kernel_stats(p) for p in ("icebond.micro", "icebond.macro")}))
"""


def _python(code, env=None):
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=600)


COMPILE_ALL = """
import json, os
from icebond.coupling.precompile import compile_all
out = compile_all()
print(json.dumps({"cache": os.environ["NUMBA_CACHE_DIR"], **{p: out[p] for p in ("micro", "macro")}}))
"""


def test_after_icebond_compile_a_new_process_compiles_nothing():
    """`icebond compile`'s work (compile_all, in the session's cache folder) uses every kernel signature
    that a new process running another specimen, the 1D card laws and the fits' response kernels uses,
    and that process then loads them all from the cache. The set inclusion holds whatever an earlier run
    left in the folder (a kernel the command misses is missing from its set even where another test
    cached it), so the folder need not be empty: a cold compile took 23 s here; this folder is warm after
    the README's icebond compile."""
    done = _python(COMPILE_ALL)
    assert done.returncode == 0, done.stderr
    ours = json.loads(done.stdout.strip().splitlines()[-1])
    r = _python(NEW_PROCESS + "import os; print(os.environ['NUMBA_CACHE_DIR'])")
    assert r.returncode == 0, r.stderr
    *_, line, cache = r.stdout.strip().splitlines()
    stats = json.loads(line)
    assert cache == ours["cache"]  # one folder for the command and the process after it
    for p, short in (("icebond.micro", "micro"), ("icebond.macro", "macro")):
        assert stats[p]["kernels"] >= (3 if short == "micro" else 4), stats
        missed = set(stats[p]["signatures"]) - set(ours[short]["signatures"])
        assert not missed, f"icebond compile leaves out {sorted(missed)}"
        assert stats[p]["compiled"] == 0, stats


def test_micro_and_macro_share_one_cache_folder_whichever_comes_first():
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
    show = "import os; print(os.environ['NUMBA_CACHE_DIR'])"
    a = _python(f"import icebond.micro, icebond.macro; {show}", env)
    b = _python(f"import icebond.macro, icebond.micro; {show}", env)
    assert a.returncode == 0 and b.returncode == 0, a.stderr + b.stderr
    assert a.stdout == b.stdout and a.stdout.strip()


def test_icebond_compile_refuses_an_unknown_option():
    r = subprocess.run(
        [sys.executable, "-m", "icebond.coupling.cli", "compile", "--fast"], capture_output=True, text=True, timeout=60
    )
    assert r.returncode == 2 and "--fast" in r.stderr
