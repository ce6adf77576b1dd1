"""Regenerate docs/figures/node_numbering.png: the robot at rest shape with the report's node labels.

Run: ``python docs/make_numbering_figure.py``
"""

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

import el_tensegrity as et  # noqa: E402
from el_tensegrity.plotting import plot_structure, save_figure_atomic  # noqa: E402


def main(out=Path(__file__).parent / "figures" / "node_numbering.png"):
    model = et.build_model()
    pv = model.parameters(et.preset("optimal"))
    fig = plt.figure(figsize=(11, 5.2))
    ax1 = fig.add_subplot(1, 2, 1, projection="3d")
    plot_structure(model, model.reference_configuration(pv), pv, ax=ax1,
                   title="reference shape")
    ax1.view_init(elev=22, azim=35)
    ax2 = fig.add_subplot(1, 2, 2, projection="3d")
    plot_structure(model, model.reference_configuration(pv, face=(0, 2, 5)), pv, ax=ax2, ground=True,
                   title="on open face {1, 3, 6}")
    ax2.view_init(elev=12, azim=-60)
    fig.suptitle("Node numbering (report labels): leg k joins nodes k and k+6, joint jk; "
                 "parallel pairs 1–7/6–12, 2–8/4–10, 3–9/5–11")
    save_figure_atomic(fig, out)
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
