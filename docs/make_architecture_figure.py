"""Draw the package tree of docs/architecture.md (``python docs/make_architecture_figure.py``).

The layers and their ranks come from ``el_tensegrity._layers.LAYERS`` (the table the import test checks);
the modules inside each subpackage are read from the source tree, so the figure cannot drift from the code.
"""

from __future__ import annotations

import pathlib
import sys
import textwrap

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from el_tensegrity._layers import LAYERS  # noqa: E402
from el_tensegrity.io import atomic_path  # noqa: E402

PKG = ROOT / "el_tensegrity"
OUT = ROOT / "docs" / "figures" / "architecture.png"
HIDDEN = {"_deprecated", "_layers", "fixtures"}


def modules(name: str) -> list[str]:
    """Module names inside subpackage ``name`` (without ``__init__``), or [] for a plain module."""
    d = PKG / name
    if not d.is_dir():
        return []
    return sorted(p.stem for p in d.glob("*.py") if p.stem != "__init__" and not p.stem.startswith("_"))


def main() -> pathlib.Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import FancyBboxPatch

    rows: dict[int, list[tuple[str, str]]] = {}
    for name, rank, what in LAYERS:
        if name in HIDDEN or not ((PKG / name).is_dir() or (PKG / f"{name}.py").is_file()):
            continue
        rows.setdefault(rank, []).append((name, what))
    ranks = sorted(rows)
    fig_h = 0.95 * len(ranks) + 0.5
    fig, ax = plt.subplots(figsize=(11, fig_h))
    ax.set_xlim(0, 11)
    ax.set_ylim(0.3, fig_h)
    ax.axis("off")
    y = fig_h - 0.9
    centers = {}
    for rank in ranks:
        items = rows[rank]
        w = 10.4 / len(items)
        for k, (name, what) in enumerate(items):
            x0 = 0.3 + k * w
            box = FancyBboxPatch((x0 + 0.05, y), w - 0.1, 0.72, boxstyle="round,pad=0.02",
                                 fc="#e8f0fa" if (PKG / name).is_dir() else "#f4f4f4", ec="#34495e", lw=1.0)
            ax.add_patch(box)
            mods = modules(name)
            title = f"{name}/" if (PKG / name).is_dir() else f"{name}.py"
            ax.text(x0 + 0.15, y + 0.55, title, fontsize=10, fontweight="bold", family="monospace", va="center")
            ax.text(x0 + 0.15, y + 0.35, what, fontsize=7.5, va="center", color="#333")
            if mods:
                text = textwrap.fill(" · ".join(mods), width=int(w * 15.5))
                ax.text(x0 + 0.15, y + (0.09 if "\n" in text else 0.12), text, fontsize=6.3, va="center", family="monospace",
                        color="#1f4e79", linespacing=1.1)
            centers[name] = (x0 + w / 2, y)
        ax.text(0.05, y + 0.36, str(rank), fontsize=9, color="#888", va="center")
        y -= 0.95
    ax.set_title("el_tensegrity layers: a module imports only from its own row and the rows above it",
                 fontsize=10)
    OUT.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(OUT) as tmp:
        fig.savefig(tmp, dpi=130, bbox_inches="tight")
    plt.close(fig)
    return OUT


if __name__ == "__main__":
    print(main())
