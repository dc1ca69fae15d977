"""Virtual experiments on a representative agglomerate, run as micro task-farm batches.

For every packing seed:

* constant strain-rate compression at several rates (multiples of the case's rate v/H, spanning two
  decades in the full set), to failure: modulus, rate dependence, strength vs rate;
* creep at three stress levels below the strength (servo-controlled punch, ramp then hold), at
  fractions of the mean peak stress of the slowest rate test (the weakest the material showed);
* relaxation after a fast strain step (4 x the base rate to half the peak strain, punch stopped, hold);
* a confined variant of the base-rate test: a rigid cylinder around the specimen (uniaxial strain up
  to the wall's Hertz compliance). With the axial and lateral strain and stress of the free and the
  confined test, the isotropic split into bulk and shear response is determined: the free test gives
  E and nu, the confined one M = K + 4/3 G independently (lateral stress and strain are recorded,
  so the fit does not have to assume a perfectly rigid wall).

With ``long`` (``--long``): long creep holds at ``long_creep_fractions`` of the same strength on the
first seed, each covering ``long_hold_real`` s of real time (one hour; micro time = that /
``time_scale``, the paper's 200) or ending earlier where the specimen creeps to the end strain, with
the adaptive time step and density scaling where it passes the check. The long levels are lower than
the short holds' because at those (0.3-0.7 of the strength) the unconfined specimen creeps to the end
strain within minutes of real time at -10 C and at -35 C alike (docs/coupling_long/README.md): a card
for hours needs the low stresses a frozen wall carries. Phase 2 then also runs the middle long level's
short hold with the real masses and with each factor of ``long_density_scalings``, and the long holds use the largest factor
whose creep curve differs from the real masses' by less than LONG_DENSITY_TOLERANCE of the final
strain, or none (experiments.json "long": the checks, their inertial numbers, and each long run's
reach and cost). A ladder rather than one factor because the scaling's error grows steeply with it:
on the full-size polyethylene specimen at 0.158 MPa (benchmarks/creep_density_scaling.py) x3 moved
the curve by 0.14 %, x10 by 1.9 %, x30 by 5.4 %, x100 by 10 %, so one factor either fails or gives
away most of the saving. Phase 3 runs the long holds; they enter
experiments.json as creep experiments with ``"long": true`` (the fit uses them; ``icebond coupling fit``
compares the card with and without them).

Phase 1 runs the rate tests (their peaks set the creep levels and the relaxation strain), phase 2 the
rest. Each phase is one batch (`micro.batch.run_batch`), so `mpiexec -n K icebond coupling
experiments ...` farms the runs over the ranks. The result is DIR/experiments.json and one
experiment.csv per run in the format coupling.fit reads.

With ``temperatures`` the same set runs at each temperature ([loading] temperature of the case) as one
task farm (phase 1: the rate tests of every temperature; phase 2: the rest of every temperature, each
temperature's levels from its own phase 1), into DIR/T<K>K/ (each an ordinary experiments folder) and
DIR/temperatures.json (the layout: :mod:`coupling.experiments.temperature_set`).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from icebond.common.version import icebond_version
from icebond.micro.batch import run_batch
from icebond.micro.case import Case, case_to_toml, load_case
from icebond.micro.output import write_csv, write_json
from icebond.micro.paper.presets import paper_case

from ..kinds import CREEP, RATE, RELAXATION
from ..timescale import PAPER_TIME_SCALE

LONG_DENSITY_TOLERANCE = 0.02  # largest creep-strain difference / final strain that density scaling may make
EXPERIMENT_HEADER = ["time_s", "axial_strain", "lateral_strain", "axial_stress_Pa", "lateral_stress_Pa", "broken_bonds"]


@dataclass
class Plan:
    rate_factors: list = field(default_factory=lambda: [4.0, 1.0, 0.25, 0.1, 0.04])
    seeds: list = field(default_factory=lambda: [0, 1, 2, 3, 4])
    creep_fractions: list = field(default_factory=lambda: [0.3, 0.5, 0.7])
    hold_time: float = 0.05  # s of creep or relaxation hold
    relax_fraction: float = 0.5  # relaxation strain / peak strain at the base rate
    scale: float = 1.0  # specimen scale of the base case (paper cases only)
    end_strain: float = 0.06
    relaxation: bool = True  # the relaxation test of each seed
    confined: bool = True  # the confined base-rate test of each seed
    long: bool = False  # long creep holds on the first seed (module docstring)
    long_hold_real: float = 3600.0  # s of real time a long hold covers unless the specimen fails first
    # the long holds' levels, fractions of the slowest rate test's peak (module docstring: why lower)
    long_creep_fractions: list = field(default_factory=lambda: [0.03, 0.06, 0.1])
    time_scale: float = PAPER_TIME_SCALE  # real s per micro s for long_hold_real
    # density-scaling factors tried for the long holds: the largest that passes the check is used
    long_density_scalings: list = field(default_factory=lambda: [100.0, 30.0, 10.0, 3.0])

    @classmethod
    def quick(cls) -> "Plan":
        # a few minutes on a 2-core machine: a small specimen, 2 seeds, 3 rates over 1.2 decades
        return cls(rate_factors=[4.0, 1.0, 0.25], seeds=[0, 1], hold_time=0.01, scale=0.6, end_strain=0.05)


def _tag(v: float) -> str:
    """A number for a folder name (no '+' of exponents)."""
    return f"{v:.4g}".replace("+", "")


def _base_case(case_path, plan: Plan) -> Case:
    if case_path is None:
        return paper_case("polyethylene", "high", 100, scale=plan.scale, end_strain=plan.end_strain)
    case = load_case(case_path)
    if plan.scale != 1.0 and case.packing.file is None and case.packing.shape == "cylinder":
        from icebond.micro.paper.presets import scaled_porosity

        pk = case.packing
        pk.porosity = scaled_porosity(
            pk.porosity, pk.particle_diameter, pk.specimen_diameter, pk.specimen_height, plan.scale
        )
        pk.specimen_diameter *= plan.scale
        pk.specimen_height *= plan.scale
    return case


def _variant(base: Case, name: str, seed: int, **loading) -> Case:
    d = base.to_dict()
    d["name"] = name
    if base.packing.file is None:
        d["packing"]["seed"] = seed
    d["loading"].update(loading)
    d["output"].update(vtk_frames=0, progress=False, curve_points=500)
    from icebond.micro.case import case_from_dict

    return case_from_dict(d, source=name, base_dir=base.base_dir)


def _write_batch(out: Path, name: str, entries: list[tuple[str, str, Case]]) -> Path:
    """Case files plus a batch file listing them (only rank 0 calls this). ``entries``: (name of the
    run in the batch, case file relative to ``out``, case)."""
    lines = []
    for run_name, rel, c in entries:
        path = out / rel
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(case_to_toml(c))
        lines += ["[[cases]]", f'name = "{run_name}"', f'file = "{rel}"', ""]
    path = out / f"{name}.toml"
    path.write_text("\n".join(lines))
    return path


@dataclass
class _Set:
    """The experiments at one temperature: their folder (experiments.json, cases/, runs/), the base
    case, and where their runs sit in the batch (``prefix`` + name, relative to the batch's folder)."""

    folder: Path
    base: Case
    rel: str  # the folder relative to the batch file's folder ("" or "T248.15K/")
    prefix: str  # batch names: "" (runs in out/runs) or "T248.15K/runs/" (runs in out)
    temperature: float | None = None
    rate_cases: list = field(default_factory=list)
    cases: list = field(default_factory=list)
    meta: dict = field(default_factory=dict)
    levels: dict = field(default_factory=dict)
    check_cases: list = field(default_factory=list)  # the density-scaling check of the long holds
    long_cases: list = field(default_factory=list)
    long: dict = field(default_factory=dict)  # experiments.json "long"

    def entries(self, cases):
        return [(self.prefix + c.name, f"{self.rel}cases/{c.name}.toml", c) for c in cases]

    def where(self) -> str:
        return "" if self.temperature is None else f" at {self.temperature:g} K"


def _at_temperature(base: Case, temperature: float) -> Case:
    from icebond.micro.case import case_from_dict

    d = base.to_dict()
    d["loading"]["temperature"] = float(temperature)
    return case_from_dict(d, source=f"{base.name} at {temperature:g} K", base_dir=base.base_dir)


def check_long_levels(levels, shown: str) -> None:
    """The long holds' levels: distinct fractions in (0, 1) of the slowest rate test's peak stress
    (ValueError naming ``shown``, the option or key with its value, otherwise)."""
    if not (
        levels
        and len(set(levels)) == len(levels)
        and all(isinstance(f, (int, float)) and 0.0 < f < 1.0 for f in levels)
    ):
        raise ValueError(f"{shown}: expected distinct fractions of the slowest rate test's peak stress, each in (0, 1)")


def experiments_plan(base, plan: Plan, n_temperatures: int, ranks: int, command: str):
    """What the set runs and about how long (common/plan.py): phase 1 exactly (the rate tests), phase 2
    as creep, relaxation and confined runs each lasting about a base-rate test plus the hold."""
    from icebond.common.plan import Plan as RunPlan
    from icebond.micro.estimate import LIMITS_FARM, case_plan, estimate_case

    H, v0 = base.packing.specimen_height, base.loading.punch_velocity
    out = RunPlan(command)
    t1 = 0.0
    for f in plan.rate_factors:
        c = _variant(
            base,
            f"rate_x{_tag(f)}",
            plan.seeds[0],
            punch_velocity=v0 * f,
            end_strain=plan.end_strain,
            end_time=None,
            control="velocity",
            hold_strain=None,
            lateral_wall=False,
        )
        sub = case_plan(c, command)
        out.exceeded += sub.exceeded
        t1 += sub.seconds
    per_seed2 = len(plan.creep_fractions) + int(plan.relaxation) + int(plan.confined)
    e = estimate_case(base)
    base_time = plan.end_strain * H / v0
    t2 = per_seed2 * e["seconds"] * (base_time + plan.hold_time) / max(e["simulated_time_s"], 1e-300)
    seeds, k = len(plan.seeds), max(n_temperatures, 1)
    runs = k * seeds * (len(plan.rate_factors) + per_seed2)
    out.add(
        f"{base.name}: {k} temperature(s) x {seeds} seed(s) x ({len(plan.rate_factors)} rate tests + "
        f"{per_seed2} creep, relaxation and confined tests) = {runs:,} runs, about {e['particles']:,.0f} "
        f"particles each"
        + (
            f"; + {len(plan.long_creep_fractions)} long holds ({plan.long_hold_real:g} s real "
            "each, not in the estimate)"
            if plan.long
            else ""
        )
    )
    out.seconds = k * seeds * (t1 + t2) / max(ranks, 1)
    out.limit("runs", runs, LIMITS_FARM["runs"])
    out.limit("estimated time", out.seconds / 86400, LIMITS_FARM["seconds"] / 86400, " days")
    return out


def run_experiments(
    case_path,
    out,
    quick: bool = False,
    seeds: int | None = None,
    comm=None,
    progress=print,
    *,
    temperatures=None,
    plan: Plan | None = None,
    check: bool = False,
    yes: bool = False,
) -> Path | None:
    """Run the whole set into `out`; returns out/experiments.json.

    ``temperatures`` (K, at least two, distinct, > 0): the set at each temperature ([loading]
    temperature of the case), as one task farm: phase 1 holds the rate tests of every temperature,
    phase 2 the rest of every temperature, each temperature's creep levels and relaxation strain from
    its own rate tests. Then out/T<K>K/ is an ordinary experiments folder for each, and the return
    value is out/temperatures.json (:mod:`coupling.experiments.temperature_set`).
    ``plan``: the experiment plan (default: ``Plan.quick()`` with ``quick``, else ``Plan()``).
    ``check``: print what it would run and about how long (experiments_plan) and return None; ``yes``: run
    even above the plan's limits.
    """
    from dataclasses import replace

    from icebond.micro.mpi import ranks

    from .temperature_set import MIN_EXPERIMENT_TEMPERATURES, check_temperatures, folder_name

    job = ranks(comm)
    plan = plan if plan is not None else (Plan.quick() if quick else Plan())
    if plan.long and not all(isinstance(f, (int, float)) and 1.0 < f < math.inf for f in plan.long_density_scalings):
        raise ValueError(
            f"Plan.long_density_scalings = {plan.long_density_scalings!r}: expected finite factors > 1 "
            "(the real masses are always the check's reference)"
        )
    if plan.long:
        check_long_levels(plan.long_creep_fractions, f"Plan.long_creep_fractions = {plan.long_creep_fractions!r}")
    if seeds is not None:
        if isinstance(seeds, bool) or not isinstance(seeds, int) or seeds < 1:
            raise ValueError(f"seeds = {seeds!r}: expected an integer >= 1 (the packing seeds 0 .. seeds-1)")
        plan = replace(plan, seeds=list(range(seeds)))
    out = Path(out)
    temps = (
        None
        if temperatures is None
        else check_temperatures(list(temperatures), "temperatures", MIN_EXPERIMENT_TEMPERATURES)
    )
    base = _base_case(case_path, plan)
    base.loading.end_strain = base.loading.end_strain or plan.end_strain
    from icebond.common.plan import announce

    if announce(
        experiments_plan(base, plan, len(temps or []), job.size, "icebond coupling experiments"),
        yes=yes,
        check=check,
        log=progress,
    ):
        return None
    if temps is None:
        sets, runs_root = [_Set(out, base, "", "")], out / "runs"
    else:
        sets = [
            _Set(out / folder_name(T), _at_temperature(base, T), f"{folder_name(T)}/", f"{folder_name(T)}/runs/", T)
            for T in temps
        ]
        runs_root = out
    H = base.packing.specimen_height
    v0 = base.loading.punch_velocity
    r0 = v0 / H

    def rate_name(f, seed):
        return f"rate_{_tag(f * r0)}_seed{seed}"

    # phase 1: the rate tests of every temperature
    for st in sets:
        st.rate_cases = [
            _variant(
                st.base,
                rate_name(f, s),
                s,
                punch_velocity=v0 * f,
                end_strain=base.loading.end_strain,
                end_time=None,
                control="velocity",
                hold_strain=None,
                lateral_wall=False,
            )
            for s in plan.seeds
            for f in plan.rate_factors
        ]
    entries1 = [e for st in sets for e in st.entries(st.rate_cases)]
    batch1 = job.on_root(lambda: str(_write_batch(out, "phase1_rates", entries1)))
    at = "" if temps is None else f" at {len(temps)} temperatures"
    progress(f"[experiments] phase 1: {len(entries1)} constant-rate tests{at}")
    rep1 = run_batch(batch1, runs_root, comm=job, progress=progress)
    # phase 2: creep, relaxation, confined; each temperature's levels from its own rate tests
    for st in sets:
        _phase2_cases(st, plan, rate_name, v0, r0, rep1)
    entries2 = [e for st in sets for e in st.entries(st.cases)]
    rep2 = {"failed": []}
    if entries2:
        batch2 = job.on_root(lambda: str(_write_batch(out, "phase2_creep_relax_confined", entries2)))
        progress(f"[experiments] phase 2: {len(entries2)} creep, relaxation and confined tests{at}")
        rep2 = run_batch(batch2, runs_root, comm=job, progress=progress)
    failed = rep1["failed"] + rep2["failed"]
    if plan.long:  # phase 3: the long holds, with density scaling where its check passed
        for st in sets:
            _long_cases(st, plan)
        entries3 = [e for st in sets for e in st.entries(st.long_cases)]
        batch3 = job.on_root(lambda: str(_write_batch(out, "phase3_long_creep", entries3)))
        hours = plan.long_hold_real / 3600.0
        progress(
            f"[experiments] phase 3: {len(entries3)} long creep holds{at} ({hours:g} h real = "
            f"{plan.long_hold_real / plan.time_scale:g} s micro each, or to the end strain)"
        )
        failed += run_batch(batch3, runs_root, comm=job, progress=progress)["failed"]

    def finish():
        paths = [_finish_set(st, plan, quick, H, r0, failed) for st in sets]
        if temps is None:
            return str(paths[0])
        from .temperature_set import write_index

        bm = base.bond_material
        bond = {
            "reference_temperature_K": bm.reference_temperature,
            "activation_energy_J_per_mol": bm.activation_energy,
            "activation_switch_temperature_K": bm.activation_switch_temperature,
            "strength_temperature_coefficient_per_K": bm.strength_temperature_coefficient,
        }
        return str(
            write_index(
                out,
                temps,
                bm.reference_temperature,
                case=base.name,
                bond=bond,
                creep_factors=[st.base.bond_material.temperature_factors(st.base.temperature)[0] for st in sets],
                extra={
                    "case_sha256": base.digest(),
                    "icebond_version": icebond_version(),
                    "seeds": plan.seeds,
                    "quick": quick,
                    "time_scale": plan.time_scale,
                },
            )
        )

    return Path(job.on_root(finish))


def _phase2_cases(st: _Set, plan: Plan, rate_name, v0: float, r0: float, rep1: dict) -> None:
    """The creep, relaxation and confined cases of one temperature, from its own rate tests."""
    base = st.base
    runs = st.folder / "runs"
    summaries = {
        c.name: json.loads((runs / c.name / "summary.json").read_text())
        for c in st.rate_cases
        if (runs / c.name / "summary.json").is_file()
    }
    slow = [
        summaries[rate_name(min(plan.rate_factors), s)]
        for s in plan.seeds
        if rate_name(min(plan.rate_factors), s) in summaries
    ]
    basis = [summaries[rate_name(1.0, s)] for s in plan.seeds if rate_name(1.0, s) in summaries] or slow
    if not slow or not basis:
        raise RuntimeError(
            f"phase 1 failed for every seed{st.where()} ({rep1['failed']}): no strength to set creep levels"
        )
    peak_slow = float(np.mean([s["peak_stress_Pa"] for s in slow]))
    peak_strain = float(np.mean([s["peak_strain"] for s in basis]))
    modulus = float(np.nanmean([s["youngs_modulus_Pa"] or math.nan for s in basis]))
    st.levels = {"peak_stress_slowest_Pa": peak_slow, "peak_strain_base": peak_strain, "modulus_Pa": modulus}
    cases, meta = st.cases, st.meta
    for s in plan.seeds:
        for frac in plan.creep_fractions:
            sig = frac * peak_slow
            name = f"creep_{_tag(sig / 1e6)}MPa_seed{s}"
            # ramp at about the base rate (the servo's top speed is v0), then hold
            ramp = _ramp(sig, modulus, r0, plan)
            cases.append(_creep_case(base, name, s, sig, ramp, plan.hold_time, peak_strain, v0))
            meta[name] = CREEP.entry(sig, ramp_time_s=ramp)
        if plan.relaxation:
            eps = plan.relax_fraction * peak_strain
            name = f"relax_{_tag(eps)}_seed{s}"
            ramp = eps / (4.0 * r0)
            cases.append(
                _variant(
                    base,
                    name,
                    s,
                    punch_velocity=4.0 * v0,
                    hold_strain=eps,
                    end_time=ramp + plan.hold_time,
                    end_strain=None,
                    control="velocity",
                    lateral_wall=False,
                )
            )
            meta[name] = RELAXATION.entry(eps, ramp_time_s=ramp)
        if plan.confined:
            name = f"confined_rate_{_tag(r0)}_seed{s}"
            cases.append(
                _variant(
                    base,
                    name,
                    s,
                    punch_velocity=v0,
                    end_strain=peak_strain,
                    end_time=None,
                    control="velocity",
                    hold_strain=None,
                    lateral_wall=True,
                )
            )
            meta[name] = RATE.entry(r0, confined=True)
    if plan.long:
        # the check of density scaling for the long holds: the middle long level's short hold on the
        # first seed, adaptive step, with the real masses (first) and each factor tried
        s, frac = plan.seeds[0], sorted(plan.long_creep_fractions)[len(plan.long_creep_fractions) // 2]
        sig = frac * peak_slow
        ramp = _ramp(sig, modulus, r0, plan)
        for f in [1.0] + sorted(set(map(float, plan.long_density_scalings)), reverse=True):
            name = f"check_creep_{_tag(sig / 1e6)}MPa_seed{s}_density{_tag(f)}"
            st.check_cases.append(
                _creep_case(
                    base,
                    name,
                    s,
                    sig,
                    ramp,
                    plan.hold_time,
                    peak_strain,
                    v0,
                    time_step_control="adaptive",
                    time_step=None,
                    density_scaling=f,
                )
            )
        cases += st.check_cases


def _ramp(sig: float, modulus: float, r0: float, plan: Plan) -> float:
    """A creep ramp at about the base rate (the servo's top speed is v0)."""
    return 1.2 * sig / (modulus * r0) if modulus > 0 else 0.2 * plan.hold_time


def _creep_case(
    base: Case, name: str, seed: int, sig: float, ramp: float, hold: float, peak_strain: float, v0: float, **loading
) -> Case:
    """A servo creep test: the stress ramped to sig, then held for `hold` s or to the end strain."""
    return _variant(
        base,
        name,
        seed,
        control="stress",
        target_stress=sig,
        ramp_time=ramp,
        end_time=ramp + hold,
        end_strain=min(0.5, 3 * peak_strain),
        punch_velocity=v0,
        hold_strain=None,
        lateral_wall=False,
        **loading,
    )


def _read_run(folder: Path) -> tuple[dict, np.ndarray, np.ndarray] | None:
    if not (folder / "summary.json").is_file():
        return None
    c = np.atleast_1d(np.genfromtxt(folder / "curve.csv", delimiter=",", names=True))
    return json.loads((folder / "summary.json").read_text()), c["time_s"], c["strain"]


def density_check(reference: Path, scaled: Path, tolerance: float = LONG_DENSITY_TOLERANCE) -> dict:
    """The density-scaling check of the long holds: the largest creep-strain difference of the scaled
    run from the reference over the reference's times (the scaled curve interpolated), as a fraction of
    the reference's final strain; passed below `tolerance`. Missing runs: not passed."""
    a, b = _read_run(reference), _read_run(scaled)
    out = {"reference": reference.name, "scaled": scaled.name, "tolerance": tolerance}
    if a is None or b is None:
        return out | {"passed": False, "why": "a check run is missing (failed)"}
    (sa, ta, ea), (sb, tb, eb) = a, b
    t_end = min(ta[-1], tb[-1])
    keep = ta <= t_end
    diff = float(np.max(np.abs(np.interp(ta[keep], tb, eb) - ea[keep])) / abs(ea[keep][-1]))
    return out | {
        "density_scaling": sb["density_scaling"],
        "difference": diff,
        "passed": bool(diff < tolerance),
        "inertial_number": sb["inertial_number"],
        "steps": [sa["steps"], sb["steps"]],
        "wall_seconds": [sa["wall_seconds"], sb["wall_seconds"]],
    }


def _long_cases(st: _Set, plan: Plan) -> None:
    """The long holds of one temperature at its long levels (fractions of its phase-1 strength), on the
    first seed."""
    lv, base = st.levels, st.base
    runs = st.folder / "runs"
    checks = [density_check(runs / st.check_cases[0].name, runs / c.name) for c in st.check_cases[1:]]
    f, check = choose_density_scaling(checks)
    hold = plan.long_hold_real / plan.time_scale
    H, v0 = base.packing.specimen_height, base.loading.punch_velocity
    s = plan.seeds[0]
    for frac in plan.long_creep_fractions:
        sig = frac * lv["peak_stress_slowest_Pa"]
        ramp = _ramp(sig, lv["modulus_Pa"], v0 / H, plan)
        name = f"long_creep_{_tag(sig / 1e6)}MPa_seed{s}"
        st.long_cases.append(
            _creep_case(
                base,
                name,
                s,
                sig,
                ramp,
                hold,
                lv["peak_strain_base"],
                v0,
                time_step_control="adaptive",
                time_step=None,
                density_scaling=f,
            )
        )
        st.meta[name] = CREEP.entry(sig, ramp_time_s=ramp, long=True)
    st.long = {
        "hold_real_s": plan.long_hold_real,
        "time_scale": plan.time_scale,
        "hold_time_s": hold,
        "density_scaling": f,
        "density_check": check,
        "density_checks": checks,
    }


def choose_density_scaling(checks: list[dict]) -> tuple[float, dict | None]:
    """The long holds' density scaling from the checks of the factors tried (density_check, in any
    order): the largest factor that passed, with its check, else 1 with the check of the smallest factor
    (the nearest miss; None without checks)."""
    passed = [c for c in checks if c["passed"]]
    if passed:
        best = max(passed, key=lambda c: c["density_scaling"])
        return float(best["density_scaling"]), best
    tried = [c for c in checks if "density_scaling" in c]
    return 1.0, (min(tried, key=lambda c: c["density_scaling"]) if tried else (checks[0] if checks else None))


def _long_record(st: _Set) -> dict:
    """experiments.json "long": the check, and per long hold how far it reached and what it cost."""
    runs = []
    for c in st.long_cases:
        got = _read_run(st.folder / "runs" / c.name)
        if got is None:
            continue
        summ, t, strain = got
        ramp = st.meta[c.name]["ramp_time_s"]
        reached = float(t[-1]) - ramp
        runs.append(
            {
                "name": c.name,
                "stress_Pa": st.meta[c.name]["stress_Pa"],
                "hold_reached_s": reached,
                "hold_reached_real_s": reached * st.long["time_scale"],
                "ended_by": "hold" if reached >= 0.999 * st.long["hold_time_s"] else "end strain or failure",
                "final_strain": float(strain[-1]),
                "steps": summ["steps"],
                "wall_seconds": summ["wall_seconds"],
                "dt_min_s": summ["dt_min_s"],
                "dt_max_s": summ["dt_max_s"],
                "inertial_number": summ["inertial_number"],
            }
        )
    return st.long | {"runs": runs}


def _finish_set(st: _Set, plan: Plan, quick: bool, H: float, r0: float, failed: list) -> Path:
    """One temperature's experiments.json and experiment.csv files (only rank 0 calls this)."""
    experiments = []
    checks = {c.name for c in st.check_cases}
    for c in st.rate_cases + [c for c in st.cases if c.name not in checks] + st.long_cases:
        run = st.folder / "runs" / c.name
        if not (run / "summary.json").is_file():
            continue
        entry = {"name": c.name, "seed": c.packing.seed, "confined": False, "curve": f"runs/{c.name}/experiment.csv"}
        entry |= st.meta.get(c.name, RATE.entry(c.loading.punch_velocity / H))
        experiments.append(entry)
        _experiment_csv(run)
    mine = sorted(f.removeprefix(st.prefix) for f in failed if f.startswith(st.prefix))
    data = {
        "case": st.base.name,
        "case_sha256": st.base.digest(),
        "icebond_version": icebond_version(),
        "seeds": plan.seeds,
        "quick": quick,
        # real s per micro s: the experiments' own (their long holds were sized with it); the fit reads it
        "time_scale": plan.time_scale,
        "base_strain_rate": r0,
        "peak_stress_slowest_Pa": st.levels["peak_stress_slowest_Pa"],
        "peak_strain_base": st.levels["peak_strain_base"],
        "failed": mine,
        "experiments": experiments,
    }
    # the runs' temperature, also for one case with [loading] temperature (the card is valid there)
    data["temperature_K"] = st.base.temperature
    if st.long:
        data["long"] = _long_record(st)
    write_json(st.folder / "experiments.json", data)
    return st.folder / "experiments.json"


def _experiment_csv(run: Path) -> None:
    """Merge a micro run's curve.csv and lateral.csv into the experiment format."""
    c = np.genfromtxt(run / "curve.csv", delimiter=",", names=True)
    lat = np.genfromtxt(run / "lateral.csv", delimiter=",", names=True)
    c, lat = np.atleast_1d(c), np.atleast_1d(lat)
    write_csv(
        run / "experiment.csv",
        EXPERIMENT_HEADER,
        [
            c["time_s"],
            c["strain"],
            lat["lateral_strain"],
            c["stress_Pa"],
            lat["lateral_stress_Pa"],
            c["broken_bonds"].astype(np.int64),
        ],
    )
