"""``icebond micro calibrate CONFIG.toml --out DIR``: Bayesian calibration of case keys against tests.

The paper tuned its bond parameters "by a trial-and-error procedure". This makes that a command: an
iterative Bayesian filter (GrainLearning's: sequential Monte Carlo with the likelihood tempered to a
target effective sample size, then a Gaussian mixture fitted to the weighted samples proposes the next
iteration's) over chosen case keys, the micro runs of each iteration farmed over the ranks of mpiexec.

Config (TOML)::

    [calibration]
    runs_per_iteration = 16       # samples per iteration (each runs every test x seeds)
    max_iterations = 6
    seeds = 1                     # packing seeds per sample (the residuals are averaged over them)
    # random_seed = 0             # of the Gaussian-mixture resampling
    # ess_target = 0.3            # effective sample size the likelihood is tempered to (GrainLearning)
    # class_miss = "constant"     # a wrong class costs BEHAVIOUR_MISS; "graded": by its distance (below)
    [parameters]                  # dotted case keys, applied to every test unless `tests` names some
    "bond_material.normal_strength" = { low = 1e6, high = 3e7, scale = "log", also = ["bond_material.shear_strength"] }
    "bond_material.fracture_strain" = { low = 0.003, high = 0.2, scale = "log", tests = ["al_high"] }
    "bond_material.creep_stress_unit" = { choices = ["Pa", "MPa"] }   # a categorical key: its posterior mass
    [[tests]]
    name = "al_high"
    paper = { material = "alpha_alumina", rate = "high", saturation = 100 }   # or case = "file.toml"
    # scale = 0.3  keep_strain_rate = true  end_strain = 0.06  set = { "loading.density_scaling" = 10.0 }   (optional)
    youngs_modulus_Pa = { value = 3.0e8, std = 0.5e8 }   # any number of summary.json: a value with std,
    peak_stress_Pa = { max = 9.95e6 }                    # or a bound (min and/or max; std: its softness)
    behaviour = "brittle_after_yield"               # optional: the class (or a list of classes) to show
    curve = "al_high.csv"                           # optional: strain,stress_Pa, compared up to the peak
    [[relations]]                                   # optional: the ratio of a summary number between two tests
    ratio = ["al_high", "al_low"]
    of = "youngs_modulus_Pa"
    min = 1.0                                       # E rises with the rate (a value with std, or bounds)

A paper test is the campaign's run of that configuration (:func:`icebond.micro.paper.campaign.campaign_case`:
adaptive step, stopped at half the peak after it, sigma in Pa unless ``set`` says otherwise). With
``scale`` < 1 the specimen shrinks and keeps the paper's punch speed, so its strain rate is 1/scale
times the paper's (the quick campaign's sand); ``keep_strain_rate = true`` scales the punch speed too,
so that a creeping specimen sees the paper's rate (the plan says which for every scaled test).

**Misfit.** Each target gives one normalised residual r: (x - value) / std for a value; for a bound the
distance beyond it over its softness ``std`` (default 5 % of the bound, r = 0 inside); for the class 0
when the run shows it, else BEHAVIOUR_MISS (3: a wrong class weighs as a 3-sigma miss; with
``class_miss = "graded"`` BEHAVIOUR_MISS times the run's distance to the nearest wanted class,
micro/behaviour.py class_distance, between 0.05 and 1: a brittle run wanted softening costs the less the
more gradually it fails, so that the samples near the class weigh more than those far from it); for a curve the
RMS of the stress difference up to the target's peak over that peak, divided by ``curve_std`` (default
0.1). A target the run leaves undefined (breakage_stress_Pa of a specimen that did not fail) counts
UNDEFINED_MISS (3). The misfit of a sample is the sum of r^2 (chi-square); with several seeds each r is
the mean over the seeds. GrainLearning's likelihood is exp(-misfit / (2 sigma)), sigma >= 1 chosen so
that the effective sample size is ``ess_target``; sigma = 1 is the untempered likelihood of the stated
std. Samples after the first iteration are weighted by likelihood / proposal density (the Gaussian
mixture they were drawn from), so the last iteration's weights are the posterior for a prior uniform
in each parameter's scale (log: uniform in log10).

**Outputs** in DIR: ``calibration.json`` (per parameter ``mean``, ``std``, ``best``, ``ci95``; ``runs``,
``failed_runs``, ``iterations`` with ``ess``, ``sigma``, ``best_misfit``; ``best``), ``samples.csv`` (one
row per sample: iteration, parameters, misfit, weight, status), ``best.toml`` (the best set as case
overrides: the smallest misfit, among equal misfits the latest iteration's largest weight;
``icebond micro paper --overrides MATERIAL=DIR/best.toml``), ``report.md`` with figures, and
the runs under ``runs/iterNN/``. The calibration stops after ``max_iterations``, or earlier once the
likelihood is untempered (sigma = 1) in two iterations running, the last with an effective sample size
of at least ``ess_target``.

**Behaviour.** Restartable: the same command goes on where it stopped, finished runs are kept
(``DIR/config.toml`` must be the same config). A run that fails or blows up is recorded
(``runs/iterNN/NAME.error.txt``), its sample gets zero weight, and the calibration goes on. Parameters
stay inside their bounds. One progress line per iteration. A bad config is one line, exit 2.
"""

from __future__ import annotations

import csv
import hashlib
import json
import math
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from icebond.common.schema import (
    Expected,
    InputError,
    Table,
    boolean,
    check_table,
    integer,
    list_of,
    number,
    read_toml,
    string,
    toml_value,
)

from .behaviour import class_distance
from .case import CaseError, load_case, with_overrides
from .output import write_atomic, write_json

BEHAVIOUR_MISS = 3.0  # a run of the wrong class weighs as a 3-sigma miss
CLASS_MISS = ("constant", "graded")  # [calibration] class_miss: the first is the default
UNDEFINED_MISS = 3.0  # a target the run leaves undefined (null in summary.json)
BOUND_SOFTNESS = 0.05  # a bound's default std: this fraction of its magnitude
CURVE_STD = 0.1  # a curve's default std: RMS difference / peak
SIGMA_TOL = 1.0  # GrainLearning's sigma floor: 1 = the likelihood of the stated std, untempered
SCALES = ("linear", "log")  # and { choices = [...] } for a categorical key
# summary.json numbers a test may target
SUMMARY_TARGETS = (
    "youngs_modulus_Pa",
    "peak_stress_Pa",
    "peak_strain",
    "breakage_stress_Pa",
    "breakage_strain",
    "n_broken_bonds",
    "n_fragments",
    "largest_fragment_fraction",
    "loose_particles",
    "post_peak_drop",
    "inertial_number",
    "n_bonds",
    "n_particles",
    "creep_to_loading_rate_at_peak",
    "plane_capacity_Pa",
)
TEST_KEYS = (
    "name",
    "paper",
    "case",
    "scale",
    "keep_strain_rate",
    "end_strain",
    "set",
    "behaviour",
    "curve",
    "curve_std",
)


class CalibrationError(InputError):
    """A bad calibration config or folder (message: one line)."""


# --- the config ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Parameter:
    key: str
    low: float
    high: float
    scale: str = "linear"  # "linear", "log", or "choice" (then low = 0, high = len(choices))
    tests: tuple[str, ...] | None = None  # None: every test
    choices: tuple | None = None  # scale "choice": the values, sampled as u in [0, n)
    also: tuple[str, ...] = ()  # more case keys that take the same value (Table 4: shear = normal)

    def to_u(self, x):
        """The sampling coordinate: x itself, log10 x, or the middle of a choice's unit interval."""
        if self.scale == "choice":
            return float(self.choices.index(x)) + 0.5
        return np.log10(x) if self.scale == "log" else np.asarray(x, dtype=float)

    def from_u(self, u):
        if self.scale == "choice":
            return self.choices[min(int(math.floor(float(u))), len(self.choices) - 1)]
        x = 10.0 ** np.asarray(u, dtype=float) if self.scale == "log" else np.asarray(u, dtype=float)
        return float(np.clip(x, self.low, self.high))  # bounds hold exactly (10**log10 x rounds)

    def u_bounds(self) -> tuple[float, float]:
        """The sampling coordinate's range."""
        if self.scale == "choice":
            return 0.0, float(len(self.choices))
        return float(self.to_u(self.low)), float(self.to_u(self.high))

    def mid(self):
        """A value inside the bounds (the config check runs every test with it)."""
        return self.from_u(0.5 * sum(self.u_bounds()))

    def applies_to(self, test: str) -> bool:
        return self.tests is None or test in self.tests


@dataclass(frozen=True)
class Target:
    key: str
    value: float | None = None
    std: float | None = None
    min: float | None = None
    max: float | None = None

    def residual(self, x) -> float:
        if x is None or not math.isfinite(x):
            return UNDEFINED_MISS
        if self.value is not None:
            return (x - self.value) / self.std
        if self.max is not None and x > self.max:
            return (x - self.max) / (self.std or BOUND_SOFTNESS * abs(self.max))
        if self.min is not None and x < self.min:
            return (self.min - x) / (self.std or BOUND_SOFTNESS * abs(self.min))
        return 0.0


@dataclass(frozen=True)
class Relation:
    """A target on the ratio of one summary number between two tests (E at the high over the low rate)."""

    name: str
    tests: tuple[str, str]
    key: str
    target: Target

    def residual(self, a, b) -> float:
        if a is None or b is None or not (math.isfinite(a) and math.isfinite(b)) or b == 0:
            return UNDEFINED_MISS
        return self.target.residual(a / b)


@dataclass
class CalibrationTest:
    name: str
    paper: dict | None = None
    case: str | None = None
    scale: float = 1.0
    keep_strain_rate: bool = False  # a scaled paper test: the punch speed x scale (the paper's strain rate)
    end_strain: float | None = None
    settings: dict = field(default_factory=dict)
    targets: list[Target] = field(default_factory=list)
    behaviour: tuple[str, ...] = ()
    curve: tuple[np.ndarray, np.ndarray] | None = None
    curve_std: float = CURVE_STD
    graded: bool = False  # class_miss = "graded": a class miss by its distance (micro/behaviour.py)

    def residuals(self, summary: dict, curve: tuple[np.ndarray, np.ndarray] | None) -> list[float]:
        out = [t.residual(summary.get(t.key)) for t in self.targets]
        if self.behaviour:
            if self.graded:
                out.append(BEHAVIOUR_MISS * class_distance(summary, self.behaviour))
            else:
                out.append(0.0 if summary.get("behaviour") in self.behaviour else BEHAVIOUR_MISS)
        if self.curve is not None:
            out.append(curve_error(self.curve, curve) / self.curve_std)
        return out


@dataclass
class CalibrationConfig:
    runs_per_iteration: int
    max_iterations: int
    seeds: int
    parameters: list[Parameter]
    tests: list[CalibrationTest]
    random_seed: int = 0
    ess_target: float = 0.3
    relations: list[Relation] = field(default_factory=list)
    source: str = "calibration"
    text: str = ""  # the file's text: DIR/config.toml, what a restart is checked against

    def digest(self) -> str:
        return hashlib.sha256(self.text.encode()).hexdigest()


def _bound_table(value):
    if not isinstance(value, dict):
        raise Expected('a table { low = ..., high = ..., scale = "linear" | "log", tests = [...] }')
    return value


_CALIBRATION = Table(
    {
        "runs_per_iteration": integer(minimum=2),
        "max_iterations": integer(minimum=1),
        "seeds": integer(minimum=1),
        "random_seed": integer(minimum=0),
        "ess_target": number(minimum=0.0, open_min=True, maximum=1.0, open_max=True),
        "class_miss": string(CLASS_MISS),
    },
    required=("runs_per_iteration", "max_iterations", "seeds"),
)
_PARAMETER = Table(
    {
        "low": number(),
        "high": number(),
        "scale": string(SCALES),
        "tests": list_of(string(), what="test names"),
        "also": list_of(string(), what="dotted case keys"),
    },
    required=("low", "high"),
)
_CHOICE = Table(
    {"choices": list_of(toml_value(), what="values"), "tests": list_of(string(), what="test names")},
    required=("choices",),
)
_RELATION = Table(
    {
        "name": string(),
        "ratio": list_of(string(), what="test names", length=2),
        "of": string(),
        "value": number(),
        "std": number(minimum=0.0, open_min=True),
        "min": number(),
        "max": number(),
    },
    required=("ratio", "of"),
)
_TARGET = Table({"value": number(), "std": number(minimum=0.0, open_min=True), "min": number(), "max": number()})
_PAPER = Table(
    {"material": string(), "rate": string(), "saturation": integer()}, required=("material", "rate", "saturation")
)


def _fail(source: str, msg: str):
    raise CalibrationError(f"{source}: {msg}")


def read_config(path) -> CalibrationConfig:
    """The config file, every table and key checked (one CalibrationError line naming the key)."""
    path = Path(path)
    data = read_toml(path, "calibration config", CalibrationError)
    src = str(path)
    for key in data:
        if key not in ("calibration", "parameters", "tests", "relations"):
            _fail(src, f"unknown table [{key}]; expected [calibration], [parameters], [[tests]] and [[relations]]")
    for key in ("calibration", "parameters", "tests"):
        if key not in data:
            _fail(src, f"{'[[tests]]' if key == 'tests' else f'[{key}]'} is missing")
    cal = check_table(data["calibration"], _CALIBRATION, "calibration", src, CalibrationError)
    if not isinstance(data["tests"], list) or not data["tests"]:
        _fail(src, "[[tests]]: expected at least one test table")
    tests = [_read_test(t, i, path) for i, t in enumerate(data["tests"])]
    names = [t.name for t in tests]
    for name in names:
        if names.count(name) > 1:
            _fail(src, f"tests: name = {name!r} is given twice: expected unique names")
    if not isinstance(data["parameters"], dict) or not data["parameters"]:
        _fail(src, "[parameters]: expected at least one case key to calibrate")
    params = []
    for key, spec in data["parameters"].items():
        where = f'parameters."{key}"'
        if not isinstance(spec, dict):
            _fail(src, f"{where} = {spec!r}: expected a table {{ low = ..., high = ..., scale = ... }}")
        if "choices" in spec:
            p = check_table(spec, _CHOICE, where, src, CalibrationError)
            choices = tuple(tuple(c) if isinstance(c, list) else c for c in p["choices"])
            if len(choices) < 2 or len(set(map(repr, choices))) < len(choices):
                _fail(src, f"{where}.choices: expected at least two distinct values")
            for t in p.get("tests", []):
                if t not in names:
                    _fail(src, f"{where}.tests: {t!r} is not a test; expected names from {names}")
            params.append(
                Parameter(key, 0.0, float(len(choices)), "choice", tuple(p["tests"]) if "tests" in p else None, choices)
            )
            continue
        p = check_table(spec, _PARAMETER, where, src, CalibrationError)
        if not p["low"] < p["high"]:
            _fail(src, f"{where}: low = {p['low']:g}, high = {p['high']:g}: expected low < high")
        scale = p.get("scale", "linear")
        if scale == "log" and p["low"] <= 0:
            _fail(src, f'{where}.low = {p["low"]:g}: expected a number > 0 with scale = "log"')
        for t in p.get("tests", []):
            if t not in names:
                _fail(src, f"{where}.tests: {t!r} is not a test; expected names from {names}")
        params.append(
            Parameter(
                key,
                p["low"],
                p["high"],
                scale,
                tuple(p["tests"]) if "tests" in p else None,
                also=tuple(p.get("also", ())),
            )
        )
    relations = _read_relations(data.get("relations", []), names, src)
    for test in tests:
        test.graded = cal.get("class_miss", CLASS_MISS[0]) == "graded"
    cfg = CalibrationConfig(
        cal["runs_per_iteration"],
        cal["max_iterations"],
        cal["seeds"],
        params,
        tests,
        cal.get("random_seed", 0),
        cal.get("ess_target", 0.3),
        relations,
        src,
        path.read_text(encoding="utf-8"),
    )
    for test in tests:  # every key the test is given must be a case key with a valid value
        mid = {k: case_value(p.mid()) for p in params if p.applies_to(test.name) for k in (p.key, *p.also)}
        try:
            with_overrides(base_case(cfg, test, 0), mid, source=f"{src}: [parameters] for test {test.name!r}")
        except CaseError as exc:
            raise CalibrationError(str(exc)) from None
    return cfg


def _read_relations(items, names: list[str], src: str) -> list[Relation]:
    if not isinstance(items, list):
        _fail(src, "relations: expected [[relations]] tables")
    out = []
    for i, r in enumerate(items):
        where = f"relations[{i}]"
        rel = check_table(r, _RELATION, where, src, CalibrationError)
        for t in rel["ratio"]:
            if t not in names:
                _fail(src, f"{where}.ratio: {t!r} is not a test; expected names from {names}")
        if rel["of"] not in SUMMARY_TARGETS:
            _fail(src, f"{where}.of = {rel['of']!r}: expected a summary.json number ({', '.join(SUMMARY_TARGETS)})")
        target = _target(rel, where, r, src)
        out.append(
            Relation(
                rel.get("name", f"{rel['of']} {rel['ratio'][0]} / {rel['ratio'][1]}"),
                tuple(rel["ratio"]),
                rel["of"],
                target,
            )
        )
    return out


def _target(tv: dict, where: str, value, src: str, key: str = "ratio") -> Target:
    """A Target from a checked table {value, std} or {min and/or max, std}."""
    if "value" in tv:
        if "std" not in tv or "min" in tv or "max" in tv:
            _fail(src, f"{where} = {value!r}: expected {{ value = ..., std = ... }} (std > 0), or a bound")
    elif "min" not in tv and "max" not in tv:
        _fail(src, f"{where} = {value!r}: expected {{ value, std }} or {{ min and/or max }}")
    elif "min" in tv and "max" in tv and not tv["min"] < tv["max"]:
        _fail(src, f"{where}: min = {tv['min']:g}, max = {tv['max']:g}: expected min < max")
    return Target(key, tv.get("value"), tv.get("std"), tv.get("min"), tv.get("max"))


def case_value(v):
    """A parameter value as a case key takes it (a choice's tuple as a TOML list)."""
    return list(v) if isinstance(v, tuple) else v


def _read_test(t, i: int, path: Path) -> CalibrationTest:
    src = str(path)
    where = f"tests[{i}]"
    if not isinstance(t, dict):
        _fail(src, f"{where} = {t!r}: expected a table")
    name = t.get("name")
    if not isinstance(name, str) or not name.replace("_", "").replace("-", "").isalnum():
        _fail(src, f"{where}.name = {name!r}: expected a name of letters, digits, '_' and '-'")
    where = f"tests[{name}]"
    if ("paper" in t) == ("case" in t):
        _fail(src, f'{where}: expected either paper = {{ material, rate, saturation }} or case = "file.toml"')
    test = CalibrationTest(name)
    if "paper" in t:
        from .paper.presets import MATERIALS, RATES, SATURATIONS

        p = check_table(t["paper"], _PAPER, f"{where}.paper", src, CalibrationError)
        for key, allowed in (("material", MATERIALS), ("rate", RATES), ("saturation", SATURATIONS)):
            if p[key] not in allowed:
                _fail(src, f"{where}.paper.{key} = {p[key]!r}: expected one of {list(allowed)}")
        test.paper = p
    else:
        if not isinstance(t["case"], str):
            _fail(src, f"{where}.case = {t['case']!r}: expected a case file name")
        case_path = path.parent / t["case"]
        if not case_path.is_file():
            _fail(src, f"{where}.case = {t['case']!r}: no such file ({case_path})")
        test.case = str(case_path.resolve())
    for key, check in (
        ("scale", number(minimum=0.0, open_min=True, maximum=1.0)),
        ("end_strain", number(minimum=0.0, open_min=True, maximum=1.0, open_max=True)),
        ("curve_std", number(minimum=0.0, open_min=True)),
    ):
        if key in t:
            try:
                setattr(test, key, check(t[key]))
            except Expected as exc:
                _fail(src, f"{where}.{key} = {t[key]!r}: expected {exc.args[0]}")
    if "scale" in t and test.paper is None:
        _fail(src, f"{where}.scale: only for a paper test (a case file has its own specimen)")
    if "keep_strain_rate" in t:
        if test.paper is None:
            _fail(src, f"{where}.keep_strain_rate: only for a paper test (a case file has its own punch speed)")
        try:
            test.keep_strain_rate = boolean()(t["keep_strain_rate"])
        except Expected as exc:
            _fail(src, f"{where}.keep_strain_rate = {t['keep_strain_rate']!r}: expected {exc.args[0]}")
    if "set" in t:
        test.settings = check_table(t["set"], Table(rest=toml_value()), f"{where}.set", src, CalibrationError)
    if "behaviour" in t:
        from .behaviour import BEHAVIOURS as CLASSES

        b = t["behaviour"]
        b = [b] if isinstance(b, str) else b
        if not isinstance(b, list) or not b or any(c not in CLASSES for c in b):
            _fail(
                src, f"{where}.behaviour = {t['behaviour']!r}: expected a class or a list of classes of {list(CLASSES)}"
            )
        test.behaviour = tuple(b)
    if "curve" in t:
        test.curve = read_target_curve(path.parent / str(t["curve"]), f"{src}: {where}.curve")
    for key, value in t.items():
        if key in TEST_KEYS:
            continue
        if key not in SUMMARY_TARGETS:
            import difflib

            near = difflib.get_close_matches(key, [*TEST_KEYS, *SUMMARY_TARGETS], n=1)
            _fail(
                src,
                f"unknown key {where}.{key}{f' (did you mean {near[0]!r}?)' if near else ''}; expected "
                f"{', '.join(TEST_KEYS)} or a summary.json number ({', '.join(SUMMARY_TARGETS)})",
            )
        tv = check_table(value, _TARGET, f"{where}.{key}", src, CalibrationError)
        test.targets.append(_target(tv, f"{where}.{key}", value, src, key))
    if not (test.targets or test.behaviour or test.curve is not None):
        _fail(src, f"{where}: no target: expected a summary.json number, behaviour or curve to compare with")
    return test


def read_target_curve(path: Path, what: str) -> tuple[np.ndarray, np.ndarray]:
    """strain,stress_Pa (a header line, then numbers; strain increasing)."""
    try:
        with open(path, newline="", encoding="utf-8") as fh:
            rows = list(csv.reader(fh))
    except (OSError, UnicodeDecodeError) as exc:
        raise CalibrationError(f"{what}: cannot read {path} ({getattr(exc, 'strerror', None) or exc})") from None
    if not rows or [c.strip() for c in rows[0][:2]] != ["strain", "stress_Pa"]:
        raise CalibrationError(f"{what}: {path}: expected a header 'strain,stress_Pa'")
    try:
        data = np.array([[float(r[0]), float(r[1])] for r in rows[1:] if r], dtype=float)
    except (ValueError, IndexError):
        raise CalibrationError(f"{what}: {path}: expected two numbers per row") from None
    if len(data) < 2 or not np.all(np.isfinite(data)) or np.any(np.diff(data[:, 0]) <= 0):
        raise CalibrationError(f"{what}: {path}: expected at least 2 rows of finite numbers, strain increasing")
    return data[:, 0], data[:, 1]


def curve_error(target, curve) -> float:
    """RMS of (run - target) stress at the target's strains up to its peak, / the target's peak; a run
    that ends before a strain counts its last stress there (a run with no curve: UNDEFINED_MISS x std)."""
    strain, stress = target
    if curve is None or len(curve[0]) < 2:
        return UNDEFINED_MISS * CURVE_STD
    k = int(np.argmax(stress)) + 1
    peak = float(stress[k - 1])
    sim = np.interp(strain[:k], curve[0], curve[1])
    return float(np.sqrt(np.mean((sim - stress[:k]) ** 2)) / peak)


# --- the runs -----------------------------------------------------------------------------------------------


def base_case(cfg: CalibrationConfig, test: CalibrationTest, seed: int):
    """The test's case before the calibrated keys: the campaign's run of a paper configuration, or the
    case file; then the test's own `set` keys."""
    if test.paper is not None:
        from .paper.campaign import campaign_case
        from .paper.presets import DEFAULT_END_STRAIN

        p = test.paper
        case = campaign_case(
            p["material"],
            p["rate"],
            p["saturation"],
            seed=seed,
            scale=test.scale,
            end_strain=test.end_strain or DEFAULT_END_STRAIN,
        )
        if test.keep_strain_rate:  # the same strain rate on the smaller specimen: the paper's test, shrunk
            case.loading.punch_velocity *= test.scale
    else:
        case = load_case(test.case)
        case.packing.seed = seed
        if test.end_strain is not None:
            case.loading.end_strain = test.end_strain
    case.output.vtk_frames = 0  # the calibration reads summary.json and curve.csv only
    case.output.progress = False
    if test.settings:
        case = with_overrides(case, test.settings, source=f"{cfg.source}: tests[{test.name}].set")
    return case


def run_name(iteration: int, sample: int, test: str, seed: int, seeds: int) -> str:
    return f"iter{iteration:02d}/s{sample:03d}_{test}" + (f"_seed{seed}" if seeds > 1 else "")


def sample_items(cfg: CalibrationConfig, iteration: int, params: np.ndarray):
    """The BatchItems of one iteration: every sample x test x seed."""
    from .batch import BatchItem

    items = []
    for s, row in enumerate(params):
        for test in cfg.tests:
            keys = {
                k: case_value(v)
                for p, v in zip(cfg.parameters, row)
                if p.applies_to(test.name)
                for k in (p.key, *p.also)
            }
            for seed in range(cfg.seeds):
                name = run_name(iteration, s, test.name, seed, cfg.seeds)
                case = with_overrides(base_case(cfg, test, seed), keys, source=f"{cfg.source}: sample {s}")
                case.name = name
                items.append(BatchItem(name, case))
    return items


def read_run(folder: Path) -> tuple[dict, tuple[np.ndarray, np.ndarray]] | None:
    """summary.json and the strain/stress columns of curve.csv of a finished run (None: missing)."""
    try:
        summary = json.loads((folder / "summary.json").read_text())
        with open(folder / "curve.csv", newline="") as fh:
            rows = list(csv.DictReader(fh))
    except (OSError, ValueError):
        return None
    return summary, (np.array([float(r["strain"]) for r in rows]), np.array([float(r["stress_Pa"]) for r in rows]))


def read_sample(cfg: CalibrationConfig, runs: Path, iteration: int, sample: int) -> dict[str, list] | None:
    """Each test's runs of one sample, (summary, curve) per seed (None: one of them failed or is missing)."""
    out = {}
    for test in cfg.tests:
        out[test.name] = []
        for seed in range(cfg.seeds):
            got = read_run(runs / run_name(iteration, sample, test.name, seed, cfg.seeds))
            if got is None:
                return None
            out[test.name].append(got)
    return out


def seed_mean(runs: list, key: str) -> float | None:
    """The mean over the seeds of a summary.json number (None: a seed's run leaves it undefined)."""
    v = [summary.get(key) for summary, _ in runs]
    return None if any(x is None for x in v) else float(np.mean(v))


def sample_residuals(cfg: CalibrationConfig, runs: Path, iteration: int, sample: int) -> np.ndarray | None:
    """The residual vector of one sample (None: one of its runs failed or is missing): the tests' targets
    (each residual the mean over the seeds), then the relations (ratios of the means over the seeds)."""
    got = read_sample(cfg, runs, iteration, sample)
    if got is None:
        return None
    out = []
    for test in cfg.tests:
        out.extend(np.mean([test.residuals(*run) for run in got[test.name]], axis=0))
    for rel in cfg.relations:
        out.append(rel.residual(seed_mean(got[rel.tests[0]], rel.key), seed_mean(got[rel.tests[1]], rel.key)))
    return np.array(out, dtype=float)


# --- the filter (GrainLearning) -------------------------------------------------------------------------------


def _grainlearning():
    try:
        from grainlearning.dynamic_systems import DynamicSystem
        from grainlearning.inference import SMC
        from grainlearning.sampling import GaussianMixtureModel, generate_params_qmc
    except ImportError:
        raise CalibrationError(
            'icebond micro calibrate needs GrainLearning: pip install -e ".[calibrate]" (or pip install grainlearning)'
        ) from None
    return DynamicSystem, SMC, GaussianMixtureModel, generate_params_qmc


def _system(cfg: CalibrationConfig, u: np.ndarray, residuals: np.ndarray | None, sigma: float):
    DynamicSystem, *_ = _grainlearning()
    lo, hi = (list(b) for b in zip(*(p.u_bounds() for p in cfg.parameters)))
    n_obs = 1 if residuals is None else residuals.shape[1]
    system = DynamicSystem(
        obs_data=np.ones((n_obs, 1)),
        num_samples=len(u),
        param_min=lo,
        param_max=hi,
        param_data=np.array(u, dtype=float),
        param_names=[p.key for p in cfg.parameters],
        sigma_max=sigma,
        sigma_tol=SIGMA_TOL,
    )
    if residuals is not None:
        # GrainLearning compares sim with obs relative to obs: obs = 1, sim = 1 + r gives exp(-sum r^2 / (2 sigma))
        system.set_sim_data((1.0 + residuals)[:, :, None])
    return system


def _mixture(cfg: CalibrationConfig, iteration: int):
    _, _, GaussianMixtureModel, _ = _grainlearning()
    k = min(3, max(1, cfg.runs_per_iteration // 8))
    return GaussianMixtureModel(
        max_num_components=k,
        covariance_type="full",
        n_init=3,
        random_state=cfg.random_seed + iteration,
        expand_factor=100,
    )


def first_samples(cfg: CalibrationConfig) -> np.ndarray:
    """Iteration 0: a Halton sequence over the bounds (in each parameter's scale), as GrainLearning starts."""
    *_, generate_params_qmc = _grainlearning()
    return generate_params_qmc(
        _system(cfg, np.zeros((cfg.runs_per_iteration, len(cfg.parameters))), None, 1e6), cfg.runs_per_iteration
    )


def infer(
    cfg: CalibrationConfig, iteration: int, u: np.ndarray, residuals: list, sigma: float, proposal: np.ndarray | None
) -> dict:
    """Posterior weights of one iteration's samples (failed ones: weight 0) and the next samples.

    residuals: one vector per sample, None for a failed one. proposal: the density each sample was drawn
    from (None: iteration 0, uniform Halton). Returns weights, sigma, ess, misfit, next_u."""
    _, SMC, _, _ = _grainlearning()
    ok = np.array([r is not None for r in residuals])
    n = len(u)
    misfit = np.array([float(np.sum(r**2)) if r is not None else math.nan for r in residuals])
    weights = np.zeros(n)
    if ok.sum() < 2:
        raise CalibrationError(
            f"iteration {iteration}: {int(ok.sum())} of {n} samples ran (the others failed: "
            "see runs/iterNN/*.error.txt); nothing to infer from"
        )
    R = np.array([r for r in residuals if r is not None])
    system = _system(cfg, u[ok], R, sigma)
    smc = SMC(ess_target=cfg.ess_target)
    q = None if proposal is None else proposal[ok] / proposal[ok].sum()
    from scipy import optimize

    # GrainLearning's inference step (IterativeBayesianFilter.run_inference), with the proposal density
    res = optimize.minimize_scalar(
        smc.data_assimilation_loop,
        args=(system, q),
        method="bounded",
        options={"xatol": 0.01},
        bounds=(system.sigma_lower_bound, system.sigma_max),
    )
    sigma = max(float(np.ravel(res.x)[0]), SIGMA_TOL)
    smc.data_assimilation_loop(sigma, system, q)
    weights[ok] = smc.get_posterior_at_time(-1)
    ess = float(smc.ess[-1][0])
    # the next samples from a Gaussian mixture fitted to the weighted samples (GrainLearning's resampling).
    # Any proposal is valid, as the next weights divide by its density: a tenth of uniform weight keeps
    # the mixture from collapsing onto one sample when the likelihood is sharp.
    mix = _mixture(cfg, iteration)
    mix.train(0.9 * weights[ok] + 0.1 / ok.sum(), system)
    n_draw, next_u = 4 * cfg.runs_per_iteration, np.empty((0, len(cfg.parameters)))
    while len(next_u) < cfg.runs_per_iteration and n_draw < 10**7:
        next_u = mix.draw_samples_within_bounds(system, n_draw)
        n_draw *= 4
    if len(next_u) < cfg.runs_per_iteration:
        raise CalibrationError(f"iteration {iteration}: the fitted mixture puts its samples outside the bounds")
    next_u = next_u[: cfg.runs_per_iteration]
    density = np.exp(mix.gmm.score_samples(mix.normalize(next_u)))
    return {
        "weights": weights,
        "sigma": sigma,
        "ess": ess,
        "misfit": misfit,
        "next_u": next_u,
        "next_proposal": density,
    }


# --- the command --------------------------------------------------------------------------------------------


def _state_path(out: Path, k: int) -> Path:
    return out / "iterations" / f"iter{k:02d}.json"


def _check_folder(cfg: CalibrationConfig, out: Path) -> None:
    saved = out / "config.toml"
    if saved.is_file():
        if saved.read_text(encoding="utf-8") != cfg.text:
            raise CalibrationError(
                f"{out}: holds a calibration of another config ({saved} differs from "
                f"{cfg.source}): choose another --out, or remove it to start over"
            )
    elif out.is_dir() and any(out.iterdir()):
        raise CalibrationError(
            f"--out {out}: the folder exists and is not a calibration folder (no config.toml): "
            "choose a new or empty folder"
        )


def calibrate(
    cfg: CalibrationConfig, out, comm=None, progress=print, ranks_per_case: int = 1, so_far: bool = False
) -> dict:
    """Run (or go on with) the calibration into `out`; returns calibration.json's content on every rank.
    so_far: run nothing, write the outputs of the iterations `out` has finished (an interrupted or running
    calibration; calibration.json's "complete" is then false)."""
    from .batch import run_items
    from .mpi import ranks

    job = ranks(comm)
    out = Path(out)
    say = progress if job.is_root else (lambda line: None)
    t0 = time.perf_counter()
    if so_far:
        return job.on_root(lambda: _outputs_so_far(cfg, out, time.perf_counter() - t0))

    def prepare():
        _check_folder(cfg, out)
        out.mkdir(parents=True, exist_ok=True)
        if not (out / "config.toml").is_file():
            write_atomic(out / "config.toml", cfg.text)
        _grainlearning()

    job.on_root(prepare)
    names = [p.key for p in cfg.parameters]
    say(
        f"[calibrate] {len(names)} parameter(s) ({', '.join(names)}), {len(cfg.tests)} test(s) x {cfg.seeds} seed(s), "
        f"{cfg.runs_per_iteration} samples per iteration, up to {cfg.max_iterations} iterations -> {out}"
    )
    history = []
    u = job.on_root(lambda: first_samples(cfg))
    proposal, sigma = None, 1.0e6
    for k in range(cfg.max_iterations):
        state = job.on_root(
            lambda: json.loads(_state_path(out, k).read_text()) if _state_path(out, k).is_file() else None
        )
        params = [[p.from_u(x) for p, x in zip(cfg.parameters, row)] for row in u]
        if state is None:
            items = sample_items(cfg, k, params)
            t_it = time.perf_counter()
            run_items(
                items,
                out / "runs",
                ranks_per_case=ranks_per_case,
                comm=job,
                progress=lambda line: None,
                source=f"{out} (icebond micro calibrate)",
            )

            def inference():
                residuals = [sample_residuals(cfg, out / "runs", k, s) for s in range(len(u))]
                r = infer(cfg, k, np.asarray(u), residuals, sigma, proposal)
                st = {
                    "iteration": k,
                    "u": np.asarray(u).tolist(),
                    "params": [[case_value(v) for v in row] for row in params],
                    "status": ["done" if x is not None else "failed" for x in residuals],
                    "misfit": [None if not math.isfinite(m) else m for m in r["misfit"]],
                    "weights": r["weights"].tolist(),
                    "sigma": r["sigma"],
                    "ess": r["ess"],
                    "next_u": np.asarray(r["next_u"]).tolist(),
                    "next_proposal": r["next_proposal"].tolist(),
                    "wall_seconds": time.perf_counter() - t_it,
                }
                write_json(_state_path(out, k), st)
                return st

            state = job.on_root(inference)
        history.append(state)
        say(_iteration_line(cfg, state))
        u, proposal, sigma = np.array(state["next_u"]), np.array(state["next_proposal"]), state["sigma"]
        if converged(cfg, history):
            say(
                f"[calibrate] the likelihood is untempered (sigma = 1) in two iterations running, with an "
                f"effective sample size of {state['ess']:.2f} >= {cfg.ess_target:g}: done after {k + 1} iterations"
            )
            break

    def finish():
        result = summarise(cfg, history, out, time.perf_counter() - t0)
        write_outputs(cfg, result, history, out)
        return result

    return job.on_root(finish)


def _outputs_so_far(cfg: CalibrationConfig, out: Path, seconds: float) -> dict:
    if not (out / "config.toml").is_file():
        raise CalibrationError(f"--out {out}: no calibration there (no config.toml): nothing to report so far")
    _check_folder(cfg, out)
    history = []
    while len(history) < cfg.max_iterations and _state_path(out, len(history)).is_file():
        history.append(json.loads(_state_path(out, len(history)).read_text()))
    if not history:
        raise CalibrationError(f"--out {out}: no iteration finished yet: nothing to report so far")
    result = summarise(cfg, history, out, seconds)
    write_outputs(cfg, result, history, out)
    return result


def converged(cfg: CalibrationConfig, history: list) -> bool:
    """The likelihood untempered (sigma = 1) in the last two iterations, the last with the target effective
    sample size: its samples were drawn around a posterior that already was the untempered one."""
    return (
        len(history) >= 2
        and all(st["sigma"] <= SIGMA_TOL for st in history[-2:])
        and history[-1]["ess"] >= cfg.ess_target
    )


def _iteration_line(cfg, st) -> str:
    w = np.array(st["weights"])
    failed = st["status"].count("failed")
    misfits = [m for m in st["misfit"] if m is not None]
    est = "; ".join(
        f"{p.key.split('.')[-1]} {_estimate(p, [row[i] for row in st['params']], w)}"
        for i, p in enumerate(cfg.parameters)
    )
    return (
        f"[calibrate] iteration {st['iteration'] + 1}/{cfg.max_iterations}: {len(w)} samples "
        f"({failed} failed), best misfit {min(misfits):.4g}, ESS {st['ess']:.2f}, sigma {st['sigma']:.4g}; "
        f"posterior mean {est} ({st['wall_seconds']:.0f} s)"
    )


def _weighted_mean(x, w) -> float:
    return float(np.sum(w * np.asarray(x, dtype=float)) / np.sum(w))


def choice_probabilities(p: Parameter, values, w) -> dict:
    """The posterior mass of each choice of a categorical parameter (keys: the values as TOML writes them)."""
    out = {}
    for c in p.choices:
        mass = sum(float(wi) for v, wi in zip(values, w) if (tuple(v) if isinstance(v, list) else v) == c)
        out[json.dumps(case_value(c))] = mass / float(np.sum(w))
    return out


def _estimate(p: Parameter, values, w) -> str:
    if p.scale == "choice":
        probs = choice_probabilities(p, values, w)
        return ", ".join(f"{k} {v:.2f}" for k, v in probs.items())
    return f"{_weighted_mean(values, w):.4g}"


def weighted_quantile(x, w, q) -> float:
    """The q-quantile of the weighted sample (x_i, w_i): the inverse of the weights' CDF at the midpoints."""
    order = np.argsort(x)
    x, w = np.asarray(x)[order], np.asarray(w)[order]
    keep = w > 0
    x, w = x[keep], w[keep]
    c = (np.cumsum(w) - 0.5 * w) / w.sum()
    return float(np.interp(q, c, x))


def best_key(row) -> tuple:
    """The order of samples for ``best``: the smallest misfit; among equal misfits (bounds and classes
    met exactly leave many samples at 0) the latest iteration's, drawn around the posterior, and there
    the largest weight: a sample the posterior holds, not the first corner of the first design that met
    every bound. ``row``: (iteration, sample, params, misfit, status, weight)."""
    return (row[3], -row[0], -row[5])


def summarise(cfg: CalibrationConfig, history: list, out: Path, seconds: float) -> dict:
    last = history[-1]
    w = np.array(last["weights"])
    all_rows = [
        (st["iteration"], s, st["params"][s], st["misfit"][s], st["status"][s], st["weights"][s])
        for st in history
        for s in range(len(st["params"]))
    ]
    done = [r for r in all_rows if r[4] == "done"]
    best = min(done, key=best_key)
    params = {}
    for i, p in enumerate(cfg.parameters):
        values = [row[i] for row in last["params"]]
        tests = list(p.tests) if p.tests is not None else [t.name for t in cfg.tests]
        if p.scale == "choice":
            params[p.key] = {
                "choices": [case_value(c) for c in p.choices],
                "probabilities": choice_probabilities(p, values, w),
                "best": best[2][i],
                "scale": "choice",
                "tests": tests,
            }
            continue
        x = np.asarray(values, dtype=float)
        mean = _weighted_mean(x, w)
        params[p.key] = {
            "mean": mean,
            "std": float(np.sqrt(np.sum(w * (x - mean) ** 2) / np.sum(w))),
            "best": best[2][i],
            "ci95": [weighted_quantile(x, w, 0.025), weighted_quantile(x, w, 0.975)],
            "low": p.low,
            "high": p.high,
            "scale": p.scale,
            "tests": tests,
        }
    runs_per_sample = len(cfg.tests) * cfg.seeds
    return {
        "parameters": params,
        "best": {p.key: best[2][i] for i, p in enumerate(cfg.parameters)},
        "best_sample": {"iteration": best[0], "sample": best[1], "misfit": best[3]},
        "runs": len(all_rows) * runs_per_sample,
        "samples": len(all_rows),
        "failed_runs": sorted(
            str(f.relative_to(out / "runs")).removesuffix(".error.txt") for f in (out / "runs").rglob("*.error.txt")
        ),
        "iterations": [
            {
                "iteration": st["iteration"],
                "ess": st["ess"],
                "sigma": st["sigma"],
                "best_misfit": min(m for m in st["misfit"] if m is not None),
                "samples": len(st["params"]),
                "failed": st["status"].count("failed"),
                "wall_seconds": st["wall_seconds"],
            }
            for st in history
        ],
        "converged": converged(cfg, history),
        # ended: converged, or max_iterations run (false for the outputs of a calibration so far)
        "complete": converged(cfg, history) or len(history) >= cfg.max_iterations,
        "method": "GrainLearning's iterative Bayesian filter: SMC with the likelihood exp(-misfit / (2 sigma)) "
        "tempered to the target effective sample size (sigma >= 1), weights / proposal density, "
        "Gaussian-mixture resampling; statistics of the last iteration's weighted samples",
        "misfit": "sum of squared normalised residuals (micro/calibrate.py docstring)",
        "config": cfg.source,
        "config_sha256": cfg.digest(),
        # the iterations' own times, summed: a rerun on a finished calibration only rewrites the outputs
        "wall_seconds": sum(st["wall_seconds"] for st in history),
        "wall_seconds_this_invocation": seconds,
    }


def write_outputs(cfg: CalibrationConfig, result: dict, history: list, out: Path) -> None:
    import io

    import tomli_w

    write_json(out / "calibration.json", result)
    buf = io.StringIO()
    wr = csv.writer(buf)
    wr.writerow(["iteration", "sample", *[p.key for p in cfg.parameters], "misfit", "weight", "status"])
    for st in history:
        for s, row in enumerate(st["params"]):
            m = st["misfit"][s]
            wr.writerow(
                [
                    st["iteration"],
                    s,
                    *[json.dumps(v) if not isinstance(v, float) else repr(v) for v in row],
                    "" if m is None else repr(m),
                    repr(float(st["weights"][s])),
                    st["status"][s],
                ]
            )
    write_atomic(out / "samples.csv", buf.getvalue())
    best = {k: v for p in cfg.parameters for k in (p.key, *p.also) for v in [result["best"][p.key]]}
    write_atomic(
        out / "best.toml",
        "# the best sample of icebond micro calibrate, as case overrides "
        f"(misfit {result['best_sample']['misfit']:.4g})\n" + tomli_w.dumps(best),
    )
    from .calibration_report import write_report

    write_report(cfg, result, history, out)


def scale_notes(cfg: CalibrationConfig) -> list[str]:
    """One line for each scaled paper test that keeps the paper's punch speed: its strain rate is then
    1/scale times the paper's, which moves a rate-dependent (creeping) specimen to another test."""
    return [
        f"icebond micro calibrate: note: test {t.name!r} at scale {t.scale:g} keeps the paper's punch speed, so "
        f"its strain rate is {1 / t.scale:.3g}x the paper's (keep_strain_rate = true keeps the rate)"
        for t in cfg.tests
        if t.paper is not None and t.scale < 1.0 and not t.keep_strain_rate
    ]


def main_calibrate(args) -> int:
    """The command-line entry (icebond micro calibrate)."""
    from icebond.common.plan import announce

    from .estimate import items_plan
    from .mpi import world

    cfg = read_config(args.config)
    mid = [[p.mid() for p in cfg.parameters]]
    plan = items_plan(
        sample_items(cfg, 0, mid),
        "icebond micro calibrate",
        world().size,
        repeat=cfg.runs_per_iteration * cfg.max_iterations,
        what=f" at most ({cfg.runs_per_iteration} samples x {cfg.max_iterations} iterations)",
    )
    log = (lambda line: print(line, file=sys.stderr, flush=True)) if world().is_root else (lambda line: None)
    for line in scale_notes(cfg):
        log(line)
    if not args.so_far and announce(plan, yes=args.yes, check=args.check, log=log):
        return 0
    res = calibrate(cfg, args.out, progress=lambda line: print(line, flush=True), comm=world(), so_far=args.so_far)
    if world().is_root:
        best = ", ".join(
            f"{k} = {v:.4g}" if isinstance(v, float) else f"{k} = {json.dumps(v)}" for k, v in res["best"].items()
        )
        print(
            f"icebond micro calibrate: {res['runs']} runs ({len(res['failed_runs'])} failed) in "
            f"{res['wall_seconds']:.0f} s ({res['wall_seconds_this_invocation']:.0f} s in this invocation); "
            f"best {best}; {Path(args.out) / 'calibration.json'}"
        )
    return 0
