"""Typed TOML: read a file and check a table against a declared schema, with one error type.

A schema is a tree of checkers. A checker takes a value and returns it (converted: ints to floats
where a number is asked for, lists to tuples) or raises :class:`Expected` with what was expected;
:func:`check_table` walks a table and turns the first problem into one :class:`InputError` line that
names the source, the dotted key, the value and the expectation::

    card.toml: validity.time_s = "12 s": expected a range [low, high] of two finite numbers >= 0

Every problem is one line: the command-line entries print it after "icebond ...: error:" and exit 2.
"""

from __future__ import annotations

import difflib
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import tomllib


class InputError(ValueError):
    """A bad input file or value; the message is one line naming the key, the value and the expectation."""


class Expected(Exception):
    """Raised by a checker: ``args[0]`` is what was expected ("a finite number > 0")."""


Checker = Callable[[Any], Any]


def show(value) -> str:
    """A value as a TOML file writes it: true/false, quoted strings, numbers, lists (shortened)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, (list, tuple)):
        inner = ", ".join(show(v) for v in value[:6])
        return f"[{inner}{', ...' if len(value) > 6 else ''}]"
    if isinstance(value, dict):
        return (
            "{"
            + ", ".join(f"{k} = {show(v)}" for k, v in list(value.items())[:4])
            + (", ..." if len(value) > 4 else "")
            + "}"
        )
    return repr(value)


def is_number(value) -> bool:
    """An int or float, not a bool (TOML's true is not 1)."""
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def is_finite_number(value) -> bool:
    """A finite int or float, not a bool."""
    return is_number(value) and math.isfinite(value)


# --- checkers ---------------------------------------------------------------------------------------------


def number(
    *,
    minimum: float | None = None,
    open_min: bool = False,
    maximum: float | None = None,
    open_max: bool = False,
    finite: bool = True,
    unit: str = "",
) -> Checker:
    """A number (int or float, returned as float) within the given bounds."""
    parts = []
    if minimum is not None:
        parts.append(f"{'>' if open_min else '>='} {minimum:g}")
    if maximum is not None:
        parts.append(f"{'<' if open_max else '<='} {maximum:g}")
    expect = (
        ("a finite number" if finite else "a number")
        + (" " + " and ".join(parts) if parts else "")
        + (f" in {unit}" if unit else "")
    )

    def check(v):
        if not is_number(v):
            raise Expected(expect)
        x = float(v)
        if (finite and not math.isfinite(x)) or math.isnan(x):
            raise Expected(expect)
        if minimum is not None and (x < minimum or (open_min and x == minimum)):
            raise Expected(expect)
        if maximum is not None and (x > maximum or (open_max and x == maximum)):
            raise Expected(expect)
        return x

    return check


def integer(*, minimum: int | None = None) -> Checker:
    expect = "an integer" + (f" >= {minimum}" if minimum is not None else "")

    def check(v):
        if isinstance(v, bool) or not isinstance(v, int) or (minimum is not None and v < minimum):
            raise Expected(expect)
        return int(v)

    return check


def boolean() -> Checker:
    def check(v):
        if not isinstance(v, bool):
            raise Expected("true or false")
        return v

    return check


def string(choices=None) -> Checker:
    expect = f"one of {', '.join(map(show, choices))}" if choices else "a string"

    def check(v):
        if not isinstance(v, str) or (choices and v not in choices):
            raise Expected(expect)
        return v

    return check


def list_of(item: Checker, *, what: str, nonempty: bool = True, length: int | None = None) -> Checker:
    """A list whose every entry passes ``item`` (returned as a list); ``what`` names the entries."""
    size = f"{length} " if length is not None else ("a non-empty list of " if nonempty else "a list of ")
    expect = f"a list of {size}{what}" if length is not None else f"{size}{what}"

    def check(v):
        if not isinstance(v, (list, tuple)) or (nonempty and not v) or (length is not None and len(v) != length):
            raise Expected(expect)
        try:
            return [item(x) for x in v]
        except Expected:
            raise Expected(expect) from None

    return check


def value_range(*, minimum: float | None = 0.0, unit: str = "") -> Checker:
    """A closed range [low, high] of two finite numbers with low <= high (returned as a list)."""
    bound = f" >= {minimum:g}" if minimum is not None else ""
    expect = f"a range [low, high] of two finite numbers{bound}{' in ' + unit if unit else ''} with low <= high"

    def check(v):
        if not isinstance(v, (list, tuple)) or len(v) != 2 or not all(is_number(x) for x in v):
            raise Expected(expect)
        lo, hi = float(v[0]), float(v[1])
        if not (math.isfinite(lo) and math.isfinite(hi)) or (minimum is not None and lo < minimum):
            raise Expected(expect)
        if lo > hi:
            raise Expected(f"{expect} (the range is reversed)")
        return [lo, hi]

    return check


def toml_value() -> Checker:
    """Anything a TOML or JSON file can hold (free-form information): strings, numbers, booleans, dates,
    null (JSON writes a NaN as null), lists and tables of them."""
    import datetime

    def ok(v) -> bool:
        if v is None or isinstance(v, (str, bool, int, float, datetime.date, datetime.time)):
            return True
        if isinstance(v, (list, tuple)):
            return all(ok(x) for x in v)
        if isinstance(v, dict):
            return all(isinstance(k, str) and ok(x) for k, x in v.items())
        return False

    def check(v):
        if not ok(v):
            raise Expected("a value a TOML file can hold (string, number, boolean, list or table)")
        return v

    return check


@dataclass(frozen=True)
class Table:
    """A table's schema: ``keys`` its known keys (checker, or a nested :class:`Table`); ``required`` the
    keys it must have; ``rest``: the checker of any other key (None: other keys are refused)."""

    keys: dict[str, Any] = field(default_factory=dict)
    required: tuple[str, ...] = ()
    rest: Checker | None = None

    def __call__(self, value):  # a Table is a checker too (nested tables are checked by check_table)
        if not isinstance(value, dict):
            raise Expected("a table")
        return value


def check_table(data, schema: Table, where: str, source: str, error=InputError) -> dict:
    """``data`` checked against ``schema``; returns the converted table. ``where``: the dotted path of
    the table ("validity"); ``error``: the exception class raised (a subclass of InputError)."""
    if not isinstance(data, dict):
        raise error(f"{source}: {where} = {show(data)}: expected a table [{where}]")
    out = {}
    for key, value in data.items():
        dotted = f"{where}.{key}"
        spec = schema.keys.get(key, schema.rest)
        if spec is None:
            known = list(schema.keys)
            near = difflib.get_close_matches(key, known, n=1)
            hint = f" (did you mean {near[0]!r}?)" if near else ""
            raise error(f"{source}: unknown key {dotted} = {show(value)}{hint}; expected one of {', '.join(known)}")
        if isinstance(spec, Table):
            out[key] = check_table(value, spec, dotted, source, error)
            continue
        try:
            out[key] = spec(value)
        except Expected as exc:
            raise error(f"{source}: {dotted} = {show(value)}: expected {exc.args[0]}") from None
    for key in schema.required:
        if key not in data:
            raise error(f"{source}: key {where}.{key} is missing")
    return out


def read_toml(path, what: str, error=InputError) -> dict:
    """The table of a TOML file, or one ``error`` line naming the file when it cannot be read, is not
    UTF-8 text (a binary file, UTF-16) or is not valid TOML. ``what`` names the file's role ("case")."""
    path = Path(path)
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise error(f"{path}: cannot read the {what} ({exc.strerror or exc})") from None
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError:
        kind = "UTF-16 text" if raw[:2] in (b"\xff\xfe", b"\xfe\xff") else "binary data"
        raise error(
            f"{path}: the {what} is not UTF-8 text (it looks like {kind}): expected a TOML file saved as UTF-8"
        ) from None
    if "\x00" in text:
        raise error(f"{path}: the {what} holds NUL bytes (binary data): expected a TOML text file") from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise error(f"{path}: the {what} is not valid TOML: {exc}") from None


def read_json(path, what: str, error=InputError, strict: bool = False):
    """The content of a JSON file, or one ``error`` line naming the file (unreadable, not UTF-8, not
    JSON). ``strict``: bare NaN and Infinity (not JSON, though Python writes them) are refused too."""
    path = Path(path)
    try:
        text = path.read_bytes().decode("utf-8")
    except OSError as exc:
        raise error(f"{path}: cannot read the {what} ({exc.strerror or exc})") from None
    except UnicodeDecodeError:
        raise error(f"{path}: the {what} is not UTF-8 text: expected a JSON file") from None

    def constant(name):
        raise ValueError(f"bare {name} is not JSON")

    try:
        return json.loads(text, parse_constant=constant if strict else None)
    except ValueError as exc:
        raise error(f"{path}: the {what} is not valid JSON: {exc}") from None
