"""Task farm: many micro runs over the ranks of mpiexec (or one after another without it).

A batch file lists cases and/or sweeps paper configurations::

    [batch]
    ranks_per_case = 1            # a group of this many ranks runs each case (domain decomposition)

    [[cases]]
    name = "my_glass"
    file = "glass.toml"           # a case file, relative to the batch file ...
    [[cases]]
    name = "pe_low"
    paper = { material = "polyethylene", rate = "low", saturation = 100, scale = 0.6 }  # ... or a paper case

    [sweep]                       # every combination of these (paper configurations)
    material = ["polyethylene", "glass"]
    rate = ["high", "low"]
    saturation = [100, 75]
    seed = [0, 1, 2, 3, 4]
    scale = 0.6

    [overrides]                   # applied to every case: "table.key" = value
    "loading.end_strain" = 0.02

Groups of ranks take the next case from a shared counter (MPI one-sided fetch-and-add) as soon as they
are free, longest estimated case first, so long and short cases balance. Each case runs in
DIR/.NAME.partial and is renamed to DIR/NAME when it completed, so a folder DIR/NAME is always a
finished case; a restarted batch skips those and goes on with the others (from their checkpoints).
A case that fails is reported (DIR/NAME.error.txt and the batch report) and the others still run.

A case name may have '/'-separated segments (each one letters, digits, '_', '-', '.', not starting with
'.'): "creep_MPa/glass_low_75/seed0" runs in DIR/creep_MPa/glass_low_75/.seed0.partial and ends in
DIR/creep_MPa/glass_low_75/seed0. A name may not be a folder of another one ("a" and "a/b"): the
finished "a" would replace the folder holding "a/b". `run_items` runs a list of BatchItems made in
Python (e.g. micro/paper/campaign.py) on the same machinery.
"""

from __future__ import annotations

import itertools
import math
import re
import shutil
import time
import traceback
from dataclasses import dataclass
from pathlib import Path

from .case import Case, CaseError, load_case, read_toml, with_overrides
from .output import write_atomic, write_json
from .paper.presets import MATERIALS, RATES, SATURATIONS, paper_case

SWEEP_KEYS = {"material": str, "rate": str, "saturation": int, "seed": int, "scale": float}


@dataclass
class BatchItem:
    name: str
    case: Case

    def estimated_cost(self) -> float:
        """Particles x steps, from the case alone (used to start the longest cases first)."""
        c = self.case
        pk, ld, pm = c.packing, c.loading, c.particle_material
        if pk.file is not None or pk.particle_diameter is None:
            return 1.0
        vol = math.pi / 4 * pk.specimen_diameter**2 * pk.specimen_height
        n = (1 - pk.porosity) * vol / (math.pi / 6 * pk.particle_diameter**3)
        g = pm.youngs_modulus / (2 * (1 + pm.poisson))
        rho = pm.density * ld.density_scaling
        t_r = math.pi * 0.5 * pk.particle_diameter * math.sqrt(rho / g) / (0.1631 * pm.poisson + 0.8766)
        dt = ld.time_step or 0.2 * t_r
        t_end = min(
            t
            for t in (ld.end_time, (ld.end_strain or math.inf) * pk.specimen_height / ld.punch_velocity)
            if t is not None
        )
        return n * t_end / dt


def _fail(path, msg):
    raise CaseError(f"{path}: {msg}")


_SEGMENT = re.compile(r"[A-Za-z0-9_.\-]+")


def _safe_name(name, path) -> str:
    if not isinstance(name, str):
        _fail(path, f"case name {name!r}: expected a string of letters, digits, '_', '-', '.'")
    segments = name.split("/")
    if len(segments) == 1:
        if not _SEGMENT.fullmatch(name) or name.startswith("."):
            _fail(path, f"case name {name!r}: expected letters, digits, '_', '-', '.' (not starting with '.')")
        return name
    for seg in segments:
        if not _SEGMENT.fullmatch(seg) or seg.startswith("."):
            _fail(
                path,
                f"case name {name!r}: segment {seg!r}: expected '/'-separated segments of letters, "
                "digits, '_', '-', '.' (each non-empty, not starting with '.')",
            )
    return name


def check_names(names: list[str], path) -> None:
    """Every name safe, unique, and none a folder of another (see the module docstring)."""
    for n in names:
        _safe_name(n, path)
    dup = {n for n in names if names.count(n) > 1}
    if dup:
        _fail(path, f"case names must be unique, repeated: {sorted(dup)}")
    folders = {"/".join(n.split("/")[:k]) for n in names for k in range(1, n.count("/") + 1)}
    nested = sorted(n for n in names if n in folders)
    if nested:
        inner = sorted(m for m in names if any(m.startswith(n + "/") for n in nested))
        _fail(
            path,
            f"case names {nested} are also folders of the cases {inner}: expected a name that is "
            "not the first segments of another",
        )


def partial_folder(out: Path, name: str) -> Path:
    """Where case `name` runs until it completes: DIR/<parent>/.<last>.partial."""
    final = Path(out) / name
    return final.parent / f".{final.name}.partial"


def load_batch(path) -> tuple[list[BatchItem], dict]:
    path = Path(path)
    data = read_toml(path, "batch")
    for k in data:
        if k not in ("batch", "cases", "sweep", "overrides"):
            _fail(path, f"unknown table [{k}]; expected [batch], [[cases]], [sweep], [overrides]")
    opts = dict(data.get("batch", {}))
    for k in opts:
        if k not in ("ranks_per_case",):
            _fail(path, f"[batch] unknown key {k!r}; known: ranks_per_case")
    rpc = opts.setdefault("ranks_per_case", 1)
    if not isinstance(rpc, int) or isinstance(rpc, bool) or rpc < 1:
        _fail(path, f"[batch] ranks_per_case = {rpc!r}: expected a positive integer")
    overrides = data.get("overrides", {})
    items: list[BatchItem] = []
    for n, entry in enumerate(data.get("cases", [])):
        if not isinstance(entry, dict) or "name" not in entry:
            _fail(path, f"[[cases]] entry {n}: expected a table with name and file or paper")
        name = _safe_name(entry["name"], path)
        extra = set(entry) - {"name", "file", "paper"}
        if extra or ("file" in entry) == ("paper" in entry):
            _fail(path, f"[[cases]] {name!r}: expected name and exactly one of file / paper")
        if "file" in entry:
            f = Path(entry["file"])
            case = load_case(f if f.is_absolute() else path.parent / f)
        else:
            case = _paper(entry["paper"], path, f"[[cases]] {name!r} paper")
        case.name = name
        items.append(BatchItem(name, case))
    if "sweep" in data:
        sw = data["sweep"]
        axes = {}
        for k, v in sw.items():
            if k not in SWEEP_KEYS:
                _fail(path, f"[sweep] unknown key {k!r}; known: {', '.join(SWEEP_KEYS)}")
            axes[k] = v if isinstance(v, list) else [v]
        keys = list(axes)
        for combo in itertools.product(*(axes[k] for k in keys)):
            spec = dict(zip(keys, combo))
            case = _paper(spec, path, "[sweep]")
            name = "_".join(f"{spec[k]}" if k in ("material", "rate") else f"{k}{spec[k]}" for k in keys)
            case.name = _safe_name(name.replace("saturation", "sat"), path)
            items.append(BatchItem(case.name, case))
    if overrides:
        items = [BatchItem(it.name, with_overrides(it.case, overrides, source=f"{path} [overrides]")) for it in items]
        for it in items:
            it.case.name = it.name
    check_names([it.name for it in items], path)
    if not items:
        _fail(path, "no cases: expected [[cases]] entries and/or a [sweep]")
    return items, opts


def _paper(spec, path, where) -> Case:
    if not isinstance(spec, dict):
        _fail(path, f"{where}: expected a table of material, rate, saturation, scale, seed")
    for k, v in spec.items():
        if k not in SWEEP_KEYS:
            _fail(path, f"{where}: unknown key {k!r}; known: {', '.join(SWEEP_KEYS)}")
    choices = {"material": MATERIALS, "rate": RATES, "saturation": SATURATIONS}
    for k, opts in choices.items():
        if k in spec and spec[k] not in opts:
            _fail(path, f"{where}: {k} = {spec[k]!r}: expected one of {list(opts)}")
    return paper_case(**spec)


# --- running --------------------------------------------------------------------------------------


def run_batch(batch_file, out, comm=None, progress=print) -> dict:
    """Run every case of a batch into out/NAME; returns the report (also written to out/batch.json)."""
    items, opts = load_batch(batch_file)
    return run_items(items, out, ranks_per_case=opts["ranks_per_case"], comm=comm, progress=progress, source=batch_file)


def run_items(items: list[BatchItem], out, ranks_per_case: int = 1, comm=None, progress=print, source="batch") -> dict:
    """Run BatchItems made in Python like the cases of a batch file (`source` names them in errors)."""
    from .compression import build
    from .compression import run as run_case
    from .mpi import ranks
    from .parallel import make_domain

    job = ranks(comm)
    if not items:
        _fail(source, "no cases to run")
    check_names([it.name for it in items], source)
    if not isinstance(ranks_per_case, int) or isinstance(ranks_per_case, bool) or ranks_per_case < 1:
        _fail(source, f"[batch] ranks_per_case = {ranks_per_case!r}: expected a positive integer")
    out = Path(out)
    rank, size = job.rank, job.size
    rpc = min(ranks_per_case, size)
    if size % rpc:
        raise CaseError(f"{source}: [batch] ranks_per_case = {rpc} does not divide the {size} ranks")
    if rank == 0:
        out.mkdir(parents=True, exist_ok=True)
    group = job.split(rank // rpc)  # the ranks that run one case together
    leader = group.is_root
    todo = [it for it in sorted(items, key=lambda it: -it.estimated_cost()) if not (out / it.name).is_dir()]
    skipped = len(items) - len(todo)
    counter = job.counter(2)  # slot 0: cases taken, slot 1: cases finished
    t0 = time.perf_counter()
    results = {}
    if skipped and rank == 0:
        progress(
            f"[batch] {skipped} of {len(items)} cases finished in an earlier run: skipped"
            + ("" if todo else " (nothing left to run)")
        )
    while True:
        idx = group.bcast(counter.fetch_add(0) if leader else None)
        if idx >= len(todo):
            break
        it = todo[idx]
        partial = partial_folder(out, it.name)
        started = time.perf_counter()
        try:
            if leader:
                partial.parent.mkdir(parents=True, exist_ok=True)
            case = it.case
            case.output.progress = False
            test = build(case, domain=make_domain(group))
            if job.parallel:
                # MPICH serves the shared counter's one-sided requests only while the rank that holds
                # it (rank 0) is inside MPI: without this poke a rank asking for its next case waited
                # until rank 0 had finished its own (minutes), and the farm ran its cases one by one
                test.sim.between_calls = job.poke
            res = run_case(case, out=partial, test=test, restart=True)
            if leader:
                if (out / it.name).exists():
                    shutil.rmtree(out / it.name)
                partial.rename(out / it.name)
                (out / f"{it.name}.error.txt").unlink(missing_ok=True)
            results[it.name] = {
                "status": "done",
                "seconds": time.perf_counter() - started,
                "breakage_stress_Pa": res.summary["breakage_stress_Pa"],
                "youngs_modulus_Pa": res.summary["youngs_modulus_Pa"],
            }
        except (CaseError, ArithmeticError, RuntimeError, ValueError, OSError) as exc:
            if leader:
                msg = f"{type(exc).__name__}: {exc}\n\n{traceback.format_exc()}"
                write_atomic(out / f"{it.name}.error.txt", msg)
            results[it.name] = {
                "status": "failed",
                "error": f"{type(exc).__name__}: {exc}",
                "seconds": time.perf_counter() - started,
            }
        if leader:
            done = counter.fetch_add(1) + 1
            if rank == 0:
                taken = min(counter.fetch_add(0, 0), len(todo))
                progress(
                    f"[batch] {done + skipped} done, {taken - done} running, {len(todo) - taken} left "
                    f"(of {len(items)}); {it.name}: {results[it.name]['status']} "
                    f"in {results[it.name]['seconds']:.1f} s"
                )
    counter.free()
    # gather every leader's results on rank 0 and write the report
    gathered = job.gather(results if leader else {})
    report = None
    if rank == 0:
        merged = {}
        for g in gathered:
            merged.update(g)
        for it in items:
            if it.name not in merged and (out / it.name).is_dir():
                merged[it.name] = {"status": "done", "note": "finished in an earlier run"}
        report = {
            "cases": len(items),
            "done": sum(v["status"] == "done" for v in merged.values()),
            "failed": sorted(k for k, v in merged.items() if v["status"] == "failed"),
            "skipped_as_finished": skipped,
            "ranks": size,
            "ranks_per_case": rpc,
            "wall_seconds": time.perf_counter() - t0,
            "results": merged,
        }
        write_json(out / "batch.json", report)
    report = job.bcast(report)
    group.free()
    return report
