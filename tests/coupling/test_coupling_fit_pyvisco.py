"""Cross-check of the Prony fit against pyvisco on the same relaxation data (skipped without pyvisco).

The numbers of the full comparison are printed by benchmarks/bench_prony_vs_pyvisco.py."""

import importlib.util
from pathlib import Path

import numpy as np
import pytest

from icebond.macro.card import MaterialCard

pytest.importorskip("pyvisco")

_spec = importlib.util.spec_from_file_location(
    "bench_prony_vs_pyvisco", Path(__file__).parents[2] / "benchmarks" / "bench_prony_vs_pyvisco.py"
)
bench = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(bench)

G, TAU = [0.2, 0.2, 0.2], [1e-3, 1e-2, 1e-1]  # on pyvisco's decade grid (1/decade, τ <= t_max/2π)
DECADES = MaterialCard.from_dict(
    {
        "law": "prony",
        "elastic": {"youngs_modulus": 3e8, "poisson": 0.3},
        "prony": {"shear_weights": G, "times": TAU, "bulk_weights": G, "bulk_times": TAU},
    }
)


def test_pyvisco_and_icebond_agree_on_a_step_relaxation(tmp_path):
    out = bench.compare("step", points=200, workdir=tmp_path, true=DECADES, duration=2.0)
    ours, theirs = out["icebond"], out["pyvisco"]
    assert ours["max_err"] < 1e-6 and ours["terms"] == 3
    # two independent fitters, same data: E(t) over the hold agrees to pyvisco's own accuracy (its E0 is
    # the first sample, 1e-5 s after the step: ~0.1 % low)
    assert np.max(np.abs(theirs["E_fit"] / ours["E_fit"] - 1)) < 5e-3
    assert theirs["terms"] == 3


def test_finite_ramp_is_fitted_by_convolution_not_as_a_step(tmp_path):
    out = bench.compare("ramp_1ms", points=200, workdir=tmp_path, true=DECADES, duration=2.0)
    # ours fits the response to the measured ramp; pyvisco reads sigma/eps0 as E(t) of an ideal step,
    # which under-reads the fast terms relaxed during the 1 ms ramp (its E0 is ~9 % low here)
    assert out["icebond"]["max_err"] < 1e-6
    assert out["pyvisco"]["max_err"] > 100 * out["icebond"]["max_err"]
