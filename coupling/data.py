"""The experiment data of a fit: the folder written by the runner, read and checked.

    data = load_experiments("runs/pe_experiments")   # DIR/experiments.json and every curve it names
    data.experiments[0].part("axial_stress")          # the fitted part (before the peak / the failure)

``Experiment`` holds one curve (compression positive) with its metadata and the part that is fitted;
``ExperimentSet`` the whole folder with what the card's provenance records.  Every problem stops with
one ``FitError`` line naming the file, the key or line, the value and what was expected.  The format is
in ``coupling/README.md`` ("Input: the experiments folder").  Nothing here fits: the fitting modules
(:mod:`coupling.fit.common`, :mod:`coupling.fit.prony_norton`, :mod:`coupling.fit.branches`) and the
validation (:mod:`coupling.validation`) take these objects.
"""

from __future__ import annotations

import csv
import hashlib
import json
import math
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from icebond.common.schema import is_finite_number as is_number

from .kinds import KINDS

HEADER = ("time_s", "axial_strain", "lateral_strain", "axial_stress_Pa", "lateral_stress_Pa", "broken_bonds")

LEVEL_KEY = {k.name: k.level_key for k in KINDS.values()}  # kind -> its level in experiments.json


class FitError(ValueError):
    """Bad experiment data or a fit that cannot be made (message: one line naming file, key, value)."""


@dataclass
class Experiment:
    """One virtual experiment: its metadata and its curve (compression positive)."""

    name: str
    kind: str  # a name of coupling.kinds.KINDS: rate | creep | relaxation
    seed: int
    confined: bool
    level: float  # strain_rate (1/s), stress_Pa or strain
    ramp_time_s: float | None
    curve_path: Path
    time: np.ndarray
    axial_strain: np.ndarray
    lateral_strain: np.ndarray
    axial_stress: np.ndarray
    lateral_stress: np.ndarray
    broken_bonds: np.ndarray
    fit_end: int = 0  # samples [0, fit_end) are fitted/compared (before the peak for rate tests)
    has_peak: bool = False  # a rate test that went past its peak (the peak is a strength)
    holdout: bool = False
    long: bool = False  # a long creep hold (experiments --long)

    @property
    def control(self) -> str:
        return KINDS[self.kind].control

    @property
    def group(self) -> tuple:
        """Experiments repeated over seeds share a group: (kind, confined, level)."""
        return (self.kind, self.confined, self.level)

    @property
    def label(self) -> str:
        return group_label(self.group)

    def part(self, name: str) -> np.ndarray:
        return getattr(self, name)[: self.fit_end]

    @property
    def peak_stress(self) -> float:
        return float(np.max(self.axial_stress[: self.fit_end]))


def in_reduced_time(e: Experiment, a: float, name: str) -> Experiment:
    """The experiment as one at the reference temperature, for a material whose rates at its own
    temperature are ``a`` x the reference's (time–temperature superposition): the same curve in reduced
    time ξ = a t, i.e. its times and ramp time x a and a rate test's strain rate / a; stresses, strains,
    the fitted part and the seed unchanged. ``name``: unique among the experiments it is pooled with."""
    if not (a > 0 and math.isfinite(a)):
        raise FitError(f"{e.name}: shift factor {a!r}: expected a finite factor > 0")
    return replace(
        e,
        name=name,
        time=e.time * a,
        level=e.level / a if KINDS[e.kind].level_is_rate else e.level,
        ramp_time_s=None if e.ramp_time_s is None else e.ramp_time_s * a,
    )


def level_name(x: float) -> str:
    """0.01 -> '0.01', 2e6 -> '2e6', 1e-5 -> '1e-5' (how the runner names levels)."""
    s = f"{x:g}"
    if "e" in s:
        mant, ex = s.split("e")
        s = f"{mant}e{int(ex)}"
    return s


def group_label(group) -> str:
    kind, confined, level = group
    return f"{'confined ' if confined else ''}{kind} {LEVEL_KEY[kind]}={level:g}"


@dataclass
class ExperimentSet:
    folder: Path
    case: str
    case_sha256: str
    icebond_version: str
    seeds: list[int]
    experiments: list[Experiment]
    sha256: str  # of experiments.json
    temperature_K: float | None = None  # the runs' temperature (absent in files written before it)
    time_scale: float | None = None  # real s per micro s the experiments were run for (None: not recorded)

    @property
    def long(self) -> bool:
        """The set holds long creep holds (their real durations were sized with time_scale)."""
        return any(e.long for e in self.experiments)


def load_experiments(folder) -> ExperimentSet:
    """Read and check ``folder/experiments.json`` and every curve it names (FitError on the first problem)."""
    folder = Path(folder)
    index = folder / "experiments.json"
    if not folder.is_dir():
        raise FitError(f"{folder}: experiments folder not found (expected a folder with experiments.json)")
    if not index.is_file():
        raise FitError(f"{index}: file not found (expected the experiment index written by the runner)")
    raw = index.read_bytes()
    try:
        data = json.loads(raw.decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise FitError(f"{index}: not valid JSON: {exc}") from None
    if not isinstance(data, dict):
        raise FitError(
            f"{index}: expected a JSON object with keys case, case_sha256, icebond_version, "
            f"seeds, experiments; got {type(data).__name__}"
        )
    for key in ("case", "case_sha256", "icebond_version"):
        if key not in data:
            raise FitError(f"{index}: key '{key}' is missing (expected a string)")
        if not isinstance(data[key], str):
            raise FitError(f"{index}: {key} = {data[key]!r}: expected a string")
    seeds = data.get("seeds")
    if not isinstance(seeds, list) or not seeds or any(not is_int(s) for s in seeds):
        raise FitError(f"{index}: seeds = {seeds!r}: expected a non-empty list of integers")
    if len(set(seeds)) != len(seeds):
        raise FitError(f"{index}: seeds = {seeds!r}: expected distinct seeds")
    exps = data.get("experiments")
    if not isinstance(exps, list) or not exps:
        raise FitError(f"{index}: experiments = {exps!r}: expected a non-empty list of experiments")
    out, names = [], set()
    for i, e in enumerate(exps):
        out.append(_experiment(index, i, e, seeds, names))
    temp = data.get("temperature_K")
    if temp is not None and not (is_number(temp) and temp > 0):
        raise FitError(f"{index}: temperature_K = {temp!r}: expected an absolute temperature > 0 in K")
    scale = data.get("time_scale")
    if scale is not None and not (is_number(scale) and 0 < scale < math.inf):
        raise FitError(f"{index}: time_scale = {scale!r}: expected real seconds per micro second, a number > 0")
    return ExperimentSet(
        folder,
        data["case"],
        data["case_sha256"],
        data["icebond_version"],
        [int(s) for s in seeds],
        out,
        hashlib.sha256(raw).hexdigest(),
        None if temp is None else float(temp),
        None if scale is None else float(scale),
    )


def is_int(v) -> bool:
    """An int that is not a bool (JSON true/false are not integers here)."""
    return isinstance(v, int) and not isinstance(v, bool)


def _experiment(index: Path, i: int, e, seeds, names) -> Experiment:
    where = f"{index}: experiments[{i}]"
    if not isinstance(e, dict):
        raise FitError(f"{where} = {e!r}: expected an object")
    for key in ("name", "kind", "seed", "confined", "curve"):
        if key not in e:
            raise FitError(f"{where}: key '{key}' is missing")
    name = e["name"]
    if not isinstance(name, str) or not name:
        raise FitError(f"{where}.name = {name!r}: expected a non-empty string")
    where = f"{index}: experiment {name!r}"
    if name in names:
        raise FitError(f"{where}: name used twice: expected unique experiment names")
    names.add(name)
    kind = e["kind"]
    if kind not in LEVEL_KEY:
        raise FitError(f"{where}: kind = {kind!r}: expected one of {', '.join(LEVEL_KEY)}")
    if not is_int(e["seed"]) or e["seed"] not in seeds:
        raise FitError(f"{where}: seed = {e['seed']!r}: expected one of the listed seeds {seeds}")
    if not isinstance(e["confined"], bool):
        raise FitError(f"{where}: confined = {e['confined']!r}: expected true or false")
    key = LEVEL_KEY[kind]
    if key not in e:
        raise FitError(f"{where}: key '{key}' is missing (a {kind} experiment needs it)")
    level = e[key]
    if not is_number(level) or level <= 0:
        raise FitError(f"{where}: {key} = {level!r}: expected a finite number > 0 (compression positive)")
    ramp = None
    if KINDS[kind].needs_ramp:
        if "ramp_time_s" not in e:
            raise FitError(f"{where}: key 'ramp_time_s' is missing (a {kind} experiment needs it)")
        ramp = e["ramp_time_s"]
        if not is_number(ramp) or ramp < 0:
            raise FitError(f"{where}: ramp_time_s = {ramp!r}: expected a finite number >= 0")
        ramp = float(ramp)
    if not isinstance(e["curve"], str) or not e["curve"]:
        raise FitError(f"{where}: curve = {e['curve']!r}: expected a path relative to the folder")
    long = e.get("long", False)
    if not isinstance(long, bool) or (long and not KINDS[kind].may_be_long):
        holding = " or ".join(k.name for k in KINDS.values() if k.may_be_long)
        raise FitError(f"{where}: long = {long!r}: expected true (a {holding} experiment's long hold) or false")
    path = index.parent / e["curve"]
    cols = read_curve(path)
    exp = Experiment(name, kind, int(e["seed"]), e["confined"], float(level), ramp, path, *cols, long=long)
    _mark_fitted_part(exp)
    return exp


def read_curve(path: Path):
    """The six columns of a curve.csv (header checked, every value finite, time increasing).

    lateral_strain may be NaN: the micro runs write NaN once the specimen has come apart (the lateral
    strain of fragments means nothing); the fitted part must have it (checked in _mark_fitted_part)."""
    if not path.is_file():
        raise FitError(f"{path}: curve file not found")
    with open(path, newline="", encoding="utf-8") as fh:
        rows = list(csv.reader(fh))
    if not rows:
        raise FitError(f"{path}: empty file; expected the header {','.join(HEADER)}")
    header = tuple(c.strip() for c in rows[0])
    if header != HEADER:
        raise FitError(f"{path}: header = {','.join(header)!r}: expected {','.join(HEADER)!r}")
    values = np.empty((len(rows) - 1, len(HEADER)))
    for r, row in enumerate(rows[1:], start=2):
        if len(row) != len(HEADER):
            raise FitError(f"{path}: line {r} has {len(row)} values: expected {len(HEADER)}")
        for c, text in enumerate(row):
            try:
                v = float(text)
            except ValueError:
                raise FitError(f"{path}: line {r}, {HEADER[c]} = {text!r}: expected a number") from None
            if not math.isfinite(v) and not (HEADER[c] == "lateral_strain" and v != v):
                raise FitError(f"{path}: line {r}, {HEADER[c]} = {text!r}: expected a finite number")
            values[r - 2, c] = v
    if values.shape[0] < 3:
        raise FitError(f"{path}: {values.shape[0]} data lines: expected at least 3")
    t = values[:, 0]
    bad = np.nonzero(np.diff(t) <= 0)[0]
    if bad.size:
        k = int(bad[0]) + 1
        raise FitError(
            f"{path}: line {k + 2}, time_s = {float(t[k])!r} after {float(t[k - 1])!r}: expected increasing times"
        )
    if values[:, 3].max() <= 0 or values[:, 1].max() <= 0:
        raise FitError(
            f"{path}: axial_stress_Pa and axial_strain are never positive: expected compression "
            "positive (a compression test gives positive numbers)"
        )
    return tuple(values[:, c].copy() for c in range(len(HEADER)))


def _mark_fitted_part(e: Experiment) -> None:
    try:
        e.fit_end, e.has_peak = KINDS[e.kind].fitted_part(e.axial_stress, e.level)
    except ValueError as exc:
        raise FitError(f"{e.curve_path}: {exc}") from None
    if e.fit_end < 3:
        raise FitError(f"{e.curve_path}: only {e.fit_end} samples before the peak/failure: expected at least 3 to fit")
    undefined = np.flatnonzero(~np.isfinite(e.lateral_strain[: e.fit_end]))
    if undefined.size:
        raise FitError(
            f"{e.curve_path}: line {int(undefined[0]) + 2}, lateral_strain = nan within the part "
            f"to fit (the first {e.fit_end} samples): expected a number there"
        )


def resolution(e: Experiment) -> float:
    """The early sample interval of a curve: the median of its first ten intervals (fitted part)."""
    return float(np.median(np.diff(e.time[: min(e.fit_end, 11)])))


def from_rest(t, *columns):
    """(samples added, t, columns...) with the state at rest (t = 0, every value 0) in front when the
    times start later: the micro runs start from rest at t = 0 and write their first sample one
    interval in, which read alone would be a jump from rest (the glassy response) instead of the ramp
    it was.  The added sample (0 or 1) is not a measurement: predictions drop it again."""
    if t[0] > 0:
        return (1, np.concatenate([[0.0], t]), *(np.concatenate([[0.0], c]) for c in columns))
    return (0, t, *columns)


def at_rest(e: Experiment, name: str) -> np.ndarray:
    """The fitted part of a column, with the state at rest in front (:func:`from_rest`)."""
    return from_rest(e.part("time"), e.part(name))[2]
