"""Matplotlib views of a configuration, a jump and a parameter sweep (the numerical modules never import
this one at import time; matplotlib itself is imported inside each function)."""

from __future__ import annotations

import math

import numpy as np

__all__ = ["plot_structure", "plot_jump", "plot_sweep", "save_figure_atomic"]


def plot_structure(model, q, pvec, ax=None, labels: bool = True, title: str | None = None, ground: bool = False):
    """3-D view: half-bars (or legs), joints, cables (taut solid blue, slack dashed grey), node labels.

    Labels are the report's 1-based node numbers; joints are labelled ``j1`` … by leg.
    """
    import matplotlib.pyplot as plt

    if ax is None:
        fig = plt.figure(figsize=(6.4, 6.0))
        ax = fig.add_subplot(projection="3d")
    q = np.asarray(q, float).ravel()
    X = q.reshape(-1, 3)
    t = model.topology
    J = model["joint_positions"](q, pvec).full() if t.n_legs else np.zeros((0, 3))
    lengths, _, taut = (a.full().ravel() for a in model["cables"](q, np.zeros_like(q), pvec))
    for k, (i, j) in enumerate(t.cables):
        style = dict(color="tab:blue", lw=1.0) if taut[k] > 0.5 else dict(color="0.6", lw=0.8, ls="--")
        ax.plot(*np.c_[X[i], X[j]], **style)
    colors = ["tab:red", "tab:orange", "tab:green", "tab:purple", "tab:brown", "tab:pink"]
    for k, (i, j) in enumerate(t.legs):
        c = colors[k % len(colors)]
        ax.plot(*np.c_[X[i], J[k], X[j]], color=c, lw=3.0, solid_capstyle="round")
        ax.scatter(*J[k], color=c, s=25, marker="o")
        if labels:
            ax.text(*J[k], f" j{k + 1}", color=c, fontsize=8)
    for k, (i, j) in enumerate(t.bars):
        ax.plot(*np.c_[X[i], X[j]], color="k", lw=3.0)
    ax.scatter(*X[:model.n_end].T, color="k", s=18)
    if labels:
        for i in range(model.n_end):
            ax.text(*X[i], f" {i + 1}", fontsize=10, weight="bold")
    if ground:
        lo, hi = X[:, :2].min(axis=0) - 0.05, X[:, :2].max(axis=0) + 0.05
        gx, gy = np.meshgrid([lo[0], hi[0]], [lo[1], hi[1]])
        ax.plot_surface(gx, gy, 0 * gx, color="0.85", alpha=0.4)
    span = (X.max(axis=0) - X.min(axis=0)).max() / 2
    mid = (X.max(axis=0) + X.min(axis=0)) / 2
    for setter, m in zip((ax.set_xlim, ax.set_ylim, ax.set_zlim), mid):
        setter(m - span, m + span)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")
    if title:
        ax.set_title(title)
    return ax


def save_figure_atomic(fig, path, dpi: int = 130, bbox_inches: str | None = "tight") -> None:
    """``fig.savefig`` to a temporary file in the target folder, then rename: no half-written PNGs."""
    from .io import atomic_path

    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=dpi, bbox_inches=bbox_inches)


def plot_jump(res, metrics, path) -> None:
    """A simulated jump: COM and lowest-node height vs time with the events marked, and the joint angles;
    written atomically as a PNG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (a1, a2) = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    a1.plot(res.t, res.com[:, 2] * 100, "k-", lw=1.2, label="COM height")
    a1.plot(res.t, res.q[:, 2::3].min(axis=1) * 100, "b-", lw=0.8, alpha=0.7, label="lowest node")
    colors = {"take-off": "tab:green", "apex": "tab:red", "touch-down": "tab:orange"}
    seen = set()
    for e in res.events:
        a1.axvline(e["t"], color=colors[e["kind"]], ls="--", lw=0.8,
                   label=e["kind"] if e["kind"] not in seen else None)
        seen.add(e["kind"])
    a1.set_ylabel("height (cm)")
    a1.set_title(f"{metrics.get('scenario', '')}: apex rise {metrics.get('apex_rise_m', 0) * 100:.1f} cm, "
                 f"flight {metrics.get('flight_time_s', 0):.3f} s")
    a1.legend(fontsize=8, loc="upper right")
    a1.grid(alpha=0.3)
    for k in range(res.joint_angles.shape[1]):
        a2.plot(res.t, np.degrees(res.joint_angles[:, k]), lw=1, label=f"leg {k + 1}")
    a2.set_ylabel("joint angle α (deg)")
    a2.set_xlabel("time (s)")
    a2.legend(fontsize=7, ncol=6, loc="lower right")
    a2.grid(alpha=0.3)
    fig.tight_layout()
    try:
        save_figure_atomic(fig, path, dpi=120)
    finally:
        plt.close(fig)


def plot_sweep(result, path, metrics, title: str | None = None):
    """PNG of a :class:`~el_tensegrity.studies.sweep.SweepResult`: each of ``metrics`` (record keys; those
    missing are skipped, and with none left the first six numeric columns are drawn) against the first swept
    parameter, one curve per value of the second.  Points whose status is not 'converged' (or that raised)
    are hollow markers the curve does not join; a missing value (e.g. U or h of a collapsed point) leaves a gap.  Written atomically; returns
    the path."""
    from pathlib import Path

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    keys = result.keys()
    metrics = [k for k in metrics if k in keys] or \
        [k for k in keys if k not in result.names and k not in ("error", "wall_time_s", "worker_pid")
         and np.any(np.isfinite(result.column(k)))][:6]
    n = max(len(metrics), 1)
    ncol = min(n, 2 if n <= 4 else 3)
    nrow = math.ceil(n / ncol)
    fig, axes = plt.subplots(nrow, ncol, figsize=(5.0 * ncol, 3.4 * nrow), squeeze=False)
    x0 = result.values[0]
    try:
        x = np.asarray(x0, float)
    except (TypeError, ValueError):
        x = np.arange(len(x0), dtype=float)
    ok = np.array([s in ("converged", None) for s in result.statuses()]).reshape(result.shape)  # None: no status
    for ax, key in zip(axes.flat, metrics):
        Y = result.table(key)
        if Y.ndim == 1:
            Y, OK, labels = Y[:, None], ok[:, None], [None]
        else:
            OK, labels = ok, [f"{result.names[1]} = {v:g}" for v in result.values[1]]
        for j in range(Y.shape[1]):
            line, = ax.plot(x, np.where(OK[:, j], Y[:, j], np.nan), "-", label=labels[j])  # no line through failed points
            ax.plot(x[OK[:, j]], Y[OK[:, j], j], "o", color=line.get_color(), ms=3.5)
            ax.plot(x[~OK[:, j]], Y[~OK[:, j], j], "o", mfc="none", color=line.get_color(), ms=5)
        ax.set_xlabel(result.names[0])
        ax.set_ylabel(key)
        ax.grid(True, alpha=0.3)
        if labels[0] is not None and len(labels) <= 8:
            ax.legend(fontsize=7)
    for ax in list(axes.flat)[len(metrics):]:
        ax.axis("off")
    fig.suptitle(title or f"sweep over {' × '.join(result.names)} (hollow: status not 'converged')", fontsize=10)
    fig.tight_layout()
    try:
        save_figure_atomic(fig, path, dpi=110, bbox_inches=None)
    finally:
        plt.close(fig)
    return Path(path)
