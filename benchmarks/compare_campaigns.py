"""Compare two campaign folders case by case (e.g. without and with density scaling).

    python benchmarks/compare_campaigns.py runs/paper runs/paper_ds

For every run folder present in both (both creep readings): the largest stress difference up to the
first campaign's peak, as a fraction of that peak (the acceptance measure of a faster setting: below
2 %), the two peaks, the two behaviour classes, the steps and wall seconds of each.
"""

from __future__ import annotations

import csv
import json
import sys
from pathlib import Path

import numpy as np


def curve(folder: Path) -> tuple[np.ndarray, np.ndarray]:
    with open(folder / "curve.csv") as fh:
        rows = list(csv.DictReader(fh))
    return np.array([float(r["strain"]) for r in rows]), np.array([float(r["stress_Pa"]) for r in rows])


def main() -> None:
    a, b = Path(sys.argv[1]), Path(sys.argv[2])
    worst = 0.0
    print(
        f"{'run':38s} {'diff/peak':>9s} {'peak A':>9s} {'peak B':>9s}  class A / class B  steps A / B  wall A / B (s)"
    )
    for sa in sorted(a.rglob("summary.json")):
        rel = sa.parent.relative_to(a)
        sb = b / rel / "summary.json"
        if not sb.is_file():
            continue
        ea, sa_ = curve(sa.parent)
        eb, sb_ = curve(sb.parent)
        ip = int(np.argmax(sa_))
        diff = float(np.max(np.abs(np.interp(ea[: ip + 1], eb, sb_) - sa_[: ip + 1])) / sa_[ip])
        worst = max(worst, diff)
        ja, jb = json.loads(sa.read_text()), json.loads(sb.read_text())
        print(
            f"{str(rel):38s} {diff:9.2%} {ja['peak_stress_Pa'] / 1e6:8.3g}M {jb['peak_stress_Pa'] / 1e6:8.3g}M  "
            f"{ja['behaviour']} / {jb['behaviour']}  {ja['steps']} / {jb['steps']}  "
            f"{ja['wall_seconds']:.0f} / {jb['wall_seconds']:.0f}"
        )
    print(f"largest difference: {worst:.2%} of the peak")


if __name__ == "__main__":
    main()
