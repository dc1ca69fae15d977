"""Pictures and a summary of a temperature fit (:mod:`coupling.fit.temperature`).

``plot_temperature_fit(result, folder)`` writes everything :func:`coupling.report.plot_fit` writes for
the master-curve card (its pooled fit, the curves in reduced time at the reference), with report.json and report.txt extended by the
temperature entries, and:

* ``temperature_shift.png``: ln a_T against 1000/T: the fitted shift factors, the card's law (Arrhenius
  or the table), the least-squares Arrhenius line, the micro bond's own creep factor (points from the
  runs, the bond's two-regime Arrhenius law as a line) and the hold-out card's shift at the middle
  temperature;
* ``temperature_holdout_<group>.png``: the held-out temperature's micro curves against the prediction of
  the card built without it.
"""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path
from types import SimpleNamespace

import numpy as np
from matplotlib.figure import Figure

from ..experiments.temperature_set import folder_name
from ..fit.temperature import TemperatureFitResult
from . import _experiment_figure, _group_file, _save, plot_fit


def plot_temperature_fit(result: TemperatureFitResult, folder) -> list[Path]:
    """Write the base report, the temperature figures and the extended report.json / report.txt."""
    folder = Path(folder)
    out = plot_fit(
        replace(result.base, card=result.card),
        folder,
        report_extra={"temperature": temperature_report(result)},
        text_extra=temperature_text(result),
    )
    out.append(_save(_shift_figure(result), folder / "temperature_shift.png"))
    groups: dict[tuple, list] = {}
    for e in result.holdout_experiments:
        e.holdout = True  # titles say "prediction (held out)"
        groups.setdefault(e.group, []).append(e)
    view = SimpleNamespace(
        predictions=result.holdout_predictions,
        fit_errors={},
        holdout={"results": {k: {"rms_error": v} for k, v in result.holdout["experiments"].items()}},
    )
    T = result.holdout["temperature_K"]
    for group, exps in sorted(groups.items()):
        fig = _experiment_figure(view, group, exps)
        fig.suptitle(f"{T:g} K predicted by the card fitted at {result.holdout['fitted_from_K']} K", fontsize=9)
        out.append(_save(fig, folder / f"temperature_holdout_{folder_name(T)}_{_group_file(group)[4:]}"))
    return out


def temperature_report(result: TemperatureFitResult) -> dict:
    """report.json's "temperature" entry."""
    return {
        "card_temperature": result.law.table(),
        "temperature_fit": result.table,
        "card_errors": {f"{T:g}": errs for T, errs in result.card_errors.items()},
        "shift_fits": {
            f"{T:g}": {
                "shift": s.a,
                "ln_shift": s.ln_a,
                "mean_rms": s.mean_rms,
                "evaluations": s.evaluations,
                "errors": s.errors,
                **({"note": s.note} if s.note else {}),
            }
            for T, s in result.shifts.items()
        },
        "metrics": {
            "shift_fit": result.table["metric"],
            "holdout": "the middle temperature predicted by a card from the others alone",
        },
    }


def temperature_text(result: TemperatureFitResult) -> str:
    t, law = result.table, result.law
    bond = t.get("bond_shift")
    span = t.get("reduced_strain_rate_per_s")
    lines = [
        "",
        f"temperature: time-temperature superposition, card reference {result.reference:g} K "
        f"(the case's bond reference {t['case_reference_temperature_K']:g} K)",
        f"master curve: one card on all temperatures in reduced time, {t['iterations']} sweeps over the "
        f"shifts ({'converged' if t['converged'] else 'NOT converged'})"
        + (f", reduced strain rates {span[0]:.3g}-{span[1]:.3g} 1/s" if span else "")
        + "; start: "
        + t["shift_initial_method"],
        "  T / K     shift fitted  shift card   bond factor  mean RMS fitted  mean RMS card  max RMS card",
    ]
    for i, T in enumerate(law.temperatures):
        a_card = math.exp(float(law.ln_a(T)))
        b = f"{bond[i]:11.4g}" if bond else f"{'-':>11}"
        lines.append(
            f"  {T:<9g} {t['shift_fitted'][i]:12.4g} {a_card:11.4g} {b}  "
            f"{100 * t['rms_mean_fitted_shift'][i]:13.3f} %  {100 * t['rms_mean_card'][i]:10.3f} %"
            f"  {100 * t['rms_max_card'][i]:9.3f} %"
        )
    lines.append(f"law = {law.law}: {law.reason}")
    lines.append(
        f"apparent activation energy (least squares on ln a): {law.activation_energy:.4g} J/mol"
        + (
            f"; the bond's creep factor gives {t['bond_activation_energy_apparent_J_per_mol']:.4g} J/mol"
            if "bond_activation_energy_apparent_J_per_mol" in t
            else ""
        )
    )
    for note in t.get("notes", []):
        lines.append(f"note: {note}")
    h = result.holdout
    lines += [
        "",
        f"temperature hold-out: {h['temperature_K']:g} K predicted by a card from "
        f"{', '.join(f'{v:g}' for v in h['fitted_from_K'])} K (base {h['base_temperature_K']:g} K, "
        f"{h['law']}, shift {h['shift_predicted']:.4g}; the fit's own "
        f"{h['shift_fitted_same_reference']:.4g}); target <= {100 * h['target_rms']:.0f} % RMS",
    ]
    for name, err in sorted(h["experiments"].items()):
        lines.append(f"  {name:<40}{100 * err:8.3f} %")
    lines.append(f"  worst {100 * h['max_rms']:.3f} %: {'within' if h['within_target'] else 'ABOVE'} the target")
    return "\n".join(lines) + "\n"


def _shift_figure(result: TemperatureFitResult) -> Figure:
    law, t = result.law, result.table
    temps = np.asarray(law.temperatures)
    fig = Figure(figsize=(7.0, 4.6), layout="constrained")
    ax = fig.subplots()
    pad = 0.1 * (temps.max() - temps.min())
    TT = np.linspace(temps.min() - pad, temps.max() + pad, 200)
    x = 1000.0 / TT
    ax.plot(x, law.ln_a(TT), "k-", label=f"card: {law.law}")
    if law.law != "arrhenius":
        from ..fit.temperature import arrhenius_ln_a

        ax.plot(
            x,
            arrhenius_ln_a(TT, law.activation_energy, law.reference),
            "k--",
            lw=0.8,
            label=f"Arrhenius, Q = {law.activation_energy / 1e3:.3g} kJ/mol (not chosen)",
        )
    ax.plot(1000.0 / temps, law.ln_a_fitted, "o", color="C0", ms=7, label="fitted shift factors")
    if "bond_shift" in t:
        ax.plot(
            1000.0 / temps, np.log(t["bond_shift"]), "s", mfc="none", color="C3", ms=9, label="bond creep factor (runs)"
        )
    bond = result.temperature_set.bond
    if "activation_energy_J_per_mol" in bond and "reference_temperature_K" in bond:
        from icebond.micro.laws.ice_temperature import creep_factor

        def f(T):
            return creep_factor(
                float(T),
                bond["reference_temperature_K"],
                bond["activation_energy_J_per_mol"],
                bond.get("activation_switch_temperature_K", bond["reference_temperature_K"]),
            )

        ref = f(law.reference)
        ax.plot(x, [math.log(f(T) / ref) for T in TT], ":", color="C3", label="bond's Arrhenius law")
    h = result.holdout
    # the hold-out card's shift at the middle temperature, on the card's reference
    fitted = dict(zip(law.temperatures, law.ln_a_fitted))
    y = math.log(h["shift_predicted"]) + fitted[h["base_temperature_K"]]
    ax.plot(
        1000.0 / h["temperature_K"],
        y,
        "^",
        color="C2",
        ms=8,
        label=f"hold-out card's shift at {h['temperature_K']:g} K",
    )
    ax.set_xlabel("1000 / T  (1/K)")
    ax.set_ylabel(f"ln a_T  (reference {law.reference:g} K)")
    ax.set_title(f"shift factors: {law.law}, Q = {law.activation_energy / 1e3:.3g} kJ/mol (least squares)", fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    return fig


__all__ = ["plot_temperature_fit", "temperature_report", "temperature_text"]
