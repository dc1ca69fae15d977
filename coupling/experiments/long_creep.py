"""What the long creep holds (``icebond coupling experiments --long``) change in the card.

``icebond coupling fit`` on a folder with long holds fits the card twice: with every experiment (the
card it writes) and without the long holds (the short-time card, as a folder without ``--long`` would
give). For each long hold it compares, at the hold's end (one hour of real time where the specimen
lasted that long), the micro creep strain with what both cards predict for the same stress history,
and the two cards' [validity] time ranges: ``<card>_report/long_creep.json``, ``long_creep.md`` and
``long_creep.png`` (creep strain against real time, micro and both cards, one panel per level).
"""

from __future__ import annotations

import json
from pathlib import Path

from icebond.common.atomic import figure, save_figure, write_json, write_text

from ..data import Experiment
from ..validation import predict


def short_predictions(full, short) -> dict:
    """The short-time card's response to each long hold's stress history (name -> PathResponse)."""
    return {e.name: predict(short.card, e) for e in full.experiments if e.long}


def long_comparison(full, short, time_scale: float, short_pred: dict | None = None) -> dict:
    """The numbers of the comparison (module docstring); ``full``/``short``: FitResults with and without
    the long holds (cards in micro time), ``time_scale``: real s per micro s, ``short_pred``: the
    short_predictions if already made."""
    short_pred = short_predictions(full, short) if short_pred is None else short_pred
    rows = []
    for e in (x for x in full.experiments if x.long):
        k = e.fit_end
        pred_full = full.predictions[e.name]
        pred_short = short_pred[e.name]
        micro = float(e.axial_strain[k - 1])
        row = {
            "name": e.name,
            "stress_Pa": e.level,
            "end_time_s": float(e.time[k - 1]),
            "end_time_real_s": float(e.time[k - 1]) * time_scale,
            "micro_strain": micro,
            "card_strain": float(pred_full.axial_strain[-1]),
            "short_card_strain": float(pred_short.axial_strain[-1]),
            "held_out": e.holdout,
        }
        row["card_error"] = (row["card_strain"] - micro) / micro
        row["short_card_error"] = (row["short_card_strain"] - micro) / micro
        rows.append(row)
    v_full, v_short = full.validity["time_s"], short.validity["time_s"]
    index = Path(full.folder) / "experiments.json"
    runs = json.loads(index.read_text()).get("long", {}) if index.is_file() else {}
    return {
        "time_scale": time_scale,
        "holds": rows,
        "runs": runs,
        "validity_time_real_s": {
            "card": [t * time_scale for t in v_full],
            "short_card": [t * time_scale for t in v_short],
        },
    }


def write_long_comparison(full, short, time_scale: float, folder) -> tuple[list[Path], dict]:
    """long_creep.json, .md and .png in ``folder`` (made if missing); returns their paths and the
    comparison (long_comparison)."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    short_pred = short_predictions(full, short)
    cmp = long_comparison(full, short, time_scale, short_pred)
    paths = [folder / "long_creep.json", folder / "long_creep.md", folder / "long_creep.png"]
    write_json(paths[0], cmp)
    write_text(paths[1], _markdown(cmp))
    _plot([e for e in full.experiments if e.long], full, short_pred, time_scale, paths[2])
    return paths, cmp


def _markdown(cmp: dict) -> str:
    v = cmp["validity_time_real_s"]
    lines = [
        "# Long creep holds: the card with and without them",
        "",
        f"Real time = micro time x {cmp['time_scale']:g}. Creep strain at the end of each long hold (one "
        "hour of real time, or earlier where the specimen crept to the end strain or failed): the micro "
        "run, the card fitted with the long holds and the short-time card fitted without them "
        "(relative differences to the micro run; a held-out level was fitted by neither).",
        "",
        "| stress (MPa) | hold end (real s) | micro | card | short-time card | held out |",
        "|---|---|---|---|---|---|",
    ]
    for r in cmp["holds"]:
        lines.append(
            f"| {r['stress_Pa'] / 1e6:.4g} | {r['end_time_real_s']:.4g} | {r['micro_strain']:.4g} | "
            f"{r['card_strain']:.4g} ({r['card_error']:+.1%}) | {r['short_card_strain']:.4g} "
            f"({r['short_card_error']:+.1%}) | {'yes' if r['held_out'] else 'no'} |"
        )
    lines += [
        "",
        f"[validity] time_s (real): card {v['card'][0]:.3g} to {v['card'][1]:.4g} s, short-time card "
        f"{v['short_card'][0]:.3g} to {v['short_card'][1]:.4g} s.",
        "",
    ]
    runs = cmp["runs"]
    if runs:
        checks = runs.get("density_checks") or [runs["density_check"]]  # folders before the ladder: one
        lines += [
            "## What the long holds cost",
            "",
            f"Density scaling against the real masses on a short hold ({checks[0]['reference']}), "
            f"tolerance {checks[0]['tolerance']:.0%} of the final strain:",
            "",
            "| factor | creep-curve difference | inertial number | check |",
            "|---|---|---|---|",
        ]
        for c in checks:
            if "difference" in c:
                lines.append(
                    f"| x{c['density_scaling']:g} | {c['difference']:.2%} | {c['inertial_number']:.2g} | "
                    f"{'passed' if c['passed'] else 'failed'} |"
                )
            else:
                lines.append(f"| {c['scaled']} | — | — | {c.get('why', 'not made')} |")
        lines += [
            "",
            f"The long holds ran with x{runs['density_scaling']:g} (the largest factor that passed, else "
            f"none), each asked to cover {runs['hold_real_s']:g} s real ({runs['hold_time_s']:g} s micro).",
            "",
            "| run | stress (MPa) | hold reached (real s) | ended by | final strain | steps | wall (s) | step (s) |",
            "|---|---|---|---|---|---|---|---|",
        ]
        for r in runs["runs"]:
            lines.append(
                f"| {r['name']} | {r['stress_Pa'] / 1e6:.4g} | {r['hold_reached_real_s']:.4g} | {r['ended_by']} | "
                f"{r['final_strain']:.4g} | {r['steps']:,} | {r['wall_seconds']:.0f} | "
                f"{r['dt_min_s']:.2g}–{r['dt_max_s']:.2g} |"
            )
        lines.append("")
    return "\n".join(lines)


def _plot(longs: list[Experiment], full, short_pred: dict, time_scale: float, path: Path) -> None:
    fig = figure(4.2 * len(longs), 3.4)
    axes = fig.subplots(1, len(longs), squeeze=False)
    for ax, e in zip(axes[0], longs):
        k = e.fit_end
        ax.plot(e.time[:k] * time_scale, e.axial_strain[:k] * 100, "k-", lw=1.5, label="micro")
        p = full.predictions[e.name]
        ax.plot(p.time * time_scale, p.axial_strain * 100, "C0--", label="card (with long holds)")
        q = short_pred[e.name]
        ax.plot(q.time * time_scale, q.axial_strain * 100, "C3:", lw=2, label="short-time card")
        ax.set_title(f"creep at {e.level / 1e6:.3g} MPa{' (held out)' if e.holdout else ''}", fontsize=10)
        ax.set_xlabel("real time (s)")
        ax.set_ylabel("axial strain (%)")
    axes[0][0].legend(fontsize=8)
    save_figure(fig, path, dpi=90)
