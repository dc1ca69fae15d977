"""The configuration of ``icebond pipeline``: one TOML table per stage, every key checked.

The keys, their defaults and meaning are documented in :mod:`icebond.coupling.pipeline` (module
docstring, the user's reference). This module reads a config file (or none: the built-in default),
checks every table and key the way case files are checked (:mod:`icebond.micro.case`) and resolves
the defaults that depend on other tables (the specimen scale and end strain of the chosen experiment
set), so that the resolved tables are what the stage hashes are made of.

Every problem is one :class:`PipelineError` line naming the file, the table, the key, the value and
what was expected; the command exits with 2.
"""

from __future__ import annotations

import difflib
import hashlib
import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import tomllib

from icebond.common.version import icebond_version

STAGES = ("micro", "experiments", "fit", "macro")


class PipelineError(ValueError):
    """A bad configuration or a stage that cannot run as asked (message: one line)."""


# --- key specifications ------------------------------------------------------------------------------


@dataclass(frozen=True)
class Key:
    name: str
    kind: type  # float, int, bool, str
    default: object  # None: "not given" (a default resolved later, or none)
    check: object = None  # value -> expectation string when bad, else None
    doc: str = ""


def _positive(v):
    return None if v > 0 and math.isfinite(v) else "a finite number > 0"


def _duration(v):
    from icebond.macro.solver import duration_problem

    return _positive(v) or duration_problem(v)


def _non_negative_int(v):
    return None if v >= 0 else "an integer >= 0"


def _at_least_one(v):
    return None if v >= 1 else "an integer >= 1"


def _open_unit(v):
    return None if 0.0 < v < 1.0 else "a number in (0, 1)"


def _scale(v):
    return None if 0.0 < v <= 1.0 else "a number in (0, 1]"


def _choice(options):
    def check(v):
        return None if v in options else f"one of {list(options)}"

    return check


def _micro_keys():
    from icebond.micro.paper.presets import MATERIALS, RATES, SATURATIONS

    return [
        Key(
            "case", str, None, None, "a micro case file (relative to the config file) instead of a paper configuration"
        ),
        Key("material", str, None, _choice(MATERIALS), "paper material (default polyethylene)"),
        Key("rate", str, None, _choice(RATES), "paper loading rate (default high)"),
        Key("saturation", int, None, _choice(SATURATIONS), "paper saturation in % (default 100)"),
        Key("scale", float, None, _scale, "specimen scale of the agglomerate the experiments run on"),
        Key("seed", int, 0, _non_negative_int, "packing seed of the micro stage's own compression test"),
        Key("end_strain", float, None, _open_unit, "end strain of the rate tests"),
        Key("vtk_frames", int, 10, _non_negative_int, "ParaView frames of the micro compression test"),
    ]


def _experiments_keys():
    return [
        Key("quick", bool, True, None, "the quick experiment set (3 rates, short holds, 2 seeds)"),
        Key("seeds", int, None, _at_least_one, "number of packing seeds (default: 2 quick, 5 full)"),
    ]


def _fit_keys():
    from ..fit.common import law_fit_names
    from ..timescale import PAPER_TIME_SCALE

    return [
        Key("law", str, "norton-branches", _choice(law_fit_names()), "the law fitted"),
        Key("time_scale", float, PAPER_TIME_SCALE, _positive, "real seconds per micro second"),
    ]


def _macro_keys():
    return [
        Key("inner_radius", float, 3.0, _positive, "shaft radius a (m)"),
        Key("outer_radius", float, 5.0, _positive, "outer radius b of the frozen wall (m)"),
        Key(
            "pressure",
            float,
            None,
            lambda v: None if v >= 0 and math.isfinite(v) else "a finite pressure >= 0 in Pa",
            "earth pressure on r = b (Pa)",
        ),
        Key("duration", float, None, _duration, "unsupported period (s, real time)"),
        Key("radial_elements", int, 16, _at_least_one, "P2 elements across the wall"),
        Key(
            "angular_elements",
            int,
            16,
            lambda v: (
                None
                if v >= 2 and v % 2 == 0
                else "an even integer >= 2 (the stress profile is read along 45 degrees, on a node line)"
            ),
            "P2 elements around the quarter annulus",
        ),
        Key("vtk_frames", int, 8, _at_least_one, "ParaView frames of the shaft (above 2000: needs --yes)"),
        Key("allowable_convergence", float, None, _positive, "deformation criterion (m; default 5 % of a)"),
        Key("allow_extrapolation", bool, False, None, "run outside the card's [validity] anyway"),
    ]


def key_specs() -> dict[str, list[Key]]:
    return {"micro": _micro_keys(), "experiments": _experiments_keys(), "fit": _fit_keys(), "macro": _macro_keys()}


# --- reading and checking ------------------------------------------------------------------------------


def _show(value) -> str:
    """A value as the config file writes it (true/false, quoted strings, numbers)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return json.dumps(value)
    return repr(value)


def _type_name(kind) -> str:
    return {float: "a number", int: "an integer", bool: "true or false", str: "a string"}[kind]


def _typed(value, kind):
    """(ok, value converted) for a TOML value against a key's kind; ints are accepted for floats."""
    if kind is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            return False, value
        return True, float(value)
    if kind is int:
        return isinstance(value, int) and not isinstance(value, bool), value
    if kind is bool:
        return isinstance(value, bool), value
    return isinstance(value, str), value


def _table(data, name: str, src: str) -> dict:
    specs = {k.name: k for k in key_specs()[name]}
    table = data.get(name, {})
    if not isinstance(table, dict):
        raise PipelineError(f"{src}: {name} = {_show(table)}: expected a table [{name}]")
    out = {}
    for key, value in table.items():
        if key not in specs:
            close = difflib.get_close_matches(key, list(specs), n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            raise PipelineError(
                f"{src}: [{name}] unknown key {key} = {_show(value)}: expected one of {', '.join(specs)}{hint}"
            )
        spec = specs[key]
        ok, v = _typed(value, spec.kind)
        if not ok:
            raise PipelineError(f"{src}: [{name}] {key} = {_show(value)}: expected {_type_name(spec.kind)}")
        if spec.check is not None and (why := spec.check(v)) is not None:
            raise PipelineError(f"{src}: [{name}] {key} = {_show(value)}: expected {why}")
        out[key] = v
    return {k.name: out.get(k.name, k.default) for k in specs.values()}


@dataclass
class Config:
    """The checked and resolved configuration: one dict per stage (what the stage hashes are made of),
    the micro base case, and where the file came from."""

    tables: dict
    source: str
    case: object = None  # micro.case.Case: the agglomerate the experiments run on
    notes: list = field(default_factory=list)

    def table_toml(self) -> str:
        """The resolved tables as TOML (None values left out: they mean 'derived later')."""
        import tomli_w

        return tomli_w.dumps({t: {k: v for k, v in self.tables[t].items() if v is not None} for t in STAGES})


def read_config(path=None) -> Config:
    """Read (path None: the built-in default), check and resolve a pipeline configuration."""
    if path is None:
        return resolve({}, "built-in default", base=Path.cwd())
    path = Path(path)
    if not path.is_file():
        raise PipelineError(f"{path}: no such config file")
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise PipelineError(f"{path}: not valid TOML: {exc}") from None
    return resolve(data, str(path), base=path.parent)


def resolve(data: dict, src: str, base: Path) -> Config:
    for key, value in data.items():
        if key in STAGES:
            continue
        if isinstance(value, dict):
            close = difflib.get_close_matches(key, STAGES, n=1)
            hint = f" (did you mean [{close[0]}]?)" if close else ""
            raise PipelineError(
                f"{src}: unknown table [{key}]: expected one of {', '.join(f'[{s}]' for s in STAGES)}{hint}"
            )
        raise PipelineError(
            f"{src}: {key} = {_show(value)}: expected the tables "
            f"{', '.join(f'[{s}]' for s in STAGES)} (a key belongs into one of them)"
        )
    tables = {name: _table(data, name, src) for name in STAGES}
    from ..experiments import Plan

    ex = tables["experiments"]
    plan = Plan.quick() if ex["quick"] else Plan()
    if ex["seeds"] is None:
        ex["seeds"] = len(plan.seeds)
    mi = tables["micro"]
    if mi["case"] is None:
        for key, default in (("material", "polyethylene"), ("rate", "high"), ("saturation", 100)):
            mi[key] = default if mi[key] is None else mi[key]
    if mi["scale"] is None:
        mi["scale"] = plan.scale
    if mi["end_strain"] is None:
        mi["end_strain"] = plan.end_strain
    ma = tables["macro"]
    if not ma["outer_radius"] > ma["inner_radius"]:
        raise PipelineError(
            f"{src}: [macro] outer_radius = {_show(ma['outer_radius'])}: expected a radius > "
            f"inner_radius = {ma['inner_radius']!r} m"
        )
    cfg = Config(tables, src)
    cfg.case = base_case(mi, src, base)
    return cfg


def base_case(mi: dict, src: str, base: Path):
    """The micro case of the [micro] table: a paper configuration or a case file, at the table's
    scale, ending at its end strain (the agglomerate every experiment runs on; packing seed `seed`)."""
    from icebond.micro.case import CaseError, case_from_dict, load_case
    from icebond.micro.paper.presets import MIN_PARTICLES_ACROSS, paper_case, paper_data

    scale = mi["scale"]
    try:
        if mi["case"] is None:
            material = mi["material"]
            m = paper_data()["materials"][material]
            least = MIN_PARTICLES_ACROSS * m["particle_diameter"] / paper_data()["specimen"]["diameter"]
            if scale < least:
                raise PipelineError(
                    f"{src}: [micro] scale = {_show(scale)}: expected a number in "
                    f"[{math.ceil(least * 100) / 100:g}, 1] (a smaller {material} specimen "
                    f"is fewer than {MIN_PARTICLES_ACROSS} particles across)"
                )
            case = paper_case(
                material, mi["rate"], mi["saturation"], scale=scale, seed=mi["seed"], end_strain=mi["end_strain"]
            )
        else:
            for k in ("material", "rate", "saturation"):
                if mi[k] is not None:
                    raise PipelineError(
                        f"{src}: [micro] {k} = {_show(mi[k])}: expected no {k} with case = "
                        f"{_show(mi['case'])} (the case file sets it)"
                    )
            path = Path(mi["case"])
            path = path if path.is_absolute() else base / path
            if not path.is_file():
                raise PipelineError(
                    f"{src}: [micro] case = {_show(mi['case'])}: expected an existing case file (looked for {path})"
                )
            case = load_case(path)
            d = case.to_dict()
            for table in ("packing", "bonding"):  # absolute paths: the case is written elsewhere
                if d[table].get("file") is not None:
                    d[table]["file"] = str(case.resolve(d[table]["file"]).resolve())
            pk = d["packing"]
            if scale != 1.0:
                if pk["file"] is not None or pk["shape"] != "cylinder":
                    raise PipelineError(
                        f"{src}: [micro] scale = {_show(scale)}: expected 1 for a case with a "
                        "packing file or a box (only a generated cylinder can be scaled)"
                    )
                from icebond.micro.paper.presets import scaled_porosity

                pk["porosity"] = scaled_porosity(
                    pk["porosity"], pk["particle_diameter"], pk["specimen_diameter"], pk["specimen_height"], scale
                )
                pk["specimen_diameter"] *= scale
                pk["specimen_height"] *= scale
                d["name"] = f"{case.name}_scale{scale:g}"
            if pk["file"] is None:
                pk["seed"] = mi["seed"]
            d["loading"]["end_strain"] = mi["end_strain"]
            case = case_from_dict(d, source=str(path), base_dir=str(path.parent.resolve()))
    except CaseError as exc:
        raise PipelineError(f"{src}: [micro] {exc}") from None
    case.output.vtk_frames = mi["vtk_frames"]
    case.output.progress = False
    return case


# --- stage hashes ---------------------------------------------------------------------------------------


def stage_inputs(cfg: Config) -> dict[str, dict]:
    """What each stage's hash is made of: its resolved table (the micro case file replaced by the
    content of the case it gives) and the hash of the stage before it (added in :func:`stage_hashes`)."""
    micro = dict(cfg.tables["micro"])
    micro["case"] = None if micro["case"] is None else "file"
    micro["case_sha256"] = cfg.case.digest()
    return {
        "micro": micro,
        "experiments": dict(cfg.tables["experiments"]),
        "fit": dict(cfg.tables["fit"]),
        "macro": dict(cfg.tables["macro"]),
    }


def stage_hashes(cfg: Config) -> dict[str, str]:
    out, before = {}, None
    version = icebond_version()
    for name, table in stage_inputs(cfg).items():
        payload = {"stage": name, "config": table, "upstream": before, "icebond_version": version}
        out[name] = hashlib.sha256(json.dumps(payload, sort_keys=True).encode()).hexdigest()
        before = out[name]
    return out
