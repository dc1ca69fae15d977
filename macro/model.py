"""Model files (TOML) for ``icebond macro run``: a shaft wall, a silo, or a custom boundary-value problem.

::

    model = "shaft"                 # or "silo", "custom"
    [shaft]                         # the fields of macro.shaft.ShaftModel; instead of 'pressure' the
    inner_radius = 3.5              # earth pressure may be given from depth:
    outer_radius = 6.0              #   depth (m), unit_weight (N/m^3), lateral_ratio (-): p = K γ z
    depth = 200.0
    unit_weight = 2.0e4
    lateral_ratio = 0.8
    duration = 259200.0

    [silo]                          # the fields of macro.silo.SiloModel
    ...

    [custom]
    formulation = "axisymmetric"    # plane-strain | axisymmetric | 3d
    order = 2
    duration = 8.64e5
    mesh = { file = "wall.msh" }    # or { generator = "rectangle", x = [a, b], y = [0, h], n = [20, 10] }
    dirichlet = [ { boundary = "bottom", components = ["z"], value = 0.0 } ]
    pressure = [ { boundary = "right", value = 2.0e6, gradient = [0.0, -1.6e4] } ]
    gravity = { density = 1800.0, acceleration = [0.0, -9.81] }
    wall = [ { boundary = "right", friction = 0.4 } ]
    temperature = 263.15            # optional, K (card with [temperature]): uniform, or steady conduction
                                    #   between boundaries: { left = 248.15, right = 273.15 }
    [custom.time]                   # optional: the fields of macro.solver.Controls
    creep_increment = 2e-4
    [custom.linear_solver]          # optional: the fields of macro.linsolve.LinearSolverOptions
    method = "iterative"            # auto (default) | direct | iterative
    max_iterations = 500

Every key is checked against the dataclass it fills; a wrong one stops with one line naming the key, its
value and what was expected (``ModelError``).
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import tomllib

from icebond.common.atomic import write_json
from icebond.common.schema import is_number as _is_number

from . import meshes, thermal
from .discretisation import Discretisation, DiscretisationError
from .laws import law_from_card
from .linsolve import LinearSolverOptions
from .loads import Amplitude, Dirichlet, Gravity, LoadError, LoadSet, Pressure
from .output import VTKSeries, plot_curves, write_csv
from .shaft import ShaftModel, run_shaft
from .silo import SiloModel, run_silo
from .solver import Controls, Output, Problem, TimeStepping
from .validity import ValidityMonitor, guard
from .wall import CoulombWall, WallInterface

KINDS = ("shaft", "silo", "custom")


class ModelError(ValueError):
    """A model file is missing a key or holds a wrong value (message: one line)."""


def _fill(cls, table, where: str, src: str, extra=()):
    """Build dataclass ``cls`` from ``table`` checking every key and its type."""
    if not isinstance(table, dict):
        raise ModelError(f"{src}: [{where}] = {table!r}: expected a table")
    fields = {f.name: f for f in dataclasses.fields(cls)}
    kwargs = {}
    for key, value in table.items():
        if key in extra:
            continue
        if key not in fields:
            allowed = ", ".join([*fields, *extra])
            raise ModelError(f"{src}: unknown key {where}.{key} = {value!r}; expected one of {allowed}")
        typ = str(fields[key].type)
        if ("float" in typ or "int" in typ) and "tuple" not in typ:
            if value is None or not _is_number(value) or not math.isfinite(value):
                raise ModelError(f"{src}: {where}.{key} = {value!r}: expected a number")
            if typ.startswith("int") and not float(value).is_integer():
                raise ModelError(f"{src}: {where}.{key} = {value!r}: expected an integer")
            value = int(value) if typ.startswith("int") else float(value)
        elif typ == "str" and not isinstance(value, str):
            raise ModelError(f"{src}: {where}.{key} = {value!r}: expected a string")
        elif typ.startswith("bool") and not isinstance(value, bool):
            raise ModelError(f"{src}: {where}.{key} = {value!r}: expected true or false")
        kwargs[key] = value
    missing = [
        n
        for n, f in fields.items()
        if n not in kwargs and f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING
    ]
    if missing:
        raise ModelError(f"{src}: key {where}.{missing[0]} is missing")
    try:
        return cls(**kwargs)
    except (ValueError, TypeError) as exc:
        raise ModelError(f"{src}: [{where}]: {exc}") from None


def load_model(path):
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise ModelError(f"{path}: cannot read the model ({exc.strerror or exc})") from None
    except tomllib.TOMLDecodeError as exc:
        raise ModelError(f"{path}: not valid TOML: {exc}") from None
    return parse_model(data, str(path), base=path.parent)


def parse_model(data: dict, src: str = "model", base: Path = Path(".")):
    kind = data.get("model")
    if kind not in KINDS:
        raise ModelError(f"{src}: model = {kind!r}: expected one of {', '.join(KINDS)}")
    for key in data:
        if key not in ("model", kind):
            raise ModelError(f"{src}: unexpected key or table {key!r} for model = {kind!r}; expected [{kind}]")
    if kind not in data:
        raise ModelError(f"{src}: table [{kind}] is missing")
    table = dict(data[kind])
    if kind == "shaft":
        depth_keys = ("depth", "unit_weight", "lateral_ratio")
        given = [k for k in depth_keys if k in table]
        if given and "pressure" in table:
            raise ModelError(f"{src}: give either shaft.pressure or shaft.depth/unit_weight/lateral_ratio")
        if given:
            if len(given) != 3:
                missing = [k for k in depth_keys if k not in table][0]
                raise ModelError(
                    f"{src}: key shaft.{missing} is missing (earth pressure p = K γ z needs "
                    "depth, unit_weight and lateral_ratio)"
                )
            for k in depth_keys:
                if not _is_number(table[k]) or table[k] < 0:
                    raise ModelError(f"{src}: shaft.{k} = {table[k]!r}: expected a number >= 0")
            table["pressure"] = float(table["lateral_ratio"] * table["unit_weight"] * table["depth"])
        return "shaft", _fill(ShaftModel, table, "shaft", src, extra=depth_keys)
    if kind == "silo":
        return "silo", _fill(SiloModel, table, "silo", src)
    return "custom", _parse_custom(table, src, base)


@dataclasses.dataclass
class CustomModel:
    formulation: str
    order: int
    mesh: object
    dirichlet: list
    loads: list
    walls: list
    controls: Controls
    frames: int = 8
    linear_solver: LinearSolverOptions = dataclasses.field(default_factory=LinearSolverOptions)
    temperature: object = None  # K, or thermal.SteadyConduction


def _amplitude(spec, where, src):
    if spec is None:
        return Amplitude()
    try:
        return Amplitude(tuple(tuple(p) for p in spec))
    except (LoadError, TypeError) as exc:
        raise ModelError(f"{src}: {where}.amplitude: {exc}") from None


def _items(table, key, src):
    items = table.get(key, [])
    if isinstance(items, dict):
        items = [items]
    if not isinstance(items, list) or not all(isinstance(i, dict) for i in items):
        raise ModelError(f"{src}: custom.{key} = {items!r}: expected a list of tables")
    return items


def _keys(item, where, src, allowed, required):
    for k in item:
        if k not in allowed:
            raise ModelError(f"{src}: unknown key {where}.{k} = {item[k]!r}; expected one of {', '.join(allowed)}")
    for k in required:
        if k not in item:
            raise ModelError(f"{src}: key {where}.{k} is missing")


def _parse_custom(t: dict, src: str, base: Path) -> CustomModel:
    allowed = (
        "formulation",
        "order",
        "duration",
        "mesh",
        "dirichlet",
        "pressure",
        "gravity",
        "wall",
        "time",
        "frames",
        "linear_solver",
        "temperature",
    )
    _keys(t, "custom", src, allowed, ("formulation", "duration", "mesh"))
    if not _is_number(t["duration"]) or t["duration"] < 0:
        raise ModelError(f"{src}: custom.duration = {t['duration']!r}: expected a time >= 0 in s")
    mesh_spec = t["mesh"]
    if not isinstance(mesh_spec, dict):
        raise ModelError(f"{src}: custom.mesh = {mesh_spec!r}: expected a table")
    try:
        if "file" in mesh_spec:
            _keys(mesh_spec, "custom.mesh", src, ("file",), ())
            mesh = meshes.load_mesh(base / mesh_spec["file"])
        else:
            gen = mesh_spec.get("generator")
            args = {k: v for k, v in mesh_spec.items() if k != "generator"}
            if gen == "rectangle":
                _keys(args, "custom.mesh", src, ("x", "y", "n", "grading"), ("x", "y", "n"))
                mesh = meshes.rectangle(*args["x"], *args["y"], *args["n"], grading_x=args.get("grading", 1.0))
            elif gen == "quarter_annulus":
                _keys(
                    args,
                    "custom.mesh",
                    src,
                    ("inner_radius", "outer_radius", "n", "grading"),
                    ("inner_radius", "outer_radius", "n"),
                )
                mesh = meshes.quarter_annulus(
                    args["inner_radius"], args["outer_radius"], *args["n"], args.get("grading", 1.0)
                )
            elif gen == "box":
                _keys(args, "custom.mesh", src, ("lengths", "n"), ("lengths", "n"))
                mesh = meshes.box(args["lengths"], args["n"])
            else:
                raise ModelError(
                    f"{src}: custom.mesh.generator = {gen!r}: expected rectangle, "
                    "quarter_annulus or box (or give mesh.file)"
                )
    except meshes.MeshError as exc:
        raise ModelError(f"{src}: custom.mesh: {exc}") from None
    except TypeError as exc:
        raise ModelError(f"{src}: custom.mesh: wrong arguments ({exc})") from None
    dirichlet = []
    for i, d in enumerate(_items(t, "dirichlet", src)):
        w = f"custom.dirichlet[{i}]"
        _keys(d, w, src, ("boundary", "components", "value", "amplitude"), ("boundary", "components"))
        dirichlet.append(
            Dirichlet(
                d["boundary"],
                tuple(d["components"]),
                float(d.get("value", 0.0)),
                _amplitude(d.get("amplitude"), w, src),
            )
        )
    loads = []
    for i, p in enumerate(_items(t, "pressure", src)):
        w = f"custom.pressure[{i}]"
        _keys(p, w, src, ("boundary", "value", "gradient", "amplitude"), ("boundary", "value"))
        loads.append(
            Pressure(
                p["boundary"],
                float(p["value"]),
                tuple(p["gradient"]) if "gradient" in p else None,
                _amplitude(p.get("amplitude"), w, src),
            )
        )
    if "gravity" in t:
        g = t["gravity"]
        _keys(g, "custom.gravity", src, ("density", "acceleration", "amplitude"), ("density",))
        dim = 3 if t["formulation"] == "3d" else 2
        acc = tuple(g.get("acceleration", (0.0,) * (dim - 1) + (-9.81,)))
        loads.append(Gravity(float(g["density"]), acc, _amplitude(g.get("amplitude"), "custom.gravity", src)))
    walls = []
    for i, w in enumerate(_items(t, "wall", src)):
        where = f"custom.wall[{i}]"
        walls.append(_fill(CoulombWall, w, where, src))
    time = dict(t.get("time", {}))
    time["duration"] = float(t["duration"])
    controls = _fill(Controls, time, "custom.time", src)
    linear = _fill(LinearSolverOptions, t.get("linear_solver", {}), "custom.linear_solver", src)
    return CustomModel(
        t["formulation"],
        int(t.get("order", 2)),
        mesh,
        dirichlet,
        loads,
        walls,
        controls,
        int(t.get("frames", 8)),
        linear,
        _temperature(t.get("temperature"), src),
    )


def _temperature(spec, src):
    """custom.temperature: a number (K, uniform) or a table boundary -> K (steady conduction)."""
    if spec is None:
        return None
    expected = (
        "an absolute temperature > 0 in K, or a table of boundary temperatures such as "
        "{ left = 248.15, right = 273.15 } (steady conduction)"
    )
    if _is_number(spec):
        if not (math.isfinite(spec) and spec > 0):
            raise ModelError(f"{src}: custom.temperature = {spec!r}: expected {expected}")
        return float(spec)
    if not isinstance(spec, dict) or not spec:
        raise ModelError(f"{src}: custom.temperature = {spec!r}: expected {expected}")
    for name, value in spec.items():
        if not _is_number(value) or not (math.isfinite(value) and value > 0):
            raise ModelError(f"{src}: custom.temperature.{name} = {value!r}: expected an absolute temperature > 0 in K")
    return thermal.SteadyConduction({k: float(v) for k, v in spec.items()})


def run_custom(card, model: CustomModel, out=None, log=None, allow_extrapolation: bool = False, progress: bool = False):
    disc = Discretisation(model.mesh, model.formulation, model.order)
    loads = LoadSet(disc, model.dirichlet, model.loads)
    walls = [WallInterface(disc, w, card.elastic.youngs_modulus) for w in model.walls]
    temp = thermal.point_temperature(card, disc, model.temperature)
    problem = Problem(
        disc,
        law_from_card(card),
        loads,
        walls,
        strength=card.strength,
        linear_solver=model.linear_solver,
        temperature=temp,
    )
    span = None
    if isinstance(model.temperature, thermal.SteadyConduction):  # extremes on the boundaries
        span = (min(model.temperature.boundaries.values()), max(model.temperature.boundaries.values()))
    elif model.temperature is not None:
        span = (model.temperature, model.temperature)
    validity = guard(
        card, model.controls.duration, None, allow_extrapolation, log, temperature_K=span
    )  # after the input checks
    rows = []

    def record(prob, st):
        f = prob.fields(st)
        rows.append(
            (
                st.t,
                float(np.abs(st.u).max()),
                float(f["von_mises"].max()),
                float(f["eq_creep_strain"].max()),
                st.iterations,
            )
        )

    c = model.controls
    frames = (
        tuple(np.geomspace(c.duration * 1e-3, c.duration, model.frames - 1))
        if c.duration > 0 and model.frames > 1
        else ()
    )
    outputs = [Output(record), Output(ValidityMonitor(validity, log))]
    if out is not None:
        outputs.append(Output(VTKSeries(out, meta=card.to_dict(), validity=validity), every=0, times=frames))
    state = TimeStepping(problem, c, outputs, log=log, progress=progress).run()
    if out is not None:
        write_json(Path(out) / "validity.json", validity.as_dict())
        header = ["time_s", "max_displacement_m", "max_von_mises_Pa", "max_eq_creep_strain", "newton_iterations"]
        write_csv(Path(out) / "history.csv", header, rows)
        r = np.array(rows)
        plot_curves(
            Path(out) / "history.png", [(r[:, 0], r[:, 1] * 1e3, "", "-")], "time (s)", "max |u| (mm)", "Custom model"
        )
    return problem, state


def run_model(kind, model, card, out=None, log=None, allow_extrapolation: bool = False, progress: bool = False):
    """Run a parsed model (as returned by :func:`load_model`); returns the result object."""
    try:
        if kind == "shaft":
            return run_shaft(card, model, out, log, allow_extrapolation, progress)
        if kind == "silo":
            return run_silo(card, model, out, log, allow_extrapolation, progress)
        return run_custom(card, model, out, log, allow_extrapolation, progress)
    except (LoadError, DiscretisationError) as exc:
        raise ModelError(str(exc)) from None


def write_summary(out, kind, model, card):
    info = {"model": kind, "card": card.to_dict()}
    info["parameters"] = dataclasses.asdict(model) if kind != "custom" else {"formulation": model.formulation}
    write_json(Path(out) / "run.json", info, default=str)
