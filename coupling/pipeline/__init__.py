"""``icebond pipeline``: the multiscale chain as one restartable command.

::

    icebond pipeline [CONFIG.toml] --out DIR [--from STAGE] [--quiet]
    mpiexec -n 2 icebond pipeline --out DIR          # the experiments farmed over the ranks

Four stages, each in its own folder of DIR, then a report:

1. ``micro``: the base agglomerate (a paper configuration or a case file) and one uniaxial compression
   test of it at the base rate with ParaView frames -> ``DIR/micro/`` (``case.toml``, ``curve.csv``,
   ``summary.json``, ``particles.pvd``, ``bonds.pvd``, ``broken_bonds.pvd``, ``curve.png``,
   ``agglomerate.png``);
2. ``experiments``: the virtual experiments on that agglomerate (constant rates, creep, relaxation, a
   confined test, over packing seeds; :func:`icebond.coupling.experiments.run_experiments`, a task farm
   under mpiexec) -> ``DIR/experiments/`` (``experiments.json``, ``runs/*/``, ``overview.png``);
3. ``fit``: the homogenised law and its hold-out validation (:func:`icebond.coupling.fit.fit_experiments`),
   the card converted to real time (:func:`icebond.coupling.timescale.to_real_time`) -> ``DIR/fit/``
   (``card.toml``, ``card.json``, ``plots/``: figures, ``report.json``, ``report.txt``);
4. ``macro``: a frozen shaft wall under the card (:func:`icebond.macro.shaft.run_shaft`) -> ``DIR/macro/``
   (``macro.json``, ``shaft_summary.png``, ``shaft/``: ``fields.pvd``, ``convergence.csv``,
   ``profile.csv``, ``design.json``, ``validity.json``);

then ``DIR/report.md`` and ``DIR/report.html`` (self-contained, figures embedded) with the key figures,
the card, the fit and hold-out errors, the shaft next to the classic design formulas (Lamé–Clapeyron,
Domke, deformation criterion) and the ParaView files. ``DIR/log.txt`` gets everything printed.

Without CONFIG the built-in default runs: the paper's polyethylene agglomerate (100 % saturation,
high rate) at the quick experiment set's scale 0.6, the quick set with 2 seeds, the norton-branches
law at the paper's time scale 200, and a 3 m / 5 m shaft wall for the card's longest fitted time at
half the largest pressure the card's stress range covers. It takes about a minute on 2 cores (69 s
measured with both cores loaded by another job).

**Configuration** (TOML; every table and key optional, every key checked: an unknown table or key, a
wrong type or value stops with one line naming the key, the value and what was expected, exit 2)::

    [micro]                      # the agglomerate: a paper configuration ...
    material = "polyethylene"    #   polyethylene | glass | alpha_alumina | sand
    rate = "high"                #   high | low (the paper's punch speeds)
    saturation = 100             #   100 | 75 (%)
    # case = "my_case.toml"      # ... or a micro case file (relative to this file; not with the three above)
    scale = 0.6                  # specimen scale, (0, 1]; default: the experiment set's (quick 0.6, full 1)
    seed = 0                     # packing seed of the micro stage's own test (the experiments use seeds 0..N-1)
    end_strain = 0.05            # end strain of the rate tests; default: the set's (quick 0.05, full 0.06)
    vtk_frames = 10              # ParaView frames of the micro stage's test (0: none)

    [experiments]
    quick = true                 # the quick set (3 rates, 10 ms holds) or the full one (5 rates, 50 ms)
    seeds = 2                    # packing seeds; default 2 (quick) or 5 (full)

    [fit]
    law = "norton-branches"      # norton-branches | prony-norton
    time_scale = 200.0           # real seconds per micro second (the paper's punch speed-up)

    [macro]
    inner_radius = 3.0           # m
    outer_radius = 5.0           # m, > inner_radius
    # pressure = 6e5             # Pa on r = b; default: half the largest pressure whose elastic Lamé
                                 #   von Mises stress at the inner wall, 2 p b²/(b²-a²) sqrt(1-ν+ν²), lies
                                 #   within the card's [validity] stress_Pa range
    # duration = 10.0            # s, real time; default: the card's longest fitted time (validity time_s)
    radial_elements = 16         # P2 elements across the wall
    angular_elements = 16        # around the quarter annulus
    vtk_frames = 8               # ParaView frames of the shaft
    # allowable_convergence = 0.15   # m, the deformation criterion; default 5 % of inner_radius
    allow_extrapolation = false  # run a duration/pressure outside the card's validity (the report says so)

**Stages are reused.** Each stage's inputs hash (its resolved table, the micro case's content, the hash
of the stage before it, the icebond version) and the sha256 of every file it wrote are stored in its
folder (``stage.json``) and in ``DIR/stages.json`` (written atomically). A re-run reuses every stage
whose inputs hash did not change and whose outputs are as it wrote them, and says so (changing a
``[macro]`` key re-runs the shaft only). A stage with a missing output runs again, and so does the
stage that reads its outputs (:data:`READS`); a stage whose outputs were edited or damaged stops the
pipeline with one line naming the file (exit 2) rather than be mixed with results made from the
original or silently replaced; ``--from STAGE`` forces that stage and the ones
after it (the hash does not see changes of the code within one icebond version: after changing the
micro code, run with ``--from micro``). A stage runs in ``DIR/.STAGE.partial`` and is renamed to
``DIR/STAGE`` when complete, so an interrupted pipeline (Ctrl-C, SIGTERM: exit 130) goes on where it
stopped when run again: the micro test and the experiments resume from their checkpoints and finished
runs (bit for bit), the fit and the shaft start over. The report depends only on the stage folders,
except its last section (the run information below the marker
:data:`icebond.coupling.pipeline.report.RUN_MARKER`: which stages ran, wall times).

**MPI.** Under mpiexec the experiments stage runs as a task farm on all ranks, every other stage on
rank 0 (the others wait); only rank 0 prints and writes. ``--quiet`` prints only errors and the final
line (the log still gets everything).
"""

from __future__ import annotations

import argparse
import datetime as _dt
import json
import shutil
import sys
import time
import warnings
from dataclasses import asdict
from pathlib import Path

from .config import STAGES, Config, PipelineError, read_config, stage_hashes, stage_inputs

EPILOG = """examples:
  icebond pipeline --out runs/pipeline                    # the built-in default (about a minute on 2 cores)
  icebond pipeline chain.toml --out runs/chain            # a config file: [micro] [experiments] [fit] [macro]
  icebond pipeline chain.toml --out runs/chain --from fit # force the fit and the shaft
  mpiexec -n 2 icebond pipeline --out runs/pipeline       # the experiments over 2 ranks
The config keys are documented in the docstring of icebond.coupling.pipeline (python -m pydoc
icebond.coupling.pipeline).

exit status: 0 done, 2 a bad config, input or stage output (one line naming it), 3 the shaft's solver did
not converge, 130 interrupted (the same command goes on: finished stages, runs and checkpoints are kept)"""


def _parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(
        prog="icebond pipeline",
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
        description="micro agglomerate -> virtual experiments -> fitted card (real "
        "time) -> frozen shaft wall -> DIR/report.md and report.html; "
        "stages whose inputs did not change are reused",
    )
    ap.add_argument("config", nargs="?", help="pipeline config TOML (default: the built-in default)")
    ap.add_argument(
        "--out", required=True, metavar="DIR", help="output folder (made if missing; finished stages are reused)"
    )
    ap.add_argument(
        "--from",
        dest="from_stage",
        choices=STAGES,
        default=None,
        help="force this stage and the ones after it to run again",
    )
    ap.add_argument("--quiet", action="store_true", help="print only errors and the final line (log.txt gets all)")
    from icebond.common.plan import add_plan_options

    add_plan_options(ap, "those of the micro run, the experiments and the shaft: common/plan.py")
    return ap


def pipeline_plan(cfg: Config, ranks: int):
    """The stages' plan: the micro test, the experiments, the shaft (common/plan.py)."""
    from dataclasses import replace

    from icebond.common.plan import Plan
    from icebond.macro.estimate import shaft_plan
    from icebond.macro.shaft import ShaftModel
    from icebond.micro.estimate import case_plan

    from ..experiments import Plan as ExperimentPlan
    from ..experiments import experiments_plan

    plan = Plan("icebond pipeline")
    micro = case_plan(cfg.case, plan.command)
    ex = cfg.tables["experiments"]
    xp = ExperimentPlan.quick() if ex["quick"] else ExperimentPlan()
    if ex["seeds"] is not None:
        xp = replace(xp, seeds=list(range(ex["seeds"])))
    experiments = experiments_plan(cfg.case, xp, 0, ranks, plan.command)  # the set runs on cfg.case itself
    ma = cfg.tables["macro"]
    model = ShaftModel(
        ma["inner_radius"],
        ma["outer_radius"],
        ma["pressure"] or 0.0,
        ma["duration"] or 1.0,
        radial_elements=ma["radial_elements"],
        angular_elements=ma["angular_elements"],
        vtk_frames=ma["vtk_frames"],
    )
    macro = shaft_plan(model, plan.command)
    if ma["pressure"] is None or ma["duration"] is None:  # defaults that come from the card's [validity]
        macro.lines = [
            line.replace(
                f"p = {model.pressure:.4g} Pa",
                "p = " + ("from the card" if ma["pressure"] is None else f"{model.pressure:.4g} Pa"),
            ).replace(
                f"for {model.duration:.4g} s",
                "for " + ("the card's longest fitted time" if ma["duration"] is None else f"{model.duration:.4g} s"),
            )
            for line in macro.lines
        ]
    for stage, sub in (("micro", micro), ("experiments", experiments), ("macro", macro)):
        plan.lines += [f"[{stage}] {line}" for line in sub.lines]
        plan.exceeded += [f"[{stage}] {x}" for x in sub.exceeded]
        plan.seconds = (plan.seconds or 0.0) + (sub.seconds or 0.0)
    plan.add("[fit] a least-squares fit of the experiments (seconds to a minute)")
    return plan


# --- the log ------------------------------------------------------------------------------------------------


class Log:
    """Prints (unless quiet) and appends to DIR/log.txt; on other ranks than 0 it says nothing."""

    def __init__(self, path: Path | None, quiet: bool, active: bool = True):
        self.quiet, self.active = quiet, active
        self.fh = None
        if active and path is not None:
            path.parent.mkdir(parents=True, exist_ok=True)
            self.fh = open(path, "a", encoding="utf-8")

    def _file(self, msg: str):
        if self.fh is not None:
            self.fh.write(msg + "\n")
            self.fh.flush()

    def __call__(self, msg: str) -> None:
        if not self.active:
            return
        self._file(msg)
        if not self.quiet:
            print(msg, flush=True)

    def error(self, msg: str) -> None:
        if not self.active:
            return
        self._file(msg)
        print(msg, file=sys.stderr, flush=True)

    def final(self, msg: str) -> None:
        if not self.active:
            return
        self._file(msg)
        print(msg, flush=True)

    def close(self):
        if self.fh is not None:
            self.fh.close()
            self.fh = None


# --- stage folders ------------------------------------------------------------------------------------------


def _now() -> str:
    return _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")


def _record(folder: Path) -> dict | None:
    try:
        return json.loads((folder / "stage.json").read_text())
    except (OSError, ValueError):
        return None


RESUMABLE = ("micro", "experiments")  # stages that go on from an interrupted run's partial folder
READS = {"fit": "experiments", "macro": "fit"}  # the stage whose outputs a stage reads
_RECORDS = ("stage.json", "stage_inputs.json")  # a stage folder's own bookkeeping, not outputs


def outputs_manifest(folder: Path) -> dict[str, str]:
    """sha256 of every file a stage wrote, by its path relative to the stage folder."""
    import hashlib

    out = {}
    for p in sorted(folder.rglob("*")):
        if p.is_file() and p.name not in _RECORDS:
            h = hashlib.sha256()
            with open(p, "rb") as fh:
                for block in iter(lambda: fh.read(1 << 20), b""):
                    h.update(block)
            out[p.relative_to(folder).as_posix()] = h.hexdigest()
    return out


def manifest_sha256(manifest: dict) -> str:
    import hashlib

    return hashlib.sha256(json.dumps(manifest, sort_keys=True).encode()).hexdigest()


def _outputs_problem(out: Path, name: str, rec: dict) -> tuple[str, str] | None:
    """Why a finished stage's outputs cannot be reused: ("missing", why) -> rerun it; ("changed", why)
    -> refuse (a hand edit is neither silently used nor silently replaced); None: they are as written."""
    recorded = rec.get("outputs")
    if not isinstance(recorded, dict):
        return "missing", "its record holds no hashes of its outputs (written by an older icebond)"
    now = outputs_manifest(out / name)
    gone = [f for f in recorded if f not in now]
    if gone:
        return "missing", f"{len(gone)} of its output files are missing ({name}/{gone[0]}" + (
            f" and {len(gone) - 1} more)" if len(gone) > 1 else ")"
        )
    edited = [f for f, h in recorded.items() if now[f] != h]
    if edited:
        return "changed", f"{name}/{edited[0]}" + (f" and {len(edited) - 1} more files" if len(edited) > 1 else "")
    return None


def _upstream_moved(out: Path, name: str, rec: dict) -> bool:
    """The stage read outputs of an earlier stage that have since been replaced (that stage ran again)."""
    up = READS.get(name)
    if up is None:
        return False
    up_rec = _record(out / up)
    return up_rec is None or up_rec.get("outputs_sha256") != rec.get("upstream_outputs_sha256")


def is_done(out: Path, name: str, h: str) -> bool:
    rec = _record(out / name)
    return (
        rec is not None
        and rec.get("inputs_sha256") == h
        and _outputs_problem(out, name, rec) is None
        and not _upstream_moved(out, name, rec)
    )


def _partial_hash(p: Path) -> str | None:
    try:
        return json.loads((p / "stage_inputs.json").read_text()).get("inputs_sha256")
    except (OSError, ValueError):
        return None


def stage_state(out: Path, name: str, h: str, forced: bool) -> tuple[str, str]:
    """(state, why): reuse | forced | resume | changed | outputs | upstream | new; raises PipelineError
    when a finished stage's outputs were edited after it wrote them."""
    if forced:
        return "forced", ""
    rec = _record(out / name)
    if rec is not None and rec.get("inputs_sha256") == h:
        problem = _outputs_problem(out, name, rec)
        if problem is not None and problem[0] == "changed":
            raise PipelineError(
                f"[{name}] {problem[1]} changed after the stage wrote it (its sha256 differs from "
                f"{name}/stage.json): the report would mix it with results made from the "
                f"original; restore it, or run with --from {name} to redo the stage (this "
                "replaces the edit)"
            )
        if problem is not None:
            return "outputs", problem[1]
        if _upstream_moved(out, name, rec):
            return "upstream", f"the {READS[name]} stage it reads ran again since"
        return "reuse", ""
    if name in RESUMABLE and _partial_hash(out / f".{name}.partial") == h:
        return "resume", ""
    return ("changed", "") if rec is not None else ("new", "")


def _partial(out: Path, name: str, h: str, resumable: bool, fresh: bool) -> Path:
    """DIR/.NAME.partial, emptied unless it holds an unfinished run of the same inputs that can go on."""
    from icebond.common.atomic import write_json

    p = out / f".{name}.partial"
    if p.exists() and (fresh or not resumable or _partial_hash(p) != h):
        shutil.rmtree(p)
    p.mkdir(parents=True, exist_ok=True)
    write_json(p / "stage_inputs.json", {"stage": name, "inputs_sha256": h})
    return p


def _finish(out: Path, name: str, partial: Path, h: str, inputs: dict, seconds: float, extra=None) -> dict:
    """Record the stage in its folder, then put the folder in place in one rename."""
    from icebond.common.atomic import write_json

    manifest = outputs_manifest(partial)
    rec = {
        "stage": name,
        "inputs_sha256": h,
        "inputs": inputs,
        "wall_seconds": seconds,
        "finished": _now(),
        "outputs_sha256": manifest_sha256(manifest),
        "outputs": manifest,
    }
    if name in READS:
        rec["upstream_outputs_sha256"] = (_record(out / READS[name]) or {}).get("outputs_sha256")
    rec |= extra or {}
    write_json(partial / "stage.json", rec, default=str)
    final = out / name
    if final.exists():
        shutil.rmtree(final)
    partial.rename(final)
    return rec


def write_stages(out: Path, hashes: dict, ran: list, reused: list, from_stage) -> dict:
    """DIR/stages.json (atomically): every stage's record as its folder holds it, and this run's story."""
    from icebond.common.atomic import write_json

    stages = {}
    for name in STAGES:
        rec = _record(out / name)
        if rec is not None:
            stages[name] = {k: rec[k] for k in ("inputs_sha256", "inputs", "wall_seconds", "finished") if k in rec}
            stages[name]["current"] = rec.get("inputs_sha256") == hashes.get(name)
    data = {"stages": stages, "last_run": {"ran": ran, "reused": reused, "from": from_stage, "finished": _now()}}
    write_json(out / "stages.json", data, default=str)
    return data


# --- the stages ---------------------------------------------------------------------------------------------


def experiments_base_case(case, quick: bool):
    """The case to hand to run_experiments so that, after the experiment set shrinks it by its own
    scale (generated cylinder packings only), the experiments run on `case` itself."""
    from icebond.micro.case import case_from_dict
    from icebond.micro.paper.presets import scaled_porosity

    from ..experiments import Plan

    q = (Plan.quick() if quick else Plan()).scale
    d = case.to_dict()
    pk = d["packing"]
    if q != 1.0 and pk["file"] is None and pk["shape"] == "cylinder":
        pk["porosity"] = scaled_porosity(
            pk["porosity"], pk["particle_diameter"], pk["specimen_diameter"], pk["specimen_height"], 1.0 / q
        )
        pk["specimen_diameter"] /= q
        pk["specimen_height"] /= q
    return case_from_dict(d, source=case.name, base_dir=case.base_dir)


def run_micro(cfg: Config, folder: Path, log) -> None:
    from icebond.common.atomic import write_text
    from icebond.micro.case import case_to_toml
    from icebond.micro.compression import build, run
    from icebond.micro.mpi import SERIAL
    from icebond.micro.parallel import make_domain

    from .report import micro_figures

    case = cfg.case
    write_text(folder / "case.toml", case_to_toml(case))
    resumed = (folder / "checkpoint.npz").is_file()
    log(
        f"[micro] {case.name}: uniaxial compression at {case.loading.punch_velocity:g} m/s to strain "
        f"{case.loading.end_strain:g}" + (" (going on from its checkpoint)" if resumed else "")
    )
    test = build(case, domain=make_domain(SERIAL))  # rank 0 alone: the other ranks wait
    res = run(case, out=folder, test=test, restart=True, progress=False)
    s = res.summary
    log(
        f"[micro] {s['n_particles']} particles, {s['n_bonds']} bonds; E = {s['youngs_modulus_Pa'] or 0:.4g} Pa, "
        f"peak {s['peak_stress_Pa']:.4g} Pa at strain {s['peak_strain']:.4g}, {s['behaviour']}"
    )
    micro_figures(folder)


def run_experiments_stage(cfg: Config, out: Path, folder: Path, job, log) -> None:
    from icebond.micro.case import case_to_toml

    from ..experiments import run_experiments
    from .report import experiments_figure

    ex = cfg.tables["experiments"]

    def write_base():
        from icebond.common.atomic import write_text

        base = experiments_base_case(cfg.case, ex["quick"])
        return str(write_text(folder / "base_case.toml", case_to_toml(base)))

    base = job.on_root(write_base)
    path = run_experiments(
        base, folder, quick=ex["quick"], seeds=ex["seeds"], comm=job, progress=log if job.is_root else (lambda s: None)
    )
    job.on_root(lambda: experiments_figure(Path(path).parent))


def run_fit(cfg: Config, out: Path, folder: Path, log) -> None:
    from dataclasses import replace

    from ..fit import fit_experiments, write_card
    from ..report import plot_fit
    from ..timescale import to_real_time

    fit = cfg.tables["fit"]
    log(f"[fit] law {fit['law']} on {out / 'experiments'}")
    result = fit_experiments(out / "experiments", law=fit["law"])
    card = to_real_time(result.card, fit["time_scale"])
    write_card(replace(result, card=card), folder / "card.toml")
    plot_fit(result, folder / "plots")  # micro time: the law against the micro curves
    h = result.holdout
    log(
        f"[fit] E = {card.elastic.youngs_modulus:.4g} Pa, nu = {card.elastic.poisson:.4g}; worst fit error "
        f"{max(result.fit_errors.values()):.3f}, hold-out RMS {h.get('max_rms', float('nan')):.3f} (target "
        f"{h.get('target_rms', 0.1)}: {'within' if h.get('within_target') else 'ABOVE'}); card valid up to "
        f"{card.extra['validity']['time_s'][1]:.4g} s and {card.extra['validity']['stress_Pa'][1]:.4g} Pa"
    )


def _validity_upper(cfg: Config, val: dict, key: str, option: str, expected: str) -> float:
    """The upper end of the card's [validity] range `key`, the default of [macro] `option`."""
    try:
        return float(val[key][1])
    except (KeyError, TypeError, IndexError, ValueError):
        raise PipelineError(
            f"{cfg.source}: [macro] {option}: the card has no [validity] {key} range to derive a "
            f"default from: expected {expected}"
        ) from None


def shaft_inputs(cfg: Config, card) -> tuple[dict, str, str]:
    """The shaft's pressure and duration (given, or derived from the card's [validity]) and why."""
    import math

    from icebond.macro.shaft import ShaftModel, lame_inner_von_mises
    from icebond.macro.validity import request_problems

    ma = cfg.tables["macro"]
    a, b = ma["inner_radius"], ma["outer_radius"]
    val = card.extra.get("validity") or {}
    lame_factor = lame_inner_von_mises(card, ShaftModel(a, b, 1.0, 0.0))  # von Mises / p
    if ma["pressure"] is None:
        s_max = _validity_upper(cfg, val, "stress_Pa", "pressure", "a pressure in Pa")
        p_max = s_max / lame_factor
        mag = 10.0 ** (math.floor(math.log10(0.5 * p_max)) - 1) if p_max > 0 else 1.0
        p = math.floor(0.5 * p_max / mag) * mag  # two significant digits, rounded down
        p = float(f"{p:.2g}")
        p_note = (
            f"default: half of {p_max:.4g} Pa (rounded down to 2 digits), the largest pressure whose "
            f"elastic Lamé von Mises stress at the inner wall stays within the card's stress range (up "
            f"to {s_max:.4g} Pa)"
        )
    else:
        p, p_note = ma["pressure"], "[macro] pressure"
    if ma["duration"] is None:
        duration = _validity_upper(cfg, val, "time_s", "duration", "a duration in s")
        d_note = "default: the card's longest fitted time (validity time_s, real time)"
    else:
        duration, d_note = ma["duration"], "[macro] duration"
    if not ma["allow_extrapolation"]:
        for key, value, problem in (
            (k, v, request_problems(val, *args))
            for k, v, args in (("duration", duration, (duration,)), ("pressure", p, (0.0, p * lame_factor)))
        ):
            if problem:
                raise PipelineError(
                    f"{cfg.source}: [macro] {key} = {value!r}: outside the card's validity "
                    f"({problem[0]}): expected a {key} within it, or allow_extrapolation = true"
                )
    return {"pressure": p, "duration": duration}, p_note, d_note


DEFAULT_ALLOWABLE_FRACTION = 0.05  # of the inner radius: [macro] allowable_convergence's default


def allowable_convergence(ma: dict) -> float:
    """[macro] allowable_convergence, or 5 % of the inner radius: the frozen agglomerate of the quick set is
    soft (E about 90 MPa), so at 1 % of the radius (the shaft command's default) no wall of any thickness
    meets the deformation criterion within the card's range, and the verdict would say nothing."""
    v = ma["allowable_convergence"]
    return v if v is not None else DEFAULT_ALLOWABLE_FRACTION * ma["inner_radius"]


def run_macro(cfg: Config, out: Path, folder: Path, log) -> None:
    from icebond.common.atomic import write_json
    from icebond.macro import design, load_card
    from icebond.macro.shaft import ShaftModel, run_shaft

    from .report import shaft_figure

    ma = cfg.tables["macro"]
    card = load_card(out / "fit" / "card.toml")
    chosen, p_note, d_note = shaft_inputs(cfg, card)
    model = ShaftModel(
        inner_radius=ma["inner_radius"],
        outer_radius=ma["outer_radius"],
        pressure=chosen["pressure"],
        duration=chosen["duration"],
        radial_elements=ma["radial_elements"],
        angular_elements=ma["angular_elements"],
        vtk_frames=ma["vtk_frames"],
        allowable_convergence=allowable_convergence(ma),
    )
    log(
        f"[macro] shaft a = {model.inner_radius:g} m, b = {model.outer_radius:g} m, p = {model.pressure:.4g} Pa "
        f"({p_note}), {model.duration:.4g} s ({d_note})"
    )
    res = run_shaft(
        card,
        model,
        out=folder / "shaft",
        log=lambda m: log(f"[macro] {m}"),
        allow_extrapolation=ma["allow_extrapolation"],
    )
    a, b, p = model.inner_radius, model.outer_radius, model.pressure
    E, nu = card.elastic.youngs_modulus, card.elastic.poisson
    summary = {
        "model": asdict(model),
        "pressure_note": p_note,
        "duration_note": d_note,
        "E_Pa": E,
        "poisson": nu,
        "steps": res.steps,
        "convergence_t0_m": float(res.convergence[0]),
        "convergence_end_m": float(res.convergence[-1]),
        "lame_convergence_m": float(design.convergence_estimate(a, b, p, E, nu, 0.0, 1.0, 0.0)),
        "sigma_theta_inner_end_Pa": float(res.profile["sigma_theta_Pa"][0]),
        "lame_sigma_theta_inner_Pa": -2.0 * p * b * b / (b * b - a * a),
        "design": res.design,
        "validity": res.validity,
    }
    write_json(folder / "macro.json", summary, default=float)
    shaft_figure(folder, summary)
    log(
        f"[macro] {res.steps} steps: inner-wall convergence {res.convergence[0] * 1e3:.4g} mm at t = 0 -> "
        f"{res.convergence[-1] * 1e3:.4g} mm at {model.duration:.4g} s"
        + ("" if res.validity["within_validity"] else f"; warnings: {'; '.join(res.validity['warnings'])}")
    )


# --- the whole chain ----------------------------------------------------------------------------------------


def run_pipeline(cfg: Config, out, from_stage: str | None = None, log=print, comm=None) -> dict:
    """Run (or reuse) every stage into `out` and write the report; returns {ran, reused, report}."""
    from icebond.micro.mpi import ranks

    from .report import build_report

    job = ranks(comm)
    out = Path(out)
    t_run = time.perf_counter()
    hashes = stage_hashes(cfg)
    inputs = stage_inputs(cfg)
    forced = set(STAGES[STAGES.index(from_stage) :]) if from_stage else set()
    ran, reused = [], []
    for name in STAGES:
        h = hashes[name]
        state, detail = job.on_root(lambda: stage_state(out, name, h, name in forced))
        if state == "reuse":
            log(
                f"[{name}] reused: its inputs did not change and its outputs are as it wrote them (inputs hash "
                f"{h[:12]})"
            )
            reused.append(name)
            continue
        why = {
            "forced": f"forced by --from {from_stage}",
            "resume": "going on from an interrupted run",
            "changed": "its inputs changed",
            "new": "not run yet",
            "outputs": detail,
            "upstream": detail,
        }[state]
        log(f"[{name}] running: {why} (inputs hash {h[:12]})")
        t0 = time.perf_counter()
        folder = Path(
            job.on_root(lambda: str(_partial(out, name, h, resumable=name in RESUMABLE, fresh=name in forced)))
        )
        try:
            if name == "experiments":
                run_experiments_stage(cfg, out, folder, job, log)
            else:
                job.on_root(
                    lambda: {
                        "micro": lambda: run_micro(cfg, folder, log),
                        "fit": lambda: run_fit(cfg, out, folder, log),
                        "macro": lambda: run_macro(cfg, out, folder, log),
                    }[name]()
                )
        except KeyboardInterrupt:
            raise
        except _one_line_errors() as exc:  # a case, card, fit or validity problem: say which stage
            if isinstance(exc, PipelineError):
                raise
            raise PipelineError(f"[{name}] {exc}") from exc
        seconds = time.perf_counter() - t0

        def finish():
            _finish(out, name, folder, h, inputs[name], seconds)
            write_stages(out, hashes, ran + [name], reused, from_stage)

        job.on_root(finish)
        log(f"[{name}] done in {seconds:.1f} s -> {out / name}")
        ran.append(name)

    def report():
        stages = write_stages(out, hashes, ran, reused, from_stage)["stages"]
        run = {
            "stages": stages,
            "ran": ran,
            "reused": reused,
            "from": from_stage,
            "wall_seconds": time.perf_counter() - t_run,
        }
        return [str(p) for p in build_report(out, cfg.table_toml(), cfg.source, run)]

    paths = job.on_root(report)
    return {"ran": ran, "reused": reused, "report": paths, "wall_seconds": time.perf_counter() - t_run}


def _one_line_errors() -> tuple:
    """The errors whose message is one line naming the input at fault (anything else is a bug and
    keeps its traceback)."""
    from icebond.macro.card import CardError
    from icebond.macro.validity import ValidityError
    from icebond.micro.case import CaseError

    from ..data import FitError

    return PipelineError, CaseError, CardError, FitError, ValidityError


def _convergence_error():
    from icebond.macro.solver import ConvergenceError

    return ConvergenceError


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    from icebond.micro.mpi import world

    job = world()
    out = Path(args.out)
    from icebond.common.plan import announce

    if args.check:  # validate and plan only: nothing is written, not even the folder and its log
        log = Log(None, args.quiet, active=job.is_root)
        try:
            cfg = job.on_root(lambda: read_config(args.config))
            job.on_root(lambda: announce(pipeline_plan(cfg, job.size), yes=args.yes, check=True, log=log))
            return 0
        except (ValueError, *_one_line_errors()) as exc:
            log.error(f"icebond pipeline: error: {exc}")
            return 2
    if out.exists() and not out.is_dir():
        if job.is_root:
            print(
                f"icebond pipeline: error: --out {out}: expected a folder (made if missing), got an existing file",
                file=sys.stderr,
            )
        return 2
    if job.is_root:
        out.mkdir(parents=True, exist_ok=True)
    job.barrier()
    log = Log(out / "log.txt", args.quiet, active=job.is_root)
    old_showwarning = warnings.showwarning

    def showwarning(message, category, filename, lineno, file=None, line=None):
        log(f"warning: {category.__name__}: {message} ({Path(filename).name}:{lineno})")

    warnings.showwarning = showwarning
    argv_text = " ".join(sys.argv[1:] if argv is None else ["pipeline", *argv])
    log._file(f"--- {_now()} icebond {argv_text}")
    try:
        cfg = job.on_root(lambda: read_config(args.config))
        job.on_root(lambda: announce(pipeline_plan(cfg, job.size), yes=args.yes, log=log))
        result = run_pipeline(cfg, out, args.from_stage, log, job)
        log.final(
            f"icebond pipeline: {out / 'report.html'} and report.md written in "
            f"{result['wall_seconds']:.1f} s; ran: {', '.join(result['ran']) or 'none'}; "
            f"reused: {', '.join(result['reused']) or 'none'}"
        )
        return 0
    except KeyboardInterrupt:
        log.error(
            "icebond pipeline: interrupted; run the same command again to go on (finished stages, "
            "finished runs and checkpoints are kept)"
        )
        return 130
    except _one_line_errors() as exc:
        log.error(f"icebond pipeline: error: {exc}")
        return 2
    except ValueError as exc:  # the plan's LimitError and the checks of the models it builds
        from icebond.common.schema import InputError

        if not isinstance(exc, InputError) and "expected" not in str(exc):
            raise
        log.error(f"icebond pipeline: error: {exc}")
        return 2
    except _convergence_error() as exc:  # imported only when something failed
        log.error(f"icebond pipeline: error: [macro] the solver failed: {exc}")
        return 3
    finally:
        warnings.showwarning = old_showwarning
        log.close()


if __name__ == "__main__":
    sys.exit(main())
