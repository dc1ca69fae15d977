"""coupling.fit on synthetic experiments written by the law itself: recovery, hold-out, seeds, card, report.
(Recovery from data no integrator of the code wrote: tests/coupling/test_coupling_fit_closed_form.py.)"""

import json

import numpy as np
import pytest
from uniaxial_reference import reference_response  # tests/reference/uniaxial_reference.py

from icebond.coupling.card_response import relaxation_modulus
from icebond.coupling.fit import FitError, fit_experiments, load_experiments, predict, write_card
from icebond.coupling.report import plot_fit
from icebond.coupling.synthetic import write_synthetic_experiments
from icebond.macro.card import MaterialCard, load_card

G, TAU = [0.25, 0.15, 0.2], [4e-4, 7e-3, 0.3]  # true times between the default grid's points
TRUE = MaterialCard.from_dict(
    {
        "law": "prony-norton",
        "elastic": {"youngs_modulus": 3.0e8, "poisson": 0.3},
        "prony": {"shear_weights": G, "times": TAU, "bulk_weights": G, "bulk_times": TAU},
        "norton": {"A": 5e-22, "n": 3.0},
        "strength": {"sigma_0": 3.0e6, "rate_0": 0.1, "k": 0.1},
    }
)
RATES, CREEP, RELAX = [0.01, 0.1, 1.0], [1e6, 2e6, 3e6], [0.004]


def rel(a, b):
    return abs(a / b - 1.0)


@pytest.fixture(scope="module")
def clean(tmp_path_factory):
    folder = tmp_path_factory.mktemp("clean")
    write_synthetic_experiments(folder, TRUE, [0], RATES, CREEP, RELAX, points=150, confined=[0.1])
    return folder, fit_experiments(folder, law="prony-norton")


def test_recovers_the_law_that_made_the_data(clean):
    _, r = clean
    p = r.params
    assert r.card.law == "prony-norton"
    lo, hi = r.validity["time_s"]
    t = np.geomspace(lo, hi, 300)
    # relaxation modulus over the data's time range (issue: 0.5 %), glassy modulus, Poisson
    assert np.max(np.abs(relaxation_modulus(r.card, t) / relaxation_modulus(TRUE, t) - 1)) < 1e-3
    assert rel(p.youngs_modulus, 3e8) < 1e-3
    assert rel(p.poisson, 0.3) < 1e-4
    # the discrete spectrum lies between grid points: the refinement finds its three terms
    assert np.allclose(r.card.prony.times, TAU, rtol=1e-3)
    assert np.allclose(r.card.prony.shear_weights, G, atol=2e-4)
    assert r.card.prony.bulk_weights == r.card.prony.shear_weights
    # Norton (issue: 1-2 %) and strength (issue: 1 %)
    assert rel(p.A, 5e-22) < 1e-2
    assert rel(p.n, 3.0) < 1e-3
    s = r.card.strength
    assert s.rate_0 == 0.1  # power of ten nearest the geometric mean of the fitted rates 0.01 and 1
    assert rel(s.sigma_0, 3e6) < 1e-4 and rel(s.k, 0.1) < 1e-4
    # ν from each source alone agrees (lateral strain of unconfined tests, confined tests)
    assert rel(r.diagnostics["poisson_from_lateral_strain"], 0.3) < 1e-4
    assert rel(r.diagnostics["poisson_from_confined_tests"], 0.3) < 1e-3
    assert "notes" not in r.diagnostics  # nothing at a bound, the dashpot is seen


def test_fit_and_holdout_errors_are_tiny_on_the_law_itself(clean):
    _, r = clean
    assert max(r.fit_errors.values()) < 1e-3
    h = r.holdout
    # default: the interior rate and the middle creep level are left out
    assert set(h["experiments"]) == {"rate_0.1_seed0", "creep_2e6_seed0"}
    assert "rate_0.1_seed0" not in r.fit_errors
    assert h["within_target"] and h["max_rms"] < 1e-3
    res = h["results"]
    assert abs(res["rate_0.1_seed0"]["strength_error"]) < 1e-3
    c = res["creep_2e6_seed0"]
    assert c["time_micro_s"] > 0.05 and abs(c["time_error"]) < 2e-3
    assert r.validity["strain_rate_per_s"] == [0.01, 1.0]
    assert r.validity["creep_stress_Pa"] == [1e6, 3e6]


def test_prediction_is_macro_uniaxial_response(clean):
    """The prediction of every unconfined experiment is the 1D integration of the same card under the
    same history by the tests' plain-Python reference (same update, same sub-steps): round-off."""
    _, r = clean
    for e in r.experiments:
        if e.confined:
            continue
        k = e.fit_end
        mine = predict(r.card, e, substeps=2)
        if e.control == "strain":
            ref = reference_response(r.card, e.time[:k], strain=e.axial_strain[:k], substeps=2)
            assert np.abs(mine.axial_stress - ref.stress).max() < 1e-11 * np.abs(ref.stress).max()
        else:
            ref = reference_response(r.card, e.time[:k], stress=e.axial_stress[:k], substeps=2)
            assert np.abs(mine.axial_strain - ref.strain).max() < 1e-11 * np.abs(ref.strain).max()


def test_grid_containing_the_true_times_gives_the_weights(clean):
    folder, _ = clean
    grid = [1e-4, 4e-4, 2e-3, 7e-3, 0.05, 0.3, 1.0]
    r = fit_experiments(folder, times=grid, law="prony-norton")
    # the other grid terms get (almost) nothing: the sampling's discretisation error is all they fit
    assert np.allclose(r.params.weights, [0, G[0], 0, G[1], 0, G[2], 0], atol=2e-4)
    assert r.params.weights[-1] == 0  # terms NNLS set to zero are left off the card
    assert list(r.card.prony.times) == [t for t, w in zip(r.tau_grid, r.params.weights) if w > 0]
    # an explicit grid is not refined: the card's times are grid points, the true ones among them
    assert set(TAU) <= set(r.card.prony.times) <= set(grid)
    assert rel(r.params.A, 5e-22) < 1e-2 and rel(r.params.n, 3.0) < 1e-3
    # the grid is a set of times, not a sequence: given in any order it gives the same fit, bit for bit
    shuffled = fit_experiments(folder, times=[0.05, 1e-4, 1.0, 7e-3, 4e-4, 0.3, 2e-3], law="prony-norton")
    np.testing.assert_array_equal(shuffled.params.weights, r.params.weights)
    assert shuffled.card.prony == r.card.prony and shuffled.params.A == r.params.A


def test_holdout_selection(clean):
    folder, _ = clean
    r = fit_experiments(folder, holdout=["rate:1", "relax_0.004_seed0"], n_prony=6, law="prony-norton")
    assert r.holdout["experiments"] == ["rate_1_seed0", "relax_0.004_seed0"]
    assert r.tau_grid.size == 6
    assert r.holdout["max_rms"] < 5e-3  # extrapolated to the fastest rate: still close
    r = fit_experiments(folder, holdout=[], law="prony-norton")
    assert r.holdout["experiments"] == [] and "rate_0.1_seed0" in r.fit_errors
    with pytest.raises(FitError, match="no rate experiment with strain_rate = 0.5"):
        fit_experiments(folder, holdout=["rate:0.5"], law="prony-norton")
    with pytest.raises(FitError, match="holdout item 'speed:3'"):
        fit_experiments(folder, holdout=["speed:3"], law="prony-norton")


def test_card_round_trip_keeps_parameters_and_tables(clean, tmp_path):
    _, r = clean
    paths = write_card(r, tmp_path / "card.toml")
    assert paths == [tmp_path / "card.toml", tmp_path / "card.json"]
    for path in paths:
        c = load_card(path)
        assert c.law == r.card.law
        assert c.elastic == r.card.elastic and c.prony == r.card.prony
        assert c.norton == r.card.norton and c.strength == r.card.strength
        for table in ("uncertainty", "fit_error", "holdout", "validity", "provenance"):
            assert table in c.extra
        assert c.extra["fit_error"]["experiments"]["rate_0.01_seed0"] == r.fit_errors["rate_0.01_seed0"]
        assert c.extra["holdout"]["experiments"] == r.holdout["experiments"]
        prov = c.extra["provenance"]
        assert prov["case"] == "synthetic" and prov["seeds"] == [0] and prov["icebond_version"]
        assert len(prov["case_sha256"]) == 64 and prov["date"].endswith("+00:00")
    assert json.loads(paths[1].read_text())["validity"]["stress_Pa"][1] > 2e6
    with pytest.raises(FitError, match="expected a .toml path"):
        write_card(r, tmp_path / "card.json")


def test_noise_and_seed_scatter_give_the_injected_uncertainty(tmp_path):
    """Three packings with 4 % parameter scatter and 0.5 % noise: every seed's own fit finds its own
    parameters, so the reported standard deviation is the injected scatter's (same seeds)."""
    sc = 0.04
    syn = write_synthetic_experiments(
        tmp_path,
        TRUE,
        [0, 1, 2],
        RATES,
        CREEP,
        RELAX,
        points=150,
        confined=[0.1],
        noise=0.005,
        scatter={k: sc for k in ("youngs_modulus", "poisson", "A", "n", "sigma_0", "k")},
    )
    r = fit_experiments(tmp_path, law="prony-norton")
    s_ref = r.params.sigma_ref
    truth = {
        s: {
            "youngs_modulus": c.elastic.youngs_modulus,
            "poisson": c.elastic.poisson,
            "n": c.norton.n,
            "creep_rate_at_sigma_ref": c.norton.A * s_ref**c.norton.n,
            "sigma_0": c.strength.sigma_0,
            "k": c.strength.k,
        }
        for s, c in syn.cards.items()
    }
    tol = {
        "youngs_modulus": 0.04,
        "poisson": 0.002,
        "n": 0.02,
        "creep_rate_at_sigma_ref": 0.03,
        "sigma_0": 0.01,
        "k": 0.05,
    }
    for key, t in tol.items():
        true = np.array([truth[s][key] for s in (0, 1, 2)])
        fitted = np.array([r.seed_params[s].flat()[key] for s in (0, 1, 2)])
        assert np.max(np.abs(fitted / true - 1)) < t, key
        ratio = r.uncertainty["std"][key] / np.std(true, ddof=1)
        assert 0.6 < ratio < 1.6, (key, ratio)
    assert r.uncertainty["seeds"] == [0, 1, 2]
    E_t = r.uncertainty["relaxation_modulus"]
    assert len(E_t["std_Pa"]) == len(E_t["times"]) == r.tau_grid.size
    # the spread of E(t) over the seeds is of the injected 4 % (log-normal E scatter)
    assert 0.01 < max(E_t["std_Pa"][i] / E_t["mean_Pa"][i] for i in range(r.tau_grid.size)) < 0.08
    # what the numbers are is said, and each seed's values are given: the mean is theirs, not the card's
    u = r.uncertainty
    assert "each seed's experiments fitted alone" in u["quantity"]
    assert np.mean(u["per_seed"]["youngs_modulus"]) == pytest.approx(u["mean"]["youngs_modulus"], rel=1e-12)
    ef = u["youngs_modulus_fitted_times"]
    assert list(ef["times"]) == list(r.validity["time_s"])
    # E(t) at the fitted times: the card (all seeds) lies within the seeds' spread, and the seeds agree
    # there to the injected scatter
    for j in range(2):
        assert abs(ef["card_Pa"][j] - ef["mean_Pa"][j]) < 2.5 * ef["std_Pa"][j] + 1e-9 * ef["card_Pa"][j]
        assert ef["std_Pa"][j] / ef["mean_Pa"][j] < 0.08
    assert np.allclose(E_t["card_Pa"], [relaxation_modulus(r.card, np.array([t]))[0] for t in E_t["times"]], rtol=1e-12)
    r = fit_experiments(
        tmp_path, times=[4e-4, 7e-3, 0.3], law="prony-norton"
    )  # one grid for all seeds: weights compare
    assert np.allclose(r.uncertainty["prony"]["shear_weights_mean"], G, atol=0.02)
    assert max(r.uncertainty["prony"]["shear_weights_std"]) < 0.02
    assert r.holdout["max_rms"] < 0.05  # the pooled card on each seed's held-out curves
    assert max(r.fit_errors.values()) < 0.05


def test_plot_fit_writes_figures_and_report(clean, tmp_path):
    _, r = clean
    paths = plot_fit(r, tmp_path / "report")
    names = {p.name for p in paths}
    assert {
        "spectrum.png",
        "strength.png",
        "report.json",
        "report.txt",
        "exp_rate_0.1.png",
        "exp_creep_2e6.png",
        "exp_rate_0.1_confined.png",
        "exp_relaxation_0.004.png",
    } <= names
    for p in paths:
        assert p.stat().st_size > 0
        if p.suffix == ".png":
            assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    rep = json.loads((tmp_path / "report" / "report.json").read_text())
    assert rep["parameters"]["n"] == pytest.approx(r.params.n)
    assert (
        rep["holdout"]["results"]["creep_2e6_seed0"]["time_error"]
        == r.holdout["results"]["creep_2e6_seed0"]["time_error"]
    )
    text = (tmp_path / "report" / "report.txt").read_text()
    assert "rate_0.1_seed0" in text and "within the target" in text


def test_without_creep_tests_the_law_is_prony_and_no_peak_no_strength(tmp_path):
    c = MaterialCard.from_dict({**{k: v for k, v in TRUE.to_dict().items() if k != "norton"}, "law": "prony"})
    write_synthetic_experiments(tmp_path, c, [3], [0.01, 1.0], [], RELAX, points=120, confined=False)
    # cut the post-peak part of one rate curve: that test ended before failure
    data = load_experiments(tmp_path)
    e = next(x for x in data.experiments if x.name == "rate_1_seed3")
    lines = e.curve_path.read_text().splitlines()
    e.curve_path.write_text("\n".join(lines[: e.fit_end - 10]) + "\n")
    r = fit_experiments(tmp_path, law="prony-norton")
    assert r.card.law == "prony" and r.card.norton is None
    assert rel(r.params.poisson, 0.3) < 1e-3 and rel(r.params.youngs_modulus, 3e8) < 1e-2
    # one peak left: strength at one rate, k not determined
    assert r.card.strength.k == 0.0 and rel(r.card.strength.sigma_0, TRUE.strength.strength(0.01)) < 1e-3
    assert "one strain rate only" in r.diagnostics["strength_note"]
    assert r.holdout["experiments"] == [] and len(r.holdout["notes"]) == 2


def test_creep_failure_is_cut_from_the_fit(tmp_path):
    write_synthetic_experiments(tmp_path, TRUE, [0], [0.01, 1.0], [1e6, 3e6], [], points=120, confined=[1.0])
    data = load_experiments(tmp_path)
    e = next(x for x in data.experiments if x.name == "creep_3e6_seed0")
    rows = [line.split(",") for line in e.curve_path.read_text().splitlines()]
    for row in rows[-10:]:  # the servo loses the load: the specimen failed
        row[3] = str(0.3 * float(row[3]))
    e.curve_path.write_text("\n".join(",".join(r) for r in rows) + "\n")
    data = load_experiments(tmp_path)
    e = next(x for x in data.experiments if x.name == "creep_3e6_seed0")
    assert e.fit_end == e.time.size - 10
    r = fit_experiments(tmp_path, law="prony-norton")
    assert r.fit_errors["creep_3e6_seed0"] < 2e-3 and rel(r.params.n, 3.0) < 1e-2
    assert r.predictions["creep_3e6_seed0"].time[-1] == e.time[e.fit_end - 1]  # compared up to the cut


def test_dilatancy_before_the_peak_is_flagged_and_can_be_left_out(tmp_path):
    """Extra lateral expansion near the peak of the rate tests (micro-cracking, not in the law): the
    lateral-strain errors show it, the creep parameters stay with the stress curves, and lateral_range
    leaves it out of the fit."""
    write_synthetic_experiments(tmp_path, TRUE, [0], RATES, CREEP, RELAX, points=150, confined=[0.1])
    for e in load_experiments(tmp_path).experiments:
        if e.kind == "rate" and not e.confined:
            rows = [line.split(",") for line in e.curve_path.read_text().splitlines()]
            for row in rows[1 : e.fit_end + 1]:
                row[2] = repr(float(row[2]) + 0.5 * float(row[1]) * (float(row[3]) / e.peak_stress) ** 6)
            e.curve_path.write_text("\n".join(",".join(r) for r in rows) + "\n")
    for lateral_range, tol in ((1.0, 2e-2), (0.6, 2e-3)):
        r = fit_experiments(tmp_path, lateral_range=lateral_range, law="prony-norton")
        p = r.params
        rate_ref = 5e-22 * p.sigma_ref**3
        assert rel(p.flat()["creep_rate_at_sigma_ref"], rate_ref) < tol and rel(p.n, 3.0) < tol
        assert rel(p.poisson, 0.3) < 1e-3
        lat = r.diagnostics["lateral_strain_error"]
        assert min(lat[k] for k in lat if k.startswith("rate")) > 0.1
        assert max(lat[k] for k in lat if not k.startswith("rate")) < 0.02
    with pytest.raises(FitError, match="lateral_range = 0: expected a fraction"):
        fit_experiments(tmp_path, lateral_range=0, law="prony-norton")


def test_creep_too_slow_to_see_is_reported(tmp_path):
    """A dashpot a million times slower than the holds: the fit cannot identify it and says so."""
    d = TRUE.to_dict()
    d["norton"]["A"] = 5e-28
    write_synthetic_experiments(
        tmp_path, MaterialCard.from_dict(d), [0], [0.01, 1.0], [1e6, 3e6], [], points=120, confined=[1.0]
    )
    r = fit_experiments(tmp_path, law="prony-norton")
    assert any("creep seen is viscoelastic" in n for n in r.diagnostics["notes"])
    assert max(r.fit_errors.values()) < 1e-3  # the rest of the law is still found


HARD = MaterialCard.from_dict(
    {
        "law": "prony-norton",
        "elastic": {"youngs_modulus": 3.0e8, "poisson": 0.3},
        "prony": {"shear_weights": G, "times": TAU, "bulk_weights": G, "bulk_times": TAU},
        "norton": {"A": 7e-7, "n": 0.4, "hardening": 0.5},
        "strength": {"sigma_0": 3.0e6, "rate_0": 0.1, "k": 0.1},
    }
)


def test_recovers_a_strain_hardening_dashpot_with_n_below_one(tmp_path):
    """The law the micro data need (n < 1, α > 0, see coupling/README.md): on its own data the fit finds
    n, α and the creep rate, and the hold-out is exact.  Tolerances: the creep strain of the equation-error
    model integrates A|σ|^n over the samples by the trapezoid rule (~1e-4 here)."""
    write_synthetic_experiments(tmp_path, HARD, [0], RATES, CREEP, RELAX, points=150, confined=[0.1])
    r = fit_experiments(tmp_path, law="prony-norton")
    p, c = r.params, r.card
    assert c.law == "prony-norton" and c.norton.hardening == p.alpha
    assert rel(p.n, 0.4) < 2e-3 and rel(p.alpha, 0.5) < 2e-3
    assert rel(p.A * p.sigma_ref**p.n, 7e-7 * p.sigma_ref**0.4) < 5e-3
    assert rel(p.youngs_modulus, 3e8) < 1e-3 and rel(p.poisson, 0.3) < 1e-3
    assert max(r.fit_errors.values()) < 2e-3
    assert r.holdout["within_target"] and r.holdout["max_rms"] < 2e-3
    assert abs(r.holdout["results"]["creep_2e6_seed0"]["time_error"]) < 1e-2


BR = MaterialCard.from_dict(
    {  # two mechanisms: a fast bond-like branch and a slow hardening one
        "law": "norton-branches",
        "elastic": {"youngs_modulus": 3.0e8, "poisson": 0.3},
        "branches": {"weights": [0.4, 0.3], "rates": [10.0, 0.1], "n": [0.1, 0.4], "hardening": [0.0, 1.0]},
        "strength": {"sigma_0": 3.0e6, "rate_0": 0.1, "k": 0.1},
    }
)


def test_recovers_a_norton_branches_card_with_two_mechanisms(tmp_path):
    """--law norton-branches on the law's own data, two branches with different exponents on the
    dictionary's grids: both found at their (rate, n, α) with their moduli within 2 % (measured 0.3 and
    0.5 %), the equilibrium spring within 0.2 % (measured 6e-5), ν within 1e-3 (measured 3e-5: from the
    confined curve with the moduli fixed).  The equation-error stage takes two backward-Euler sub-steps
    per sample; the other dictionary branches slow enough to be resolved take up that first-order error
    with < 1 % of E (measured 0.5 %); branches faster than the sampling take some modulus too but relax
    within the first sample (glassy E not asserted).  Fit and hold-out errors ~1e-4."""
    write_synthetic_experiments(tmp_path, BR, [0], RATES, CREEP, RELAX, points=150, confined=[0.1])
    r = fit_experiments(tmp_path, law="norton-branches")
    c = r.card
    assert c.law == "norton-branches"
    assert rel(c.elastic.poisson, 0.3) < 1e-3
    E = c.elastic.youngs_modulus
    assert rel(E * (1 - sum(c.branches.weights)), 0.3 * 3e8) < 2e-3
    found = {
        (round(float(np.log10(a)), 6), n, al): E * w
        for w, a, n, al in zip(c.branches.weights, c.branches.rates, *c.branches.exponents)
    }
    assert rel(found.pop((1.0, 0.1, 0.0)), 0.4 * 3e8) < 2e-2
    assert rel(found.pop((-1.0, 0.4, 1.0)), 0.3 * 3e8) < 2e-2
    assert sum(v for (lg, *_), v in found.items() if lg <= 3) < 1e-2 * 3e8
    assert max(r.fit_errors.values()) < 1e-3 and r.holdout["max_rms"] < 2e-3
    assert r.provenance["branch_rate_grid_per_s"][0] <= 0.1 and "tau_grid_s" not in r.provenance
    assert r.provenance["branch_exponent_grid"]["n"][0] == 0.1
    assert "branch_rates_per_s" in r.validity
    assert abs(r.diagnostics["poisson_from_confined_tests"] - 0.3) < 1e-3
    write_card(r, tmp_path / "card.toml")
    back = load_card(tmp_path / "card.toml")
    assert isinstance(back.branches.n, tuple) and back.branches.exponents == c.branches.exponents


@pytest.mark.slow
def test_cli_fit_writes_the_default_branches_card_and_prony_norton_on_request(tmp_path, capsys):
    """`icebond coupling fit DIR --out card.toml [--time-scale S] [--law ...]`: the default law is
    norton-branches; the card goes to real time (branch rates / S), the report beside it."""
    from icebond.coupling.cli import main

    write_synthetic_experiments(tmp_path / "exp", BR, [0], RATES, CREEP, RELAX, points=80, confined=[0.1])
    assert (
        main(["coupling", "fit", str(tmp_path / "exp"), "--out", str(tmp_path / "b.toml"), "--time-scale", "10"]) == 0
    )
    assert "law norton-branches" in capsys.readouterr().out
    b = load_card(tmp_path / "b.toml")
    assert b.law == "norton-branches" and (tmp_path / "b.json").is_file()
    assert (tmp_path / "b_report" / "report.txt").is_file() and (tmp_path / "b_report" / "spectrum.png").is_file()
    micro = fit_experiments(tmp_path / "exp").card.branches.rates
    assert np.allclose(np.array(b.branches.rates) * 10, micro, rtol=1e-12)
    # the other law on request, on the same tests at 30 points a curve (its output-error polish integrates
    # every curve ~750 times: 80 points took 8 s of this test)
    write_synthetic_experiments(tmp_path / "few", BR, [0], RATES, CREEP, RELAX, points=30, confined=[0.1])
    assert (
        main(["coupling", "fit", str(tmp_path / "few"), "--out", str(tmp_path / "p.toml"), "--law", "prony-norton"])
        == 0
    )
    assert load_card(tmp_path / "p.toml").law == "prony-norton"


def test_the_fit_reads_the_time_scale_the_experiments_recorded(tmp_path, capsys):
    """experiments.json's time_scale is the default of the fit's --time-scale (one default, where the
    experiments were run); an index that records none needs the option, in one line."""
    import json

    from icebond.coupling.cli import main

    exp = tmp_path / "exp"
    write_synthetic_experiments(exp, BR, [0], RATES, CREEP, RELAX, points=80, confined=[0.1])
    index = json.loads((exp / "experiments.json").read_text())
    assert index["time_scale"] == 1.0  # synthetic curves are in the card's own time
    index["time_scale"] = 10.0
    (exp / "experiments.json").write_text(json.dumps(index))
    assert main(["coupling", "fit", str(exp), "--out", str(tmp_path / "a.toml")]) == 0
    assert "real time = micro time x 10, the experiments' time_scale 10" in capsys.readouterr().out
    a = load_card(tmp_path / "a.toml")
    assert a.extra["provenance"]["time_scale"] == 10.0
    micro = fit_experiments(exp).card.branches.rates
    assert np.allclose(np.array(a.branches.rates) * 10, micro, rtol=1e-12)
    del index["time_scale"]
    (exp / "experiments.json").write_text(json.dumps(index))
    assert main(["coupling", "fit", str(exp), "--out", str(tmp_path / "b.toml")]) == 2
    err = capsys.readouterr().err
    assert "records no time_scale" in err and "give --time-scale S" in err and "Traceback" not in err
    assert not (tmp_path / "b.toml").exists()
    index["time_scale"] = "200"
    (exp / "experiments.json").write_text(json.dumps(index))
    assert main(["coupling", "fit", str(exp), "--out", str(tmp_path / "c.toml")]) == 2
    assert "time_scale = '200': expected real seconds per micro second" in capsys.readouterr().err


def test_nnls_gives_no_modulus_to_a_column_of_negligible_norm():
    """A column 1e-46 of the others' size, whose direction would take up a residual of 1e-6 of the
    data: scaled to unit norm it got a coefficient of ~1e-6, ~1e40 once scaled back (the confined-only
    fit's E of 4e44 Pa under scipy 1.17). Left out, it gets 0 and the rest is the least-squares solution."""
    from icebond.coupling.fit.branches import _nnls

    rng = np.random.default_rng(3)
    good = rng.uniform(0.5, 1.0, size=(40, 2))
    tiny = rng.normal(size=40)
    tiny -= good @ np.linalg.lstsq(good, tiny, rcond=None)[0]  # orthogonal to the good columns
    tiny /= np.linalg.norm(tiny)
    Phi = np.column_stack([good, 1e-46 * tiny])
    y = good @ [2.0, 0.5] + 1e-6 * tiny
    w = _nnls(Phi, y)
    assert w[2] == 0.0
    assert w[:2] == pytest.approx([2.0, 0.5], rel=1e-10)


@pytest.mark.parametrize("scale, kept", [(1e-9, True), (1e-11, False)])
def test_nnls_keeps_a_small_column_above_the_threshold_and_drops_one_below(scale, kept):
    """NEGLIGIBLE_COLUMN = 1e-10 of the largest norm: a column 10 x above it is a real (if weak)
    branch and must get its own modulus back (3.0, to round-off of 1e-16 / 1e-9 of the scaled
    coefficient); 10 x below it gets none, and the other columns stay the least-squares solution."""
    from icebond.coupling.fit.branches import _nnls

    rng = np.random.default_rng(5)
    good = rng.uniform(0.5, 1.0, size=(40, 2))
    weak = rng.normal(size=40)
    weak -= good @ np.linalg.lstsq(good, weak, rcond=None)[0]
    weak /= np.linalg.norm(weak)
    Phi = np.column_stack([good, scale * weak])
    y = good @ [2.0, 0.5] + 3.0 * scale * weak
    w = _nnls(Phi, y)
    if kept:
        assert w[2] == pytest.approx(3.0, rel=1e-5)
    else:
        assert w[2] == 0.0
    assert w[:2] == pytest.approx([2.0, 0.5], rel=1e-10)


def test_branches_fit_from_confined_tests_alone(tmp_path):
    """No unconfined curve: the moduli and ν are fitted together on the confined ones (variable
    projection); on the law's own data ν within 1e-3 (measured 2e-13) and the curves within 1 %
    (measured 0.025 %; the confined path alone identifies the branches less well)."""
    import json

    write_synthetic_experiments(tmp_path, BR, [0], RATES, CREEP, RELAX, points=100, confined=True)
    index = json.loads((tmp_path / "experiments.json").read_text())
    index["experiments"] = [e for e in index["experiments"] if e["confined"]]
    (tmp_path / "experiments.json").write_text(json.dumps(index))
    r = fit_experiments(tmp_path, holdout=[])
    assert "no unconfined curve" in r.diagnostics["optimizer"]
    assert rel(r.card.elastic.poisson, 0.3) < 1e-3
    assert max(r.fit_errors.values()) < 1e-2


def test_branches_fit_flags_a_dilating_packing_and_takes_nu_from_the_confined_test(tmp_path):
    """The micro packing's lateral strain exceeds half its axial strain (it dilates): every unconfined
    lateral strain doubled (apparent ν = 0.6) is flagged in the notes, while ν still comes out of the
    confined curve (within 1e-2: the lateral rows count at 3 %) and the moduli, fitted on the axial
    stress, are untouched (curves within 3e-3, measured 1.3e-3 with 100 samples a curve)."""
    write_synthetic_experiments(tmp_path, BR, [0], RATES, CREEP, RELAX, points=100, confined=[0.1])
    for e in load_experiments(tmp_path).experiments:
        if not e.confined:
            rows = [line.split(",") for line in e.curve_path.read_text().splitlines()]
            for row in rows[1:]:
                row[2] = repr(2.0 * float(row[2]))
            e.curve_path.write_text("\n".join(",".join(r) for r in rows) + "\n")
    r = fit_experiments(tmp_path)
    assert r.diagnostics["poisson_from_lateral_strain"] == pytest.approx(0.6, rel=1e-6)
    assert any("dilates" in note for note in r.diagnostics["notes"])
    assert abs(r.card.elastic.poisson - 0.3) < 1e-2
    assert max(r.fit_errors.values()) < 3e-3
