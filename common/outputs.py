"""No command overwrites its inputs, or a file it did not write.

A command that writes files at a path the user names (``icebond coupling fit --out card.toml``) calls
:func:`refuse_overwrite` before it computes anything. An output path that is one of the command's
inputs, or an existing file the command does not recognise as its own, stops it with one line
(:class:`OverwriteError`, exit 2): ``fit --out EXP/experiments.toml`` once replaced the index of hours of
runs, ``EXP/experiments.json``, with the card's JSON twin.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Callable, Iterable

from .schema import InputError


class OverwriteError(InputError):
    """An output would replace an input or a file the command did not write (message: one line)."""


def _key(path: Path) -> str:
    return os.path.normcase(os.path.realpath(path))


def files_under(folder: Path) -> list[Path]:
    """Every file below ``folder`` (the inputs of a command that reads a folder)."""
    folder = Path(folder)
    return [p for p in folder.rglob("*") if p.is_file()] if folder.is_dir() else []


def refuse_overwrite(
    option: str, outputs: Iterable[Path], inputs: Iterable[Path], ours: Callable[[Path], bool], what: str
) -> None:
    """Raise OverwriteError when an output is an input, or exists and ``ours(path)`` is false.

    option: the option that named the outputs ("--out card.toml"); what: what the command writes, for the
    message ("a card written by 'icebond coupling fit'")."""
    taken = {_key(p): Path(p) for p in inputs}
    for out in map(Path, outputs):
        hit = taken.get(_key(out))
        if hit is not None:
            raise OverwriteError(
                f"{option}: the output {out} is an input of this command ({hit}); it would "
                "be overwritten: choose another output path"
            )
        if out.is_dir():
            raise OverwriteError(f"{option}: the output {out} is an existing folder: expected a file path")
        if out.exists() and not ours(out):
            raise OverwriteError(
                f"{option}: {out} exists and is not {what}; it would be overwritten: choose "
                "another output path, or move that file away first"
            )
