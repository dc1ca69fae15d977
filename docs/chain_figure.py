"""Draws docs/chain.png, the figure of the chain in the README:  python docs/chain_figure.py"""

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

STAGES = [
    ("micro", "bonded-particle DEM\ncreep ice bonds\n(icebond micro)"),
    ("experiments", "virtual experiments\nrates, creep, relaxation\n(task farm)"),
    ("fit", "homogenised law\n+ hold-out, [validity]\n(icebond coupling fit)"),
    ("card", "material card\nin real time\n(TOML / JSON)"),
    ("macro", "scikit-fem models\nshaft wall, silo\n(icebond macro)"),
]


def main() -> None:
    fig, ax = plt.subplots(figsize=(11, 2.2))
    ax.set_xlim(0, len(STAGES) * 2.2)
    ax.set_ylim(0, 2)
    ax.axis("off")
    for k, (name, text) in enumerate(STAGES):
        x = 0.1 + 2.2 * k
        ax.add_patch(plt.Rectangle((x, 0.2), 1.8, 1.6, fc="#dce9f5", ec="#2b5d8a", lw=1.5))
        ax.text(x + 0.9, 1.55, name, ha="center", va="center", fontsize=11, weight="bold", color="#2b5d8a")
        ax.text(x + 0.9, 0.85, text, ha="center", va="center", fontsize=7.8)
        if k:
            ax.annotate("", xy=(x, 1.0), xytext=(x - 0.4, 1.0), arrowprops={"arrowstyle": "->", "lw": 1.5})
    ax.text(
        len(STAGES) * 1.1,
        0.02,
        "icebond pipeline: all five in one command; every stage writes VTK for ParaView",
        ha="center",
        fontsize=8.5,
        style="italic",
    )
    fig.savefig(Path(__file__).with_name("chain.png"), dpi=110, bbox_inches="tight")


if __name__ == "__main__":
    main()
