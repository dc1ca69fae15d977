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


def to_real_time(card: MaterialCard, factor: float) -> MaterialCard:
    """The same law with micro time scaled to real time by `factor` (S > 0; 1 leaves it as it is)."""
    if not factor > 0:
        raise ValueError(f"time scale {factor!r}: expected a positive factor (real seconds per micro second)")
    prov = dict(card.extra.get("provenance", {}))
    done = float(prov.get("time_scale", 1.0))
    if done != 1.0:
        raise ValueError(f"card: [provenance] time_scale = {done}: the card is already in real time")
    if factor == 1.0:
        return card
    scaled = scale_rates(card, 1.0 / factor)
    prov["time_scale"] = float(factor)
    prov["time_scale_note"] = (
        "relaxation times x S, Norton A / S, branch rates / S, strength rate_0 / S: "
        "micro (accelerated) time converted to real time"
    )
    extra = dict(card.extra, provenance=prov)
    validity = dict(extra.get("validity", {}))
    for key in ("time_s", "relaxation_times_s"):
        if key in validity:
            validity[key] = [v * factor for v in validity[key]]
    for key in [k for k in validity if k.endswith("_per_s")]:  # strain rates, branch rates
        validity[key] = [v / factor for v in validity[key]]
    if validity:
        extra["validity"] = validity
    extra = _rescale_tables(extra, factor)
    return replace(scaled, extra=extra)


def shift_rates(card: MaterialCard, a: float) -> MaterialCard:
    """The same law with every rate multiplied by ``a`` (> 0): the card in reduced time ξ = a t, i.e. at
    a temperature whose shift factor is ``a`` (thermorheological simplicity). Unlike :func:`to_real_time`
    this changes no table but the law's (the rates' unit stays; the card is not "in another time")."""
    if not (a > 0 and math.isfinite(a)):
        raise ValueError(f"shift factor {a!r}: expected a finite factor > 0")
    if a == 1.0:
        return card
    return scale_rates(card, a)


def _rescale_tables(extra: dict, S: float) -> dict:
    """The fit's own tables in real time too: every time (keys ending in "_s", E(t) times, the tau grid)
    x S, creep parameters and rates / S."""

    def times(v):
        return [x * S for x in v] if isinstance(v, list) else v * S

    def walk(d: dict) -> dict:
        out = {}
        for k, v in d.items():
            if isinstance(v, dict):
                out[k] = walk(v)
            elif k in ("A", "creep_rate_at_sigma_ref") and isinstance(v, (int, float)):
                out[k] = v / S
            elif k == "log10_A" and isinstance(v, (int, float)):
                # the mean shifts by log10 S; a spread of log10 A does not
                out[k] = v - math.log10(S) if d is extra.get("uncertainty", {}).get("mean") else v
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
        prov["branch_rate_grid_per_s"] = [a / S for a in prov["branch_rate_grid_per_s"]]
    return out
