"""A run against the card's [validity]: refused before it starts when the request lies outside, and
watched while it runs.

A fitted card holds (``[validity]``, written by the coupling fit, in real time after ``--time-scale``)
the ranges its experiments covered: ``time_s`` (shortest resolved to longest fitted time),
``stress_Pa`` and ``strain`` (largest axial stress and strain reached), ``strain_rate_per_s``. A law
fitted there says nothing reliable far outside: a 3 m shaft "converged" by 25 m over a duration
70,000 times the longest fitted time.

* Before the run (`guard`): the duration against ``time_s[1]``, and where the problem has a closed-form
  first stress (the shaft: the elastic Lame field at the inner wall) its von Mises stress against
  ``stress_Pa[1]``. Outside -> :class:`ValidityError` naming the quantity, the request and the range,
  unless the run is asked to extrapolate; then the reasons are kept as warnings.
* Temperatures (`guard`, with ``temperature_K`` = (lowest, highest) of the run's field): against the
  card's ``[temperature] range``; a card with [temperature] but no range gets a warning (unknown range).
* During the run (`ValidityMonitor`, an Output): the largest von Mises stress and equivalent strain
  (sqrt(2/3 e:e), the uniaxial strain for an incompressible solid) of any quadrature point against
  ``stress_Pa[1]`` and ``strain[1]``; the first time each leaves the range becomes a warning.

The warnings go into the run's summary (``validity``), the design/report files and the VTK metadata.
A card without [validity] (written by hand) is run with one warning saying its range is unknown.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from . import tensor


class ValidityError(ValueError):
    """The request lies outside the card's [validity] (message: one line)."""


@dataclass
class ValidityReport:
    ranges: dict | None
    extrapolation_allowed: bool = False
    warnings: list[str] = field(default_factory=list)
    max_von_mises_Pa: float = 0.0
    max_equivalent_strain: float = 0.0

    def as_dict(self) -> dict:
        return {
            "card_validity": self.ranges,
            "extrapolation_allowed": self.extrapolation_allowed,
            "within_validity": not self.warnings,
            "warnings": list(self.warnings),
            "max_von_mises_Pa": self.max_von_mises_Pa,
            "max_equivalent_strain": self.max_equivalent_strain,
        }


def _upper(ranges: dict | None, key: str) -> float | None:
    v = (ranges or {}).get(key)  # the card's schema made every range [low, high] of finite floats
    return None if v is None else v[1]


def request_problems(ranges: dict | None, duration: float, stress_Pa: float | None = None) -> list[str]:
    """What of the request lies outside the ranges (empty: inside, or nothing to compare)."""
    out = []
    t_max = _upper(ranges, "time_s")
    if t_max is not None and duration > t_max * (1 + 1e-9):
        out.append(
            f"duration {duration:.4g} s exceeds the card's time_s range (up to {t_max:.4g} s, {duration / t_max:.3g} x)"
        )
    s_max = _upper(ranges, "stress_Pa")
    if stress_Pa is not None and s_max is not None and stress_Pa > s_max * (1 + 1e-9):
        out.append(
            f"initial von Mises stress {stress_Pa:.4g} Pa exceeds the card's stress_Pa range (up to {s_max:.4g} Pa)"
        )
    return out


def temperature_problems(card, temperature_K) -> list[str]:
    """The run's temperatures (lowest, highest) against the card's [temperature] range."""
    if temperature_K is None or card.temperature is None or card.temperature.range is None:
        return []
    lo, hi = card.temperature.range
    t_min, t_max = temperature_K
    out = []
    if t_min < lo * (1 - 1e-9):
        out.append(f"temperature {t_min:.5g} K is below the card's temperature range ({lo:.5g} to {hi:.5g} K)")
    if t_max > hi * (1 + 1e-9):
        out.append(f"temperature {t_max:.5g} K is above the card's temperature range ({lo:.5g} to {hi:.5g} K)")
    return out


def guard(
    card,
    duration: float,
    stress_Pa: float | None = None,
    allow_extrapolation: bool = False,
    log=None,
    temperature_K: tuple[float, float] | None = None,
) -> ValidityReport:
    """Check a run before it starts; raises ValidityError outside the card's range unless allowed.
    temperature_K: the lowest and highest temperature of the run (None: no temperature field)."""
    ranges = card.extra.get("validity")
    report = ValidityReport(ranges if isinstance(ranges, dict) else None, bool(allow_extrapolation))
    if report.ranges is None:
        report.warnings.append("the card has no [validity] table: the range its law was fitted on is unknown")
    if temperature_K is not None and card.temperature is not None and card.temperature.range is None:
        report.warnings.append(
            "the card's [temperature] has no range: the temperatures its law was fitted at are unknown"
        )
    problems = request_problems(report.ranges, duration, stress_Pa) + temperature_problems(card, temperature_K)
    if problems and not allow_extrapolation:
        raise ValidityError(
            f"{card.source}: outside the card's validity: {'; '.join(problems)}. "
            "Keep the run inside the card's ranges (shorter, or at the fitted stresses and "
            "temperatures) or fit the card on a wider set, or allow extrapolation "
            "(--allow-extrapolation; the results then carry the warning)"
        )
    report.warnings += [f"extrapolated: {p}" for p in problems]
    for w in report.warnings:
        if log is not None:
            log(f"warning: {w}")
    return report


class ValidityMonitor:
    """An Output action: the largest stress and strain so far against the card's range."""

    def __init__(self, report: ValidityReport, log=None):
        self.report, self.log = report, log
        self.s_max = _upper(report.ranges, "stress_Pa")
        self.e_max = _upper(report.ranges, "strain")
        self.said = set()

    def __call__(self, problem, state) -> None:
        r = self.report
        vm = float(np.max(tensor.von_mises(state.stress), initial=0.0))
        eq = float(np.max(tensor.equivalent_strain(state.strain), initial=0.0))
        r.max_von_mises_Pa = max(r.max_von_mises_Pa, vm)
        r.max_equivalent_strain = max(r.max_equivalent_strain, eq)
        for key, value, limit, what in (
            ("stress", vm, self.s_max, "von Mises stress"),
            ("strain", eq, self.e_max, "equivalent strain"),
        ):
            if limit is not None and key not in self.said and value > limit * (1 + 1e-9) and math.isfinite(value):
                self.said.add(key)
                msg = (
                    f"at t = {state.t:.4g} s the {what} reached {value:.4g}, beyond the card's "
                    f"{'stress_Pa' if key == 'stress' else 'strain'} range (up to {limit:.4g})"
                )
                r.warnings.append(msg)
                if self.log is not None:
                    self.log(f"warning: {msg}")
