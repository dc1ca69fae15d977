"""Benchmark (not a test): our Prony fit against pyvisco's on the same relaxation data.

    pip install pyvisco          # only for this comparison; never a dependency of icebond
    python benchmarks/bench_prony_vs_pyvisco.py [--points 300] [--out DIR]

Data: relaxation tests written by :mod:`coupling.synthetic` from a known card, strain ramped over
``ramp`` and held: (a) five terms whose times sit between decades (2.5e-4 ... 0.5 s), hold 1 s;
(b) three terms on decades (1e-3, 1e-2, 0.1 s: exactly pyvisco's default grid), hold 2 s.
Three cases: a near-ideal step (ramp 1e-5 s), a finite ramp (1e-3 s, comparable to the shortest times),
and the near-ideal step with 1 % stress noise.

* **icebond**: ``coupling.fit.fit_experiments`` on the experiment folder (NNLS on the convolution with
  the measured strain history, ramp included; τ refinement; ν from the lateral strain).
* **pyvisco** (time domain, "master curve" input): E(t) = σ(t)/ε_0 of the hold, time from the start of
  the ramp (pyvisco assumes an ideal step), ``prony.discretize(window="round")`` (one term per decade,
  τ = t/2π) then ``prony.fit`` with ``opt=False`` (weights only, L-BFGS-B) and ``opt=True`` (weights and
  times).

Reported per case and fitter: max and RMS relative error of E(t) against the true card over the hold
samples, the number of Prony terms with a non-zero weight, the glassy modulus E0 relative error, and the
wall time of the fit.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np

from icebond.coupling.card_response import relaxation_modulus
from icebond.coupling.fit import fit_experiments, load_experiments
from icebond.coupling.synthetic import write_synthetic_experiments
from icebond.macro.card import MaterialCard

G = [0.10, 0.15, 0.10, 0.15, 0.10]
TAU = [2.5e-4, 3e-3, 4e-2, 0.12, 0.5]
TRUE = MaterialCard.from_dict(
    {
        "law": "prony",
        "elastic": {"youngs_modulus": 3.0e8, "poisson": 0.3},
        "prony": {"shear_weights": G, "times": TAU, "bulk_weights": G, "bulk_times": TAU},
    }
)
CASES = {
    "step": dict(ramp=1e-5, noise=0.0),
    "ramp_1ms": dict(ramp=1e-3, noise=0.0),
    "step_noise_1pc": dict(ramp=1e-5, noise=0.01),
}
STRAIN = 0.004


def _errors(E_fit, E_true):
    r = E_fit / E_true - 1.0
    return float(np.max(np.abs(r))), float(np.sqrt(np.mean(r**2)))


def run_icebond(folder: Path, hold_t: np.ndarray, true: MaterialCard) -> dict:
    t0 = time.perf_counter()
    res = fit_experiments(folder, holdout=[], law="prony-norton")
    wall = time.perf_counter() - t0
    E_fit = relaxation_modulus(res.card, hold_t)
    mx, rms = _errors(E_fit, relaxation_modulus(true, hold_t))
    return {
        "max_err": mx,
        "rms_err": rms,
        "terms": len(res.card.prony.times),
        "E0_err": res.params.youngs_modulus / true.elastic.youngs_modulus - 1.0,
        "wall_s": wall,
        "times": list(res.card.prony.times),
        "E_fit": E_fit,
    }


def run_pyvisco(t: np.ndarray, E_meas: np.ndarray, hold_t: np.ndarray, opt: bool, true: MaterialCard) -> dict:
    import pandas as pd
    from pyvisco import prony

    with warnings.catch_warnings(), contextlib.redirect_stdout(io.StringIO()):
        warnings.simplefilter("ignore")  # pyvisco stores metadata as DataFrame attributes
        df = pd.DataFrame({"t": t, "E_relax": E_meas, "E_relax_filt": E_meas})
        df["f"] = 1.0 / df["t"]
        df["omega"] = 2.0 * np.pi * df["f"]
        df.domain, df.modul, df.RefT = "time", "E", 0.0
        t0 = time.perf_counter()
        dis = prony.discretize(df, window="round")
        pr, _ = prony.fit(dis, df, opt=opt)
        wall = time.perf_counter() - t0
    terms = pr["df_terms"]
    a, tau = terms["alpha_i"].to_numpy(), terms["tau_i"].to_numpy()
    E_fit = pr["E_0"] * (1.0 - a.sum() + (a[:, None] * np.exp(-hold_t[None, :] / tau[:, None])).sum(axis=0))
    mx, rms = _errors(E_fit, relaxation_modulus(true, hold_t))
    return {
        "max_err": mx,
        "rms_err": rms,
        "terms": int(np.sum(a > 1e-6)),
        "E0_err": pr["E_0"] / true.elastic.youngs_modulus - 1.0,
        "wall_s": wall,
        "times": [float(x) for x in tau[a > 1e-6]],
        "E_fit": E_fit,
    }


def compare(case: str, points: int = 300, workdir=None, true: MaterialCard = TRUE, duration: float = 1.0) -> dict:
    """Run both fitters on one case; returns {fitter: metrics} (E_fit: E(t) at the hold samples)."""
    cfg = CASES[case]
    with tempfile.TemporaryDirectory(dir=workdir) as tmp:
        folder = Path(tmp)
        write_synthetic_experiments(
            folder,
            true,
            [0],
            [],
            [],
            [STRAIN],
            noise=cfg["noise"],
            confined=False,
            points=points,
            ramp_time_s=cfg["ramp"],
            relax_duration_s=duration,
        )
        (e,) = load_experiments(folder).experiments
        hold = e.time >= cfg["ramp"] * (1 + 1e-9)
        t, E_meas = e.time[hold], e.axial_stress[hold] / STRAIN
        out = {"icebond": run_icebond(folder, t, true)}
        try:
            out["pyvisco"] = run_pyvisco(t, E_meas, t, opt=False, true=true)
            out["pyvisco_opt"] = run_pyvisco(t, E_meas, t, opt=True, true=true)
        except ImportError:
            out["pyvisco"] = None
    return out


G_DEC, TAU_DEC = [0.2, 0.2, 0.2], [1e-3, 1e-2, 1e-1]
DECADES = MaterialCard.from_dict(
    {
        "law": "prony",
        "elastic": {"youngs_modulus": 3.0e8, "poisson": 0.3},
        "prony": {"shear_weights": G_DEC, "times": TAU_DEC, "bulk_weights": G_DEC, "bulk_times": TAU_DEC},
    }
)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--points", type=int, default=300)
    args = ap.parse_args(argv)
    for title, card, weights, times, duration in (
        ("five terms between decades", TRUE, G, TAU, 1.0),
        ("three terms on decades (pyvisco's grid), hold 2 s", DECADES, G_DEC, TAU_DEC, 2.0),
    ):
        print(
            f"\n{title}: E0 = 3e8 Pa, weights {weights}, times {times}; relaxation to {STRAIN}, {args.points} samples"
        )
        print(f"{'case':<16}{'fitter':<13}{'max |dE/E|':>11}{'RMS dE/E':>10}{'terms':>6}{'E0 err':>9}{'wall s':>8}")
        for case in CASES:
            for fitter, m in compare(case, args.points, true=card, duration=duration).items():
                if m is None:
                    print(f"{case:<16}{fitter:<13}  pyvisco not installed")
                    continue
                print(
                    f"{case:<16}{fitter:<13}{m['max_err']:>11.2e}{m['rms_err']:>10.2e}{m['terms']:>6d}"
                    f"{m['E0_err']:>+9.2%}{m['wall_s']:>8.3f}"
                )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
