"""Figures of the pipeline's stages and its report (Markdown and self-contained HTML).

The report is built from the files the stages left in the output folder only (never from objects in
memory), so a run that reused every stage writes the same report as the run that made them. It is one
list of blocks rendered twice: ``report.md`` (figures linked by their path in the folder) and
``report.html`` (figures embedded as base64 PNG, no external file). Everything above
:data:`RUN_MARKER` depends only on the stages' results; the section below it (which stages ran or were
reused in this run, their wall times, the date) is the only part that changes from run to run.

Figures are built with ``matplotlib.figure.Figure`` (no pyplot state); every file is written atomically.
"""

from __future__ import annotations

import base64
import csv
import datetime as _dt
import html
import json
import math
import re
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import tomllib
from matplotlib.figure import Figure

from icebond.common.atomic import atomic_path, write_text

from ..kinds import CREEP, KINDS, RATE

RUN_MARKER = "<!-- run information below: it changes from run to run; everything above is the result -->"


# --- figures ---------------------------------------------------------------------------------------------


def _save(fig: Figure, path: Path) -> Path:
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=100)
    return Path(path)


def _read_csv(path: Path) -> dict[str, np.ndarray]:
    with open(path, newline="") as fh:
        rows = list(csv.reader(fh))
    head, body = rows[0], np.array(rows[1:], dtype=float).reshape(-1, len(rows[0]))
    return {h: body[:, k] for k, h in enumerate(head)}


def _frames(pvd: Path) -> list[Path]:
    sets = sorted(ET.parse(pvd).getroot().iter("DataSet"), key=lambda e: float(e.get("timestep", 0)))
    return [pvd.parent / e.get("file") for e in sets]


def micro_figures(folder: Path) -> list[Path]:
    """curve.png (the stress-strain curve of the micro stage's test) and, with VTK frames,
    agglomerate.png (the specimen before and after: x-z view, bonds, fragments)."""
    folder = Path(folder)
    c = _read_csv(folder / "curve.csv")
    s = json.loads((folder / "summary.json").read_text())
    fig = Figure(figsize=(6.4, 4.0), layout="constrained")
    ax = fig.subplots()
    ax.plot(c["strain"] * 100, c["stress_Pa"] / 1e6, "C0-", label="micro (bonded-particle model)")
    if s.get("peak_stress_Pa"):
        ax.plot([s["peak_strain"] * 100], [s["peak_stress_Pa"] / 1e6], "kv", label="peak")
    ax2 = ax.twinx()
    ax2.plot(c["strain"] * 100, c["broken_bonds"] / max(1, s["n_bonds"]) * 100, "C3:", label="broken bonds")
    ax2.set_ylabel("broken bonds (%)", color="C3")
    ax.set(
        xlabel="axial strain (%)",
        ylabel="axial stress (MPa)",
        title=f"{s['case']}: {s['n_particles']} particles, {s['n_bonds']} bonds",
    )
    ax.grid(True, alpha=0.3)
    ax.legend(loc="upper left", fontsize=8)
    out = [_save(fig, folder / "curve.png")]
    pvd = folder / "particles.pvd"
    if pvd.is_file():
        out.append(_agglomerate(folder, _frames(pvd), _frames(folder / "bonds.pvd")))
    return out


def _agglomerate(folder: Path, pframes: list[Path], bframes: list[Path]) -> Path:
    import pyvista as pv
    from matplotlib import colormaps
    from matplotlib.collections import LineCollection, PatchCollection
    from matplotlib.patches import Circle

    palette = [c for i, c in enumerate(colormaps["tab10"].colors) if i != 7]
    fig = Figure(figsize=(7.0, 4.6), layout="constrained")
    axes = fig.subplots(1, 2, sharex=True, sharey=True)
    limits = None
    for k, (ax, pf, bf) in enumerate(((axes[0], pframes[0], bframes[0]), (axes[1], pframes[-1], bframes[-1]))):
        cloud, net = pv.read(pf), pv.read(bf)
        x = np.asarray(cloud.points) * 1e3
        r = np.asarray(cloud.point_data["radius"]) * 1e3
        frag = np.asarray(cloud.point_data["fragment"])
        if limits is None:  # the specimen before loading, with a margin: both views show this
            pad = 0.6 * (x[:, 2].max() - x[:, 2].min() + 2 * r.max())
            cx = 0.5 * (x[:, 0].min() + x[:, 0].max())
            limits = ((cx - pad, cx + pad), (x[:, 2].min() - r.max() - 0.1 * pad, x[:, 2].max() + r.max() + 0.1 * pad))
        order = np.argsort(-x[:, 1])  # far (large y) first: the near particles are drawn over them
        if k == 0:
            colours = ["#c9d7e8"] * len(order)
        else:
            colours = ["lightgrey" if frag[i] < 0 else palette[frag[i] % len(palette)] for i in order]
        ax.add_collection(
            PatchCollection(
                [Circle((x[i, 0], x[i, 2]), r[i]) for i in order], facecolors=colours, edgecolors="0.3", linewidths=0.4
            )
        )
        lines = np.asarray(net.lines).reshape(-1, 3)[:, 1:] if net.n_lines else np.zeros((0, 2), int)
        if len(lines):
            ax.add_collection(
                LineCollection(
                    [[(x[i, 0], x[i, 2]), (x[j, 0], x[j, 2])] for i, j in lines], colors="C3", linewidths=0.8, alpha=0.8
                )
            )
        outside = int(
            np.sum(
                (x[:, 0] < limits[0][0])
                | (x[:, 0] > limits[0][1])
                | (x[:, 2] < limits[1][0])
                | (x[:, 2] > limits[1][1])
            )
        )
        if k == 0:
            title = f"before loading: {len(lines)} intact bonds"
        else:
            title = f"end: {len(lines)} intact bonds, fragments" + (
                f"\n({outside} particles out of view)" if outside else ""
            )
        ax.set(xlabel="x (mm)", title=title, xlim=limits[0], ylim=limits[1])
        ax.set_aspect("equal")
    axes[0].set_ylabel("z (mm)")
    return _save(fig, folder / "agglomerate.png")


def experiments_figure(folder: Path) -> Path:
    """overview.png: every micro curve of the virtual experiments (micro time)."""
    folder = Path(folder)
    data = json.loads((folder / "experiments.json").read_text())
    fig = Figure(figsize=(10.5, 3.8), layout="constrained")
    ax_r, ax_c, ax_x = fig.subplots(1, 3)
    rates = sorted({e[RATE.level_key] for e in data["experiments"] if e["kind"] == RATE.name and not e["confined"]})
    creeps = sorted({e[CREEP.level_key] for e in data["experiments"] if e["kind"] == CREEP.name})
    styles = ["-", "--", ":", "-.", (0, (1, 3))]
    labelled = set()
    for e in sorted(data["experiments"], key=lambda e: (e["kind"], e["name"])):
        c = _read_csv(folder / e["curve"])
        ls = styles[data["seeds"].index(e["seed"]) % len(styles)] if e["seed"] in data["seeds"] else "-"
        # one panel per kind: its curves in the units of this overview (%, ms, MPa)
        if e["kind"] == RATE.name:
            key = "confined" if e["confined"] else f"{e['strain_rate']:.4g} 1/s"
            col = "k" if e["confined"] else f"C{rates.index(e['strain_rate']) % 10}"
            ax_r.plot(
                c["axial_strain"] * 100,
                c["axial_stress_Pa"] / 1e6,
                color=col,
                ls=ls,
                label=None if key in labelled else key,
            )
        elif e["kind"] == CREEP.name:
            key = f"{e['stress_Pa'] / 1e6:.3g} MPa"
            ax_c.plot(
                c["time_s"] * 1e3,
                c["axial_strain"] * 100,
                color=f"C{creeps.index(e['stress_Pa']) % 10}",
                ls=ls,
                label=None if key in labelled else key,
            )
        else:
            key = f"strain {e['strain'] * 100:.3g} %"
            ax_x.plot(
                c["time_s"] * 1e3, c["axial_stress_Pa"] / 1e6, color="C4", ls=ls, label=None if key in labelled else key
            )
        labelled.add(key)
    ax_r.set(xlabel="axial strain (%)", ylabel="axial stress (MPa)", title="constant strain rate")
    ax_c.set(xlabel="micro time (ms)", ylabel="axial strain (%)", title="creep (servo-held stress)")
    ax_x.set(xlabel="micro time (ms)", ylabel="axial stress (MPa)", title="relaxation after a strain step")
    for ax in (ax_r, ax_c, ax_x):
        ax.grid(True, alpha=0.3)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=7)
    fig.suptitle(f"virtual experiments on {data['case']} (line style: packing seed)", fontsize=10)
    return _save(fig, folder / "overview.png")


def shaft_figure(folder: Path, summary: dict) -> Path:
    """shaft_summary.png: inner-wall convergence over time (FEM, elastic Lame, the deformation
    criterion's estimate, the allowable value) and the stresses across the wall (FEM at the end, Lame)."""
    from icebond.macro import design

    folder = Path(folder)
    m, d = summary["model"], summary["design"]
    a, b, p, E, nu = m["inner_radius"], m["outer_radius"], m["pressure"], summary["E_Pa"], summary["poisson"]
    conv = _read_csv(folder / "shaft" / "convergence.csv")
    prof = _read_csv(folder / "shaft" / "profile.csv")
    fig = Figure(figsize=(10.0, 4.0), layout="constrained")
    ax1, ax2 = fig.subplots(1, 2)
    t, u = conv["time_s"], conv["convergence_m"]
    later = t > 0
    ax1.plot(t[later], u[later] * 1e3, "C0-o", ms=3, label="FEM (card's law)")
    ax1.axhline(summary["lame_convergence_m"] * 1e3, color="C2", ls="--", label="Lamé, elastic (t = 0)")
    eq = d.get("equivalent_creep_law")
    if eq is not None and later.any():
        tt = np.geomspace(t[later][0], t[-1], 60)
        est = [design.convergence_estimate(a, b, p, E, nu, eq["A"], eq["n"], ti, eq["hardening"]) for ti in tt]
        ax1.plot(tt, np.asarray(est) * 1e3, "C1-.", label="Vyalov estimate (equivalent law)")
    ax1.axhline(d["allowable_convergence_m"] * 1e3, color="C3", ls=":", label="allowable convergence")
    ax1.set_xscale("log")
    ax1.set(
        xlabel="time (s)",
        ylabel="inner-wall convergence (mm)",
        title=f"a = {a:g} m, b = {b:g} m, p = {p / 1e6:.3g} MPa",
    )
    ax1.grid(True, alpha=0.3)
    ax1.legend(fontsize=7)
    r = prof["r_m"]
    k = p * b * b / (b * b - a * a)
    ax2.plot(r, prof["sigma_r_Pa"] / 1e6, "C0-", label="σ_r FEM (end)")
    ax2.plot(r, prof["sigma_theta_Pa"] / 1e6, "C1-", label="σ_θ FEM (end)")
    ax2.plot(r, prof["sigma_z_Pa"] / 1e6, "C4-", label="σ_z FEM (end)")
    ax2.plot(r, -k * (1 - a * a / r**2) / 1e6, "C0--", label="σ_r Lamé")
    ax2.plot(r, -k * (1 + a * a / r**2) / 1e6, "C1--", label="σ_θ Lamé")
    ax2.set(
        xlabel="r (m)",
        ylabel="stress (MPa, compression < 0)",
        title=f"stresses across the wall at t = {m['duration']:.4g} s",
    )
    ax2.grid(True, alpha=0.3)
    ax2.legend(fontsize=7)
    return _save(fig, folder / "shaft_summary.png")


# --- the document ------------------------------------------------------------------------------------------


def _g(v, digits: int = 4) -> str:
    if v is None:
        return "–"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    v = float(v)
    if not math.isfinite(v):
        return str(v)
    return f"{v:.{digits}g}"


def _pct(v) -> str:
    return "–" if v is None else f"{100 * float(v):.2f} %"


def _mpa(v) -> str:
    return "–" if v is None else f"{float(v) / 1e6:.4g} MPa"


def _mm(v) -> str:
    return "not reachable" if v is None else f"{float(v) * 1e3:.4g} mm"


def _m(v) -> str:
    return "not reachable (u > allowable for any thickness up to 50 a)" if v is None else f"{float(v):.4g} m"


class Doc:
    def __init__(self):
        self.blocks: list[tuple] = []

    def h(self, level: int, text: str):
        self.blocks.append(("h", level, text))

    def p(self, text: str):
        self.blocks.append(("p", text))

    def items(self, items: list[str]):
        self.blocks.append(("ul", items))

    def table(self, header: list[str], rows: list[list]):
        self.blocks.append(("table", header, [[str(c) for c in r] for r in rows]))

    def code(self, text: str, lang: str = ""):
        self.blocks.append(("code", lang, text.rstrip("\n")))

    def figures(self, figs: list[tuple[Path, str]]):
        self.blocks.append(("figs", [f for f in figs if Path(f[0]).is_file()]))

    def raw(self, text: str):
        self.blocks.append(("raw", text))


def _html_inline(text: str) -> str:
    parts = re.split(r"(`[^`]*`)", text)
    out = []
    for part in parts:
        if part.startswith("`") and part.endswith("`") and len(part) >= 2:
            out.append(f"<code>{html.escape(part[1:-1])}</code>")
        else:
            s = html.escape(part)
            s = re.sub(r"\*\*([^*]+)\*\*", r"<strong>\1</strong>", s)
            out.append(s)
    return "".join(out)


def render_md(doc: Doc, root: Path) -> str:
    lines: list[str] = []
    for b in doc.blocks:
        kind = b[0]
        if kind == "h":
            lines += ["#" * b[1] + " " + b[2], ""]
        elif kind == "p":
            lines += [b[1], ""]
        elif kind == "ul":
            lines += [f"- {it}" for it in b[1]] + [""]
        elif kind == "table":
            cell = lambda s: s.replace("|", "\\|").replace("\n", " ")
            lines += ["| " + " | ".join(map(cell, b[1])) + " |", "|" + "---|" * len(b[1])]
            lines += ["| " + " | ".join(map(cell, r)) + " |" for r in b[2]] + [""]
        elif kind == "code":
            lines += [f"```{b[1]}", b[2], "```", ""]
        elif kind == "figs":
            for path, caption in b[1]:
                rel = Path(path).relative_to(root).as_posix()
                lines += [f"![{caption}]({rel})", "", f"*{caption}* (`{rel}`)", ""]
        elif kind == "raw":
            lines += [b[1], ""]
    return "\n".join(lines).rstrip("\n") + "\n"


_CSS = """
body { font-family: -apple-system, "Segoe UI", Helvetica, Arial, sans-serif; max-width: 1100px;
       margin: 2em auto; padding: 0 1em; color: #1d232b; line-height: 1.45; }
h1 { border-bottom: 2px solid #2c5d8f; padding-bottom: .2em; }
h2 { border-bottom: 1px solid #c5ccd4; padding-bottom: .15em; margin-top: 1.8em; color: #2c5d8f; }
table { border-collapse: collapse; margin: .6em 0 1.2em; font-size: 90%; }
th, td { border: 1px solid #c5ccd4; padding: .25em .6em; text-align: left; vertical-align: top; }
th { background: #e8eef5; }
tr:nth-child(even) td { background: #f6f8fa; }
code { background: #eef1f4; padding: 0 .25em; border-radius: 3px; font-size: 90%; }
pre { background: #f4f6f8; border: 1px solid #d8dde3; padding: .7em; overflow-x: auto; font-size: 85%; }
pre code { background: none; padding: 0; }
.figs { display: flex; flex-wrap: wrap; gap: 1em; }
figure { margin: 0; flex: 1 1 460px; max-width: 100%; }
figure img { max-width: 100%; border: 1px solid #d8dde3; }
figcaption { font-size: 85%; color: #4a5561; }
"""


def render_html(doc: Doc, root: Path, title: str) -> str:
    out = [
        "<!DOCTYPE html>",
        '<html lang="en">',
        "<head>",
        '<meta charset="utf-8">',
        f"<title>{html.escape(title)}</title>",
        f"<style>{_CSS}</style>",
        "</head>",
        "<body>",
    ]
    for b in doc.blocks:
        kind = b[0]
        if kind == "h":
            out.append(f"<h{b[1]}>{_html_inline(b[2])}</h{b[1]}>")
        elif kind == "p":
            out.append(f"<p>{_html_inline(b[1])}</p>")
        elif kind == "ul":
            out.append("<ul>" + "".join(f"<li>{_html_inline(it)}</li>" for it in b[1]) + "</ul>")
        elif kind == "table":
            head = "".join(f"<th>{_html_inline(c)}</th>" for c in b[1])
            body = "".join("<tr>" + "".join(f"<td>{_html_inline(c)}</td>" for c in r) + "</tr>" for r in b[2])
            out.append(f"<table><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>")
        elif kind == "code":
            out.append(f"<pre><code>{html.escape(b[2])}</code></pre>")
        elif kind == "figs":
            figs = []
            for path, caption in b[1]:
                rel = Path(path).relative_to(root).as_posix()
                data = base64.b64encode(Path(path).read_bytes()).decode("ascii")
                figs.append(
                    f'<figure><img alt="{html.escape(caption)}" src="data:image/png;base64,{data}">'
                    f"<figcaption>{_html_inline(caption)} (<code>{html.escape(rel)}</code>)"
                    "</figcaption></figure>"
                )
            out.append('<div class="figs">' + "".join(figs) + "</div>")
        elif kind == "raw":
            out.append(b[1])
    out += ["</body>", "</html>", ""]
    return "\n".join(out)


# --- sections -----------------------------------------------------------------------------------------------


def _micro_section(doc: Doc, root: Path, case_toml: dict):
    folder = root / "micro"
    s = json.loads((folder / "summary.json").read_text())
    pk, ld = case_toml["packing"], case_toml["loading"]
    doc.h(2, "1. Micro: the agglomerate")
    doc.p(
        f"The base case `{s['case']}` (bonded-particle DEM, creep ice bonds of Chan et al. 2022): every "
        "virtual experiment runs on this agglomerate with its own packing seed. The micro stage loads "
        f"packing seed {pk.get('seed', 0)} once at the base rate to show the specimen and its failure."
    )
    rate = ld["punch_velocity"] / pk["specimen_height"]
    doc.table(
        ["quantity", "value"],
        [
            [
                "specimen (diameter × height)",
                f"{pk['specimen_diameter'] * 1e3:.4g} mm × {pk['specimen_height'] * 1e3:.4g} mm",
            ],
            ["particles / bonds", f"{s['n_particles']} / {s['n_bonds']}"],
            ["particle diameter, porosity", f"{_g(pk.get('particle_diameter', 0) * 1e3)} mm, {_g(pk.get('porosity'))}"],
            ["punch velocity (strain rate, micro time)", f"{_g(ld['punch_velocity'])} m/s ({_g(rate)} 1/s)"],
            ["Young's modulus", _mpa(s.get("youngs_modulus_Pa"))],
            ["peak stress at strain", f"{_mpa(s.get('peak_stress_Pa'))} at {_pct(s.get('peak_strain'))}"],
            [
                "behaviour",
                f"{s.get('behaviour')} ({s.get('n_broken_bonds')} bonds broken, {s.get('n_fragments')} "
                f"fragment(s), {s.get('loose_particles')} loose particles)",
            ],
        ],
    )
    doc.figures(
        [
            (folder / "curve.png", "micro stress-strain curve of the base case (micro time)"),
            (
                folder / "agglomerate.png",
                "the agglomerate before loading (bonds in red) and at the end "
                "(colour: fragment of the intact-bond network, grey: loose)",
            ),
        ]
    )


def _experiments_section(doc: Doc, root: Path, holdout: set):
    folder = root / "experiments"
    data = json.loads((folder / "experiments.json").read_text())
    doc.h(2, "2. Virtual experiments")
    kinds = {}
    for e in data["experiments"]:
        key = (e["kind"], bool(e["confined"]), e.get("strain_rate") or e.get("stress_Pa") or e.get("strain"))
        kinds.setdefault(key, []).append(e)
    doc.p(
        f"{len(data['experiments'])} micro runs ({'quick' if data.get('quick') else 'full'} set, packing seeds "
        f"{', '.join(map(str, data['seeds']))}) on `{data['case']}`, run as a task farm "
        f"(`icebond coupling experiments`); times are micro (accelerated) times. Base strain rate "
        f"{_g(data['base_strain_rate'])} 1/s; the creep levels are fractions of the slowest rate's mean peak "
        f"({_mpa(data['peak_stress_slowest_Pa'])})."
    )
    rows = []
    for (kind, confined, lev), exps in sorted(kinds.items(), key=lambda kv: (kv[0][0], kv[0][1], kv[0][2])):
        held = any(e["name"] in holdout for e in exps)
        rows.append(
            [
                kind + (" (confined)" if confined else ""),
                KINDS[kind].level_text(lev),
                len(exps),
                "held out" if held else "fitted",
            ]
        )
    doc.table(["test", "level", "runs (seeds)", "in the fit"], rows)
    if data.get("failed"):
        doc.p(f"**Failed runs** (left out of the fit): {', '.join(data['failed'])}.")
    doc.figures([(folder / "overview.png", "all micro curves of the virtual experiments")])


def _fit_section(doc: Doc, root: Path, card: dict):
    folder = root / "fit"
    ex = card
    prov = ex.get("provenance", {})
    doc.h(2, "3. Fit: the material card")
    doc.p(
        f"Law `{card['law']}` fitted to the pooled seeds (`icebond coupling fit`), converted to real time "
        f"with the time scale S = {_g(prov.get('time_scale', 1.0))} (micro time is accelerated: times × S, "
        "rates ÷ S). The card is `fit/card.toml` (and `fit/card.json`)."
    )
    el = card["elastic"]
    rows = [["Young's modulus E (glassy)", _mpa(el["youngs_modulus"])], ["Poisson's ratio ν", _g(el["poisson"])]]
    if "strength" in card:
        st = card["strength"]
        rows += [
            [
                "strength σ_f = σ_0 (rate/rate_0)^k",
                f"σ_0 = {_mpa(st['sigma_0'])}, rate_0 = {_g(st['rate_0'])} 1/s, k = {_g(st['k'])}",
            ]
        ]
    if "norton" in card:
        no = card["norton"]
        rows += [["Norton dashpot", ", ".join(f"{k} = {_g(v)}" for k, v in no.items())]]
    doc.table(["parameter (real time)", "value"], rows)
    if "branches" in card:
        br = card["branches"]
        m = len(br["weights"])
        per = lambda v: list(v) if isinstance(v, list) else [v] * m
        cols = zip(br["weights"], br["rates"], per(br["n"]), per(br.get("hardening", 0.0)))
        rows = [[i + 1, _g(w), f"{_g(a)} 1/s", _g(n), _g(al)] for i, (w, a, n, al) in enumerate(cols)]
        doc.p("Branches (ds_i/dt = dε/dt − a_i |s_i|^n_i p_i^(−α_i), stress E Σ w_i s_i plus the equilibrium spring):")
        doc.table(["branch", "weight w_i", "rate a_i", "n_i", "α_i (hardening)"], rows)
    if "prony" in card:
        pr = card["prony"]
        doc.table(
            ["Prony term", "weight", "time (s)"],
            [[i + 1, _g(g), _g(t)] for i, (g, t) in enumerate(zip(pr.get("shear_weights", []), pr.get("times", [])))],
        )
    fe = ex.get("fit_error", {})
    doc.h(3, "Fit errors (fitted experiments)")
    doc.p(f"Metric: {fe.get('metric', '')}. Worst: {_pct(fe.get('max'))}.")
    doc.table(["experiment", "relative RMS"], [[k, _pct(v)] for k, v in sorted(fe.get("experiments", {}).items())])
    h = ex.get("holdout", {})
    doc.h(3, "Hold-out errors (experiments the fit did not see)")
    verdict = ("within" if h.get("within_target") else "ABOVE") if "within_target" in h else "not judged"
    doc.p(
        f"Target: relative RMS ≤ {_pct(h.get('target_rms'))}; worst {_pct(h.get('max_rms'))}: **{verdict}** the "
        "target." + "".join(f" Note: {n}" for n in h.get("notes", []))
    )
    rows = []
    for name, r in sorted(h.get("results", {}).items()):
        rows.append(
            [
                name,
                _pct(r.get("rms_error")),
                _pct(r.get("strength_error")) if "strength_error" in r else "–",
                _pct(r.get("time_error")) if "time_error" in r else "–",
            ]
        )
    doc.table(["experiment", "relative RMS", "strength error", "creep-time error"], rows)
    _uncertainty_section(doc, ex.get("uncertainty", {}), card)
    val = ex.get("validity", {})
    doc.h(3, "Validity (real time)")
    doc.table(
        ["range", "from", "to"],
        [[k, _g(v[0]), _g(v[1])] for k, v in val.items() if isinstance(v, list) and len(v) == 2]
        + [[k, _g(v), ""] for k, v in val.items() if not isinstance(v, list)],
    )
    core = {k: card[k] for k in ("law", "elastic", "prony", "norton", "branches", "strength") if k in card}
    import tomli_w

    doc.p("The card's law (the whole card, with uncertainty, errors, validity and provenance, is in `fit/card.toml`):")
    doc.code(tomli_w.dumps(core), "toml")
    plots = sorted((folder / "plots").glob("*.png"))
    caption = {
        "spectrum.png": "relaxation spectrum and modulus of the card and of each seed's fit",
        "seeds.png": "each seed's parameters relative to the card's",
        "strength.png": "micro peaks and the fitted rate-dependent strength",
    }
    doc.figures([(p, caption.get(p.name) or _group_caption(p.stem)) for p in plots])


def _uncertainty_section(doc: Doc, unc: dict, card: dict) -> None:
    """The seed-to-seed spread: each seed fitted alone against the card (the fit to all seeds), E(t) at the
    fitted times first - the quantity the data determine - then the seed fits' glassy modulus E(0+)."""
    if "per_seed" not in unc:
        if unc.get("note"):
            doc.h(3, "Uncertainty (seed to seed)")
            doc.p(unc["note"] + ".")
        return
    doc.h(3, "Uncertainty (seed to seed)")
    seeds = unc.get("seeds", [])
    doc.p(
        "Each seed's experiments fitted alone, against the card (one fit to all seeds together). The data "
        "constrain E(t) over the fitted times, least at the shortest one, which only the first samples of the "
        "fastest test reach; a seed fit's glassy modulus E(0+) includes branches faster than any fitted time, "
        "which one seed's data alone may leave undetermined, so it can scatter far more than the card's "
        "(`[uncertainty]` of `fit/card.toml`, with `quantity` saying so)."
    )
    rows = []
    ef = unc.get("youngs_modulus_fitted_times")
    if ef:
        for j, t in enumerate(ef["times"]):
            rows.append(
                [f"E(t = {_g(t)} s)", _mpa(ef["card_Pa"][j])]
                + [_mpa(v[j]) for v in ef["per_seed_Pa"]]
                + [f"{_mpa(ef['mean_Pa'][j])} ± {_mpa(ef['std_Pa'][j])}"]
            )
    per = unc["per_seed"]
    labels = {
        "youngs_modulus": "glassy E(0+)",
        "poisson": "ν",
        "sigma_0": "strength σ_0",
        "n": "mean n",
        "hardening": "mean α",
    }
    for key, label in labels.items():
        if key in per:
            fmt = _mpa if key in ("youngs_modulus", "sigma_0") else _g
            card_v = {
                "youngs_modulus": card["elastic"]["youngs_modulus"],
                "poisson": card["elastic"]["poisson"],
                "sigma_0": card.get("strength", {}).get("sigma_0"),
            }.get(key)
            rows.append(
                [label, fmt(card_v) if card_v is not None else "–"]
                + [fmt(v) for v in per[key]]
                + [f"{fmt(unc['mean'][key])} ± {fmt(unc['std'][key])}"]
            )
    doc.table(["quantity", "card"] + [f"seed {s}" for s in seeds] + ["seed fits: mean ± std"], rows)


def _group_caption(stem: str) -> str:
    """The caption of a fit figure exp_<kind>_<level>[_confined] (coupling.report names them so)."""
    m = re.fullmatch(rf"exp_({'|'.join(KINDS)})_([^_]+)(_confined)?", stem)
    if m is None:
        return stem
    kind, lev, confined = m.group(1), float(m.group(2)), bool(m.group(3))
    what = KINDS[kind].caption(lev)
    return f"{what}{' (confined)' if confined else ''}: micro curves (solid) and the card (dashed), micro time"


def design_verdict(s: dict) -> str:
    """One sentence: does this wall meet the deformation criterion, and what thickness does it ask for."""
    m, d = s["model"], s["design"]
    thick, u, allow = m["outer_radius"] - m["inner_radius"], s["convergence_end_m"], d["allowable_convergence_m"]
    need = d.get("deformation_criterion_thickness_m")
    within = u <= allow
    head = (
        f"the {_g(thick)} m wall converges {_mm(u)} in {_g(m['duration'])} s, "
        f"{'within' if within else 'beyond'} the allowable {_mm(allow)}"
    )
    if need is None:
        return (
            head + "; no thickness up to 50 times the inner radius meets the deformation criterion: the "
            "allowable convergence is below what the pressure causes at any thickness."
        )
    return (
        head + f"; the deformation criterion (stationary estimate) asks for at least {_m(need)}, "
        f"{'less' if need <= thick else 'more'} than this wall's."
    )


def _macro_section(doc: Doc, root: Path, s: dict):
    m, d, v = s["model"], s["design"], s["validity"]
    doc.h(2, "4. Macro: frozen shaft wall")
    doc.p(
        "Frozen wall a ≤ r ≤ b around an unsupported shaft, earth pressure p on r = b, plane strain (quarter "
        "annulus, P2 elements), the card's law, implicit creep steps (`macro.shaft.run_shaft`)."
    )
    doc.table(
        ["input", "value", "why"],
        [
            ["inner radius a / outer radius b", f"{_g(m['inner_radius'])} m / {_g(m['outer_radius'])} m", "[macro]"],
            ["earth pressure p", _mpa(m["pressure"]), s["pressure_note"]],
            ["duration", f"{_g(m['duration'])} s", s["duration_note"]],
            ["mesh", f"{m['radial_elements']} × {m['angular_elements']} P{m['order']} elements", "[macro]"],
        ],
    )
    doc.p(
        f"Validity: {'the run stayed inside' if v['within_validity'] else 'OUTSIDE'} the card's fitted range "
        f"(largest von Mises stress {_mpa(v['max_von_mises_Pa'])}, largest equivalent strain "
        f"{_pct(v['max_equivalent_strain'])})." + "".join(f" Warning: {w}." for w in v["warnings"])
    )
    doc.h(3, "Result next to the closed forms")
    rows = [
        [
            "inner-wall convergence at t = 0",
            _mm(s["convergence_t0_m"]),
            f"Lamé (elastic, plane strain, glassy E): {_mm(s['lame_convergence_m'])}",
        ],
        [
            f"inner-wall convergence at t = {_g(m['duration'])} s",
            _mm(s["convergence_end_m"]),
            f"deformation-criterion estimate (Vyalov, stationary field): {_mm(d.get('estimate_convergence_m'))}",
        ],
        [
            "hoop stress at the inner wall, end",
            _mpa(s["sigma_theta_inner_end_Pa"]),
            f"Lamé (elastic): {_mpa(s['lame_sigma_theta_inner_Pa'])}",
        ],
    ]
    doc.table(["quantity", "FEM", "classic"], rows)
    thick = m["outer_radius"] - m["inner_radius"]
    rows = []
    if "lame_clapeyron_thickness_m" in d:
        rows.append(
            [
                "Lamé–Clapeyron (elastic, strength σ at the design rate)",
                _m(d["lame_clapeyron_thickness_m"]),
                f"σ = {_mpa(d['design_strength_Pa'])} at {_g(d['design_rate_per_s'])} 1/s",
            ]
        )
        rows.append(["Domke (plastic)", _m(d["domke_thickness_m"]), "same strength"])
    rows.append(
        [
            "deformation criterion (Vyalov): u(a, t) ≤ allowable",
            _m(d.get("deformation_criterion_thickness_m")),
            f"allowable convergence {_mm(d['allowable_convergence_m'])} after {_g(m['duration'])} s",
        ]
    )
    doc.p(f"Required wall thickness by the classic design formulas, next to this wall's b − a = {_g(thick)} m:")
    doc.table(["formula", "required thickness", "with"], rows)
    doc.p(f"**Verdict:** {design_verdict(s)}")
    eq = d.get("equivalent_creep_law")
    if eq is not None:
        doc.p(
            f"The deformation criterion uses the power-hardening law fitted to the card's own creep curves "
            f"(A = {_g(eq['A'])}, n = {_g(eq['n'])}, α = {_g(eq['hardening'])}; RMS "
            f"{_pct(eq['rms_relative_error'])} on them)."
        )
    doc.figures([(root / "macro" / "shaft_summary.png", "shaft: convergence over time and stresses across the wall")])


def build_report(root: Path, config_text: str, config_source: str, run: dict) -> tuple[Path, Path]:
    """Write root/report.md and root/report.html from the stage folders; `run` holds the run
    information (stage records, which ran, which were reused, the total wall time)."""
    root = Path(root)
    card = tomllib.loads((root / "fit" / "card.toml").read_text())
    macro = json.loads((root / "macro" / "macro.json").read_text())
    case_toml = tomllib.loads((root / "micro" / "case.toml").read_text())
    holdout = set(card.get("holdout", {}).get("experiments", []))
    doc = Doc()
    title = "icebond pipeline: micro agglomerate → material card → frozen shaft wall"
    doc.h(1, title)
    d = macro["design"]
    doc.p(
        f"Micro virtual experiments on `{case_toml.get('name')}`, a `{card['law']}` card fitted to them "
        f"(hold-out worst {_pct(card.get('holdout', {}).get('max_rms'))}), and a frozen shaft wall "
        f"a = {_g(macro['model']['inner_radius'])} m, b = {_g(macro['model']['outer_radius'])} m under "
        f"{_mpa(macro['model']['pressure'])} for {_g(macro['model']['duration'])} s: inner-wall convergence "
        f"{_mm(macro['convergence_end_m'])} (FEM) against {_mm(d.get('estimate_convergence_m'))} (Vyalov "
        "estimate)."
    )
    doc.h(2, "Configuration")
    doc.p(
        f"Read from: {config_source} (resolved; keys: `icebond pipeline --help` and the docstring of "
        "`icebond.coupling.pipeline`)."
    )
    doc.code(config_text, "toml")
    _micro_section(doc, root, case_toml)
    _experiments_section(doc, root, holdout)
    _fit_section(doc, root, card)
    _macro_section(doc, root, macro)
    doc.h(2, "5. Files")
    pvds = sorted(
        p.relative_to(root).as_posix()
        for p in root.rglob("*.pvd")
        if not any(part.startswith(".") for part in p.relative_to(root).parts)
    )
    doc.p("Open in ParaView (File > Open, the .pvd series):")
    doc.items([f"`{p}`" for p in pvds])
    doc.items(
        [
            "`fit/card.toml`, `fit/card.json`: the material card; `fit/plots/report.txt`: the fit's numbers",
            "`micro/`: the base case (`case.toml`) and its compression test (`curve.csv`, `summary.json`)",
            "`experiments/experiments.json` and `experiments/runs/*/`: the virtual experiments",
            "`macro/macro.json`, `macro/shaft/`: the shaft model, its curves, `design.json`",
            "`stages.json`: the hash of each stage's inputs; `log.txt`: everything printed",
        ]
    )
    doc.raw(RUN_MARKER)
    doc.h(2, "Run information (changes from run to run)")
    rows = [
        [
            name,
            rec["inputs_sha256"][:12],
            "ran" if name in run["ran"] else "reused",
            f"{rec.get('wall_seconds', float('nan')):.1f} s",
            rec.get("finished", ""),
        ]
        for name, rec in run["stages"].items()
    ]
    doc.table(["stage", "inputs hash", "this run", "wall time when it ran", "finished"], rows)
    doc.p(
        f"This run: {run['wall_seconds']:.1f} s wall time, finished "
        f"{_dt.datetime.now(_dt.timezone.utc).isoformat(timespec='seconds')}"
        + (f", forced from stage `{run['from']}`" if run.get("from") else "")
        + "."
    )
    md = write_text(root / "report.md", render_md(doc, root))
    page = write_text(root / "report.html", render_html(doc, root, title))
    return md, page
