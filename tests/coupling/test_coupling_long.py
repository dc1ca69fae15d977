"""Long creep holds of the virtual experiments (``icebond coupling experiments --long``): the
density-scaling check that decides their masses, their reach and cost in experiments.json, and how
the fit reads them."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from icebond.coupling.data import load_experiments
from icebond.coupling.experiments import (
    LONG_DENSITY_TOLERANCE,
    Plan,
    choose_density_scaling,
    density_check,
    run_experiments,
)
from icebond.micro.case import load_case


def _plan(**kw) -> Plan:
    # 1 seed, 2 rates, 3 creep levels held 0.004 s, long holds of 4 s real = 0.02 s micro: ~10 small runs
    return Plan(
        rate_factors=[1.0, 0.25],
        seeds=[0],
        creep_fractions=[0.3, 0.5, 0.7],
        hold_time=0.004,
        scale=0.54,
        end_strain=0.02,
        relaxation=False,
        confined=False,
        long=True,
        long_hold_real=4.0,
        time_scale=200.0,
        long_density_scalings=[3.0, 100.0],
        long_creep_fractions=[0.2, 0.4, 0.6],
        **kw,
    )


@pytest.fixture(scope="module")
def long_set(tmp_path_factory):
    out = tmp_path_factory.mktemp("long")
    lines = []
    path = run_experiments(None, out, plan=_plan(), progress=lines.append)
    return out, json.loads(path.read_text()), lines


def test_long_holds_layout_reach_and_cost(long_set):
    out, data, lines = long_set
    assert data["failed"] == []
    assert any(line.startswith("[experiments] phase 3: 3 long creep holds") for line in lines)
    long = data["long"]
    assert long["hold_real_s"] == 4.0 and long["time_scale"] == 200.0 and long["hold_time_s"] == 0.02
    checks = long["density_checks"]
    assert [c["density_scaling"] for c in checks] == [100.0, 3.0]  # largest first, each once
    for c in checks:
        assert math.isfinite(c["difference"]) and c["passed"] == (c["difference"] < LONG_DENSITY_TOLERANCE)
        assert c["reference"] == checks[0]["reference"] and c["reference"].endswith("_density1")
    assert checks[0]["inertial_number"] > checks[1]["inertial_number"] > 0  # heavier: more inertial
    assert long["density_check"] in checks
    names = {e["name"]: e for e in data["experiments"]}
    assert not any(n.startswith("check_") for n in names)  # the check is not fitted
    longs = [e for e in data["experiments"] if e.get("long")]
    assert len(longs) == 3 and [r["name"] for r in long["runs"]] == [e["name"] for e in longs]
    # the long levels are their own fractions of the slowest rate test's peak, and the density check
    # ran at the middle one (its short hold with the real masses is the reference)
    peak = data["peak_stress_slowest_Pa"]
    assert [e["stress_Pa"] / peak for e in longs] == pytest.approx([0.2, 0.4, 0.6], rel=1e-12)
    ref = load_case(out / "cases" / f"{checks[0]['reference']}.toml")
    assert ref.loading.target_stress == pytest.approx(0.4 * peak, rel=1e-12) and ref.loading.density_scaling == 1.0
    for e, run in zip(longs, long["runs"]):
        case = load_case(out / "cases" / f"{e['name']}.toml")
        assert case.loading.time_step_control == "adaptive"
        assert case.loading.density_scaling == long["density_scaling"]
        assert case.loading.end_time == pytest.approx(e["ramp_time_s"] + 0.02, rel=1e-12)
        # it went on to the hold's end or stopped at the end strain, and says which
        if run["ended_by"] == "hold":
            assert run["hold_reached_s"] == pytest.approx(0.02, rel=1e-3)
        else:
            assert run["final_strain"] >= 0.999 * case.loading.end_strain
        assert run["hold_reached_real_s"] == pytest.approx(200.0 * run["hold_reached_s"], rel=1e-12)
        assert run["steps"] > 0 and run["wall_seconds"] > 0 and run["dt_min_s"] <= run["dt_max_s"]
    # creep only adds strain: five times the hold ends further than the short hold at the same stress
    c_short = np.genfromtxt(out / "runs" / checks[0]["reference"] / "curve.csv", delimiter=",", names=True)
    assert long["runs"][1]["final_strain"] > float(c_short["strain"][-1])


def test_the_fit_reads_long_holds_as_creep_experiments(long_set):
    out, data, _ = long_set
    exps = load_experiments(out).experiments
    longs = [e for e in exps if e.long]
    assert len(longs) == 3 and all(e.kind == "creep" for e in longs)
    # holds of 0.02 s after ramps of ~0.003 s against holds of 0.004 s
    assert max(e.time[-1] for e in longs) > 3 * max(e.time[-1] for e in exps if e.kind == "creep" and not e.long)


def test_the_largest_passing_density_scaling_is_chosen():
    def check(f, passed):
        return {"density_scaling": f, "passed": passed, "difference": 0.01 if passed else 0.05}

    ladder = [check(100.0, False), check(30.0, True), check(10.0, True), check(3.0, True)]
    assert choose_density_scaling(ladder) == (30.0, ladder[1])
    assert choose_density_scaling(ladder[::-1]) == (30.0, ladder[1])  # whatever the order
    # none passed: the real masses, reported with the nearest miss (the smallest factor)
    failed = [check(100.0, False), check(10.0, False)]
    assert choose_density_scaling(failed) == (1.0, failed[1])
    # a check whose scaled run is missing (failed) neither passes nor is a factor
    missing = {"reference": "r", "scaled": "s", "tolerance": 0.02, "passed": False, "why": "a check run is missing"}
    assert choose_density_scaling([missing, check(10.0, True)]) == (10.0, {**check(10.0, True)})
    assert choose_density_scaling([missing]) == (1.0, missing)
    assert choose_density_scaling([]) == (1.0, None)


def test_long_levels_must_be_distinct_fractions(tmp_path):
    for bad in ([], [0.1, 0.1], [0.0, 0.1], [0.5, 1.0]):
        with pytest.raises(ValueError, match=r"Plan.long_creep_fractions = .*expected distinct fractions"):
            run_experiments(None, tmp_path / "x", plan=Plan(long=True, long_creep_fractions=bad))
    assert not (tmp_path / "x").exists()


def test_density_scaling_ladder_rejects_factors_not_above_one(tmp_path):
    for bad in ([10.0, 1.0], [0.5], [math.inf]):
        with pytest.raises(ValueError, match=r"Plan.long_density_scalings = .*expected finite factors > 1"):
            run_experiments(None, tmp_path / "x", plan=Plan(long=True, long_density_scalings=bad))
    assert not (tmp_path / "x").exists()


def test_density_check_measures_the_curve_difference(tmp_path):
    """The check against curves written by hand: a scaled run 1 % off at the end passes, 3 % fails."""

    def run(name, strain, scaling):
        d = tmp_path / name
        d.mkdir()
        t = np.linspace(0.0, 1.0, 11)
        with open(d / "curve.csv", "w") as fh:
            fh.write("time_s,strain,stress_Pa\n" + "".join(f"{a},{b},1.0\n" for a, b in zip(t, strain(t))))
        (d / "summary.json").write_text(
            json.dumps({"density_scaling": scaling, "inertial_number": 1e-5, "steps": 10, "wall_seconds": 1.0})
        )
        return d

    ref = run("ref", lambda t: 0.01 * t, 1.0)
    ok = density_check(ref, run("ok", lambda t: 0.01 * t * (1 + 0.01 * t), 100.0))
    bad = density_check(ref, run("bad", lambda t: 0.01 * t * (1 + 0.03 * t), 100.0))
    assert ok["difference"] == pytest.approx(0.01, rel=1e-9) and ok["passed"]
    assert bad["difference"] == pytest.approx(0.03, rel=1e-9) and not bad["passed"]
    assert density_check(ref, tmp_path / "missing")["passed"] is False


def test_long_options_reject_bad_values(tmp_path, capsys):
    from icebond.coupling import commands

    for argv, words in (
        (["--long-hold", "0"], "--long-hold = 0.0: expected a finite number > 0"),
        (["--time-scale", "-1"], "--time-scale = -1.0: expected a finite number > 0"),
        (["--long-levels", "0.05", "1.5"], "--long-levels = 0.05 1.5: expected distinct fractions"),
        (["--long-levels", "0.1", "0.1"], "--long-levels = 0.1 0.1: expected distinct fractions"),
    ):
        assert commands.main(["experiments", "--out", str(tmp_path / "x"), "--long"] + argv) == 2
        assert words in capsys.readouterr().err
    assert not (tmp_path / "x").exists()


def test_fit_with_long_holds_compares_the_short_time_card(long_set, tmp_path, capsys):
    from icebond.coupling import commands

    out, data, _ = long_set
    card = tmp_path / "card.toml"
    # the experiments record their time scale; the fit reads it (no --time-scale), and refuses another one
    # for a set whose long holds were sized in real time with it
    assert data["time_scale"] == 200.0
    assert commands.main(["fit", str(out), "--out", str(tmp_path / "other.toml"), "--time-scale", "100"]) == 2
    err = capsys.readouterr().err
    assert "--time-scale 100 contradicts" in err and "time_scale = 200" in err and "Traceback" not in err
    assert not (tmp_path / "other.toml").exists()
    assert commands.main(["fit", str(out), "--out", str(card)]) == 0
    printed = capsys.readouterr().out
    assert "long holds (" in printed and "validity time_s" in printed
    assert "real time = micro time x 200, the experiments' time_scale 200" in printed
    cmp = json.loads((tmp_path / "card_report" / "long_creep.json").read_text())
    assert [r["name"] for r in cmp["holds"]] == [r["name"] for r in data["long"]["runs"]]
    # the long holds are a family of their own: their middle level is held out, as is the short holds'
    assert [r["held_out"] for r in cmp["holds"]] == [False, True, False]
    rep = json.loads((tmp_path / "card_report" / "report.json").read_text())
    held = set(rep["holdout"]["experiments"])
    assert cmp["holds"][1]["name"] in held and any(n.startswith("creep_") for n in held)
    v = cmp["validity_time_real_s"]
    # the card's validity reaches as far as its longest fitted curve: here a long hold, beyond the slow
    # rate test that set the short-time card's
    assert v["card"][1] > v["short_card"][1]
    # (from its first sample, one of 500 curve intervals in)
    assert v["card"][1] == pytest.approx(200 * max(r["end_time_s"] for r in cmp["holds"]), rel=5e-3)
    # the card as written (real time, through TOML) predicts each hold replayed in real time as the
    # comparison's micro-time card did
    from icebond.coupling.data import in_reduced_time
    from icebond.coupling.validation import predict
    from icebond.macro.card import load_card

    written = load_card(card)
    holds = {e.name: e for e in load_experiments(out).experiments if e.long}
    for r in cmp["holds"]:
        real = predict(written, in_reduced_time(holds[r["name"]], 200.0, r["name"]))
        assert float(real.axial_strain[-1]) == pytest.approx(r["card_strain"], rel=1e-9)
        assert r["end_time_real_s"] == pytest.approx(float(real.time[-1]), rel=1e-12)
    assert (tmp_path / "card_report" / "long_creep.png").stat().st_size > 5000
    md = (tmp_path / "card_report" / "long_creep.md").read_text()
    assert "| stress (MPa) |" in md and "## What the long holds cost" in md
    for c in data["long"]["density_checks"]:  # every factor tried, with its verdict
        assert f"| x{c['density_scaling']:g} | {c['difference']:.2%} |" in md
    assert f"The long holds ran with x{data['long']['density_scaling']:g} " in md
    assert all(r["name"] in md for r in data["long"]["runs"])
