"""Matplotlib views of multi-jump runs, Monte-Carlo studies and dynamic sweeps (matplotlib is imported
inside each function; the numerical modules call these at call time only).

* :func:`plot_top_view` — a multi-jump run seen from above: the COM path coloured by time, the support
  triangle at every decision (open faces green, closed faces orange), each jump numbered and marked by
  its mode, start and end;
* :func:`plot_montecarlo` — distributions of apex rise and distance with the median and the 10th/90th
  percentiles, and the faces the runs came to rest on;
* :func:`plot_dynamic_sweep` — jump figures against a swept parameter, one curve per fidelity.
"""

from __future__ import annotations

import numpy as np

from .plotting import save_figure_atomic

__all__ = ["plot_top_view", "plot_montecarlo", "plot_dynamic_sweep", "FACE_COLORS"]

#: Fill colour of a support triangle by face kind.
FACE_COLORS = {"open": "tab:green", "closed": "tab:orange", "other": "0.6"}


def plot_top_view(run, path, *, title: str | None = None):
    """Top view of a :class:`~el_tensegrity.scenarios.multijump.MultiJumpResult` (PNG at ``path``)."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt
    from matplotlib.collections import LineCollection
    from matplotlib.patches import Polygon

    fig, ax = plt.subplots(figsize=(7.0, 6.2))
    xy = run.com[:, :2]
    seg = np.stack([xy[:-1], xy[1:]], axis=1)
    lc = LineCollection(seg, cmap="viridis", lw=2.0)
    lc.set_array(run.t[:-1])
    ax.add_collection(lc)
    cb = fig.colorbar(lc, ax=ax, shrink=0.8)
    cb.set_label("time [s]")
    Q = run.q

    def triangle(k, face, kind, lw=1.0, ls="-"):
        X = Q[k].reshape(-1, 3)
        pts = X[list(face), :2]
        ax.add_patch(Polygon(pts, closed=True, fc=FACE_COLORS.get(kind, "0.6"), alpha=0.25, ec="k", lw=lw, ls=ls))

    for d in run.decisions:
        k = int(np.searchsorted(run.t, d.t))
        triangle(k, d.face, d.face_kind)
        marker = "o" if d.mode == "two-leg" else "^"
        ax.plot(*xy[k], marker=marker, ms=9, mfc="w", mec="k", zorder=5)
        ax.annotate(f"{d.index + 1}", xy[k], textcoords="offset points", xytext=(6, 6), fontsize=9, weight="bold")
    fin = run.final or {}
    if fin.get("face"):
        triangle(-1, fin["face"], fin.get("face_kind", "other"), lw=1.5, ls="--")
    ax.plot(*xy[0], "ks", ms=7, label="start")
    ax.plot(*xy[-1], "k*", ms=12, label="end")
    ax.plot([], [], "o", mfc="w", mec="k", label="2-legged jump (open face)")
    ax.plot([], [], "^", mfc="w", mec="k", label="1-legged roll (closed face)")
    lo, hi = xy.min(axis=0) - 0.25, xy.max(axis=0) + 0.25  # the robot spans ~0.25 m around its COM
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.grid(alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    s = run.summary()
    ax.set_title(title or f"{s['n_jumps']} jumps in {s['duration_s']:.1f} s: travel {s['travel_m']:.2f} m, "
                          f"net {s['net_displacement_m']:.2f} m (COM, top view)", fontsize=10)
    save_figure_atomic(fig, path)
    plt.close(fig)
    return path


def _percentile_lines(ax, vals, color="k"):
    if vals.size == 0:
        return
    p10, p50, p90 = np.percentile(vals, [10, 50, 90])
    ax.axvline(p50, color=color, lw=1.8, label=f"median {p50:.3g}")
    ax.axvspan(p10, p90, color=color, alpha=0.08, label=f"10–90 %: {p10:.3g} – {p90:.3g}")


def plot_montecarlo(result, path, *, title: str | None = None):
    """Histograms of apex rise and horizontal distance, and the rest-face counts of a Monte-Carlo study."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(13.0, 3.9))
    for ax, key, label in ((axes[0], "apex_rise_m", "apex COM rise above rest [m]"),
                           (axes[1], "distance_m", "horizontal COM distance to rest [m]")):
        vals = result.column(key)
        vals = vals[np.isfinite(vals)]
        if vals.size:
            ax.hist(vals, bins=max(5, min(40, int(np.sqrt(vals.size)) * 2)), color="tab:blue", alpha=0.7)
        _percentile_lines(ax, vals)
        ax.set_xlabel(label)
        ax.set_ylabel("runs")
        ax.legend(fontsize=8)
    kinds = [r.get("rest_face_kind") or ("error" if r.get("error") else "not at rest") for r in result.records]
    names = ["open", "closed", "other", "not at rest", "error"]
    counts = [kinds.count(k) for k in names]
    axes[2].bar(names, counts, color=[FACE_COLORS.get(k, "0.5") for k in names])
    axes[2].set_ylabel("runs")
    axes[2].set_title(f"rest face after the jump: open (can jump again) {result.summary()['open_face_fraction']:.0%}",
                      fontsize=9)
    fig.suptitle(title or f"{len(result.records)} imperfect robots (cable rest lengths ±"
                          f"{result.spec_dict.get('amplitude_m', 0) * 100:.2g} cm, seed {result.seed})", fontsize=10)
    fig.tight_layout()
    save_figure_atomic(fig, path)
    plt.close(fig)
    return path


def plot_dynamic_sweep(curves, path, *, xlabel: str, metrics=(("apex_rise_m", "apex COM rise [m]"),),
                       title: str | None = None, logx: bool = False, report=None):
    """``curves``: {label: (x, {metric: y})}; one panel per metric.  ``report``: optional {metric: (x, y)} of
    the report's figure, drawn as grey markers."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(metrics), figsize=(4.6 * len(metrics), 3.8), squeeze=False)
    styles = {"jointed": dict(ls="-", marker="o"), "lumped": dict(ls="--", marker="s")}
    for ax, (key, ylabel) in zip(axes[0], metrics):
        for label, (x, ys) in curves.items():
            st = styles.get(label.split()[0], dict(ls="-", marker="."))
            ax.plot(x, ys[key], label=label, ms=4, **st)
        if report and key in report:
            rx, ry = report[key]
            ax.plot(rx, ry, "x", color="0.4", label="report")
        if logx:
            ax.set_xscale("log")
        ax.set_xlabel(xlabel)
        ax.set_ylabel(ylabel)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    save_figure_atomic(fig, path)
    plt.close(fig)
    return path
