"""The temperature-dependent card (coupling/fit/temperature.py): time-temperature superposition fitted to
synthetic sets whose rates are shifted by known factors, in the layout `icebond coupling experiments
--temperatures` writes; and one tiny real run of that command.

The synthetic sets are written by the law itself (coupling/synthetic.py) from a two-mechanism
norton-branches card whose branches lie on the fit's dictionary grid at the reference (20 samples per
curve, no noise: half the cost of 40, and the shifts come out as well, within 0.6 %). The fit is the
master curve: one card on all temperatures' curves in reduced time, the shifts minimising its fit cost.
What limits the recovered shifts is not noise (there is none) but the fitted card's small bias on short
curves: the shifts come out within 0.03-0.56 % (measured) and Q within 0.02 % (77.99 vs 78 kJ/mol). The
1-D shift fit of a card from the reference alone, which this fit replaced, was 2.2 % off on 40-sample
curves and misses by 31 % where the reference's rates do not show a mechanism that another
temperature's do (the narrow-span test below, on 40 samples: 20 leave that fit 1.7 % off).
"""

import json
import math

import numpy as np
import pytest

from icebond.coupling.data import FitError
from icebond.coupling.experiments.temperature_set import INDEX, folder_name, is_temperature_set
from icebond.coupling.fit import fit_experiments, load_experiments, write_card
from icebond.coupling.fit.temperature import R_GAS, fit_temperatures
from icebond.coupling.synthetic import simulate, write_synthetic_temperature_set
from icebond.coupling.timescale import shift_rates, to_real_time
from icebond.macro.card import MaterialCard, load_card

TRUE = MaterialCard.from_dict(
    {  # a fast bond-like branch and a slow hardening one, on the dictionary grid
        "law": "norton-branches",
        "elastic": {"youngs_modulus": 3.0e8, "poisson": 0.3},
        "branches": {"weights": [0.4, 0.3], "rates": [10.0, 0.1], "n": [0.1, 0.4], "hardening": [0.0, 1.0]},
        "strength": {"sigma_0": 3.0e6, "rate_0": 0.1, "k": 0.1},
    }
)
TEMPS, T_REF, Q_TRUE = [248.15, 263.15, 273.15], 263.15, 7.8e4
SET = dict(seeds=[0], rates=[0.01, 0.1, 1.0], creep_stresses=[2e6], relax_strains=[0.004], points=20, confined=False)


def arrhenius(Q, T_ref=T_REF):
    return lambda T: math.exp(-Q / R_GAS * (1.0 / T - 1.0 / T_ref))


def two_regimes(T):
    """Cuffey & Paterson's ice: 60 kJ/mol below the reference, 115 kJ/mol above (the micro bond's)."""
    return arrhenius(6.0e4)(T) if T <= T_REF else arrhenius(1.15e5)(T)


def rel(a, b):
    return abs(a / b - 1.0)


@pytest.fixture(scope="module")
def arrhenius_fit(tmp_path_factory):
    folder = tmp_path_factory.mktemp("arrhenius")
    shift = arrhenius(Q_TRUE)
    write_synthetic_temperature_set(folder, TRUE, TEMPS, shift, T_REF, creep_factors=[shift(T) for T in TEMPS], **SET)
    return folder, fit_temperatures(folder)


@pytest.fixture(scope="module")
def two_regime_fit(tmp_path_factory):
    folder = tmp_path_factory.mktemp("two_regimes")
    write_synthetic_temperature_set(folder, TRUE, TEMPS, two_regimes, T_REF, **SET)
    return folder, fit_temperatures(folder)


def test_reduced_time_is_the_shifted_card():
    """shift_rates(card, a) at times t/a is the card at times t (the law in reduced time ξ = a t): the
    same steps, the rates x a and the steps / a, equal to round-off."""
    t = np.linspace(0.0, 0.5, 120)
    strain = 0.02 * np.sin(3.0 * t) ** 2
    a = 0.137
    base = simulate(TRUE, t, strain=strain)
    shifted = simulate(shift_rates(TRUE, a), t / a, strain=strain)
    assert np.allclose(shifted.axial_stress, base.axial_stress, rtol=1e-9, atol=1e-9 * base.axial_stress.max())
    assert shift_rates(TRUE, 1.0) is TRUE
    with pytest.raises(ValueError, match=r"shift factor 0.0: expected a finite factor > 0"):
        shift_rates(TRUE, 0.0)


def test_recovers_the_arrhenius_energy_and_chooses_arrhenius(arrhenius_fit):
    """Q within 1 % (measured 0.013 %); the shifts within 2 % (measured 0.28 and 0.39 %: the tolerance
    is the narrow-span test's, where the 40-sample bias reaches 0.8 %); the fit converged (measured 2
    sweeps) with no note; Arrhenius kept because it costs < 1e-3 over the fitted shifts (measured 2.2e-4),
    far inside the rule's 1 %; every curve under the card's law within 2 % (measured 0.37 %)."""
    _, r = arrhenius_fit
    assert r.reference == T_REF and r.law.law == "arrhenius" and r.table["converged"]
    assert "notes" not in r.table and not any(s.note for s in r.shifts.values())
    assert rel(r.law.activation_energy, Q_TRUE) < 0.01
    for T in TEMPS:
        assert rel(r.shifts[T].a, arrhenius(Q_TRUE)(T)) < 0.02
    assert max(a - f for a, f in zip(r.law.rms_arrhenius, r.law.rms_fitted)) < 1e-3
    assert max(max(e.values()) for e in r.card_errors.values()) < 0.02
    # the bond factors recorded for the comparison give the bond's own Q back by the same least squares
    assert rel(r.table["bond_activation_energy_apparent_J_per_mol"], Q_TRUE) < 1e-9


def test_holdout_temperature_is_predicted_on_good_data(arrhenius_fit):
    """The middle temperature (here the reference) predicted by a card from 248 and 273 K alone: the
    master curve of the two at 273 K (where the branch rates, 36.9 and 0.37 1/s, lie between the
    dictionary's grid points), shifted by the Arrhenius line through them: within the 10 % target with a
    margin (measured 0.98 % at worst; asserted < 3 %)."""
    _, r = arrhenius_fit
    h = r.holdout
    assert h["temperature_K"] == 263.15 and h["fitted_from_K"] == [248.15, 273.15]
    assert h["base_temperature_K"] == 273.15 and h["law"] == "arrhenius"
    assert h["within_target"] and h["max_rms"] < 0.03
    assert set(h["experiments"]) == {e.name for e in r.holdout_experiments}


def test_two_regimes_choose_the_table_and_reproduce_the_shifts(two_regime_fit):
    """Different Q below and above the middle: one Arrhenius line misses both ends (by 0.4 and 0.7 in
    ln a): 5.6 % more mean RMS (measured), far more than the rule's 1 %, so the table is chosen; its
    shifts are the fitted ones, within 2 % of the truth (measured 0.56 % at 248 K, 0.03 % at 273 K)."""
    _, r = two_regime_fit
    assert r.law.law == "table" and "> 0.01" in r.law.reason
    table = r.law.table()
    assert table["temperatures"] == TEMPS and table["shift"][1] == 1.0
    for T, s in zip(TEMPS, table["shift"]):
        assert rel(s, two_regimes(T)) < 0.02
    assert "bond_shift" not in r.table  # a set without micro runs has no bond factors


@pytest.mark.slow
def test_master_curve_recovers_large_shifts_where_the_1d_fit_misses(tmp_path):
    """The failure mode of the micro quick set, on synthetic data: 3 rates over one decade (0.03-0.3 1/s),
    rate tests only, the bond's own shifts 0.19 and 6.85 (Cuffey & Paterson's two regimes), and a bond-like
    branch (n = 0.1, rate 1 1/s) that switches near 0.6 1/s: above the reference's rates, inside 248 K's
    reduced window (0.16-1.6 1/s). A card fitted at the reference alone cannot know that branch, so the
    1-D shift fit of 248 K against it compensates with a wrong a (measured 31 % low; asserted > 15 %).
    The master curve's card sees the branch in 248 K's curves and recovers both shifts within 2 %
    (measured 0.6 % and 0.8 %: noise-free, what is left is the 40-sample curves' and the dictionary's
    equation-error bias; 1.4 and 1.7 % on 20-sample curves, too close to the tolerance, hence 40 here),
    and the middle temperature is predicted within the 10 % target (measured 6.0 %)."""
    from icebond.coupling.fit.temperature import fit_shifts

    card = MaterialCard.from_dict(
        TRUE.to_dict()
        | {"branches": {"weights": [0.4, 0.3], "rates": [1.0, 0.01], "n": [0.1, 0.4], "hardening": [0.0, 1.0]}}
    )
    write_synthetic_temperature_set(
        tmp_path,
        card,
        TEMPS,
        two_regimes,
        T_REF,
        **dict(SET, rates=[0.03, 0.1, 0.3], creep_stresses=[], relax_strains=[], points=40),
    )
    data = {T: load_experiments(tmp_path / folder_name(T)).experiments for T in TEMPS}
    old = fit_shifts(fit_experiments(tmp_path / folder_name(T_REF), holdout=[]).card, data, T_REF)
    assert rel(old[248.15].a, two_regimes(248.15)) > 0.15
    r = fit_temperatures(tmp_path)
    assert r.table["method"] == "master-curve" and r.table["converged"]
    for T in TEMPS:
        assert rel(r.shifts[T].a, two_regimes(T)) < 0.02
    lo, hi = r.table["reduced_strain_rate_per_s"]  # the union of the three windows: 0.0044-1.6 1/s
    assert math.isclose(lo, 0.03 / two_regimes(273.15), rel_tol=0.03)
    assert math.isclose(hi, 0.3 / two_regimes(248.15), rel_tol=0.03)
    assert r.holdout["within_target"]
    # neighbours' reduced windows overlap (1 decade of rate, shifts 0.72 and 0.84 decades apart): no note;
    # the hold-out's 248 and 273 K (1.56 decades apart) do not, and its notes say so
    assert not r.table.get("notes")
    assert (
        len(r.holdout["notes"]) == 1
        and "248.15 K and 273.15 K: the reduced-rate windows do not overlap" in r.holdout["notes"][0]
    )


def test_a_shift_beyond_the_search_limit_gets_the_note(arrhenius_fit, monkeypatch):
    """A start two decades below the true a(273 K) = 2.8: the bracket is re-centred and doubled towards
    the truth but stops SHIFT_MOVE_DECADES (1) from the start, so the shift is left at that limit
    (0.28) and the note says no shift was found (a fit that ends inside the limit has none: the
    fixtures' tables have no notes)."""
    from icebond.coupling.fit import temperature as ft

    folder, _ = arrhenius_fit
    sets = {T: load_experiments(folder / folder_name(T)) for T in (263.15, 273.15)}
    truth = math.log(arrhenius(Q_TRUE)(273.15))
    monkeypatch.setattr(ft, "MAX_ITERATIONS", 1)
    start = truth - 2 * math.log(10.0)
    monkeypatch.setattr(ft, "initial_shifts", lambda *a, **k: ({263.15: 0.0, 273.15: start}, "test"))
    m = ft.master_curve(sets, 263.15, "norton-branches", {}, folder)
    assert m.at_limit == [273.15] and "edge of the searched range" in m.note(273.15)
    assert m.note(263.15) is None
    assert math.isclose(m.ln_a[273.15], start + math.log(10.0), abs_tol=0.01)


def test_card_round_trip_and_the_macro_level_reads_the_same_shifts(arrhenius_fit, two_regime_fit, tmp_path):
    """[temperature] in the fixed format, [temperature_fit] beside it; TOML and JSON read back equal; the
    base card's law is unchanged by the table, and a card without it stays as it was. Where the macro
    level's parser has landed, its a_T at the fitted temperatures is the fit's (1e-12)."""
    for name, (_, r) in (("arr", arrhenius_fit), ("table", two_regime_fit)):
        paths = write_card(r, tmp_path / f"{name}.toml")
        back = [load_card(p) for p in paths]
        for b in back:
            d = b.to_dict()
            assert d["temperature"] == r.law.table()
            assert d["temperature_fit"]["holdout"]["within_target"] == r.holdout["within_target"]
            assert b.branches == r.base.card.branches and b.elastic == r.base.card.elastic
        assert list(r.law.table()) == (
            ["reference", "law", "activation_energy", "range"]
            if name == "arr"
            else ["reference", "law", "temperatures", "shift", "range"]
        )
        assert "temperature" not in r.base.card.to_dict()
        # --time-scale: the rates go to real time, the dimensionless shifts stay
        real = to_real_time(back[0], 200.0)
        assert real.to_dict()["temperature"] == r.law.table()
        assert np.allclose(np.array(real.branches.rates) * 200.0, back[0].branches.rates, rtol=1e-12)
        if getattr(back[0], "temperature", None) is not None:
            for T in TEMPS:
                assert math.isclose(back[0].temperature.shift_factor(T), math.exp(float(r.law.ln_a(T))), rel_tol=1e-12)


@pytest.mark.slow
def test_cli_reports_a_failed_holdout_where_superposition_breaks(tmp_path, capsys, monkeypatch):
    """The middle temperature's material is 1.5x stiffer (no shift factor maps it onto the others): the
    card built from 248 and 273 K predicts it up to 33 % off (measured, 16 samples per curve), above the
    10 % target, and the command says so (reported, not enforced, as the rate hold-out). --time-scale
    leaves [temperature]."""
    from icebond.coupling.cli import main
    from icebond.coupling.fit import temperature as fit_temperature

    # one sweep: what is asserted (the hold-out's failure and its report, the bounded search) is there
    # after the first; the second only refines shifts that fit nothing
    monkeypatch.setattr(fit_temperature, "MAX_ITERATIONS", 1)
    stiff = MaterialCard.from_dict(TRUE.to_dict() | {"elastic": {"youngs_modulus": 4.5e8, "poisson": 0.3}})
    write_synthetic_temperature_set(
        tmp_path / "exp",
        {248.15: TRUE, 263.15: stiff, 273.15: TRUE},
        TEMPS,
        arrhenius(Q_TRUE),
        T_REF,
        **dict(SET, points=16),
    )
    assert (
        main(["coupling", "fit", str(tmp_path / "exp"), "--out", str(tmp_path / "c.toml"), "--time-scale", "10"]) == 0
    )
    out = capsys.readouterr().out
    assert "at 263.15 K from the other temperatures" in out and "ABOVE" in out
    card = load_card(tmp_path / "c.toml")
    table = card.to_dict()["temperature_fit"]
    hold = table["holdout"]
    assert not hold["within_target"] and hold["max_rms"] > 0.15
    # no rate-curve offset here, and the 1-D fits against the stiff reference's card land at a ~ 1e-3 and
    # 3e5 (measured before the clamp): the start is clamped to 3 decades, the joint fit moves a decade at most
    assert table["shift_initial_method"].startswith("1-D shift fits")
    assert all(1e-3 * (1 - 1e-9) <= a <= 1e3 * (1 + 1e-9) for a in table["shift_initial"])
    assert all(1e-4 <= a <= 1e4 for a in table["shift_fitted"])
    assert card.extra["provenance"]["time_scale"] == 10.0
    assert card.to_dict()["temperature"]["reference"] == 263.15
    # the report: the base fit's figures, the shift plot, the held-out temperature's curves, the entries
    names = {p.name for p in (tmp_path / "c_report").iterdir()}
    assert {"temperature_shift.png", "spectrum.png", "report.json", "report.txt"} <= names
    assert sum(n.startswith("temperature_holdout_T263.15K_") for n in names) == 5  # 3 rates, creep, relaxation
    rep = json.loads((tmp_path / "c_report" / "report.json").read_text())
    assert rep["temperature"]["temperature_fit"]["holdout"]["max_rms"] == hold["max_rms"]
    assert set(rep["temperature"]["shift_fits"]) == {"248.15", "263.15", "273.15"}
    text = (tmp_path / "c_report" / "report.txt").read_text()
    assert "temperature hold-out: 263.15 K" in text and "ABOVE the target" in text
    # each temperature's folder is still an ordinary experiments folder (what `icebond coupling fit` does
    # with one is tests/coupling/test_coupling_fit.py's): the fit of one temperature has no [temperature]
    assert not is_temperature_set(tmp_path / "exp" / "T248.15K")
    assert "temperature" not in fit_experiments(tmp_path / "exp" / "T248.15K").card.to_dict()


def _index(folder, temps):
    folder.mkdir(parents=True, exist_ok=True)
    (folder / INDEX).write_text(
        json.dumps(
            {
                "case": "x",
                "reference_temperature_K": 263.15,
                "temperatures": [
                    {"temperature_K": T, "folder": folder_name(T) if isinstance(T, float) else "x"} for T in temps
                ],
            }
        )
    )
    return folder


@pytest.mark.parametrize(
    "temps, message",
    [
        (
            [263.15, 273.15],
            r"temperature_K = \[263.15, 273.15\]: 2 temperature\(s\): expected at least 3 distinct "
            r"temperatures \(the temperature fit holds the middle one out",
        ),
        (
            [248.15, 263.15, 263.15],
            r"temperature_K = \[248.15, 263.15, 263.15\]: 263.15 K given twice: expected "
            r"distinct temperatures",
        ),
        ([-5.0, 263.15, 273.15], r"-5.0 K: expected absolute temperatures > 0 K"),
    ],
)
def test_bad_temperature_sets_give_one_line(tmp_path, temps, message):
    with pytest.raises(FitError, match=message) as exc:
        fit_temperatures(_index(tmp_path / "set", temps))
    assert "\n" not in str(exc.value)


def test_bad_temperatures_of_the_experiments_command_give_one_line(tmp_path, capsys):
    """Checked before anything runs: non-positive, repeated, a single temperature."""
    from icebond.coupling.cli import main
    from icebond.coupling.experiments import run_experiments

    for args, message in (
        (["263.15", "0"], "--temperatures = [263.15, 0.0]: 0.0 K: expected absolute temperatures > 0 K"),
        (["263.15", "263.15"], "--temperatures = [263.15, 263.15]: 263.15 K given twice"),
        (["263.15"], "--temperatures = [263.15]: 1 temperature(s): expected at least 2"),
    ):
        assert main(["coupling", "experiments", "--out", str(tmp_path / "e"), "--temperatures", *args]) == 2
        err = capsys.readouterr().err.strip()
        assert message in err and "\n" not in err
    with pytest.raises(FitError, match=r"temperatures = \[250, 250.0\]: 250 K given twice"):
        run_experiments(None, tmp_path / "e", temperatures=[250, 250.0])
    assert not (tmp_path / "e").exists()


def test_experiments_at_two_temperatures_one_farm(tmp_path):
    """A tiny real set (1 seed, 2 rates, 1 creep level, 0.02 strain, scale 0.54: 6 runs of ~1 s): the
    layout, the temperature of every run, each temperature's creep level from its own rate tests, and the
    physics: the bonds creep 20x faster at 273 K than at 253 K (Cuffey & Paterson), so at the slow rate
    the warm specimen carries far less stress at the same strain (measured 24x less at 2 %; asserted
    < 1/3: the skeleton, which does not depend on temperature, carries a part of the load)."""
    from icebond.coupling.experiments import Plan, run_experiments
    from icebond.micro.laws.ice_temperature import creep_factor

    plan = Plan(
        rate_factors=[1.0, 0.25],
        seeds=[0],
        creep_fractions=[0.5],
        hold_time=0.005,
        scale=0.54,
        end_strain=0.02,
        relaxation=False,
        confined=False,
    )
    temps = [273.15, 253.15]
    path = run_experiments(None, tmp_path, plan=plan, temperatures=temps, progress=lambda s: None)
    assert path == tmp_path / "temperatures.json"
    index = json.loads(path.read_text())
    assert [e["folder"] for e in index["temperatures"]] == ["T253.15K", "T273.15K"]
    assert index["reference_temperature_K"] == 263.15
    stress_at = {}
    for entry in index["temperatures"]:
        T, sub = entry["temperature_K"], tmp_path / entry["folder"]
        data = json.loads((sub / "experiments.json").read_text())
        assert data["temperature_K"] == T and data["failed"] == []
        assert len(data["experiments"]) == 3
        for e in data["experiments"]:
            s = json.loads((sub / e["curve"]).parent.joinpath("summary.json").read_text())
            assert s["temperature_K"] == T and s["creep_temperature_factor"] == entry["creep_temperature_factor"]
        bond = index["bond"]
        assert math.isclose(
            entry["creep_temperature_factor"],
            creep_factor(
                T,
                bond["reference_temperature_K"],
                bond["activation_energy_J_per_mol"],
                bond["activation_switch_temperature_K"],
            ),
            rel_tol=1e-12,
        )
        creep = [e for e in data["experiments"] if e["kind"] == "creep"]
        assert math.isclose(creep[0]["stress_Pa"], 0.5 * data["peak_stress_slowest_Pa"], rel_tol=1e-12)
        exps = load_experiments(sub).experiments  # the format the fit reads
        slow = min((e for e in exps if e.kind == "rate"), key=lambda e: e.level)
        stress_at[T] = float(np.interp(0.015, slow.axial_strain, slow.axial_stress))
    assert stress_at[273.15] < stress_at[253.15] / 3
    # restartable: a second call finds every run finished
    again = run_experiments(None, tmp_path, plan=plan, temperatures=temps, progress=lambda s: None)
    assert json.loads(again.read_text())["temperatures"] == index["temperatures"]
