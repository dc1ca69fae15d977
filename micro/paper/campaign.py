"""The reference paper's uniaxial campaign (`icebond micro paper --out DIR`), run as one task farm.

What it runs
------------
Chan et al. (2022) compress four materials (polyethylene, glass, alpha_alumina, sand) at two punch
speeds (high, low) and two water saturations (100 %, 75 %): 16 configurations, each
``micro.paper.presets.paper_case(material, rate, saturation)`` with

* ``loading.time_step_control = "adaptive"``: the step follows the stiffness present (bonds, Hertz
  contacts at their actual overlaps, an impact term; micro/timestep.py) instead of the fixed bound for
  the stiffest contact the run could ever see, which is mostly far lower. That makes the campaign
  affordable, above all the low-rate cases (8x longer in simulated time). ``time_step_control="fixed"``
  (``--time-step-control fixed``) runs the same campaign with the fixed step, the reference the
  adaptive one is checked against (benchmarks/compare_campaigns.py; docs/paper/README.md).
* ``loading.stop_after_peak = 0.5``: a run stops once the stress has fallen below half of its peak
  (after a bond has broken). The campaign wants modulus, strength, behaviour class and fracture
  pattern, all decided by then; what follows is debris flying apart, which costs many steps and
  tells nothing the table or the report uses.
* ``bond_material.creep_stress_unit``: the creep law read with sigma in Pa (the default, as in the
  reference code) and/or in MPa (DESIGN.md: the paper never says; with m ~ 0.1 the reading decides
  whether the bonds creep away at the low rate). ``both`` runs every case twice in the same farm.
* output kept modest: 10 VTK frames, 400 curve points.
* ``loading.density_scaling`` only when asked (``density_scaling=F``, default 1: the paper's masses):
  F at the low rate and F/64 at the high rate, the same inertial number at both. The tests are
  quasi-static (inertial number ~1e-5), so heavier particles, which allow a sqrt(F) larger step,
  leave the curve unchanged: measured on sand scaled 0.25 to 3 % strain, F = 100 at the low rate
  moved the curve by 0.09 % of its peak (I = 6.4e-5) and F = 10 at the high rate by 0.2 % (I = 1.4e-4).

``quick`` keeps the three spherical materials at full size (~230 particles) and shrinks the sand
specimen by QUICK_SAND_SCALE (its ~11,200 grains would dominate the whole campaign).

Layout
------
::

    DIR/<material>_<rate>_<saturation>/     one run folder (curve.csv, summary.json, lateral.csv,
                                            timestep.csv, particles.pvd, vtk/...) with one seed,
    DIR/<material>_<rate>_<saturation>/seedK/   or one per packing seed K = 0..N-1 with N > 1
    DIR/table.csv, DIR/campaign.json        one row per configuration; settings and seed-0 summaries
    DIR/creep_MPa/...                       the same for the MPa reading
    DIR/report.md, DIR/figures/             micro.paper.report.write_report(DIR)
    DIR/batch.json                          the farm's report (micro/batch.py)

The runs are BatchItems named like their folders ("creep_MPa/glass_low_75/seed1") and go through
micro.batch.run_items: longest first from a shared counter under mpiexec, DIR/<parent>/.<last>.partial
renamed when complete, finished runs skipped and partial ones resumed from their checkpoints when the
same command is run again, a failing run written to DIR/<name>.error.txt while the others go on. A
finished run whose case differs from the one asked for (another --quick, --end-strain or --keep-strain-rate, or seed
folders where a one-seed run is expected) stops the campaign before anything runs.

The MPa reading alone (``creep_stress_units=("MPa",)``) writes only DIR/creep_MPa/ and leaves DIR's
table and campaign.json as they are, so a Pa campaign and a later MPa one in the same DIR give the
report with both readings.
"""

from __future__ import annotations

import json
import math
import shlex
import time
from pathlib import Path

import numpy as np

from ..batch import BatchItem, run_items
from ..case import TIME_STEP_CONTROLS, Case, CaseError, with_overrides
from ..output import write_csv, write_json
from .presets import DEFAULT_END_STRAIN, MATERIALS, RATES, SATURATIONS, paper_case, paper_data

__all__ = [
    "run_campaign",
    "campaign_case",
    "campaign_items",
    "table_row",
    "table_header",
    "QUICK_SAND_SCALE",
    "TABLE_HEADER",
]

# A quick sand specimen of 3 x 4.8 mm: 6 grains of 0.5 mm across, ~265 particles (~1240 bonds at 100 %),
# about the ~230 of the full-size spherical materials, so the quick table compares like with like. Its
# runs still cost the most (smaller, stiffer grains: smaller steps; ~35 s for high rate at 100 % here), so
# 0.4 (~650 particles) would make sand the quick campaign's bottleneck, while below 0.3 the loosely packed
# wall layer takes over (porosity 0.42 -> 0.49 at 0.3, 0.51 at 0.25, 0.53 at 0.2: fewer bonds per grain).
QUICK_SAND_SCALE = 0.3
STOP_AFTER_PEAK = 0.5
VTK_FRAMES = 10
CURVE_POINTS = 400
CREEP_UNITS = ("Pa", "MPa")
RATE_RATIO = 8.0  # high / low punch speed (32 / 4 mm/s)
UNIT_FOLDER = {"Pa": "", "MPa": "creep_MPa"}
TABLE_HEADER = [
    "material",
    "rate",
    "saturation",
    "n_particles",
    "n_bonds",
    "youngs_modulus_Pa",
    "breakage_stress_Pa",
    "breakage_strain",
    "broken_bond_fraction",
    "n_fragments",
    "largest_fragment_fraction",
    "behaviour",
    "steps",
    "wall_seconds",
]
NUMERIC = [h for h in TABLE_HEADER if h not in ("material", "rate", "saturation", "behaviour")]


def config_name(material: str, rate: str, saturation: int) -> str:
    return f"{material}_{rate}_{int(saturation)}"


def run_name(material, rate, saturation, seed: int, seeds: int, unit: str) -> str:
    """The batch name of one run = its folder relative to DIR."""
    parts = [UNIT_FOLDER[unit], config_name(material, rate, saturation)] + ([f"seed{seed}"] if seeds > 1 else [])
    return "/".join(p for p in parts if p)


def rate_density_scaling(density_scaling: float, rate: str) -> float:
    """The campaign's density scaling at a rate: the given factor at the low rate, and at the high rate
    the factor that gives the same inertial number (I ~ rate sqrt(density): 8x the speed, so / 64)."""
    return density_scaling if rate == "low" else max(1.0, density_scaling / RATE_RATIO**2)


def campaign_case(
    material: str,
    rate: str,
    saturation: int,
    seed: int = 0,
    scale: float = 1.0,
    unit: str = "Pa",
    end_strain: float = DEFAULT_END_STRAIN,
    density_scaling: float = 1.0,
    time_step_control: str = "adaptive",
    overrides: dict | None = None,
    keep_strain_rate: bool = False,
) -> Case:
    """One run of the campaign: the paper case with the campaign's overrides (module docstring);
    time_step_control="fixed" keeps the paper case's worst-case step (the reference the adaptive step
    is checked against, docs/paper/README.md). overrides: dotted case keys set last (a calibrated
    set, another creep numerics: ``icebond micro paper --set/--overrides``). keep_strain_rate: a scaled
    specimen's punch speed x scale, so that it is loaded at the paper's strain rate (by default it keeps
    the paper's punch speed: 1/scale times the paper's strain rate)."""
    case = paper_case(material, rate, saturation, scale=scale, seed=seed, end_strain=end_strain)
    if keep_strain_rate:
        case.loading.punch_velocity *= scale
    case.loading.density_scaling = rate_density_scaling(density_scaling, rate)
    case.loading.time_step_control = time_step_control
    case.loading.stop_after_peak = STOP_AFTER_PEAK
    case.bond_material.creep_stress_unit = unit
    case.output.vtk_frames = VTK_FRAMES
    case.output.curve_points = CURVE_POINTS
    case.output.progress = False  # as the farm runs it (so the case digest is the one it records)
    if overrides:
        case = with_overrides(case, overrides, source=f"campaign overrides for {material}")
    return case.validate("campaign case")


def material_overrides(overrides: dict | None, material: str) -> dict:
    """The dotted keys for one material from {"*": {...}, material: {...}} (the material's win)."""
    overrides = overrides or {}
    return {**overrides.get("*", {}), **overrides.get(material, {})}


def campaign_items(
    materials,
    rates,
    saturations,
    seeds: int,
    units,
    scales: dict,
    end_strain: float,
    density_scaling: float = 1.0,
    density_scaled=MATERIALS,
    time_step_control: str = "adaptive",
    overrides: dict | None = None,
    keep_strain_rate: bool = False,
) -> list[BatchItem]:
    items = []
    for unit in units:
        for m in materials:
            for r in rates:
                for s in saturations:
                    for k in range(seeds):
                        name = run_name(m, r, s, k, seeds, unit)
                        case = campaign_case(
                            m,
                            r,
                            s,
                            seed=k,
                            scale=scales[m],
                            unit=unit,
                            end_strain=end_strain,
                            density_scaling=density_scaling if m in density_scaled else 1.0,
                            time_step_control=time_step_control,
                            overrides=material_overrides(overrides, m),
                            keep_strain_rate=keep_strain_rate,
                        )
                        case.name = name
                        items.append(BatchItem(name, case))
    return items


# --- the table ----------------------------------------------------------------------------------------


def table_header(seeds: int) -> list[str]:
    return TABLE_HEADER + ([f"{h}_std" for h in NUMERIC] if seeds > 1 else [])


def _value(summary: dict, key: str):
    if key == "broken_bond_fraction":
        nb = summary.get("n_bonds")
        return summary.get("n_broken_bonds", 0) / nb if nb else None
    v = summary.get(key)
    if isinstance(v, float) and not math.isfinite(v):
        return None
    return v


def _cell(v):
    return "" if v is None else v


def table_row(material: str, rate: str, saturation: int, summaries: list[dict]) -> list:
    """One row of table.csv from the summaries of a configuration's seeds (seed order).

    One seed: its values (empty where null). Several: the mean over the seeds, breakage_* over the
    seeds that failed (empty if none did), behaviour the most common class (ties: the earliest seed's),
    then X_std (sample std, ddof=1; empty with fewer than 2 values) for every numeric column.
    """
    if not summaries:
        raise ValueError("table_row: expected the summary of at least one seed")
    row = [material, rate, int(saturation)]
    if len(summaries) == 1:
        s = summaries[0]
        vals = {k: _value(s, k) for k in NUMERIC}
        vals["behaviour"] = s.get("behaviour")
        return row + [_cell(vals[k]) for k in TABLE_HEADER[3:]]
    means, stds = {}, {}
    for k in NUMERIC:
        # breakage values are null exactly for the seeds that did not fail
        vs = [float(v) for v in (_value(s, k) for s in summaries) if v is not None]
        means[k] = float(np.mean(vs)) if vs else None
        stds[k] = float(np.std(vs, ddof=1)) if len(vs) > 1 else None
    seen = [s["behaviour"] for s in summaries if s.get("behaviour")]
    means["behaviour"] = max(seen, key=seen.count) if seen else None  # max keeps the first of a tie
    return row + [_cell(means[k]) for k in TABLE_HEADER[3:]] + [_cell(stds[k]) for k in NUMERIC]


# --- helpers --------------------------------------------------------------------------------------------


def _choose(name: str, values, allowed, convert=lambda v: v) -> list:
    if isinstance(values, (str, int)):
        values = [values]
    try:
        got = [convert(v) for v in values]
    except (TypeError, ValueError):
        got = None
    if not got or any(v not in allowed for v in got):
        raise CaseError(f"{name} = {values!r}: expected one or more of {list(allowed)}")
    return [a for a in allowed if a in got]  # the paper's order, each once


def _units(creep_stress_units) -> list[str]:
    if creep_stress_units == "both":
        return list(CREEP_UNITS)
    return _choose("creep_stress_units", creep_stress_units, CREEP_UNITS)


def _command(
    out,
    quick,
    seeds,
    materials,
    rates,
    saturations,
    units,
    end_strain,
    density_scaling=1.0,
    density_scaled=MATERIALS,
    time_step_control="adaptive",
    ranks_per_case=1,
    keep_strain_rate=False,
) -> str:
    """The CLI command equivalent to a call from Python."""
    cmd = ["icebond", "micro", "paper", "--out", str(out)] + (["--quick"] if quick else [])
    if seeds != 1:
        cmd += ["--seeds", str(seeds)]
    for flag, vals, every in (
        ("--materials", materials, MATERIALS),
        ("--rates", rates, RATES),
        ("--saturations", saturations, SATURATIONS),
    ):
        if tuple(vals) != tuple(every):
            cmd += [flag] + [str(v) for v in vals]
    if len(units) == 1:
        cmd += ["--creep-stress-unit", units[0]]
    if end_strain != DEFAULT_END_STRAIN:
        cmd += ["--end-strain", f"{end_strain:g}"]
    if density_scaling != 1.0:
        cmd += ["--density-scaling", f"{density_scaling:g}"]
        if tuple(density_scaled) != tuple(MATERIALS):
            cmd += ["--density-scaled"] + list(density_scaled)
    if time_step_control != "adaptive":
        cmd += ["--time-step-control", time_step_control]
    if ranks_per_case != 1:
        cmd += ["--ranks-per-case", str(ranks_per_case)]
    if keep_strain_rate:
        cmd += ["--keep-strain-rate"]
    return shlex.join(cmd)


def _read_summary(folder: Path) -> dict | None:
    f = folder / "summary.json"
    return json.loads(f.read_text()) if f.is_file() else None


def _check_existing(out: Path, items: list[BatchItem], seeds: int) -> None:
    """Finished runs in DIR must be of this campaign: same case (digest) and the same seed layout."""
    problems = []
    by_name = {it.name: it for it in items}
    configs = {n.rsplit("/", 1)[0] if seeds > 1 else n for n in by_name}
    for c in sorted(configs):
        d = out / c
        if not d.is_dir():
            continue
        if seeds > 1:
            if (d / "summary.json").exists():
                problems.append(f"{d}: a one-seed run where seed folders are expected (--seeds {seeds})")
            extra = sorted(
                p.name for p in d.glob("seed*") if p.is_dir() and p.name[4:].isdigit() and int(p.name[4:]) >= seeds
            )
            if extra:
                problems.append(f"{d}: {', '.join(extra)} beyond --seeds {seeds} (a campaign with more seeds)")
    for name, it in by_name.items():
        d = out / name
        if not d.is_dir():
            continue
        s = _read_summary(d)
        if s is None:
            why = " (seed folders of a campaign with --seeds > 1?)" if seeds == 1 and any(d.glob("seed*")) else ""
            problems.append(f"{d}: a finished run's folder without summary.json{why}")
        elif s.get("case_sha256") != it.case.digest():
            problems.append(
                f"{d}: finished with another case (its case_sha256 differs: another --quick, "
                "--end-strain, --keep-strain-rate or icebond version?)"
            )
    if problems:
        more = f" (and {len(problems) - 1} more like it)" if len(problems) > 1 else ""
        raise CaseError(
            f"{out} holds runs of another campaign: {problems[0]}{more}; expected this campaign's "
            "runs only: remove them or use another --out"
        )


def _write_reading(out: Path, unit: str, configs, seeds: int, meta: dict, progress) -> dict:
    """table.csv and campaign.json of one creep reading; returns {"table", "rows", "missing"}."""
    folder = out / UNIT_FOLDER[unit] if UNIT_FOLDER[unit] else out
    rows, cases, missing = [], {}, []
    for m, r, s in configs:
        name = config_name(m, r, s)
        runs = [folder / name / f"seed{k}" if seeds > 1 else folder / name for k in range(seeds)]
        summaries = [_read_summary(d) if d.is_dir() else None for d in runs]
        if any(x is None for x in summaries):  # a failed run: no row (the report names it "not run")
            missing.append(name)
            continue
        rows.append(table_row(m, r, s, summaries))
        cases[name] = summaries[0]
    header = table_header(seeds)
    write_csv(folder / "table.csv", header, [[row[k] for row in rows] for k in range(len(header))])
    write_json(folder / "campaign.json", {**meta, "creep_stress_unit": unit, "missing": missing, "cases": cases})
    note = f"; missing (failed): {', '.join(missing)}" if missing else ""
    progress(f"[paper] {folder / 'table.csv'}: {len(rows)} of {len(configs)} configurations{note}")
    return {"table": str(folder / "table.csv"), "rows": len(rows), "missing": missing}


# --- the campaign ---------------------------------------------------------------------------------------

WALL_STATE = ".campaign_wall.json"  # the wall seconds and count of a campaign's invocations so far


def _earlier_wall(out: Path) -> tuple[float, int]:
    """(wall seconds, invocations) of the earlier invocations of the campaign in `out` (0, 0 if none)."""
    try:
        d = json.loads((out / WALL_STATE).read_text())
        return float(d["wall_seconds"]), int(d["invocations"])
    except (OSError, ValueError, KeyError, TypeError):
        return 0.0, 0


def _record_wall(out: Path, seconds: float, invocations: int) -> None:
    out.mkdir(parents=True, exist_ok=True)
    write_json(out / WALL_STATE, {"wall_seconds": seconds, "invocations": invocations})


def run_campaign(
    out,
    quick: bool = False,
    seeds: int = 1,
    materials=MATERIALS,
    rates=RATES,
    saturations=SATURATIONS,
    creep_stress_units=CREEP_UNITS,
    end_strain: float = DEFAULT_END_STRAIN,
    progress=print,
    *,
    scale: float | None = None,
    report: bool = True,
    comm=None,
    command: str | None = None,
    density_scaling: float = 1.0,
    density_scaled=MATERIALS,
    time_step_control: str = "adaptive",
    ranks_per_case: int = 1,
    overrides: dict | None = None,
    keep_strain_rate: bool = False,
    check: bool = False,
    yes: bool = False,
) -> dict:
    """Run the campaign into `out` (module docstring) and write its tables, campaign.json and report.

    creep_stress_units: ("Pa", "MPa") (or "both"), ("Pa",) or ("MPa",). scale: specimen scale of
    every material instead of full size / QUICK_SAND_SCALE (small smoke runs; the report's particle
    counts then differ from the paper's). report=False skips report.md. Every rank of mpiexec calls
    it and gets the same dict: the farm's report ("batch"), "failed" run names, per reading the
    table path, rows and missing configurations ("readings"), "report" (path or None), "wall_seconds".
    overrides: {"*": {dotted key: value}, material: {...}}, set on every case (of that material) last.
    keep_strain_rate: every scaled specimen (the quick sand, ``scale``) is pushed at punch speed x scale,
    the paper's strain rate; by default it keeps the paper's punch speed (1/scale times the rate).
    check: print the plan (runs, estimated time) and return {"plan": ...} without running; yes: run even
    above the plan's limits (common/plan.py).
    ranks_per_case: the farm's group size (micro.batch.run_items): 2 runs each case domain-decomposed
    over 2 ranks, one case after the other, so every case finishes in about half the time (0.81 of
    the ideal for full-size sand on this machine: README, "The paper's campaign", with its command)
    instead of two at once.
    """
    from ..mpi import ranks

    t0 = time.perf_counter()
    job = ranks(comm)
    say = progress if job.is_root else (lambda line: None)
    materials = _choose("materials", materials, MATERIALS)
    rates = _choose("rates", rates, RATES)
    saturations = _choose("saturations", saturations, SATURATIONS, int)
    units = _units(creep_stress_units)
    if isinstance(seeds, bool) or not isinstance(seeds, (int, np.integer)) or seeds < 1:
        raise CaseError(f"seeds = {seeds!r}: expected an integer >= 1")
    seeds = int(seeds)
    if isinstance(end_strain, bool) or not isinstance(end_strain, (int, float)) or not 0.0 < end_strain < 1.0:
        raise CaseError(f"end_strain = {end_strain!r}: expected a number in (0, 1)")
    if scale is not None and not (isinstance(scale, (int, float)) and 0.0 < scale <= 1.0):
        raise CaseError(f"scale = {scale!r}: expected None or a number in (0, 1]")
    end_strain = float(end_strain)
    if (
        isinstance(density_scaling, bool)
        or not isinstance(density_scaling, (int, float))
        or not (1.0 <= density_scaling < math.inf)
    ):
        raise CaseError(f"density_scaling = {density_scaling!r}: expected a finite factor >= 1")
    density_scaled = _choose("density_scaled", density_scaled, MATERIALS)
    if time_step_control not in TIME_STEP_CONTROLS:
        raise CaseError(
            f"time_step_control = {time_step_control!r}: expected one of {', '.join(sorted(TIME_STEP_CONTROLS))}"
        )
    if isinstance(ranks_per_case, bool) or not isinstance(ranks_per_case, (int, np.integer)) or ranks_per_case < 1:
        raise CaseError(f"ranks_per_case = {ranks_per_case!r}: expected an integer >= 1")
    if not isinstance(keep_strain_rate, bool):
        raise CaseError(f"keep_strain_rate = {keep_strain_rate!r}: expected true or false")
    if job.size % min(int(ranks_per_case), job.size):
        raise CaseError(f"ranks_per_case = {ranks_per_case}: does not divide the {job.size} ranks")
    scales = {
        m: float(scale) if scale is not None else (QUICK_SAND_SCALE if quick and m == "sand" else 1.0)
        for m in MATERIALS
    }
    out = Path(out)
    if command is None:
        command = _command(
            out,
            quick,
            seeds,
            materials,
            rates,
            saturations,
            units,
            end_strain,
            density_scaling,
            density_scaled,
            time_step_control,
            int(ranks_per_case),
            keep_strain_rate,
        )
    if job.parallel and not command.startswith("mpiexec"):
        command = f"mpiexec -n {job.size} {command}"

    for key in overrides or {}:
        if key != "*" and key not in MATERIALS:
            raise CaseError(f"overrides for {key!r}: expected '*' or one of {', '.join(MATERIALS)}")
    items = campaign_items(
        materials,
        rates,
        saturations,
        seeds,
        units,
        scales,
        end_strain,
        float(density_scaling),
        density_scaled,
        time_step_control,
        overrides,
        keep_strain_rate,
    )
    configs = [(m, r, s) for m in materials for r in rates for s in saturations]
    say(
        f"[paper] {len(items)} runs: {len(configs)} configurations x {seeds} seed(s) x creep reading(s) "
        f"{'/'.join(units)}, end strain {end_strain:g}{', quick' if quick else ''} -> {out}"
    )
    if "sand" in materials and scales["sand"] != 1.0:
        p0 = paper_data()["materials"]["sand"]["porosity"]
        p1 = paper_case("sand", scale=scales["sand"]).packing.porosity  # the same for every rate, saturation
        rate = (
            "the paper's strain rate (--keep-strain-rate)"
            if keep_strain_rate
            else f"the paper's punch speed: {1 / scales['sand']:.3g}x its strain rate (--keep-strain-rate keeps it)"
        )
        say(
            f"[paper] sand scaled {scales['sand']:g}: porosity {p0:g} -> {p1:.3f} (wall layer, "
            f"icebond.micro.paper.presets.scaled_porosity); {rate}"
        )
    from icebond.common.plan import announce

    from ..estimate import items_plan

    plan = items_plan(items, "icebond micro paper", job.size)
    if announce(plan, yes=yes, check=check, log=say):
        return {"plan": plan.lines, "seconds": plan.seconds, "out": str(out)}
    job.on_root(lambda: _check_existing(out, items, seeds))

    earlier, invocations = _earlier_wall(out)
    try:
        batch = run_items(
            items,
            out,
            ranks_per_case=int(ranks_per_case),
            comm=job,
            progress=say,
            source=f"{out} (icebond micro paper)",
        )
    finally:  # also on Ctrl-C: the restarted campaign's wall_seconds is the total of its invocations
        if job.is_root:  # no collective here: the other ranks may be stopping on the same signal
            _record_wall(out, earlier + time.perf_counter() - t0, invocations + 1)

    def finish():
        elapsed = time.perf_counter() - t0
        meta = {
            "quick": bool(quick),
            "seeds": seeds,
            "creep_stress_unit": None,
            "command": command,
            "sand_scale": scales["sand"],
            "end_strain": end_strain,
            "wall_seconds": earlier + elapsed,
            "wall_seconds_this_invocation": elapsed,
            "invocations": invocations + 1,
            "time_step_control": time_step_control,
            "density_scaling": {r: rate_density_scaling(float(density_scaling), r) for r in RATES},
            "density_scaled_materials": [m for m in materials if m in density_scaled],
            "specimen_scale": {m: scales[m] for m in materials},
            "keep_strain_rate": keep_strain_rate,
            "overrides": {m: material_overrides(overrides, m) for m in materials},
            "ranks": job.size,
            "ranks_per_case": batch["ranks_per_case"],
            "runs": [it.name for it in items],
        }
        readings = {}
        for unit in units:
            mine = dict(meta, runs=[it.name for it in items if it.case.bond_material.creep_stress_unit == unit])
            readings[unit] = _write_reading(out, unit, configs, seeds, mine, say)
        path = None
        if report:
            from .report import load_campaign, write_report

            # the MPa reading alone: DIR's own report if a Pa reading is there, else creep_MPa's
            folder = out if "Pa" in units or load_campaign(out) is not None else out / UNIT_FOLDER["MPa"]
            path = str(write_report(folder))
            say(f"report: {path}")
        return {
            "out": str(out),
            "batch": batch,
            "failed": batch["failed"],
            "readings": readings,
            "report": path,
            "wall_seconds": time.perf_counter() - t0,
        }

    return job.on_root(finish)
