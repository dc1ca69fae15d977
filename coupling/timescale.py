"""From the micro model's accelerated time to real time.

The paper's simulations move the punch 200 x faster than the experiments (Sec. 3.2) and tune the creep
parameters to that accelerated time, so a law fitted to micro curves lives in accelerated time. If one
second of micro time stands for S seconds of real time (S = 200 for the paper's cases), every time
constant of the card is stretched by S and every rate shrinks by S:

    tau_i -> S tau_i,     A -> A / S  (creep rate A sigma^n),     a_i -> a_i / S  (branch rates),
    rate_0 -> rate_0 / S,

while the moduli, weights, n, sigma_0 and k are unchanged (a pure change of the time unit). The card
records the factor in [provenance] time_scale so the change is never applied twice silently.

A card's [temperature] table (shift factors: dimensionless) is kept as it is. :func:`shift_rates`
multiplies every rate by a shift factor a (the card at another temperature, in reduced time ξ = a t):
the same scaling with a = 1/S, without the bookkeeping of a change of unit. Both use the one
implementation of the scaling, :func:`icebond.macro.temperature.scale_rates`.
"""

from __future__ import annotations

import math
from dataclasses import replace

from icebond.macro.card import MaterialCard
from icebond.macro.temperature import scale_rates

PAPER_TIME_SCALE = 200.0  # real s per micro s of the paper's cases (its punch speed-up, Sec. 3.2)


def to_real_time(card: MaterialCard, time_scale: float) -> MaterialCard:
    """The same law with micro time scaled to real time by ``time_scale`` (S > 0; 1 leaves it as it is)."""
    if not time_scale > 0:
        raise ValueError(f"time scale {time_scale!r}: expected a positive factor (real seconds per micro second)")
    prov = dict(card.extra.get("provenance", {}))
    done = float(prov.get("time_scale", 1.0))
    if done != 1.0:
        raise ValueError(f"card: [provenance] time_scale = {done}: the card is already in real time")
    if time_scale == 1.0:
        return card
    scaled = scale_rates(card, 1.0 / time_scale)
    prov["time_scale"] = float(time_scale)
    prov["time_scale_note"] = (
        "relaxation times x S, Norton A / S, branch rates / S, strength rate_0 / S: "
        "micro (accelerated) time converted to real time"
    )
    extra = dict(card.extra, provenance=prov)
    validity = dict(extra.get("validity", {}))
    for key in ("time_s", "relaxation_times_s"):
        if key in validity:
            validity[key] = [v * time_scale for v in validity[key]]
    for key in [k for k in validity if k.endswith("_per_s")]:  # strain rates, branch rates
        validity[key] = [v / time_scale for v in validity[key]]
    if validity:
        extra["validity"] = validity
    extra = _rescale_tables(extra, time_scale)
    return replace(scaled, extra=extra)


def resolve_time_scale(given: float | None, recorded: float | None, long: bool, where: str) -> tuple[float, str]:
    """The time scale of a fit and a note on where it came from: the experiments' own (``recorded``, the
    ``time_scale`` of their experiments.json, written by ``icebond coupling experiments --time-scale``)
    unless ``given`` (the fit's ``--time-scale``). A given value that differs from the record is a new
    reading of micro time, refused where the set holds long creep holds (their real duration was sized
    with the record); a set that records none (written before icebond recorded it) needs ``given``.
    ValueError: one line naming ``where``."""
    if given is not None and not (0 < given < math.inf):
        raise ValueError(f"--time-scale {given!r}: expected real seconds per micro second, a finite number > 0")
    if recorded is None:
        if given is None:
            raise ValueError(
                f"{where} records no time_scale (written before icebond recorded it): give --time-scale S "
                f"(real seconds per micro second: {PAPER_TIME_SCALE:g} for the paper's cases, 1 keeps micro time)"
            )
        return given, f"--time-scale {given:g} (the experiments record none)"
    if given is None or given == recorded:
        return recorded, f"the experiments' time_scale {recorded:g} ({where})"
    if long:
        raise ValueError(
            f"--time-scale {given:g} contradicts {where}: time_scale = {recorded:g}, with which its long holds were "
            "sized in real time: leave --time-scale out (the fit reads it), or rerun the experiments with it"
        )
    return given, f"--time-scale {given:g} instead of the experiments' {recorded:g} ({where}): micro time read anew"


def shift_rates(card: MaterialCard, a: float) -> MaterialCard:
    """The same law with every rate multiplied by ``a`` (> 0): the card in reduced time ξ = a t, i.e. at
    a temperature whose shift factor is ``a`` (thermorheological simplicity). Unlike :func:`to_real_time`
    this changes no table but the law's (the rates' unit stays; the card is not "in another time")."""
    if not (a > 0 and math.isfinite(a)):
        raise ValueError(f"shift factor {a!r}: expected a finite factor > 0")
    if a == 1.0:
        return card
    return scale_rates(card, a)


def _rescale_tables(extra: dict, time_scale: float) -> dict:
    """The fit's own tables in real time too: every time (keys ending in "_s", E(t) times, the tau grid)
    x time_scale, creep parameters and rates / time_scale."""

    def times(v):
        return [x * time_scale for x in v] if isinstance(v, list) else v * time_scale

    def walk(d: dict) -> dict:
        out = {}
        for k, v in d.items():
            if isinstance(v, dict):
                out[k] = walk(v)
            elif k in ("A", "creep_rate_at_sigma_ref") and isinstance(v, (int, float)):
                out[k] = v / time_scale
            elif k == "log10_A" and isinstance(v, (int, float)):
                # the mean shifts by log10 S; a spread of log10 A does not
                out[k] = v - math.log10(time_scale) if d is extra.get("uncertainty", {}).get("mean") else v
            elif (k.endswith("_s") or k == "times") and isinstance(v, (int, float, list)):
                out[k] = times(v)
            else:
                out[k] = v
        return out

    out = dict(extra)
    for table in ("uncertainty", "holdout"):
        if table in out and isinstance(out[table], dict):
            out[table] = walk(out[table])
    prov = out.get("provenance", {})
    if "tau_grid_s" in prov:
        prov["tau_grid_s"] = times(prov["tau_grid_s"])
    if "branch_rate_grid_per_s" in prov:
        prov["branch_rate_grid_per_s"] = [a / time_scale for a in prov["branch_rate_grid_per_s"]]
    return out
