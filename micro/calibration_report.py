"""DIR/report.md of ``icebond micro calibrate``, with its figures in DIR/figures/: the posterior over the
parameters (pairs), each test's best run against its targets, and the misfit per iteration."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from icebond.common.atomic import figure, save_figure, write_text


def _label(key: str) -> str:
    return key.split(".")[-1]


def _coords(p, st, i) -> np.ndarray:
    """Where a parameter's samples go on an axis: its values, or for a choice its sampling coordinate u
    (each choice one unit interval)."""
    if p.scale == "choice":
        return np.array(st["u"])[:, i]
    return np.array([row[i] for row in st["params"]], dtype=float)


def _axis(ax, p, which: str) -> None:
    if p.scale == "log":
        (ax.set_xscale if which == "x" else ax.set_yscale)("log")
    elif p.scale == "choice":
        ticks = [k + 0.5 for k in range(len(p.choices))]
        labels = [str(c if not isinstance(c, tuple) else "+".join(c)) for c in p.choices]
        if which == "x":
            ax.set_xticks(ticks, labels, fontsize=7)
            ax.set_xlim(0, len(p.choices))
        else:
            ax.set_yticks(ticks, labels, fontsize=7)
            ax.set_ylim(0, len(p.choices))


def fig_posterior(cfg, history: list, result: dict, path: Path) -> Path:
    """Every sample of every iteration (grey to blue by iteration) and the last iteration's weights
    (marker area); on the diagonal the weighted histogram of the last iteration, its ci95 shaded (for a
    choice: the posterior mass of each)."""
    P = len(cfg.parameters)
    fig = figure(2.6 * P + 1.0, 2.4 * P + 0.6)
    axes = np.array(fig.subplots(P, P, squeeze=False))
    last = history[-1]
    w = np.array(last["weights"])
    for i, pi in enumerate(cfg.parameters):
        for j, pj in enumerate(cfg.parameters):
            ax = axes[i, j]
            if i == j:
                res = result["parameters"][pi.key]
                if pi.scale == "choice":
                    ax.bar(
                        [k + 0.5 for k in range(len(pi.choices))],
                        list(res["probabilities"].values()),
                        width=0.6,
                        color="C0",
                        alpha=0.8,
                    )
                else:
                    x = _coords(pi, last, i)
                    bins = np.geomspace(pi.low, pi.high, 21) if pi.scale == "log" else np.linspace(pi.low, pi.high, 21)
                    ax.hist(x, bins=bins, weights=w, color="C0", alpha=0.8)
                    ax.axvspan(*res["ci95"], color="C1", alpha=0.15, label="ci95")
                    ax.axvline(res["best"], color="C3", lw=1, label="best")
                    if i == 0:
                        ax.legend(fontsize=7)
                ax.set_yticks([])
                _axis(ax, pi, "x")
            elif i > j:
                for st in history:
                    shade = 0.25 + 0.75 * (st["iteration"] + 1) / len(history)
                    size = 6 if st is not last else 6 + 300 * np.array(st["weights"])
                    ax.scatter(_coords(pj, st, j), _coords(pi, st, i), s=size, color=(0.2, 0.3, shade), alpha=0.6, lw=0)
                _axis(ax, pj, "x")
                _axis(ax, pi, "y")
            else:
                ax.axis("off")
            if i == P - 1:
                ax.set_xlabel(_label(pj.key))
            if j == 0 and i != j:
                ax.set_ylabel(_label(pi.key))
    fig.suptitle(
        f"posterior after {len(history)} iteration(s): samples (later iterations darker), last weights (area)",
        fontsize=9,
    )
    return save_figure(fig, path)


def fig_tests(cfg, result: dict, out: Path, path: Path) -> Path:
    """Each test's best run: its stress-strain curve, the target curve, and the stress targets."""
    from .calibrate import read_run, run_name

    n = len(cfg.tests)
    fig = figure(4.2 * min(n, 3), 3.2 * ((n + 2) // 3))
    axes = np.atleast_1d(fig.subplots((n + 2) // 3, min(n, 3), squeeze=False)).ravel()
    b = result["best_sample"]
    for ax, test in zip(axes, cfg.tests):
        for seed in range(cfg.seeds):
            got = read_run(out / "runs" / run_name(b["iteration"], b["sample"], test.name, seed, cfg.seeds))
            if got is not None:
                summary, (strain, stress) = got
                ax.plot(
                    strain * 100,
                    stress / 1e6,
                    color="C0",
                    lw=1.2,
                    label=f"best run ({summary.get('behaviour')})" if seed == 0 else None,
                )
        if test.curve is not None:
            ax.plot(test.curve[0] * 100, test.curve[1] / 1e6, "k--", lw=1, label="target curve")
        for t in test.targets:
            if t.key in ("peak_stress_Pa", "breakage_stress_Pa"):
                if t.value is not None:
                    ax.axhspan(
                        (t.value - t.std) / 1e6, (t.value + t.std) / 1e6, color="C2", alpha=0.2, label=f"{t.key} target"
                    )
                for bound, style in ((t.max, "-"), (t.min, ":")):
                    if bound is not None:
                        ax.axhline(bound / 1e6, color="C3", ls=style, lw=1, label=f"{t.key} bound")
        want = f"; class {' or '.join(test.behaviour)}" if test.behaviour else ""
        ax.set_title(f"{test.name}{want}", fontsize=9)
        ax.set_xlabel("strain (%)")
        ax.set_ylabel("stress (MPa)")
        ax.legend(fontsize=7)
    for ax in axes[n:]:
        ax.axis("off")
    return save_figure(fig, path)


def fig_misfit(history: list, path: Path) -> Path:
    fig = figure(5, 3.2)
    ax = fig.subplots()
    for st in history:
        m = np.array([x for x in st["misfit"] if x is not None])
        k = st["iteration"] + 1
        ax.scatter(np.full(len(m), k), m, s=8, color="0.6", lw=0)
    ax.plot(
        [st["iteration"] + 1 for st in history],
        [min(x for x in st["misfit"] if x is not None) for st in history],
        "o-",
        color="C3",
        label="best",
    )
    ax.set_yscale("log")
    ax.set_xlabel("iteration")
    ax.set_ylabel("misfit (sum of squared residuals)")
    ax.legend(fontsize=8)
    return save_figure(fig, path)


def _bounds(t) -> str:
    if t.value is not None:
        return f"{t.value:.4g} ± {t.std:.3g}"
    return f"[{'' if t.min is None else f'{t.min:.4g}'}, {'' if t.max is None else f'{t.max:.4g}'}]"


def _number(x) -> str:
    return "undefined" if x is None or not np.isfinite(x) else f"{x:.4g}"


def best_against_targets(cfg, result: dict, out: Path) -> list[tuple[str, str, str, float, float]]:
    """The best sample against every target: (what, target, the run's value, residual, share of the misfit),
    in the order of the residual vector (each test's targets, its class, its curve, then the relations);
    values are means over the seeds. Empty when one of its runs cannot be read."""
    from .calibrate import read_sample, sample_residuals, seed_mean

    b = result["best_sample"]
    r = sample_residuals(cfg, out / "runs", b["iteration"], b["sample"])
    runs = read_sample(cfg, out / "runs", b["iteration"], b["sample"])
    if r is None or runs is None:
        return []

    def mean_of(test: str, key: str):
        return seed_mean(runs[test], key)

    rows = []
    for test in cfg.tests:
        for t in test.targets:
            rows.append((f"`{test.name}` {t.key}", _bounds(t), _number(mean_of(test.name, t.key))))
        if test.behaviour:
            shown = sorted({str(got[0].get("behaviour")) for got in runs[test.name]})
            rows.append((f"`{test.name}` class", " or ".join(test.behaviour), " / ".join(shown)))
        if test.curve is not None:
            rows.append((f"`{test.name}` curve", f"RMS within {test.curve_std:g} of its peak", "see figure"))
    for rel in cfg.relations:
        a, c = mean_of(rel.tests[0], rel.key), mean_of(rel.tests[1], rel.key)
        ratio = None if a is None or c is None or c == 0 else a / c
        rows.append(
            (f"relation `{rel.name}` ({rel.key} {rel.tests[0]} / {rel.tests[1]})", _bounds(rel.target), _number(ratio))
        )
    total = float(np.sum(r**2))
    return [(*row, float(ri), float(ri**2 / total) if total > 0 else 0.0) for row, ri in zip(rows, r)]


def write_report(cfg, result: dict, history: list, out: Path) -> Path:
    figs = out / "figures"
    paths = [
        fig_posterior(cfg, history, result, figs / "posterior.png"),
        fig_tests(cfg, result, out, figs / "tests.png"),
        fig_misfit(history, figs / "misfit.png"),
    ]
    lines = [
        f"# Calibration: {Path(cfg.source).name}",
        "",
        f"{result['samples']} samples in {len(history)} iteration(s), {result['runs']} micro runs "
        f"({len(result['failed_runs'])} failed), {result['wall_seconds']:.0f} s. "
        + (
            "The likelihood was untempered (sigma = 1) in the last two iterations, with the target effective "
            "sample size."
            if result["converged"]
            else "The calibration stopped at max_iterations before the likelihood "
            "was untempered with the target effective sample size: widen the samples or the iterations."
            if result.get("complete", True)
            else f"**Not finished:** {len(history)} of at most {cfg.max_iterations} iterations so far "
            "(`--so-far`); the same command without it goes on."
        ),
        "",
        "| parameter | mean | std | best | ci95 | bounds |",
        "|---|---|---|---|---|---|",
    ]
    for key, p in result["parameters"].items():
        if p["scale"] == "choice":
            probs = ", ".join(f"{k}: {v:.2f}" for k, v in p["probabilities"].items())
            lines.append(f"| `{key}` | posterior mass {probs} | | {json.dumps(p['best'])} | | choice |")
            continue
        lines.append(
            f"| `{key}` | {p['mean']:.4g} | {p['std']:.3g} | {p['best']:.4g} | "
            f"[{p['ci95'][0]:.4g}, {p['ci95'][1]:.4g}] | [{p['low']:g}, {p['high']:g}] {p['scale']} |"
        )
    lines += [
        "",
        "| iteration | samples | failed | ESS | sigma | best misfit | wall s |",
        "|---|---|---|---|---|---|---|",
    ]
    for it in result["iterations"]:
        lines.append(
            f"| {it['iteration'] + 1} | {it['samples']} | {it['failed']} | {it['ess']:.2f} | "
            f"{it['sigma']:.3g} | {it['best_misfit']:.4g} | {it['wall_seconds']:.0f} |"
        )
    against = best_against_targets(cfg, result, out)
    if against:
        lines += [
            "",
            f"The best sample against every target (misfit {result['best_sample']['misfit']:.4g}; "
            "a residual of 0 meets its target, the misfit is the sum of the squares):",
            "",
            "| target | wanted | best sample | residual | misfit share |",
            "|---|---|---|---|---|",
        ]
        lines += [f"| {what} | {want} | {got} | {ri:.3g} | {share:.0%} |" for what, want, got, ri, share in against]
    lines += [
        "",
        "Tests (targets; the best sample's runs in `runs/iter"
        f"{result['best_sample']['iteration']:02d}/s{result['best_sample']['sample']:03d}_*`):",
        "",
    ]
    for t in cfg.tests:
        if t.paper is not None:
            what = f"paper {t.paper['material']} {t.paper['rate']} {t.paper['saturation']} %"
            what += f" at scale {t.scale:g}" if t.scale != 1.0 else ""
        else:
            what = f"case {t.case}"
        targets = [
            f"{g.key} = {g.value:.4g} ± {g.std:.3g}"
            if g.value is not None
            else f"{g.key} in [{'' if g.min is None else f'{g.min:.4g}'}, {'' if g.max is None else f'{g.max:.4g}'}]"
            for g in t.targets
        ]
        if t.behaviour:
            targets.append(f"class {' or '.join(t.behaviour)}")
        if t.curve is not None:
            targets.append(f"curve ({len(t.curve[0])} points, std {t.curve_std:g} of its peak)")
        lines.append(f"- `{t.name}`: {what}; " + "; ".join(targets))
    for r in cfg.relations:
        bound = (
            f"= {r.target.value:.4g} ± {r.target.std:.3g}"
            if r.target.value is not None
            else f"in [{'' if r.target.min is None else f'{r.target.min:.4g}'}, "
            f"{'' if r.target.max is None else f'{r.target.max:.4g}'}]"
        )
        lines.append(f"- relation `{r.name}`: {r.key} of `{r.tests[0]}` / `{r.tests[1]}` {bound}")
    lines += [""] + [f"![{p.stem}](figures/{p.name})" for p in paths] + [""]
    return write_text(out / "report.md", "\n".join(lines))
