"""Bad experiment folders stop with one line that names the file, the key or line, and the expectation."""

import json
import shutil

import numpy as np
import pytest

from icebond.coupling.fit import HEADER, FitError, fit_experiments, load_experiments

T = np.linspace(0.0, 0.1, 20)
ROWS = np.column_stack([T, 0.01 * T, 0.003 * T, 3e6 * T, 0 * T, 0 * T])


def write(folder, experiments=None, rows=ROWS, header=",".join(HEADER), **top):
    folder.mkdir(parents=True, exist_ok=True)
    exps = (
        experiments
        if experiments is not None
        else [
            {
                "name": "rate_0.01_seed0",
                "kind": "rate",
                "seed": 0,
                "strain_rate": 0.01,
                "confined": False,
                "curve": "rate_0.01_seed0/curve.csv",
            }
        ]
    )
    index = {"case": "c", "case_sha256": "0" * 64, "icebond_version": "0.1.0", "seeds": [0], "experiments": exps, **top}
    (folder / "experiments.json").write_text(json.dumps(index))
    for e in exps:
        if isinstance(e, dict) and isinstance(e.get("curve"), str):
            p = folder / e["curve"]
            p.parent.mkdir(parents=True, exist_ok=True)
            p.write_text(header + "\n" + "\n".join(",".join(repr(float(v)) for v in r) for r in rows) + "\n")
    return folder


def fails(folder, *fragments):
    with pytest.raises(FitError) as info:
        load_experiments(folder)
    msg = str(info.value)
    assert "\n" not in msg
    for f in fragments:
        assert f in msg, msg
    return msg


def test_a_good_folder_loads(tmp_path):
    data = load_experiments(write(tmp_path / "ok"))
    (e,) = data.experiments
    assert e.kind == "rate" and e.level == 0.01 and e.time.size == 20 and e.fit_end == 20
    assert not e.has_peak  # stress rising to the end: the test stopped before failure
    assert data.temperature_K is None  # written before experiments.json recorded the temperature


def test_the_experiments_temperature_reaches_the_cards_provenance(tmp_path):
    from types import SimpleNamespace

    from icebond.coupling.validation import provenance

    data = load_experiments(write(tmp_path / "cold", temperature_K=238.15))
    assert data.temperature_K == 238.15
    prov = provenance(data, SimpleNamespace(provenance=lambda: {"method": "m"}))
    assert prov["temperature_K"] == 238.15 and prov["method"] == "m"
    assert "temperature_K" not in provenance(
        load_experiments(write(tmp_path / "old")), SimpleNamespace(provenance=dict)
    )


def test_missing_folder_and_index(tmp_path):
    fails(tmp_path / "nope", "nope", "experiments folder not found")
    (tmp_path / "empty").mkdir()
    fails(tmp_path / "empty", "experiments.json", "file not found")
    with pytest.raises(FitError, match="experiments.json: file not found"):
        fit_experiments(tmp_path / "empty")


def test_bad_index(tmp_path):
    f = write(tmp_path / "a")
    (f / "experiments.json").write_text("{not json")
    fails(f, "experiments.json", "not valid JSON")
    fails(write(tmp_path / "b", seeds=[]), "seeds = []", "non-empty list of integers")
    fails(write(tmp_path / "c", case=3), "case = 3", "expected a string")
    fails(write(tmp_path / "d", experiments=[]), "experiments = []")
    base = {"name": "x", "kind": "rate", "seed": 0, "strain_rate": 0.01, "confined": False, "curve": "x.csv"}
    fails(
        write(tmp_path / "e", experiments=[{**base, "kind": "tension"}]),
        "experiment 'x'",
        "kind = 'tension'",
        "rate, creep, relaxation",
    )
    fails(write(tmp_path / "f", experiments=[{**base, "seed": 7}]), "seed = 7", "listed seeds [0]")
    fails(write(tmp_path / "g", experiments=[{**base, "strain_rate": -1.0}]), "strain_rate = -1.0", "> 0")
    no_rate = {k: v for k, v in base.items() if k != "strain_rate"}
    fails(write(tmp_path / "h", experiments=[no_rate]), "key 'strain_rate' is missing")
    relax = {**base, "kind": "relaxation", "strain": 0.004}
    fails(write(tmp_path / "i", experiments=[relax]), "key 'ramp_time_s' is missing")
    fails(write(tmp_path / "j", experiments=[base, base]), "name used twice")
    fails(write(tmp_path / "k", experiments=[{**base, "confined": "no"}]), "confined = 'no'", "true or false")
    fails(write(tmp_path / "l", temperature_K=-3), "temperature_K = -3", "absolute temperature > 0 in K")
    fails(write(tmp_path / "m", temperature_K="cold"), "temperature_K = 'cold'")


def test_bad_curves(tmp_path):
    f = write(tmp_path / "a")
    shutil.rmtree(f / "rate_0.01_seed0")
    fails(f, "rate_0.01_seed0/curve.csv", "curve file not found")
    fails(
        write(tmp_path / "b", header="time,strain,stress"),
        "curve.csv",
        "header = 'time,strain,stress'",
        ",".join(HEADER),
    )
    nan = ROWS.copy()
    nan[7, 3] = np.nan
    fails(write(tmp_path / "c", rows=nan), "curve.csv", "line 9", "axial_stress_Pa = 'nan'", "finite number")
    f = write(tmp_path / "d")
    p = f / "rate_0.01_seed0" / "curve.csv"
    lines = p.read_text().splitlines()
    lines[4] = "0.02,abc,0,1e5,0,0"
    p.write_text("\n".join(lines) + "\n")
    fails(f, "curve.csv", "line 5, axial_strain = 'abc'", "expected a number")
    lines[4] = "0.02,0.001"
    p.write_text("\n".join(lines) + "\n")
    fails(f, "line 5 has 2 values: expected 6")
    back = ROWS.copy()
    back[5, 0] = back[3, 0]
    fails(
        write(tmp_path / "e", rows=back),
        "line 7, time_s = 0.015789473684210527 after 0.021052631578947368",
        "expected increasing times",
    )
    tension = -ROWS
    tension[:, 0] = T
    fails(write(tmp_path / "f", rows=tension), "never positive", "compression positive")
    fails(write(tmp_path / "g", rows=ROWS[:2]), "2 data lines", "at least 3")


def test_fit_level_refusals(tmp_path):
    # unconfined tests with no lateral strain and no confined test: nu is not determined
    rows = ROWS.copy()
    rows[:, 2] = 0.0
    with pytest.raises(FitError, match="Poisson's ratio cannot be determined"):
        fit_experiments(write(tmp_path / "a", rows=rows), law="prony-norton")
    # only creep tests: nothing strain-controlled to fit the relaxation modulus to
    creep = [
        {
            "name": "creep_1e6_seed0",
            "kind": "creep",
            "seed": 0,
            "stress_Pa": 3e5,
            "confined": False,
            "curve": "c/curve.csv",
        }
    ]
    with pytest.raises(FitError, match="no rate or relaxation experiment left to fit"):
        fit_experiments(write(tmp_path / "b", experiments=creep), law="prony-norton")
    with pytest.raises(FitError, match="n_prony = 0: expected an integer >= 1"):
        fit_experiments(write(tmp_path / "c"), n_prony=0, law="prony-norton")
    with pytest.raises(FitError, match="times = "):
        fit_experiments(write(tmp_path / "d"), times=[0.1, -1.0], law="prony-norton")


def test_a_creep_test_that_never_reached_its_level_is_refused(tmp_path):
    """A hold whose stress stays below 90 % of its level (here 89 %, as a servo in a limit cycle left
    the 0.129 MPa hold at 238 K) has no hold to fit: one line naming the curve, the stress reached and
    the level, not an overflow of its residual weights deep in the fit."""
    rows = ROWS.copy()
    rows[:, 3] = np.minimum(3e6 * T, 0.89 * 2e5)
    creep = [
        {
            "name": "creep_0.2MPa_seed0",
            "kind": "creep",
            "seed": 0,
            "stress_Pa": 2e5,
            "confined": False,
            "curve": "c/curve.csv",
        }
    ]
    fails(
        write(tmp_path / "low", experiments=creep, rows=rows),
        "c/curve.csv",
        "at most 178000 = 89.0% of the creep level 200000 Pa",
        "at least 90 %",
    )
    rows[:, 3] = np.minimum(3e6 * T, 0.91 * 2e5)
    (e,) = load_experiments(write(tmp_path / "held", experiments=creep, rows=rows)).experiments
    assert e.fit_end == 20


def test_lateral_strain_may_be_undefined_after_failure_but_not_where_it_is_fitted(tmp_path):
    # micro writes lateral_strain = nan once the specimen has come apart (after the peak)
    rows = ROWS.copy()
    rows[12:, 3] = 1e5  # the stress drops after sample 11: the peak is there
    rows[13:, 2] = np.nan  # the fragments' "lateral strain" is withdrawn after the drop
    (e,) = load_experiments(write(tmp_path / "ok", rows=rows)).experiments
    assert e.fit_end == 12 and np.isfinite(e.lateral_strain[: e.fit_end]).all()
    rows[5, 2] = np.nan  # but within the fitted part it is needed
    fails(
        write(tmp_path / "bad", rows=rows),
        "curve.csv",
        "line 7, lateral_strain = nan within the part to fit",
        "first 12 samples",
    )
