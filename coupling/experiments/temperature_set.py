"""The layout of a virtual-experiment set at several temperatures, shared by the runner
(:mod:`coupling.experiments`), the temperature fit (:mod:`coupling.fit.temperature`) and the synthetic
writer (:mod:`coupling.synthetic`), so that none of them retypes it::

    DIR/temperatures.json             the temperatures, their folders, the case's reference temperature
    DIR/T248.15K/experiments.json     an ordinary experiments folder (plus "temperature_K")
    DIR/T248.15K/runs/...             its runs

Each ``DIR/T<K>K`` is fitted on its own by ``icebond coupling fit DIR/T248.15K`` as before; the
temperature fit reads ``temperatures.json`` and every folder it lists.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

from icebond.common.atomic import write_json

from ..data import FitError, is_number

INDEX = "temperatures.json"
# two temperatures are a valid set to run (and each one to fit alone); the temperature fit holds the
# middle one out and needs two others to build the card that predicts it
MIN_EXPERIMENT_TEMPERATURES = 2
MIN_FIT_TEMPERATURES = 3


def folder_name(temperature: float) -> str:
    """248.15 -> 'T248.15K' (ten significant digits: distinct temperatures keep distinct folders)."""
    return f"T{temperature:.10g}K"


def check_temperatures(values, where: str, least: int) -> list[float]:
    """The temperatures sorted, after checking: a list of finite numbers > 0 K, distinct, at least
    ``least`` of them; a ValueError (FitError) line naming ``where``, the value and the expectation."""
    if not isinstance(values, (list, tuple)) or any(not is_number(v) for v in values):
        raise FitError(f"{where} = {values!r}: expected a list of absolute temperatures in K")
    for v in values:
        if not v > 0:
            raise FitError(
                f"{where} = {list(values)!r}: {v!r} K: expected absolute temperatures > 0 K (263.15 K is -10 C)"
            )
    names = [folder_name(float(v)) for v in values]
    dup = sorted({v for v, n in zip(values, names) if names.count(n) > 1})
    if dup:
        raise FitError(f"{where} = {list(values)!r}: {dup[0]!r} K given twice: expected distinct temperatures")
    if len(values) < least:
        need = (
            "the temperature fit holds the middle one out and fits the card on the others"
            if least >= MIN_FIT_TEMPERATURES
            else "a temperature set needs at least two"
        )
        raise FitError(
            f"{where} = {list(values)!r}: {len(values)} temperature(s): expected at least {least} "
            f"distinct temperatures ({need})"
        )
    return sorted(float(v) for v in values)


@dataclass(frozen=True)
class TemperatureSet:
    """What temperatures.json says, checked: the sorted temperatures and their folders."""

    folder: Path
    temperatures: list[float]
    folders: list[Path]
    reference: float  # K: the case's bond reference temperature
    bond: dict = field(default_factory=dict)  # the bond's own Arrhenius law (for comparisons)
    creep_factors: list = field(default_factory=list)  # the bond's A(T)/A(T_ref) per temperature, or None
    time_scale: float | None = None  # real s per micro s the experiments were run for (None: not recorded)

    def nearest(self, temperature: float, among=None) -> int:
        """Index of the temperature nearest ``temperature`` (of ``among`` indices; ties: the colder)."""
        among = range(len(self.temperatures)) if among is None else among
        return min(among, key=lambda i: (abs(self.temperatures[i] - temperature), self.temperatures[i]))


def is_temperature_set(folder) -> bool:
    return (Path(folder) / INDEX).is_file()


def write_index(
    folder,
    temperatures,
    reference: float,
    *,
    case: str,
    bond: dict | None = None,
    creep_factors=None,
    extra: dict | None = None,
) -> Path:
    """Write DIR/temperatures.json (atomically) for the sorted ``temperatures``."""
    temps = check_temperatures(list(temperatures), "temperatures", MIN_EXPERIMENT_TEMPERATURES)
    factors = list(creep_factors) if creep_factors is not None else [None] * len(temps)
    entries = []
    for T, f in zip(temps, factors):
        e = {"temperature_K": T, "folder": folder_name(T)}
        if f is not None:
            e["creep_temperature_factor"] = float(f)
        entries.append(e)
    data = {
        "case": case,
        "reference_temperature_K": float(reference),
        "bond": dict(bond or {}),
        "temperatures": entries,
    }
    data.update(extra or {})
    return write_json(Path(folder) / INDEX, data)


def load_temperature_set(folder, least: int = MIN_FIT_TEMPERATURES) -> TemperatureSet:
    """Read and check DIR/temperatures.json (FitError with one line on the first problem)."""
    folder = Path(folder)
    index = folder / INDEX
    if not index.is_file():
        raise FitError(
            f"{index}: file not found (expected the index written by 'icebond coupling experiments --temperatures')"
        )
    try:
        data = json.loads(index.read_text(encoding="utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise FitError(f"{index}: not valid JSON: {exc}") from None
    entries = data.get("temperatures") if isinstance(data, dict) else None
    if not isinstance(entries, list) or any(not isinstance(e, dict) for e in entries):
        raise FitError(f"{index}: temperatures = {entries!r}: expected a list of objects with temperature_K and folder")
    ref = data.get("reference_temperature_K")
    if not is_number(ref) or not ref > 0:
        raise FitError(f"{index}: reference_temperature_K = {ref!r}: expected an absolute temperature > 0 K")
    for i, e in enumerate(entries):
        for key in ("temperature_K", "folder"):
            if key not in e:
                raise FitError(f"{index}: temperatures[{i}]: key '{key}' is missing")
    temps = check_temperatures([e["temperature_K"] for e in entries], f"{index}: temperature_K", least)
    by_t = {float(e["temperature_K"]): e for e in entries}
    folders = []
    for T in temps:
        sub = by_t[T]["folder"]
        if not isinstance(sub, str) or not (folder / sub / "experiments.json").is_file():
            raise FitError(
                f"{index}: temperature_K = {T:g}: folder = {sub!r}: expected a folder beside "
                "temperatures.json holding experiments.json"
            )
        folders.append(folder / sub)
    factors = [by_t[T].get("creep_temperature_factor") for T in temps]
    bond = data.get("bond") if isinstance(data.get("bond"), dict) else {}
    scale = data.get("time_scale")
    if scale is not None and not (is_number(scale) and scale > 0):
        raise FitError(f"{index}: time_scale = {scale!r}: expected real seconds per micro second, a number > 0")
    return TemperatureSet(folder, temps, folders, float(ref), bond, factors, None if scale is None else float(scale))


__all__ = [
    "INDEX",
    "MIN_EXPERIMENT_TEMPERATURES",
    "MIN_FIT_TEMPERATURES",
    "TemperatureSet",
    "check_temperatures",
    "folder_name",
    "is_temperature_set",
    "load_temperature_set",
    "write_index",
]
