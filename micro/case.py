"""Case files: TOML in SI units, loaded into the same dataclasses the Python API uses.

Every key is validated; a bad one raises `CaseError` with one line naming the table, key, value and
what was expected (unknown keys get a "did you mean" from the known ones).
"""

from __future__ import annotations

import difflib
import hashlib
import math
import typing
from dataclasses import MISSING, asdict, dataclass, field, fields
from pathlib import Path

from icebond.common.constants import MELTING_POINT

from . import laws


class CaseError(ValueError):
    """An invalid case: the message is one line that names the key, the value and the expectation."""


# --- the tables --------------------------------------------------------------------------------


@dataclass
class ParticleMaterial:
    youngs_modulus: float
    poisson: float
    density: float
    sliding_friction: float
    rolling_friction: float
    restitution: float
    law: str = "hertz_mindlin"

    def check(self, t):
        t.positive("youngs_modulus")
        t.between("poisson", -1.0, 0.5, open_hi=True)
        t.positive("density")
        t.non_negative("sliding_friction")
        t.non_negative("rolling_friction")
        t.between("restitution", 0.0, 1.0, open_lo=True)
        t.choice("law", ["hertz_mindlin"])


@dataclass
class WallMaterial:
    youngs_modulus: float
    poisson: float
    sliding_friction: float
    rolling_friction: float
    restitution: float | None = None  # None: the particle material's

    def check(self, t):
        t.positive("youngs_modulus")
        t.between("poisson", -1.0, 0.5, open_hi=True)
        t.non_negative("sliding_friction")
        t.non_negative("rolling_friction")
        if self.restitution is not None:
            t.between("restitution", 0.0, 1.0, open_lo=True)


TIME_STEP_CONTROLS = ("fixed", "adaptive")


@dataclass
class Packing:
    specimen_diameter: float
    specimen_height: float
    particle_diameter: float | None = None
    porosity: float | None = None
    seed: int = 0
    shape: str = "cylinder"
    max_overlap: float = 1.0e-7
    size_spread: float = 0.0
    file: str | None = None

    def check(self, t):
        t.positive("specimen_diameter")
        t.positive("specimen_height")
        t.choice("shape", ["cylinder", "box"])
        t.positive("max_overlap")
        t.between("size_spread", 0.0, 1.0, open_hi=True)
        if self.file is None:
            for k in ("particle_diameter", "porosity"):
                if getattr(self, k) is None:
                    t.fail(k, None, "a value (or give file = 'packing.csv')")
            t.positive("particle_diameter")
            t.between("porosity", 0.0, 1.0, open_lo=True, open_hi=True)
            if self.seed < 0:
                t.fail("seed", self.seed, "a non-negative integer")
        else:
            t.existing_file("file")


@dataclass
class Bonding:
    # None: -[packing] max_overlap, so the touching pairs the generator leaves (overlaps up to
    # max_overlap) are bonded too; with 0 most of them would be missed
    lgen_min: float | None = None
    lgen_max: float | None = None
    file: str | None = None
    contact_between_bonded: bool = True

    def check(self, t):
        if self.file is None:
            if self.lgen_max is None:
                t.fail("lgen_max", None, "a value in metres (or give file = 'bonds.csv')")
            if self.lgen_min is not None and self.lgen_min > self.lgen_max:
                t.fail("lgen_min", self.lgen_min, f"at most lgen_max = {self.lgen_max}")
        else:
            t.existing_file("file")


@dataclass
class Loading:
    punch_velocity: float
    time_step: float | None = None  # None: the proposed stable step
    end_strain: float | None = None
    end_time: float | None = None
    gravity: list = field(default_factory=lambda: [0.0, 0.0, 0.0])
    lateral_wall: bool = False  # a rigid cylinder around the specimen (confined test)
    skin: float | None = None  # Verlet skin; None: 0.2 x mean radius
    control: str = "velocity"  # "velocity": punch_velocity; "stress": servo to target_stress (creep)
    target_stress: float | None = None  # Pa, compression positive (control = "stress")
    ramp_time: float = 0.0  # s to ramp the target stress from zero (control = "stress")
    hold_strain: float | None = None  # velocity control: stop the punch here and hold (relaxation)
    time_step_control: str = "fixed"  # "adaptive": dt from the stiffness present (micro/timestep.py)
    stop_after_peak: float | None = None  # stop once past the peak when the stress falls below this x peak
    density_scaling: float = 1.0  # particle masses and inertias x this (quasi-static runs only; see README)
    temperature: float | None = None  # K, constant for the run; None: the bond's reference_temperature

    def check(self, t):
        t.positive("punch_velocity")
        t.choice("control", ["velocity", "stress"])
        if self.control == "stress":
            if self.target_stress is None:
                t.fail("target_stress", None, "a positive stress in Pa for control = 'stress'")
            t.positive("target_stress")
            if self.end_time is None:
                t.fail("end_time", None, "the duration of the creep test for control = 'stress'")
            if self.hold_strain is not None:
                t.fail("hold_strain", self.hold_strain, "no hold_strain with control = 'stress'")
        elif self.target_stress is not None:
            t.fail("target_stress", self.target_stress, "only with control = 'stress'")
        if not self.ramp_time >= 0:
            t.fail("ramp_time", self.ramp_time, "a number of seconds >= 0")
        if self.hold_strain is not None:
            t.between("hold_strain", 0.0, 1.0, open_lo=True, open_hi=True)
            if self.end_time is None:
                t.fail("end_time", None, "the end of the hold for hold_strain (relaxation)")
        t.choice("time_step_control", list(TIME_STEP_CONTROLS))
        if self.time_step is not None:
            t.positive("time_step")
            if self.time_step_control == "adaptive":
                t.fail(
                    "time_step",
                    self.time_step,
                    "no time_step with time_step_control = 'adaptive' (the step follows the stiffness present)",
                )
        if not (self.density_scaling >= 1.0 and math.isfinite(self.density_scaling)):
            t.fail("density_scaling", self.density_scaling, "a finite factor >= 1 (1: the real density)")
        if self.stop_after_peak is not None:
            t.between("stop_after_peak", 0.0, 1.0, open_lo=True, open_hi=True)
        if self.end_strain is None and self.end_time is None:
            t.fail("end_strain", None, "end_strain and/or end_time")
        if self.end_strain is not None:
            t.between("end_strain", 0.0, 1.0, open_lo=True, open_hi=True)
        if self.end_time is not None:
            t.positive("end_time")
        if len(self.gravity) != 3:
            t.fail("gravity", self.gravity, "a list of 3 numbers (m/s^2)")
        if self.skin is not None:
            t.positive("skin")
        if self.temperature is not None:
            if not (self.temperature > 0 and math.isfinite(self.temperature)):
                t.fail("temperature", self.temperature, "an absolute temperature > 0 in K (263.15 K is -10 C)")
            if self.temperature > MELTING_POINT:
                t.fail(
                    "temperature",
                    self.temperature,
                    f"a temperature of ice, <= {MELTING_POINT} K (0 C): above it the bonds have melted",
                )
        H = t.case.packing.specimen_height
        if (
            self.control == "velocity"
            and self.hold_strain is None
            and self.end_strain is None
            and self.end_time is not None
            and H > 0
            and self.punch_velocity * self.end_time >= H
        ):
            t.fail(
                "end_time",
                self.end_time,
                f"an end_time below {H / self.punch_velocity:.4g} s, or an end_strain: "
                f"at punch_velocity = {self.punch_velocity:g} m/s the punch would travel "
                f"{self.punch_velocity * self.end_time:.4g} m, through the {H:g} m specimen",
            )
        if self.hold_strain is not None and self.end_strain is not None and self.end_strain < self.hold_strain:
            t.fail(
                "end_strain",
                self.end_strain,
                f"an end strain >= hold_strain = {self.hold_strain} (the punch "
                "stops at hold_strain, so a smaller end strain is never reached), or no end_strain",
            )


@dataclass
class Output:
    curve_points: int = 1000  # samples of the stress-strain curve over the run
    vtk_frames: int = 20  # ParaView frames over the run (0: none)
    progress: bool = True
    checkpoints: int = 10  # checkpoints over the run (0: none); also one on Ctrl-C

    def check(self, t):
        t.positive("curve_points")
        if self.checkpoints < 0:
            t.fail("checkpoints", self.checkpoints, "a non-negative integer")
        if self.vtk_frames < 0:
            t.fail("vtk_frames", self.vtk_frames, "a non-negative integer")


@dataclass
class Case:
    particle_material: ParticleMaterial
    wall_material: WallMaterial
    bond_material: typing.Any  # the table of its bond law (micro/laws: [bond_material] law selects it)
    packing: Packing
    bonding: Bonding
    loading: Loading
    output: Output = field(default_factory=Output)
    name: str = "case"
    base_dir: str = "."  # relative files are relative to this (the case file's folder)

    def resolve(self, path: str) -> Path:
        p = Path(path)
        return p if p.is_absolute() else Path(self.base_dir) / p

    def validate(self, source: str = "case") -> "Case":
        bm = self.bond_material
        _Table(source, "bond_material", bm, self).choice("law", sorted(laws.BOND_LAWS))
        for f in fields(self):
            value = getattr(self, f.name)
            if hasattr(value, "check"):
                value.check(_Table(source, f.name, value, self))
        if hasattr(bm, "check_with_case"):
            bm.check_with_case(_Table(source, "bond_material", bm, self))
        return self

    @property
    def temperature(self) -> float:
        """The run's temperature (K): [loading] temperature, else the bond's reference temperature (None
        for a bond law that has none)."""
        t = self.loading.temperature
        return getattr(self.bond_material, "reference_temperature", None) if t is None else t

    def to_dict(self) -> dict:
        d = asdict(self)
        d.pop("base_dir")
        return d

    def digest(self) -> str:
        """sha256 of the case's content (provenance; checkpoints and finished batch runs are matched by it).

        Keys added by a later version are left out while they hold their default: they change nothing
        (temperature at the reference is bit for bit the run without it), so a case, its checkpoints and
        its finished runs keep the digest they had."""
        import json

        d = self.to_dict()
        for table, keys in DIGEST_NEUTRAL_KEYS.items():
            defaults = {
                f.name: f.default if f.default_factory is MISSING else f.default_factory()
                for f in fields(getattr(self, table))
            }
            for key in keys:
                if key in d[table] and d[table][key] == defaults[key]:
                    del d[table][key]
        return hashlib.sha256(json.dumps(d, sort_keys=True, default=str).encode()).hexdigest()


TABLES = {
    "particle_material": ParticleMaterial,
    "wall_material": WallMaterial,
    "bond_material": None,  # its bond law's table: bond_table(data)
    "packing": Packing,
    "bonding": Bonding,
    "loading": Loading,
    "output": Output,
}
# the keys added after case digests were first recorded (see Case.digest)
DIGEST_NEUTRAL_KEYS = {
    "bond_material": (
        "reference_temperature",
        "activation_energy",
        "activation_switch_temperature",
        "strength_temperature_coefficient",
        "tangential_yield",
        "stress_sign",
        "creep_integration",
    ),
    "loading": ("temperature",),
}
REQUIRED_TABLES = ("particle_material", "wall_material", "bond_material", "packing", "bonding", "loading")


# --- validation helpers --------------------------------------------------------------------------


class _Table:
    def __init__(self, source, name, obj, case):
        self.source, self.name, self.obj, self.case = source, name, obj, case

    def fail(self, key, value, expected):
        raise CaseError(f"{self.source}: [{self.name}] {key} = {value!r}: expected {expected}")

    def _num(self, key):
        return getattr(self.obj, key)

    def positive(self, key):
        v = self._num(key)
        if v is not None and not (v > 0):
            self.fail(key, v, "a positive number")

    def non_negative(self, key):
        v = self._num(key)
        if v is not None and not (v >= 0 and v != math.inf):
            self.fail(key, v, "a finite number >= 0")

    def between(self, key, lo, hi, open_lo=False, open_hi=False):
        v = self._num(key)
        if v is None:
            return
        ok = (v > lo if open_lo else v >= lo) and (v < hi if open_hi else v <= hi)
        if not ok:
            self.fail(key, v, f"a number in {'(' if open_lo else '['}{lo:g}, {hi:g}{')' if open_hi else ']'}")

    def choice(self, key, options):
        v = self._num(key)
        if v not in options:
            self.fail(key, v, f"one of {options}")

    def existing_file(self, key):
        v = self._num(key)
        if not self.case.resolve(v).is_file():
            self.fail(key, v, f"an existing file (looked for {self.case.resolve(v)})")


def _type_ok(value, hint) -> tuple[bool, object]:
    """Check a TOML value against a dataclass annotation; ints are accepted for floats."""
    origin = typing.get_origin(hint)
    if origin in (typing.Union, getattr(__import__("types"), "UnionType", None)):
        args = typing.get_args(hint)
        if value is None and type(None) in args:
            return True, value
        for a in args:
            if a is type(None):
                continue
            ok, v = _type_ok(value, a)
            if ok:
                return True, v
        return False, value
    if hint is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            return False, value
        return True, float(value)
    if hint is int:
        return (isinstance(value, int) and not isinstance(value, bool)), value
    if hint is bool:
        return isinstance(value, bool), value
    if hint is str:
        return isinstance(value, str), value
    if hint is list or origin is list:
        return isinstance(value, list), value
    return True, value


def _describe(hint) -> str:
    names = {float: "a number", int: "an integer", bool: "true or false", str: "a string", list: "a list"}
    args = [a for a in typing.get_args(hint) if a is not type(None)] or [hint]
    return " or ".join(names.get(a, str(a)) for a in args)


def table_from_dict(cls, data: dict, source: str, table: str):
    hints = typing.get_type_hints(cls)
    known = {f.name: f for f in fields(cls)}
    kwargs = {}
    for key, value in data.items():
        if key not in known:
            close = difflib.get_close_matches(key, list(known), n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else f"; known keys: {', '.join(known)}"
            raise CaseError(f"{source}: [{table}] unknown key {key!r}{hint}")
        ok, v = _type_ok(value, hints[key])
        if not ok:
            raise CaseError(f"{source}: [{table}] {key} = {value!r}: expected {_describe(hints[key])}")
        kwargs[key] = v
    for name, f in known.items():
        if name not in kwargs and f.default is MISSING and f.default_factory is MISSING:
            raise CaseError(f"{source}: [{table}] {name} is missing: expected {_describe(hints[name])}")
    return cls(**kwargs)


def bond_table(data: dict, source: str = "case") -> type:
    """The dataclass of a [bond_material] table: its bond law's (key `law`, default "creep")."""
    name = data.get("law", "creep")
    if not isinstance(name, str):
        raise CaseError(f"{source}: [bond_material] law = {name!r}: expected a string, one of {sorted(laws.BOND_LAWS)}")
    try:
        return laws.bond_law(name).table
    except ValueError:
        raise CaseError(f"{source}: [bond_material] law = {name!r}: expected one of {sorted(laws.BOND_LAWS)}") from None


def case_from_dict(data: dict, source: str = "case", base_dir: str = ".") -> Case:
    if not isinstance(data, dict):
        raise CaseError(f"{source}: expected a table of tables")
    top_keys = {"name"}
    for key in data:
        if key not in TABLES and key not in top_keys:
            close = difflib.get_close_matches(key, list(TABLES), n=1)
            hint = f" (did you mean [{close[0]}]?)" if close else f"; known tables: {', '.join(TABLES)}"
            raise CaseError(f"{source}: unknown table [{key}]{hint}")
    for t in REQUIRED_TABLES:
        if t not in data:
            raise CaseError(f"{source}: table [{t}] is missing")
        if not isinstance(data[t], dict):
            raise CaseError(f"{source}: [{t}] must be a table, got {data[t]!r}")
    kw = {
        t: table_from_dict(cls or bond_table(data[t], source), data.get(t, {}), source, t) for t, cls in TABLES.items()
    }
    name = data.get("name", Path(source).stem if source != "case" else "case")
    if not isinstance(name, str):
        raise CaseError(f"{source}: name = {name!r}: expected a string")
    return Case(**kw, name=name, base_dir=str(base_dir)).validate(source)


def plausibility_warnings(case: Case) -> list[str]:
    """Lengths that look like millimetres given in metres (a specimen of metres, grains of centimetres)."""
    pk, out = case.packing, []
    for key, value, limit in (
        ("specimen_diameter", pk.specimen_diameter, 0.5),
        ("specimen_height", pk.specimen_height, 0.5),
        ("particle_diameter", pk.particle_diameter, 0.05),
    ):
        if value is not None and value > limit:
            out.append(
                f"[packing] {key} = {value:g} m is larger than {limit:g} m: lengths are in metres "
                f"({value:g} mm would be {value * 1e-3:g})"
            )
    return out


def with_overrides(case: Case, overrides: dict, source: str = "overrides") -> Case:
    """A copy of ``case`` with dotted keys set ({"bond_material.fracture_strain": 0.02, ...}), checked
    as a case file is: an unknown table or key, a wrong type or value is one CaseError line naming it."""
    d = case.to_dict()
    for dotted, value in overrides.items():
        table, _, key = str(dotted).partition(".")
        if table not in TABLES or not key or "." in key:
            close = difflib.get_close_matches(table, list(TABLES), n=1)
            hint = f" (did you mean {close[0]}.{key}?)" if close and key else ""
            raise CaseError(
                f"{source}: {dotted!r}{hint}: expected a case key 'table.key' with table one of {', '.join(TABLES)}"
            )
        d[table][key] = value
    return case_from_dict(d, source=source, base_dir=case.base_dir)


def read_toml(path, what: str = "case") -> dict:
    """A TOML file as a dict, or one CaseError line (missing file, not UTF-8 text, syntax error with its
    position)."""
    from icebond.common.schema import read_toml as read

    path = Path(path)
    if not path.is_file():
        raise CaseError(f"{path}: no such {what} file")
    return read(path, what, CaseError)


def load_case(path) -> Case:
    """Read and validate a case TOML file; relative file paths in it are relative to its folder."""
    path = Path(path)
    return case_from_dict(read_toml(path), source=str(path), base_dir=str(path.parent.resolve()))


def case_to_toml(case: Case) -> str:
    """TOML text of a case (None values are left out: they mean 'default')."""
    import tomli_w

    def clean(d):
        return {k: (clean(v) if isinstance(v, dict) else v) for k, v in d.items() if v is not None}

    return tomli_w.dumps(clean(case.to_dict()))
