"""Judge a paper campaign (`icebond micro paper --out DIR`) against Chan et al. (2022), from its files.

``evaluate(DIR)`` returns one verdict per checkable statement of ``micro/paper/paper.toml``
(``[[statements]]``: id, section, claim, check function, bands in ``args``, likely reason when icebond
differs). ``write_report(DIR)`` writes ``DIR/report.md`` and PNG figures in ``DIR/figures/``.

Only the campaign's files are read (table.csv, campaign.json, per case summary.json, curve.csv,
timestep.csv, particles.pvd) and no simulation code is imported, so a report can be regenerated from a
copied folder. ``DIR/creep_MPa/`` (same layout) is the second reading of the creep law, sigma in MPa.

Strength of a specimen = its breakage stress, or for one that did not fail in any seed the peak stress up
to the end strain (a lower bound, marked "n.f."). Several seeds: numbers are the table's means (``_std``
columns for error bars), the behaviour class is the most common one over the seeds, fragment proxies are
seed means.
"""

from __future__ import annotations

import csv
import functools
import json
import math
import os
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from icebond.common.atomic import atomic_path, figure, save_figure

from ..output import write_atomic
from .presets import MATERIALS, RATES, SATURATIONS, paper_data, scaled_porosity

__all__ = ["evaluate", "write_report", "compare_readings", "load_campaign", "load_cell_flags", "CHECKS"]

MPA_FOLDER = "creep_MPa"
_paper = functools.lru_cache(maxsize=1)(paper_data)  # parsed once; read-only here
RATE_LABEL = {"high": "HS", "low": "LS"}


def _float(v) -> float:
    try:
        return float(v) if v not in (None, "") else math.nan
    except (TypeError, ValueError):
        return math.nan


def _mean(vals) -> float:
    vals = [v for v in (_float(v) for v in vals) if math.isfinite(v)]
    return float(np.mean(vals)) if vals else math.nan


@dataclass
class CaseResult:
    material: str
    rate: str
    saturation: int
    row: dict  # table.csv row (strings), or one built from the summaries
    summaries: list[dict] = field(default_factory=list)  # one per seed
    folders: list[Path] = field(default_factory=list)  # run folder per seed

    @property
    def name(self) -> str:
        return f"{self.material}_{self.rate}_{self.saturation}"

    def num(self, key) -> float:
        return _float(self.row.get(key))

    @property
    def failed(self) -> bool:
        return math.isfinite(self.num("breakage_stress_Pa"))

    @property
    def peak(self) -> float:
        return _mean(s.get("peak_stress_Pa") for s in self.summaries)

    def value(self, q: str) -> float:
        if q == "E":
            return self.num("youngs_modulus_Pa")
        return self.num("breakage_stress_Pa") if self.failed else self.peak

    def std(self, q: str) -> float:
        if q == "E":
            return self.num("youngs_modulus_Pa_std")
        if self.failed:
            return self.num("breakage_stress_Pa_std")
        peaks = [_float(s.get("peak_stress_Pa")) for s in self.summaries]
        return float(np.std(peaks)) if len(peaks) > 1 else math.nan

    def behaviours(self) -> list[str]:
        seen = [s["behaviour"] for s in self.summaries if s.get("behaviour")]
        return seen or ([self.row["behaviour"]] if self.row.get("behaviour") else [])

    @property
    def behaviour(self) -> str:
        seen = self.behaviours()
        return max(seen, key=seen.count) if seen else ""  # ties: the earliest seed's class

    def fragments(self) -> tuple[float, float, float]:
        """Seed means of (largest fraction, second-largest fraction, pieces detached from the largest)."""
        largest, second, detached = [], [], []
        for s in self.summaries:
            sizes, n = s.get("fragment_sizes") or [], _float(s.get("n_particles"))
            largest.append(s.get("largest_fragment_fraction", sizes[0] / n if sizes else 0.0))
            second.append(sizes[1] / n if len(sizes) > 1 else 0.0)
            detached.append(max(len(sizes) - 1, 0) + int(s.get("loose_particles") or 0))
        return _mean(largest), _mean(second), _mean(detached)


@dataclass
class Campaign:
    folder: Path
    meta: dict
    header: list[str]
    rows: list[dict]
    cases: dict[str, CaseResult]

    @property
    def sand_scale(self) -> float:
        return _float(self.meta.get("sand_scale", 1.0)) or 1.0

    def get(self, material, rate, saturation) -> CaseResult | None:
        return self.cases.get(f"{material}_{rate}_{int(saturation)}")


def _run_folders(d: Path) -> list[Path]:
    seeds = sorted((p for p in d.glob("seed*") if p.is_dir() and p.name[4:].isdigit()), key=lambda p: int(p.name[4:]))
    return seeds or ([d] if (d / "summary.json").exists() else [])


def _row_from_summaries(summaries: list[dict]) -> dict:
    row = {
        k: _mean(s.get(k) for s in summaries)
        for k in ("n_particles", "n_bonds", "youngs_modulus_Pa", "breakage_stress_Pa", "largest_fragment_fraction")
    }
    row["behaviour"] = summaries[0].get("behaviour", "")
    return row


def load_campaign(folder) -> Campaign | None:
    """The campaign in `folder`, or None where nothing of one is there."""
    folder = Path(folder)
    if not folder.is_dir():
        return None
    meta = json.loads((folder / "campaign.json").read_text()) if (folder / "campaign.json").exists() else {}
    header, rows = [], []
    if (folder / "table.csv").exists():
        with open(folder / "table.csv", newline="") as fh:
            reader = csv.DictReader(fh)
            header, rows = list(reader.fieldnames or []), list(reader)
    by_name = {f"{r['material']}_{r['rate']}_{int(float(r['saturation']))}": r for r in rows}
    cases = {}
    for m in MATERIALS:
        for r in RATES:
            for s in SATURATIONS:
                name = f"{m}_{r}_{s}"
                folders = _run_folders(folder / name)
                summaries = [
                    json.loads((f / "summary.json").read_text()) for f in folders if (f / "summary.json").exists()
                ]
                if name in by_name or summaries:
                    cases[name] = CaseResult(
                        m, r, s, by_name.get(name) or _row_from_summaries(summaries), summaries, folders
                    )
    if not (meta or rows or cases):
        return None
    return Campaign(folder, meta, header, rows, cases)


# ---- checks: each returns (paper, icebond, verdict) ------------------------------------------------

CHECKS = {}


def _check(fn):
    CHECKS[fn.__name__] = fn
    return fn


def _mpa(v: float) -> str:
    return f"{v / 1e6:.3g} MPa"


def _show(case: CaseResult, q: str) -> str:
    v = case.value(q)
    return f"{_mpa(v)}{'' if q == 'E' or case.failed else ' n.f.'}"


def _verdict(oks: list[bool]) -> str:
    return "not run" if not oks else ("agrees" if all(oks) else "differs")


def _with_missing(text: str, missing: list[str]) -> str:
    return text + (f"; not run: {', '.join(missing)}" if missing else "")


def _pairs(c: Campaign, q, pick, keys):
    """(key, case_a, case_b) for each key whose two cases exist with finite values; missing names."""
    found, missing = [], []
    for k in keys:
        a, b = pick(k)
        if a is None or b is None or not (math.isfinite(a.value(q)) and math.isfinite(b.value(q))):
            missing.append("_".join(map(str, k)) if isinstance(k, tuple) else str(k))
        else:
            found.append((k, a, b))
    return found, missing


def _rate_pairs(c, q, saturation, materials):
    return _pairs(c, q, lambda m: (c.get(m, "high", saturation), c.get(m, "low", saturation)), materials)


def _rate_check(c, q, saturation, materials, ok, paper):
    found, missing = _rate_pairs(c, q, saturation, materials)
    oks = [ok(h.value(q) / l.value(q)) for _, h, l in found]
    text = "; ".join(f"{m}: HS {_show(h, q)} / LS {_show(l, q)} = x{h.value(q) / l.value(q):.2f}" for m, h, l in found)
    return paper, _with_missing(text, missing), _verdict(oks)


@_check
def check_rate_increase(c, quantity, saturation, materials):
    return _rate_check(c, quantity, saturation, materials, lambda x: x > 1.0, "HS > LS")


@_check
def check_rate_insensitive(c, quantity, saturation, materials, band):
    return _rate_check(c, quantity, saturation, materials, lambda x: abs(x - 1.0) <= band, f"HS/LS within 1 ± {band:g}")


@_check
def check_rate_not_increase(c, quantity, saturation, materials, band):
    return _rate_check(c, quantity, saturation, materials, lambda x: x <= 1.0 + band, f"HS/LS <= {1 + band:g}")


@_check
def check_extreme(c, material, saturation, lowest):
    parts, oks, missing = [], [], []
    for r in RATES:
        vals = {
            m: k.value("strength")
            for m in MATERIALS
            if (k := c.get(m, r, saturation)) and math.isfinite(k.value("strength"))
        }
        if material not in vals or len(vals) < 2:
            missing.append(f"{material}_{r}_{saturation}")
            continue
        pick = (min if lowest else max)(vals, key=vals.get)
        oks.append(pick == material)
        parts.append(
            f"{RATE_LABEL[r]}: {pick} {_mpa(vals[pick])}"
            + ("" if pick == material else f" ({material} {_mpa(vals[material])})")
        )
    word = "lowest" if lowest else "highest"
    return f"{material} {word} at HS and LS", _with_missing(f"{word}: " + "; ".join(parts), missing), _verdict(oks)


def _saturation_pairs(c, q):
    keys = [(m, r) for m in MATERIALS for r in RATES]
    return _pairs(c, q, lambda k: (c.get(*k, 75), c.get(*k, 100)), keys)


def _range(vals) -> str:
    return f"{min(vals):.2f}–{max(vals):.2f}" if vals else "–"


@_check
def check_saturation_weaker(c):
    found_e, miss_e = _saturation_pairs(c, "E")
    found_s, miss_s = _saturation_pairs(c, "strength")
    has_s = {k for k, _, _ in found_s}
    oks, bad, re_, rs_ = [], [], [], []
    for k, a, b in (t for t in found_e if t[0] in has_s):
        re_.append(a.value("E") / b.value("E"))
        rs_.append(a.value("strength") / b.value("strength"))
        oks.append(re_[-1] < 1 and rs_[-1] < 1)
        if not oks[-1]:
            bad.append(f"{k[0]} {RATE_LABEL[k[1]]}: E x{re_[-1]:.2f}, strength x{rs_[-1]:.2f}")
    text = f"75/100 over {len(oks)} pairs: E x{_range(re_)}, strength x{_range(rs_)}"
    text += ("; not weaker: " + "; ".join(bad)) if bad else ""
    return ("E75 < E100 and strength75 < strength100", _with_missing(text, sorted(set(miss_e + miss_s))), _verdict(oks))


@_check
def check_saturation_strength_drop(c, bond_volume_ratio):
    found_e, _ = _saturation_pairs(c, "E")
    found_s, missing = _saturation_pairs(c, "strength")
    e_by = {k: a.value("E") / b.value("E") for k, a, b in found_e}
    oks, bad, rs_ = [], [], []
    for k, a, b in found_s:
        if k not in e_by:
            continue
        rs = a.value("strength") / b.value("strength")
        rs_.append(rs)
        oks.append(rs < e_by[k] and rs < bond_volume_ratio)
        if not oks[-1]:
            bad.append(f"{k[0]} {RATE_LABEL[k[1]]}: strength x{rs:.2f} vs E x{e_by[k]:.2f}")
    text = f"strength 75/100 x{_range(rs_)} over {len(rs_)} pairs" + ("; " + "; ".join(bad) if bad else "")
    return f"strength ratio < E ratio and < {bond_volume_ratio:g}", _with_missing(text, missing), _verdict(oks)


def _expected_count(c: Campaign, material, saturation, what) -> float:
    """The paper's count, for a shrunk sand specimen scaled by volume and solid fraction."""
    d = _paper()
    n = d["counts"][material][what][str(saturation)]
    s = c.sand_scale if material == "sand" else 1.0
    if s == 1.0:
        return float(n)
    m, sp = d["materials"][material], d["specimen"]
    phi = scaled_porosity(m["porosity"], m["particle_diameter"], sp["diameter"], sp["height"], s)
    return n * s**3 * (1.0 - phi) / (1.0 - m["porosity"])


@_check
def check_counts(c, what, band):
    key = f"n_{what}"
    oks, bad, missing = [], [], []
    for name, k in c.cases.items():
        n = k.num(key)
        if not math.isfinite(n):
            missing.append(name)
            continue
        ref = _expected_count(c, k.material, k.saturation, what)
        oks.append(abs(n / ref - 1.0) <= band)
        if not oks[-1]:
            bad.append(f"{name} {n:.0f} vs {ref:.0f} ({100 * (n / ref - 1):+.0f} %)")
    text = f"{sum(oks)}/{len(oks)} within ±{100 * band:g} %" + ("; " + "; ".join(bad) if bad else "")
    d = _paper()["counts"]
    paper = (
        f"≈{d['polyethylene'][what]['100']}/{d['polyethylene'][what]['75']} (100/75 %), sand "
        f"≈{d['sand'][what]['100']}/{d['sand'][what]['75']}"
    )
    if c.sand_scale != 1.0:
        paper += f" (sand x{c.sand_scale:g}: scaled)"
    return paper, text, _verdict(oks)


@_check
def check_table2(c, saturation, rate, surface):
    d = _paper()
    row = next(t for t in d["table2"] if (t["saturation"], t["rate"], t["surface"]) == (saturation, rate, surface))
    parts, oks, missing = [], [], []
    for m in (m for m in MATERIALS if d["surface"][m] == surface):
        k = c.get(m, rate, saturation)
        if k is None or not k.behaviour:
            missing.append(f"{m}_{rate}_{saturation}")
            continue
        seen = k.behaviours()
        oks.append(k.behaviour in row["accepted"])
        tally = f" ({seen.count(k.behaviour)}/{len(seen)} seeds)" if len(seen) > 1 else ""
        parts.append(f"{m}: {k.behaviour}{tally}")
    return f"{row['text']} → {' / '.join(row['accepted'])}", _with_missing("; ".join(parts), missing), _verdict(oks)


@_check
def check_fracture(c, saturation, large_piece, main_body):
    parts, oks, missing = [], [], []
    for m in MATERIALS:
        k = c.get(m, "high", saturation)
        if k is None or not k.summaries:  # the fragment sizes are only in the summaries
            missing.append(f"{m}_high_{saturation}")
            continue
        largest, second, detached = k.fragments()
        if saturation == 100:
            oks.append(second >= large_piece)
        else:
            oks.append(largest >= main_body and second < large_piece and detached > 0)
        parts.append(f"{m}: largest {largest:.2f}, 2nd {second:.3f}, {detached:.0f} detached")
    paper = (
        f"2nd-largest fragment >= {large_piece:g} of particles"
        if saturation == 100
        else f"largest >= {main_body:g}, 2nd-largest < {large_piece:g}, pieces detached"
    )
    return paper, _with_missing("; ".join(parts), missing), _verdict(oks)


def load_cell_flags(c: Campaign) -> list[tuple[str, float, bool]]:
    """(case, strength, above the 8 mm mould's limit too) for each strength above the 10 mm limit."""
    lc = _paper()["load_cell"]
    return [
        (name, k.value("strength"), k.value("strength") > lc["max_stress_8mm_Pa"])
        for name, k in c.cases.items()
        if k.value("strength") > lc["max_stress_10mm_Pa"]
    ]


@_check
def check_load_cell(c):
    lc = _paper()["load_cell"]
    vals = [v for k in c.cases.values() if math.isfinite(v := k.value("strength"))]
    flags = load_cell_flags(c)
    if flags:
        text = f"{len(flags)} above: " + "; ".join(f"{n} {_mpa(v)}" for n, v, _ in flags)
    else:
        text = f"none above (max {_mpa(max(vals))})" if vals else ""
    return (
        f"<= {_mpa(lc['max_stress_10mm_Pa'])} (500 N, 10 mm)",
        text,
        _verdict([v <= lc["max_stress_10mm_Pa"] for v in vals]),
    )


def statement_basis(statement: dict) -> str:
    """What a campaign with calibrated sets did with a statement, the paper's protocol (calibrated at
    100 %, 75 % predicted): "calibrated" (only 100 % cases, which the calibration's targets saw),
    "predicted" (a 75 % case enters: nothing was tuned on it), "inputs" (the counts: Tables 3 and 5)."""
    args = statement.get("args", {})
    if statement["check"] == "check_counts":
        return "inputs"
    if statement["check"] == "check_load_cell":  # every case: the 100 % ones calibrated, the 75 % predicted
        return "both"
    return "calibrated" if args.get("saturation") == 100 else "predicted"


def _evaluate(c: Campaign | None) -> list[dict]:
    out = []
    for st in _paper()["statements"]:
        paper, icebond, verdict = (
            ("", "no campaign", "not run") if c is None else CHECKS[st["check"]](c, **st.get("args", {}))
        )
        out.append(
            {
                "id": st["id"],
                "section": st["section"],
                "text": st["text"],
                "paper": paper,
                "icebond": icebond,
                "verdict": verdict,
                "basis": statement_basis(st),
                "why": st["why_if_differs"] if verdict == "differs" else "",
            }
        )
    return out


def evaluate(campaign_dir) -> list[dict]:
    """One dict per statement: id, section, text, paper, icebond, verdict ("agrees" | "differs" |
    "not run"), why (the likely reason when icebond differs)."""
    return _evaluate(load_campaign(campaign_dir))


def compare_readings(campaign_dir) -> dict:
    """The Pa reading (DIR) against the MPa reading (DIR/creep_MPa): verdicts and case values of both."""
    pa, mpa = load_campaign(campaign_dir), load_campaign(Path(campaign_dir) / MPA_FOLDER)
    ev_pa, ev_mpa = _evaluate(pa), _evaluate(mpa)
    statements = [{"id": a["id"], "Pa": a["verdict"], "MPa": b["verdict"]} for a, b in zip(ev_pa, ev_mpa)]
    cases = []
    for name in (f"{m}_{r}_{s}" for s in SATURATIONS for m in MATERIALS for r in RATES):
        row = {"case": name}
        for label, c in (("Pa", pa), ("MPa", mpa)):
            k = c.cases.get(name) if c else None
            row[label] = (
                None
                if k is None
                else {
                    "E": k.value("E"),
                    "peak": k.peak if k.summaries else k.value("strength"),
                    "behaviour": k.behaviour,
                }
            )
        cases.append(row)
    agree = {u: sum(s[u] == "agrees" for s in statements) for u in ("Pa", "MPa")}
    return {"mpa_run": mpa is not None, "statements": statements, "cases": cases, "agreements": agree}


# ---- figures --------------------------------------------------------------------------------------


def _read_csv(path: Path) -> dict:
    with open(path, newline="") as fh:
        rows = list(csv.DictReader(fh))
    return {k: [r[k] for r in rows] for k in (rows[0] if rows else {})}


def _figure(*size):
    return figure(*size)


def _save_fig(fig, path: Path) -> Path:
    return save_figure(fig, path)


def fig_curves(c: Campaign, saturation: int, path: Path) -> Path:
    fig = _figure(8, 6)
    for ax, m in zip(fig.subplots(2, 2).ravel(), MATERIALS):
        for r, colour in (("high", "C3"), ("low", "C0")):
            k = c.get(m, r, saturation)
            for i, f in enumerate(k.folders if k else []):
                if (f / "curve.csv").exists():
                    d = _read_csv(f / "curve.csv")
                    ax.plot(
                        100 * np.array(d["strain"], float),
                        np.array(d["stress_Pa"], float) / 1e6,
                        color=colour,
                        alpha=1.0 if i == 0 else 0.35,
                        lw=1.2,
                        label=RATE_LABEL[r] if i == 0 else None,
                    )
        ax.set(title=f"{m.replace('_', '-')} {saturation} %", xlabel="strain (%)", ylabel="stress (MPa)")
        if ax.lines:
            ax.legend()
        else:
            ax.text(0.5, 0.5, "not run", ha="center", transform=ax.transAxes)
    return _save_fig(fig, path)


def fig_bars(c: Campaign, q: str, path: Path) -> Path:
    fig = _figure(8, 4)
    ax = fig.subplots()
    groups = [(100, "high", "#1f4e99"), (100, "low", "#7fa7e0"), (75, "high", "#b35900"), (75, "low", "#f0b070")]
    w = 0.2
    for j, (s, r, colour) in enumerate(groups):
        for i, m in enumerate(MATERIALS):
            k = c.get(m, r, s)
            v = k.value(q) if k else math.nan
            if not math.isfinite(v):
                continue
            err = k.std(q)
            x = i + (j - 1.5) * w
            nf = q == "strength" and not k.failed
            ax.bar(
                x,
                v / 1e6,
                w,
                color=colour,
                hatch="//" if nf else None,
                edgecolor="k",
                lw=0.5,
                yerr=err / 1e6 if math.isfinite(err) else None,
                capsize=2,
            )
            if nf:
                top = v + (err if math.isfinite(err) else 0.0)
                ax.text(x, top / 1e6, "n.f.", ha="center", va="bottom", fontsize=7)
    # the legend names the groups by colour alone; hatching marks a specimen that did not fail
    from matplotlib.patches import Patch

    handles = [
        Patch(facecolor=colour, edgecolor="k", lw=0.5, label=f"{s} % {RATE_LABEL[r]}") for s, r, colour in groups
    ]
    if q == "strength":
        handles.append(Patch(facecolor="white", edgecolor="k", hatch="//", lw=0.5, label="did not fail (peak)"))
        handles.append(
            ax.axhline(
                _paper()["load_cell"]["max_stress_10mm_Pa"] / 1e6, color="k", ls="--", lw=0.8, label="load cell (10 mm)"
            )
        )
    ax.set_xticks(range(len(MATERIALS)), [m.replace("_", "-") for m in MATERIALS])
    ax.set_ylabel("Young's modulus (MPa)" if q == "E" else "breakage stress (MPa)   (n.f.: peak, did not fail)")
    ax.legend(handles=handles, fontsize=8)
    return _save_fig(fig, path)


def fig_timestep(c: Campaign, path: Path) -> Path | None:
    fig = _figure(7, 4)
    ax = fig.subplots()
    for s in SATURATIONS:
        for r in RATES:
            k = c.get("sand", r, s)
            f = k.folders[0] / "timestep.csv" if k and k.folders else None
            if f is not None and f.exists():
                d = _read_csv(f)
                # each row holds from its time on: a step plot, drawn to the end of the run
                t, dt = np.array(d["time_s"], float), np.array(d["dt_s"], float)
                t_end = k.summaries[0].get("simulated_time_s") if k.summaries else None
                if t_end is not None and t_end > t[-1]:
                    t, dt = np.append(t, t_end), np.append(dt, dt[-1])
                ax.semilogy(t, dt, drawstyle="steps-post", label=f"sand {s} % {RATE_LABEL[r]}")
    if not ax.lines:
        return None
    ax.set(xlabel="time (s)", ylabel="time step (s)", title="time-step history, sand")
    ax.legend(fontsize=8)
    return _save_fig(fig, path)


def _last_frame(folder: Path) -> Path:
    pvd = folder / "particles.pvd"
    sets = ET.parse(pvd).getroot().iter("DataSet")
    last = max(sets, key=lambda e: float(e.get("timestep", 0)))
    return folder / last.get("file")


def render_fragments(case: CaseResult, path: Path) -> Path:
    """Spheres of the last frame, coloured by fragment, loose particles grey (like the paper's Figure 5)."""
    os.environ.setdefault("VTK_DEFAULT_OPENGL_WINDOW", "vtkEGLRenderWindow")
    import pyvista as pv
    from matplotlib import colormaps
    from matplotlib.colors import ListedColormap

    pv.OFF_SCREEN = True
    # tab10 without its grey, so that no fragment looks like a loose particle
    palette = ListedColormap([c for i, c in enumerate(colormaps["tab10"].colors) if i != 7])
    cloud = pv.read(_last_frame(case.folders[0]))
    frag = np.asarray(cloud.point_data["fragment"])
    radius = np.asarray(cloud.point_data["radius"], dtype=float)
    sphere = pv.Sphere(radius=1.0, theta_resolution=10, phi_resolution=10)
    p = pv.Plotter(off_screen=True, window_size=(400, 500))
    try:
        for sel, kw in (
            (frag >= 0, {"scalars": "colour", "cmap": palette, "clim": [-0.5, palette.N - 0.5]}),
            (frag < 0, {"color": "lightgrey", "opacity": 0.5}),
        ):
            if sel.any():
                part = pv.PolyData(np.asarray(cloud.points)[sel])
                part.point_data["radius"] = radius[sel]
                part.point_data["colour"] = frag[sel] % palette.N
                glyphs = part.glyph(scale="radius", orient=False, geom=sphere)
                p.add_mesh(glyphs, show_scalar_bar=False, **kw)
        p.add_text(case.name, font_size=10)
        p.camera_position = "xz"
        p.camera.zoom(1.3)
        with atomic_path(path, suffix=".png") as tmp:
            p.screenshot(str(tmp))
    finally:
        p.close()
    return path


def _render_choice(c: Campaign, saturation: int) -> CaseResult | None:
    """The high-rate case with frames and the most fragments at this saturation (seed 0's frames)."""
    ks = [
        k
        for m in MATERIALS
        if (k := c.get(m, "high", saturation)) and k.summaries and (k.folders[0] / "particles.pvd").exists()
    ]
    return max(ks, key=lambda k: k.summaries[0].get("n_fragments", 0), default=None)


def make_figures(c: Campaign, folder: Path) -> tuple[dict, list[str]]:
    """{name: (path, caption)} of the figures written, and notes on those that could not be."""
    figs, notes = {}, []
    for s in SATURATIONS:
        figs[f"curves_{s}"] = (fig_curves(c, s, folder / f"curves_{s}.png"), f"stress-strain curves, {s} %")
    figs["youngs_modulus"] = (fig_bars(c, "E", folder / "youngs_modulus.png"), "Young's modulus")
    figs["strength"] = (fig_bars(c, "strength", folder / "strength.png"), "breakage stress (n.f.: peak)")
    if (p := fig_timestep(c, folder / "timestep_sand.png")) is not None:
        figs["timestep_sand"] = (p, "time step, sand cases")
    else:
        notes.append("No timestep.csv of a sand case: no time-step figure.")
    for s in SATURATIONS:
        k = _render_choice(c, s)
        if k is None:
            notes.append(f"No high-rate case at {s} % with particles.pvd frames: no fracture rendering.")
            continue
        try:
            figs[f"fragments_{s}"] = (
                render_fragments(k, folder / f"fragments_{s}.png"),
                f"fracture pattern of {k.name}, last frame (colour: fragment, grey: loose)",
            )
        except Exception as e:  # no OpenGL or unreadable frames: the report is still written
            notes.append(f"Fracture rendering of {k.name} failed ({type(e).__name__}: {e}).")
    return figs, notes


# ---- report ---------------------------------------------------------------------------------------


def _cell(v) -> str:
    return str(v).replace("|", "\\|").replace("\n", " ")


def _md_table(header: list[str], rows: list[list]) -> list[str]:
    return ["| " + " | ".join(map(_cell, header)) + " |", "|" + "---|" * len(header)] + [
        "| " + " | ".join(map(_cell, r)) + " |" for r in rows
    ]


def _fmt_number(v: str) -> str:
    f = _float(v)
    if not math.isfinite(f):
        return v
    return f"{f:.0f}" if f == round(f) and abs(f) < 1e6 else f"{f:.4g}"


def _table_rows(c: Campaign) -> tuple[list[str], list[list[str]]]:
    """table.csv with each `X_std` folded into its column as "mean ± std"."""
    cols = [h for h in c.header if not (h.endswith("_std") and h[:-4] in c.header)]
    rows = []
    for r in c.rows:
        std = {h: _float(r.get(f"{h}_std")) for h in cols}
        rows.append([_fmt_number(r.get(h, "")) + (f" ± {std[h]:.2g}" if std[h] > 0 else "") for h in cols])
    return cols, rows


def _case_cell(v: dict | None, key: str) -> str:
    if v is None:
        return "not run"
    return v[key] if key == "behaviour" else (_mpa(v[key]) if math.isfinite(v[key]) else "–")


def _readings_section(cmp: dict) -> list[str]:
    lines = ["## Creep law read with sigma in Pa against sigma in MPa", ""]
    if not cmp["mpa_run"]:
        return lines + [f"The MPa reading was not run (no `{MPA_FOLDER}/` folder); only the Pa reading is shown.", ""]
    rows = [
        [r["case"]] + [_case_cell(r[u], k) for k in ("E", "peak", "behaviour") for u in ("Pa", "MPa")]
        for r in cmp["cases"]
    ]
    lines += _md_table(
        ["case", "E, σ in Pa", "E, σ in MPa", "peak, σ in Pa", "peak, σ in MPa", "class, σ in Pa", "class, σ in MPa"],
        rows,
    )
    groups = {}
    for s in cmp["statements"]:
        key = {
            (True, True): "both",
            (True, False): "only the Pa reading",
            (False, True): "only the MPa reading",
            (False, False): "neither",
        }[(s["Pa"] == "agrees", s["MPa"] == "agrees")]
        groups.setdefault(key, []).append(s["id"])
    a = cmp["agreements"]
    lines += [
        "",
        f"Statements reproduced: {a['Pa']} with sigma in Pa, {a['MPa']} with sigma in MPa "
        f"(of {len(cmp['statements'])}).",
    ]
    lines += [
        f"- {k}: {', '.join(groups[k])}"
        for k in ("both", "only the Pa reading", "only the MPa reading", "neither")
        if k in groups
    ]
    return lines + [""]


def _quick_notes(c: Campaign) -> list[str]:
    if not c.meta.get("quick"):
        return []
    s = c.sand_scale
    sp, d = _paper()["specimen"], _paper()["materials"]["sand"]["particle_diameter"]
    k = c.get("sand", "high", 100)
    n = f"{k.num('n_particles'):.0f}" if k else "?"
    return [
        "## Quick campaign",
        "",
        f"The sand specimen is shrunk by sand_scale = {s:g} ({1e3 * s * sp['diameter']:.3g} x "
        f"{1e3 * s * sp['height']:.3g} mm, {s * sp['diameter'] / d:.0f} grains across, {n} particles instead of "
        "≈11,200). Size effects: the loosely packed wall layer (fewer bonds per particle) is a larger share, "
        "fewer flaws and fewer grains per fragment make strength and fracture pattern scatter more, and the "
        "counts are compared with the paper's scaled by volume and solid fraction. The sand statements "
        f"are judged on this small specimen. {_rate_note(c.meta, s)}",
        "",
    ]


def _rate_note(meta: dict, s: float) -> str:
    if meta.get("keep_strain_rate"):
        return (
            f"Its punch speed is the paper's x {s:g} (--keep-strain-rate): it is loaded at the paper's strain "
            "rate, as a creeping bond would see the paper's test."
        )
    return (
        f"It keeps the paper's punch speed, so its strain rate is 1/{s:g} = {1 / s:.3g}x the paper's: a "
        "creeping bond sees a faster test than the paper's (the full-size specimen at the paper's rate can "
        "differ in class and strength, docs/paper/calibrated/README.md; --keep-strain-rate keeps the rate)."
    )


def _invocations(meta: dict) -> str:
    n = meta.get("invocations", 1)
    return f" over {n} invocations (the campaign was interrupted and restarted)" if n > 1 else ""


def _scaling_line(meta: dict) -> str:
    """Which runs had their masses scaled, from campaign.json (summary.json has each run's inertial number)."""
    f = meta.get("density_scaling") or {}
    if not f or all(_float(v) == 1.0 for v in f.values()):
        return "none (the paper's masses)"
    who = meta.get("density_scaled_materials")
    rates = ", ".join(f"x{_float(v):g} at the {r} rate" for r, v in f.items())
    if not who or set(who) >= set(MATERIALS):
        return f"{rates}, every material"
    return f"{rates}, for {', '.join(who)} only; the others keep the paper's masses"


def _diagnostics_section(c: Campaign) -> list[str]:
    """Per case: the bond creep rate at the peak over the loading rate (bonds relaxed when above 1), and
    the plane capacity (bonds across the weakest horizontal plane x their breaking force / area), the
    bound the bond strength sets before anything runs (summary.json; the first seed's)."""
    rows = []
    for name, k in sorted(c.cases.items()):
        s = k.summaries[0] if k.summaries else {}
        if "plane_capacity_Pa" not in s and "creep_to_loading_rate_at_peak" not in s:
            continue
        cap, ratio = s.get("plane_capacity_Pa"), s.get("creep_to_loading_rate_at_peak")
        strength = (
            _float(k.row.get("breakage_stress_Pa"))
            if k.row.get("breakage_stress_Pa") not in (None, "")
            else _float(s.get("peak_stress_Pa"))
        )
        rows.append(
            [
                name,
                "—" if ratio is None else f"{ratio:.3g}",
                {True: "**yes**", False: "no"}.get(s.get("bonds_relaxed"), "—"),
                "—" if cap is None else _mpa(cap),
                "—" if cap is None or not strength else f"{strength / cap:.2f}",
            ]
        )
    if not rows:
        return []
    return (
        [
            "## Diagnostics",
            "",
            "Bond creep against loading at the peak: the creep rate A σ^m of the RMS bond stress there over the "
            "specimen's strain rate; above 1 the bonds relax within the loading and the particle skeleton "
            "carries the load. Plane capacity: the bonds crossing the weakest of nine horizontal planes times "
            "their breaking force, over the cross-section (contacts carry no tension, so a specimen pulled "
            "apart cannot carry more; in compression the strength is that times a factor of order one).",
            "",
        ]
        + _md_table(["case", "creep / loading rate", "bonds relaxed", "plane capacity", "strength / capacity"], rows)
        + [""]
    )


def write_report(campaign_dir) -> Path:
    """Write DIR/report.md and DIR/figures/*.png; returns the report's path."""
    folder = Path(campaign_dir)
    c = load_campaign(folder)
    if c is None:
        raise FileNotFoundError(
            f"campaign_dir: expected a campaign folder (table.csv, campaign.json, case folders), got {str(folder)!r}"
        )
    statements = _evaluate(c)
    figs, notes = make_figures(c, folder / "figures")
    meta = c.meta
    counts = {v: sum(s["verdict"] == v for s in statements) for v in ("agrees", "differs", "not run")}
    lines = [
        "# icebond against Chan et al. (2022): uniaxial compression campaign",
        "",
        f"- command: `{meta.get('command', '?')}`",
        f"- wall time: {_float(meta.get('wall_seconds')):.0f} s{_invocations(meta)}; seeds: {meta.get('seeds', 1)}; "
        f"creep stress unit: {meta.get('creep_stress_unit', 'Pa')}; quick: {bool(meta.get('quick'))}",
        f"- density scaling: {_scaling_line(meta)}; time step: {meta.get('time_step_control', 'adaptive')}",
        "",
        "## Results (table.csv)",
        "",
    ]
    lines += _md_table(*_table_rows(c)) if c.rows else ["No table.csv."]
    lines += [
        "",
        "## The paper's statements",
        "",
        f"{counts['agrees']} agree, {counts['differs']} differ, {counts['not run']} not run. "
        "Bands and proxies: `micro/paper/paper.toml` ([[statements]]). Strength = breakage stress, or "
        "the peak stress for a specimen that did not fail (n.f.).",
        "",
    ]
    calibrated = any(meta.get("overrides", {}).values())
    if calibrated:  # the paper's protocol: what the calibration saw (100 %) and what it predicts (75 %)
        by = {b: [s for s in statements if s["basis"] in (b, "both")] for b in ("calibrated", "predicted", "inputs")}
        lines += [
            f"Campaign with case overrides (`campaign.json` overrides: the calibrated sets). Calibrated "
            f"(100 % cases, which the calibration targets saw): {sum(s['verdict'] == 'agrees' for s in by['calibrated'])}"
            f" of {len(by['calibrated'])} agree; predicted (a 75 % case enters, nothing was tuned on it): "
            f"{sum(s['verdict'] == 'agrees' for s in by['predicted'])} of {len(by['predicted'])} agree; "
            f"inputs (the counts of Tables 3 and 5): {sum(s['verdict'] == 'agrees' for s in by['inputs'])} of "
            f"{len(by['inputs'])}.",
            "",
        ]
    head = ["statement", "section"] + (["basis"] if calibrated else []) + ["paper", "icebond", "verdict", "why"]
    lines += _md_table(
        head,
        [
            [f"`{s['id']}`: {s['text']}", s["section"]]
            + ([s["basis"]] if calibrated else [])
            + [s["paper"], s["icebond"], s["verdict"], s["why"]]
            for s in statements
        ],
    )
    lc = _paper()["load_cell"]
    flags = load_cell_flags(c)
    lines += [
        "",
        "## Load-cell limit",
        "",
        f"The rig's 500 N load cell measures up to {_mpa(lc['max_stress_10mm_Pa'])} on a 10 mm specimen "
        f"({_mpa(lc['max_stress_8mm_Pa'])} with the 8 mm mould). Simulated strengths the rig could not have "
        "measured:",
        "",
    ]
    lines += [f"- {n}: {_mpa(v)}" + (" (above the 8 mm limit too)" if hi else "") for n, v, hi in flags] or ["- none"]
    lines += [""] + _diagnostics_section(c)
    lines += _readings_section(compare_readings(folder)) + _quick_notes(c)
    lines += ["## Figures", ""]
    for p, cap in figs.values():
        lines += [f"![{cap}](figures/{p.name})", ""]
    lines += [f"- {n}" for n in notes]
    path = folder / "report.md"
    write_atomic(path, "\n".join(lines) + "\n")
    return path
