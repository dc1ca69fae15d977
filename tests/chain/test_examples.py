"""The examples are the manual: each runs at smoke size and its numbers are checked."""

import importlib.util
from pathlib import Path

import numpy as np
import pytest

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"


def load(name):
    spec = importlib.util.spec_from_file_location(name, EXAMPLES / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_01_uniaxial_compression(tmp_path):
    rows = load("01_uniaxial_compression").main(["--out", str(tmp_path), "--smoke"])
    high, low = rows
    # the high rate is stiffer than the low rate: at 0.25 1/s the bonds creep away their load
    assert high["youngs_modulus_MPa"] > 1.5 * low["youngs_modulus_MPa"]
    assert high["broken_bonds"] > 0 and high["behaviour"] == "brittle"
    # the high-rate modulus against the affine (Voigt) estimate of the same packing's bond network
    # (tests/reference/affine_modulus.py; the example's packing is the preset's, seed 0): an upper bound for the
    # bonds alone up to the end layers ((H/(H-2r))^2 = 1.51 at most for this 9.6 mm specimen of 1.8 mm
    # grains), lowered by non-affine relaxation and bond creep, raised by the Hertz contacts between
    # bonded grains (polyethylene, 2.3x stiffer than the ice).  Measured E/E_aff = 0.938, 0.986, 1.078
    # and, brittle = linear to the peak, peak/(E_aff * peak strain) = 0.963, 0.866, 1.072 (seeds 0-2).
    from affine_modulus import affine_youngs_modulus

    from icebond.micro import compression, paper_case

    built = compression.build(paper_case("polyethylene", "high", 100, scale=0.6))
    assert (built.n_particles, built.n_bonds) == (high["particles"], high["bonds"])
    e_aff = affine_youngs_modulus(built) / 1e6
    assert 0.85 < high["youngs_modulus_MPa"] / e_aff < 1.2
    assert 0.75 < high["peak_stress_MPa"] / (e_aff * high["peak_strain"]) < 1.2
    assert (tmp_path / "curves.png").stat().st_size > 1000
    assert (tmp_path / "table.csv").read_text().startswith("case,particles,bonds")


def test_02_bond_creep(tmp_path):
    r = load("02_bond_creep").main(["--out", str(tmp_path), "--smoke"])
    assert r["max_relative_error"] < 1e-6 and r["min_stress_Pa"] == 0.0
    assert r["t_star_s"] == pytest.approx((3.5e8 * 2e-3) ** 0.9 / (0.9 * 3.5e8 * 0.1))


def test_10_multiscale_chain(tmp_path, quick_set):
    # its experiments are the session's quick set (tests/conftest.py), finished there: the example's run
    # of the set finds them and goes on to the fit and the shaft
    quick_set.copy_to(tmp_path / "experiments", index=False)
    s = load("10_multiscale_chain").main(
        ["--out", str(tmp_path), "--smoke", "--seeds", "1", "--duration", "60", "--allow-extrapolation"]
    )
    assert s["holdout_within_target"] and s["holdout_max_rms"] < 0.1
    assert (tmp_path / "card.toml").is_file() and (tmp_path / "shaft" / "convergence.csv").is_file()
    import tomllib

    card = tomllib.loads((tmp_path / "card.toml").read_text())
    assert card["law"] == s["law"] == "norton-branches"
    # the micro bonds creep almost independently of stress (m = 0.1): the fitted branches have n < 1
    assert min(np.atleast_1d(card["branches"]["n"])) < 1.0
    assert s["branch_weights"] == card["branches"]["weights"] and 0 < sum(s["branch_weights"]) <= 1
    t, u = np.loadtxt(tmp_path / "shaft" / "convergence.csv", delimiter=",", skiprows=1, unpack=True)
    # at t = 0 the wall answers with the glassy moduli: Lame in plane strain for an external pressure p
    # on r = b gives the inner-wall convergence u(a) = 2 a (1 - nu^2) p b^2 / (E0 (b^2 - a^2))
    a, b, p, nu = 3.0, 5.0, 0.5e6, s["poisson"]
    lame = 2 * a * (1 - nu**2) * p * b**2 / (s["youngs_modulus_Pa"] * (b**2 - a**2))
    assert t[0] == 0.0 and u[0] == pytest.approx(lame, rel=0.03)  # coarse smoke mesh (6 P2 elements)
    # under the constant pressure the wall only creeps inwards, and over a minute (real time) the
    # dashpot carries most of the convergence
    assert np.all(np.diff(u) > 0) and u[-1] > 2 * u[0]
    assert s["final_convergence_m"] == pytest.approx(u[-1], rel=1e-9)
    # a minute is beyond the micro experiments' time range: allowed here, and the summary says so
    assert s["extrapolated"] and any(
        "duration 60 s exceeds the card's time_s range" in w for w in s["validity_warnings"]
    )
