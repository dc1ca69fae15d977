"""Say what a command will do, and about how long it takes, before it starts; refuse beyond sane limits.

Every command that can run long builds a :class:`Plan` (its runs, steps, elements, frames and an
estimated wall time) before it starts. :func:`announce` prints it; with ``--check`` the command stops
there (exit 0: everything is valid); a plan above one of its limits stops with one line naming the
quantity, the estimate and the limit, unless ``--yes`` is given.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from .schema import InputError


class LimitError(InputError):
    """A run above a documented limit without --yes (message: one line)."""


@dataclass
class Plan:
    command: str  # "icebond micro run"
    lines: list[str] = field(default_factory=list)  # what it will do, one line each
    seconds: float | None = None  # estimated wall time on this machine's throughput
    exceeded: list[str] = field(default_factory=list)  # "3.2e9 steps (limit 2e8)", ...

    def add(self, line: str) -> "Plan":
        self.lines.append(line)
        return self

    def limit(self, what: str, value: float, limit: float, unit: str = "") -> "Plan":
        """Record `what` = value against its limit (exceeded if above)."""
        if value > limit:
            self.exceeded.append(f"{what} {value:.3g}{unit} (limit {limit:.3g}{unit})")
        return self


def duration_text(seconds: float | None) -> str:
    if seconds is None:
        return "unknown"
    if seconds < 90:
        return f"{seconds:.0f} s"
    if seconds < 5400:
        return f"{seconds / 60:.0f} min"
    if seconds < 3 * 86400:
        return f"{seconds / 3600:.1f} h"
    return f"{seconds / 86400:.1f} days"


ANNOUNCE_ABOVE_S = 30.0  # a plan is printed when the run is estimated to take at least this long (or --check)


def announce(plan: Plan, *, yes: bool = False, check: bool = False, log=print) -> bool:
    """Print the plan (every line prefixed by the command) when it runs long or with `check`; above a limit
    raise LimitError (one line naming it) unless `yes`. Returns True when the command is to stop here."""
    if plan.exceeded and not yes and not check:
        raise LimitError(
            f"{'; '.join(plan.exceeded)}: above the limit; give --yes to run it anyway, or --check to see the plan only"
        )
    if check or (plan.seconds or 0.0) >= ANNOUNCE_ABOVE_S:
        for line in plan.lines:
            log(f"{plan.command}: plan: {line}")
        log(f"{plan.command}: plan: about {duration_text(plan.seconds)} on this machine")
    if plan.exceeded and not yes:
        raise LimitError(
            f"{'; '.join(plan.exceeded)}: above the limit; give --yes to run it anyway, or --check to see the plan only"
        )
    if check:
        log(
            f"{plan.command}: check: valid"
            + (" (above a limit: needs --yes)" if plan.exceeded else "")
            + "; nothing run"
        )
    return check


def add_plan_options(parser, limits: str) -> None:
    """--check and --yes on a command's parser; `limits` says which limits --yes lifts."""
    parser.add_argument(
        "--check",
        action="store_true",
        help="check every input, print the plan and its estimated time, run nothing (exit 0 when valid)",
    )
    parser.add_argument("--yes", action="store_true", help=f"run even above a limit of the plan ({limits})")
