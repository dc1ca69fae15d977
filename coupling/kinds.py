"""The kinds of virtual experiment: what each one prescribes, how experiments.json records its level,
which part of its curve a fit takes and how it weighs it, and how a report plots and names it.

The runner (coupling/experiments), the reader (coupling/data.py), the fits, the validation and the
reports ask this registry instead of knowing ``rate``, ``creep`` and ``relaxation`` as bare strings. A new
kind is an entry here, its case builder in coupling/experiments, and whatever a law's fit does with it.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np


@dataclass(frozen=True)
class ExperimentKind:
    name: str  # experiments.json "kind"
    level_key: str  # experiments.json key of its level (positive, compression positive)
    validity_key: str  # the card's [validity] range of the fitted levels
    control: str  # "strain": the punch is driven; "stress": a servo holds the load
    level_is_rate: bool  # a strain rate: in reduced time (time-temperature shift a) it is divided by a
    needs_ramp: bool  # experiments.json gives ramp_time_s (the strain step's ramp)
    may_be_long: bool  # experiments --long holds of this kind ("long": true)
    # the fitted part of the curve: (number of samples fitted, went past a peak) from the axial stress
    # and the level; a ValueError (message without the file) when nothing of it can be fitted
    fitted_part: Callable[[np.ndarray, float], tuple[int, bool]]
    # the stress scale of its equation-error rows (fit/common.residual_scale)
    residual_scale: Callable[[float, np.ndarray, np.ndarray], float]
    lateral_below_peak: bool  # its lateral strain is fitted only below lateral_range x the peak stress
    # its fit figure: the columns plotted (x, y; y divided by y_unit), the axis labels, a symlog time axis
    x: str
    y: str
    y_unit: float
    x_label: str
    y_label: str
    log_time: bool
    level_text: Callable[[float], str]  # its level as a report writes it
    caption: Callable[[float], str]  # what the experiment is, in words

    def entry(self, level: float, **extra) -> dict:
        """Its experiments.json entry: the kind, its level, then the extra keys in the order given."""
        return {"kind": self.name, self.level_key: level, **extra}


def _past_peak(stress: np.ndarray, level: float) -> tuple[int, bool]:
    ip = int(np.argmax(stress))
    # past the peak = the stress fell clearly (10 %) after its maximum: a failure, not noise
    return ip + 1, bool(ip < stress.size - 1 and float(stress[ip + 1 :].min()) < 0.9 * stress[ip])


def _held(stress: np.ndarray, level: float) -> tuple[int, bool]:
    # a servo that can no longer hold the load (specimen failed): stop at the first sample after the
    # hold was reached where the stress is below 80 % of it; the law has no tertiary creep
    held = np.nonzero(stress >= 0.9 * level)[0]
    if not held.size:
        # nothing of a hold to fit (and no glassy modulus to scale its residual by)
        top = float(np.max(stress))
        raise ValueError(
            f"stress_Pa reaches at most {top:.6g} = {top / level:.1%} of the creep level {level:.6g} Pa: "
            "expected the hold to reach at least 90 % of it (a specimen that failed under the ramp, or a "
            "servo that did not hold the load)"
        )
    lost = np.nonzero(stress[held[0] :] < 0.8 * level)[0]
    return (int(held[0] + lost[0]) if lost.size else stress.size), False


def _whole(stress: np.ndarray, level: float) -> tuple[int, bool]:
    return stress.size, False


def _peak_scale(level: float, eps: np.ndarray, sa: np.ndarray) -> float:
    return max(float(np.max(np.abs(sa))), 1e-300)


def _creep_scale(level: float, eps: np.ndarray, sa: np.ndarray) -> float:
    """E_glassy ε_final, so that the residual reads as a strain error relative to the final strain (the
    metric the creep fit is judged by): δσ ≈ E_glassy δε, E_glassy ≈ σ_hold/ε_hold."""
    k_hold = int(np.argmax(sa >= 0.95 * level)) if np.any(sa >= 0.95 * level) else 0
    e_glassy = max(float(sa[k_hold]) / max(float(eps[k_hold]), 1e-300), 1e-300)
    return e_glassy * max(abs(float(np.median(eps[-5:]))), 1e-300)


def _mpa(v: float) -> str:
    return f"{float(v) / 1e6:.4g} MPa"


def _pct(v: float) -> str:
    return f"{100 * float(v):.2f} %"


RATE = ExperimentKind(
    name="rate",
    level_key="strain_rate",
    validity_key="strain_rate_per_s",
    control="strain",
    level_is_rate=True,
    needs_ramp=False,
    may_be_long=False,
    fitted_part=_past_peak,
    residual_scale=_peak_scale,
    lateral_below_peak=True,
    x="axial_strain",
    y="axial_stress",
    y_unit=1e6,
    x_label="axial strain (compression +)",
    y_label="axial stress / MPa",
    log_time=False,
    level_text=lambda v: f"{v:.4g} 1/s",
    caption=lambda v: f"constant strain rate {v:.4g} 1/s",
)
CREEP = ExperimentKind(
    name="creep",
    level_key="stress_Pa",
    validity_key="creep_stress_Pa",
    control="stress",
    level_is_rate=False,
    needs_ramp=False,
    may_be_long=True,
    fitted_part=_held,
    residual_scale=_creep_scale,
    lateral_below_peak=False,
    x="time",
    y="axial_strain",
    y_unit=1.0,
    x_label="time / s",
    y_label="axial strain",
    log_time=True,
    level_text=_mpa,
    caption=lambda v: f"creep at {_mpa(v)}",
)
RELAXATION = ExperimentKind(
    name="relaxation",
    level_key="strain",
    validity_key="relaxation_strain",
    control="strain",
    level_is_rate=False,
    needs_ramp=True,
    may_be_long=False,
    fitted_part=_whole,
    residual_scale=_peak_scale,
    lateral_below_peak=False,
    x="time",
    y="axial_stress",
    y_unit=1e6,
    x_label="time / s",
    y_label="axial stress / MPa",
    log_time=True,
    level_text=lambda v: f"strain {_pct(v)}",
    caption=lambda v: f"relaxation after a strain step of {_pct(v)}",
)

KINDS: dict[str, ExperimentKind] = {k.name: k for k in (RATE, CREEP, RELAXATION)}
