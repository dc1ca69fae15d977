"""Pictures and a summary of a fit: what the card does against the micro curves it came from.

``plot_fit(result, folder)`` writes into ``folder`` (created if needed, every file atomically):

* ``exp_<kind>_<level>[_confined].png``: one per experiment group (all seeds), micro curves (solid; the
  part after the peak lighter) against the card's response to the same control history (dashed), with
  the RMS error; held-out groups say so in the title;
* ``spectrum.png``: the relaxation spectrum g_i vs τ_i of the card and of every seed's own fit, and the
  normalised relaxation modulus E(t)/E0 of each;
* ``seeds.png``: every scalar parameter of each seed's fit relative to the card's value, with the
  ±1 standard deviation band that the card's [uncertainty] reports;
* ``strength.png`` (when the card has a strength): micro peaks vs strain rate and σ_0 (rate/rate_0)^k;
* ``report.json`` (everything: parameters, per-seed parameters, errors, hold-out, uncertainty,
  validity, provenance, diagnostics) and ``report.txt`` (the same numbers as a short table).

Figures are built with ``matplotlib.figure.Figure`` (no pyplot state, no display needed).
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from icebond.common.atomic import atomic_path, write_text
from icebond.macro.laws import card_law

from ..card_response import relaxation_modulus
from ..data import group_label, level_name
from ..fit import FitResult, write_json
from ..fit.common import law_fit
from ..kinds import KINDS, RATE

_PARAM_LABELS = {
    "youngs_modulus": "E",
    "poisson": "ν",
    "creep_rate_at_sigma_ref": "ε̇(σ_ref)",
    "n": "n",
    "hardening": "α",
    "sigma_0": "σ_0",
    "k": "k",
}


def plot_fit(result: FitResult, folder, *, report_extra: dict | None = None, text_extra: str = "") -> list[Path]:
    """Write the figures, report.json and report.txt; return their paths. ``report_extra`` (entries
    added to report.json) and ``text_extra`` (lines appended to report.txt): a fit built on this one,
    e.g. the temperature fit (:mod:`coupling.report.temperature`)."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    out = []
    groups: dict[tuple, list] = {}
    for e in result.experiments:
        groups.setdefault(e.group, []).append(e)
    for group, exps in sorted(groups.items(), key=lambda kv: (kv[0][0], kv[0][1], kv[0][2])):
        out.append(_save(_experiment_figure(result, group, exps), folder / _group_file(group)))
    out.append(_save(_spectrum_figure(result), folder / "spectrum.png"))
    if len(result.seed_params) > 1:
        out.append(_save(_seeds_figure(result), folder / "seeds.png"))
    if result.card.strength is not None:
        out.append(_save(_strength_figure(result), folder / "strength.png"))
    out.append(write_json(folder / "report.json", report_dict(result) | dict(report_extra or {})))
    out.append(write_text(folder / "report.txt", summary_text(result) + text_extra))
    return [Path(p) for p in out]


def _group_file(group) -> str:
    kind, confined, level = group
    name = f"exp_{kind}_{level_name(level)}{'_confined' if confined else ''}.png"
    return re.sub(r"[^A-Za-z0-9_.+-]", "_", name)


def _save(fig: Figure, path: Path) -> Path:
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110)
    return path


def _experiment_figure(result: FitResult, group, exps) -> Figure:
    kind, confined, level = group
    spec = KINDS[kind]
    fig = Figure(figsize=(7.0, 4.6), layout="constrained")
    ax = fig.subplots()
    held = any(e.holdout for e in exps)
    errs = []
    for i, e in enumerate(sorted(exps, key=lambda e: e.seed)):
        colour = f"C{i % 10}"
        pred = result.predictions[e.name]
        k = e.fit_end
        x, y = getattr(e, spec.x), getattr(e, spec.y) / spec.y_unit
        xp, yp = getattr(pred, spec.x), getattr(pred, spec.y) / spec.y_unit
        ax.set_xlabel(spec.x_label)
        ax.set_ylabel(spec.y_label)
        ax.plot(x[:k], y[:k], "-", color=colour, lw=1.2, label=f"micro seed {e.seed}")
        if k < x.size:
            ax.plot(x[k - 1 :], y[k - 1 :], "-", color=colour, lw=0.8, alpha=0.35)
        ax.plot(xp, yp, "--", color="k", lw=1.0, zorder=3, label="law" if i == 0 else None)
        if confined and spec.control == "strain":  # a driven confined test: its wall's stress too
            ax.plot(
                x[:k],
                e.lateral_stress[:k] / 1e6,
                ":",
                color=colour,
                lw=1.0,
                label="lateral stress (micro)" if i == 0 else None,
            )
            ax.plot(
                xp,
                pred.lateral_stress / 1e6,
                "-.",
                color="k",
                lw=1.0,
                zorder=3,
                label="lateral stress (law)" if i == 0 else None,
            )
        err = result.fit_errors.get(e.name)
        if err is None:
            err = result.holdout.get("results", {}).get(e.name, {}).get("rms_error")
        if err is not None:
            errs.append(err)
    if spec.log_time:
        ax.set_xscale("symlog", linthresh=max(float(min(e.time[1] - e.time[0] for e in exps)), 1e-12))
    what = "prediction (held out)" if held else "fit"
    rms = f", RMS {100 * max(errs):.2f} % (worst seed)" if errs else ""
    ax.set_title(f"{group_label(group)}: {what}{rms}", fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, ncol=2)
    return fig


def _spectrum_figure(result: FitResult) -> Figure:
    fig = Figure(figsize=(10.0, 4.2), layout="constrained")
    ax1, ax2 = fig.subplots(1, 2)
    p = result.params
    law_fit(result.fit_law).spectrum_panel(ax1, result)
    ax1.grid(alpha=0.3)
    ax1.legend(fontsize=7)
    nonlinear = card_law(result.card.law).relaxation_modulus is None
    lo, hi = result.validity["time_s"]
    t = np.geomspace(max(lo, 1e-12) / 3, hi * 3, 300)
    for s, sp in sorted(result.seed_params.items()):
        ax2.plot(t, relaxation_modulus(sp.card(), t) / sp.youngs_modulus, lw=0.8, alpha=0.6)
    ax2.plot(t, relaxation_modulus(result.card, t) / p.youngs_modulus, "k-", lw=2, label="card")
    ax2.axvspan(lo, hi, color="0.9", zorder=0, label="data time range")
    ax2.set_xscale("log")
    ax2.set_xlabel("time / s")
    ax2.set_ylabel("E(t) / E0")
    ax2.set_title(
        f"relaxation modulus{' after a 1 % strain step (nonlinear law)' if nonlinear else ''}"
        f"\nE0 = {p.youngs_modulus / 1e6:.4g} MPa",
        fontsize=10,
    )
    ax2.grid(alpha=0.3)
    ax2.legend(fontsize=7)
    return fig


def _seeds_figure(result: FitResult) -> Figure:
    fig = Figure(figsize=(7.5, 4.2), layout="constrained")
    ax = fig.subplots()
    ref = result.params.flat()
    keys = [k for k in _PARAM_LABELS if k in ref and ref[k] != 0]  # a ratio to 0 (α off, k = 0) says nothing
    std = result.uncertainty.get("std", {})
    for j, key in enumerate(keys):
        vals = np.array([sp.flat()[key] for sp in result.seed_params.values()])
        ax.plot(np.full(vals.size, j), vals / ref[key], "o", alpha=0.7)
        if key in std:
            sd = std[key] / abs(ref[key])
            ax.fill_between([j - 0.3, j + 0.3], 1 - sd, 1 + sd, color="C0", alpha=0.15)
    ax.axhline(1.0, color="k", lw=1)
    ax.set_xticks(range(len(keys)), [_PARAM_LABELS[k] for k in keys])
    ax.set_ylabel("seed fit / card value")
    ax.set_title(f"parameters of each seed's own fit ({len(result.seed_params)} seeds), band: ±1 std", fontsize=10)
    ax.grid(alpha=0.3)
    return fig


def _strength_figure(result: FitResult) -> Figure:
    fig = Figure(figsize=(6.0, 4.2), layout="constrained")
    ax = fig.subplots()
    st = result.card.strength
    rates = []
    for e in result.experiments:
        if e.kind == RATE.name and not e.confined and e.has_peak:
            rates.append(e.level)
            ax.plot(
                e.level,
                e.peak_stress / 1e6,
                "o" if not e.holdout else "^",
                color="C0" if not e.holdout else "C3",
                alpha=0.7,
            )
    if rates:
        r = np.geomspace(min(rates) / 2, max(rates) * 2, 100)
        ax.plot(
            r,
            st.strength(r) / 1e6,
            "k-",
            label=f"σ_0 = {st.sigma_0 / 1e6:.4g} MPa, rate_0 = {st.rate_0:g}/s, k = {st.k:.4g}",
        )
    ax.plot([], [], "o", color="C0", label="micro peaks (fitted)")
    ax.plot([], [], "^", color="C3", label="micro peaks (held out)")
    ax.set_xscale("log")
    ax.set_xlabel("axial strain rate / (1/s)")
    ax.set_ylabel("peak stress / MPa")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    return fig


def report_dict(result: FitResult) -> dict:
    return {
        "card": result.card.to_dict(),
        "parameters": result.params.flat(),
        "seed_parameters": {str(s): p.flat() for s, p in result.seed_params.items()},
        "seed_spectra": {str(s): {"times": p.times, "shear_weights": p.weights} for s, p in result.seed_params.items()},
        "tau_grid_s": result.tau_grid,
        "fit_error": result.fit_errors,
        "holdout": result.holdout,
        "uncertainty": result.uncertainty,
        "validity": result.validity,
        "provenance": result.provenance,
        "diagnostics": result.diagnostics,
        "metrics": {
            "fit_error": "rate, relaxation: RMS(stress_law - stress_micro) over the samples "
            "before the peak / peak stress; creep: RMS(strain_law - strain_micro) "
            "/ final strain",
            "holdout.time_error": "(t_law - t_micro) / t_micro, t = time from the start of "
            "the hold to reach 80 % of the micro creep-strain increment",
        },
    }


def summary_text(result: FitResult) -> str:
    c, p = result.card, result.params
    std = result.uncertainty.get("std", {})
    lines = [
        f"icebond coupling fit of {result.provenance.get('case')} "
        f"({len(result.seed_params)} seed fits, {len(result.experiments)} experiments)",
        f"law = {c.law}",
        "",
        "parameter                 card value    seed std",
    ]
    for key, val in p.flat().items():
        sd = std.get(key)
        lines.append(f"  {key:<24}{val:>12.5g}  {'' if sd is None else f'{sd:10.3g}'}")
    lines += law_fit(result.fit_law).summary_lines(c)
    lines += ["", "fit error (relative RMS; stress/peak, creep: strain/final)"]
    for name, err in sorted(result.fit_errors.items()):
        lines.append(f"  {name:<40}{100 * err:8.3f} %")
    h = result.holdout
    lines += ["", f"hold-out (target <= {100 * h['target_rms']:.0f} % RMS)"]
    for note in h.get("notes", []):
        lines.append(f"  note: {note}")
    for name, r in sorted(h.get("results", {}).items()):
        extra = ""
        if "strength_error" in r:
            extra += f"  strength {100 * r['strength_error']:+.2f} %"
        if "time_error" in r:
            extra += f"  creep time {100 * r['time_error']:+.2f} %"
        lines.append(f"  {name:<40}{100 * r['rms_error']:8.3f} %{extra}")
    if "within_target" in h:
        lines.append(f"  worst {100 * h['max_rms']:.3f} %: {'within' if h['within_target'] else 'ABOVE'} the target")
    d = result.diagnostics
    lines.append("")
    for key in ("poisson_from_lateral_strain", "poisson_from_confined_tests"):
        if key in d:
            lines.append(f"{key}: {d[key]:.4f} (card {p.poisson:.4f})")
    for note in [d.get("strength_note")] + list(d.get("notes", [])):
        if note:
            lines.append(f"note: {note}")
    return "\n".join(lines) + "\n"
