"""The ``icebond`` command: dispatches ``icebond micro|macro|coupling ...`` to each level's own CLI.

It lives in ``coupling`` because coupling is the top layer (it drives micro and writes cards for
macro); each level's parser is imported only when its sub-command is used, so ``icebond micro``
never pays for importing scikit-fem and vice versa.
"""

from __future__ import annotations

import importlib
import sys

LEVELS = {
    "micro": ("icebond.micro.cli", "bonded-particle DEM: cases, runs, batches"),
    "macro": ("icebond.macro.cli", "scikit-fem models driven by a material card"),
    "coupling": ("icebond.coupling.commands", "virtual experiments and fits -> material card"),
    "pipeline": ("icebond.coupling.pipeline", "the whole chain: micro -> experiments -> fit -> shaft -> report"),
    "compile": ("icebond.coupling.precompile", "compile every numba kernel into the cache (before a big mpiexec job)"),
}


def _usage() -> str:
    lines = ["usage: icebond {micro,macro,coupling,pipeline,compile} ...", "", "levels:"]
    lines += [f"  {name:<9} {help_}" for name, (_, help_) in LEVELS.items()]
    lines += [
        "",
        "examples:",
        "  icebond pipeline --out runs/pipeline                  # the whole chain, built-in default",
        "  icebond micro case --material glass > glass.toml && icebond micro run glass.toml --out runs/glass",
        "  mpiexec -n 2 icebond coupling experiments --quick --out runs/exp",
        "  icebond macro shaft --card card.toml --inner-radius 3 --outer-radius 5 --pressure 2e6 "
        "--duration 3600 --out runs/shaft",
        "",
        "Run 'icebond LEVEL --help' for the commands of a level. Output folders are written DIR; every "
        "command exits 0 when done, 2 on a bad input (one line naming it), 130 when interrupted (the same "
        "command goes on).",
    ]
    return "\n".join(lines)


INTERRUPT_GRACE_S = 20.0  # how long an interrupted rank waits for the others before aborting the job


def main(argv: list[str] | None = None) -> int:
    """Run a command; under mpiexec an exception on any rank aborts the whole job (never a hang)."""
    try:
        rc = _dispatch(argv)
    except (SystemExit, KeyboardInterrupt):
        raise
    except BrokenPipeError:
        return _reader_gone()
    except BaseException as exc:
        _abort(exc)
        return 1
    if rc == 130:
        _leave_together_or_abort(rc)
    return rc


# the shell's status for a process ended by SIGPIPE (128 + 13): what `icebond ... | head` leaves behind
EXIT_READER_GONE = 141


def _reader_gone() -> int:
    """stdout's reader went away (``icebond micro case ... | head``): stop quietly, as a command killed by
    SIGPIPE would, instead of a traceback; stdout goes to /dev/null so the exit's flush cannot fail again."""
    import os

    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, sys.stdout.fileno())
    return EXIT_READER_GONE


def _leave_together_or_abort(rc: int) -> None:
    """An interrupted rank (Ctrl-C, SIGTERM: exit 130) under mpiexec: the others stop on the same signal
    and meet here, unless one is blocked in a call that waits for this rank (a task farm's shared
    counter, a gather) - then, after INTERRUPT_GRACE_S, the job is aborted with the same code. Every
    finished case and every checkpoint written so far stays; a restart goes on from them."""
    from icebond.micro.mpi import world

    job = world()
    if not job.leave_together(INTERRUPT_GRACE_S):
        job.abort(
            rc,
            f"icebond: rank {job.rank} interrupted, the other ranks did not stop within "
            f"{INTERRUPT_GRACE_S:g} s: aborting all ranks",
        )


def _abort(exc: BaseException) -> None:
    """Under mpiexec: report this rank's failure in one line and abort every rank (alone: re-raise)."""
    from icebond.micro.mpi import world

    job = world()
    if not job.parallel:
        raise exc
    import traceback

    # the one line first: mpiexec may drop what a rank wrote last once the abort kills it
    print(
        f"icebond: rank {job.rank} of {job.size} failed: {type(exc).__name__}: {exc}; aborting all ranks",
        file=sys.stderr,
        flush=True,
    )
    traceback.print_exception(exc)
    job.abort(1, f"icebond: rank {job.rank}: aborting all ranks")


def _dispatch(argv: list[str] | None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or argv[0] in ("-h", "--help"):
        print(_usage())
        return 0 if argv else 2
    if argv[0] == "--version":
        from importlib.metadata import version

        print(version("icebond"))
        return 0
    level = argv[0]
    if level not in LEVELS:
        print(f"icebond: unknown level {level!r}; expected one of {', '.join(LEVELS)}", file=sys.stderr)
        return 2
    module = importlib.import_module(LEVELS[level][0])
    return int(module.main(argv[1:]) or 0)


if __name__ == "__main__":
    sys.exit(main())
