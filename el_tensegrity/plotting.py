"""Matplotlib views of a configuration, a jump and a parameter sweep (the numerical modules never import
this one at import time; matplotlib itself is imported inside each function)."""

from __future__ import annotations

import math

import numpy as np

__all__ = ["plot_structure", "plot_jump", "plot_jump_summary", "plot_sweep", "save_figure_atomic", "LEG_STYLES",
           "plot_ocp_trajectories", "plot_knot_convergence",
           "leg_style"]

#: One (colour, line style, width) per leg, repeated cyclically: distinct colours *and* dash patterns with
#: decreasing widths, so the two legs of a symmetric pair (identical curves) both stay visible.
LEG_STYLES = (("tab:red", "-", 2.6), ("tab:orange", (0, (6, 2)), 2.2), ("tab:green", "-.", 1.9),
              ("tab:purple", (0, (1, 1.5)), 1.8), ("tab:brown", (0, (8, 2, 1, 2, 1, 2)), 1.5),
              ("tab:blue", (0, (3, 1.2)), 1.2))


def leg_style(k: int) -> dict:
    """Matplotlib line keywords of leg ``k`` (see :data:`LEG_STYLES`)."""
    c, ls, lw = LEG_STYLES[k % len(LEG_STYLES)]
    return {"color": c, "ls": ls, "lw": lw}


def plot_structure(model, q, p, ax=None, labels: bool = True, title: str | None = None, ground: bool = False):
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
    J = model["joint_positions"](q, p).full() if t.n_legs else np.zeros((0, 3))
    lengths, _, taut = (a.full().ravel() for a in model["cables"](q, np.zeros_like(q), p))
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


def plot_jump(res, metrics, path, leg_labels=None) -> None:
    """A simulated jump: COM and lowest-node height vs time with the events marked, and the joint angles
    (labelled with ``leg_labels``, e.g. ``topology.leg_labels``); written atomically as a PNG."""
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
        lab = leg_labels[k] if leg_labels else str(k + 1)
        a2.plot(res.t, np.degrees(res.joint_angles[:, k]), **leg_style(k), label=f"leg {lab}")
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


#: Rows of the energy-budget bars of :func:`plot_jump_summary`: (label, how to get the value from a budget).
_BUDGET_ROWS = (
    ("motor work W", lambda b: b["motor_work_J"]),
    ("Δ elastic (springs, cables, barrier, roll)",
     lambda b: sum(b["delta_energy_J"].get(k, 0.0) for k in ("torsion", "cable", "barrier", "roll"))),
    ("Δ gravity", lambda b: b["delta_energy_J"]["gravity"]),
    ("Δ kinetic: COM translation", lambda b: b["delta_energy_J"]["kinetic_com"]),
    ("Δ kinetic: rotation + vibration", lambda b: b["delta_energy_J"]["kinetic_internal"]),
    ("dissipated: cables", lambda b: b["dissipated_J"].get("cable_damping", 0.0)),
    ("dissipated: joints + roll", lambda b: b["dissipated_J"].get("joint_damping", 0.0)
     + b["dissipated_J"].get("roll_damping", 0.0)),
    ("dissipated: ground damping", lambda b: b["dissipated_J"].get("ground_damping", 0.0)),
    ("dissipated: friction", lambda b: b["dissipated_J"].get("friction", 0.0)),
    ("dissipated: member contact", lambda b: b["dissipated_J"].get("member_damping", 0.0)),
)


def plot_jump_summary(traj, path, title: str | None = None):
    """The jump on one PNG (written atomically; returns the path), from a
    :class:`~el_tensegrity.scenarios.JumpTrajectory`:

    * left, against time: COM and lowest-node heights (the flight shaded, bounces marked, the events), the
      joint angle and the motor torque of every leg (labelled with the topology's leg labels, one colour and
      dash pattern per leg so the two legs of a symmetric pair — identical curves — both show);
    * right: the energies against time (motor work, elastic, gravity, kinetic of the COM and the rest,
      dissipated, relative to the start), and the energy budget up to take-off and up to the apex
      (the :func:`~el_tensegrity.scenarios.metrics.energy_budget` of the run)."""
    from pathlib import Path

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = np.asarray(traj.t, float)
    m = traj.metrics
    pr = traj.meta.get("protocol", {})
    fig = plt.figure(figsize=(14, 9.5))
    gs = fig.add_gridspec(3, 2, width_ratios=(1.25, 1.0), hspace=0.28, wspace=0.22)
    a1 = fig.add_subplot(gs[0, 0])
    a2 = fig.add_subplot(gs[1, 0], sharex=a1)
    a3 = fig.add_subplot(gs[2, 0], sharex=a1)
    b1 = fig.add_subplot(gs[0:2, 1])
    b2 = fig.add_subplot(gs[2, 1])
    _summary_heights(a1, traj, t, m)
    if pr.get("release_time_s"):
        for ax in (a1, a2, a3):
            ax.axvline(pr["release_time_s"], color="0.3", lw=0.8, ls="-.")
        a1.text(pr["release_time_s"], 0.5, " release", fontsize=7, va="bottom",
                transform=a1.get_xaxis_transform())
    _summary_static_estimate(a1, m)
    _summary_legs(a2, a3, traj, t)
    _summary_energies(b1, traj, t, m)
    _summary_budget(b2, m)
    fig.suptitle(title or _summary_title(m, pr), fontsize=11)
    try:
        save_figure_atomic(fig, path, dpi=110, bbox_inches="tight")
    finally:
        plt.close(fig)
    return Path(path)


def _summary_heights(ax, traj, t, m) -> None:
    """COM and lowest-point heights (cm) with the flight shaded, the apex, clearance, bounces and hops."""
    zmin = np.asarray(traj.q)[:, 2::3].min(axis=1)
    if traj.joints.size:
        zmin = np.minimum(zmin, np.asarray(traj.joints)[:, :, 2].min(axis=1))
    ax.plot(t, traj.com[:, 2] * 100, "k-", lw=1.4, label="COM height")
    ax.plot(t, zmin * 100, "-", color="tab:blue", lw=0.9, label="lowest point")
    rest = m.get("rest_com_height_m")
    if rest is not None:
        ax.axhline(rest * 100, color="0.5", lw=0.8, ls=":", label="COM at rest")
    if m.get("took_off"):
        t_a = m["take_off_time_s"] if m["take_off_time_s"] is not None else t[0]
        t_b = m["touch_down_time_s"] if m["touch_down_time_s"] is not None else t[-1]
        ax.axvspan(t_a, t_b, color="tab:green", alpha=0.12, label=f"flight {t_b - t_a:.3f} s")
        ax.plot([m["apex_time_s"]], [m["apex_com_height_m"] * 100], "v", color="tab:red",
                label=f"apex: rise {m['apex_rise_m'] * 100:.1f} cm")
        ax.plot([m["clearance_time_s"]], [m["clearance_m"] * 100], "^", color="tab:blue",
                label=f"clearance {m['clearance_m'] * 100:.1f} cm")
    for i, b in enumerate(m.get("bounces") or []):
        ax.axvline(b["t_start"], color="tab:orange", lw=0.8, ls="--", label="bounce" if i == 0 else None)
    for i, h in enumerate(m.get("hops") or []):
        te = h["t_end"] if h["t_end"] is not None else t[-1]
        ax.axvspan(h["t_start"], te, color="0.6", alpha=0.15, label="later hop" if i == 0 else None)


def _summary_static_estimate(ax, m) -> None:
    """The eq-2.19 static estimate as a note above the heights, then the height panel's labels."""
    est = (m.get("static_estimate") or {}).get("h_estimate_m")
    if est is not None:
        ax.text(0.01, 0.97, f"static estimate eq 2.19: h = {est * 100:.0f} cm (off scale); simulated / static "
                f"= {m.get('apex_rise_over_static', float('nan')):.3f}", transform=ax.transAxes, fontsize=7.5,
                va="top")
    lo, hi = ax.get_ylim()
    ax.set_ylim(lo, hi + 0.15 * (hi - lo))  # room for the static-estimate line above the apex
    ax.set_ylabel("height (cm)")
    ax.legend(fontsize=7, loc="center left", ncol=2)
    ax.grid(alpha=0.3)


def _summary_legs(a_angle, a_torque, traj, t) -> None:
    """Joint angle (deg) and motor torque (N·m) of every leg, one style per leg."""
    labels = traj.leg_labels
    for k in range(traj.joint_angles.shape[1]):
        a_angle.plot(t, np.degrees(traj.joint_angles[:, k]), **leg_style(k), label=f"leg {labels[k]}")
    a_angle.set_ylabel("joint angle α (deg)")
    a_angle.legend(fontsize=7, ncol=3, loc="lower right")
    a_angle.grid(alpha=0.3)
    u = np.asarray(traj.u, float)
    for k in range(u.shape[1]):
        a_torque.plot(t, u[:, k], **leg_style(k), label=f"leg {labels[k]}")
    a_torque.set_ylabel("motor torque (N·m)")
    a_torque.set_xlabel("time (s)")
    a_torque.legend(fontsize=7, ncol=3, loc="upper left")
    a_torque.grid(alpha=0.3)


def _summary_energies(ax, traj, t, m) -> None:
    """Energies relative to the start of the run (J): motor work, elastic, gravity, kinetic (COM and the
    rest), dissipated (total and each mechanism above 2 % of it) and the power-balance residual × 1000."""
    E = traj.energy
    d0 = lambda y: np.asarray(y, float) - float(np.asarray(y, float)[0])  # noqa: E731
    W = d0(np.asarray(traj.motor_work).sum(axis=1))
    elastic = sum(d0(E[k]) for k in ("torsion", "cable", "barrier", "roll") if k in E)
    mass = m.get("mass_kg")
    vg = np.asarray(traj.com_vel, float)
    ke_com = 0.5 * mass * np.einsum("ij,ij->i", vg, vg) if mass else None
    D = sum(d0(v) for v in traj.dissipated.values())
    ax.plot(t, W, "k-", lw=2.0, label="motor work W")
    ax.plot(t, elastic, "-", color="tab:purple", lw=1.4, label="Δ elastic (springs, cables, barrier, roll)")
    ax.plot(t, d0(E["gravity"]), "-", color="tab:brown", lw=1.2, label="Δ gravity")
    if ke_com is not None:
        ax.plot(t, ke_com - ke_com[0], "-", color="tab:red", lw=1.2, label="kinetic: COM translation ½ m v_G²")
        ax.plot(t, d0(E["kinetic"]) - (ke_com - ke_com[0]), "-", color="tab:orange", lw=1.0,
                label="kinetic: rotation + vibration")
    ax.plot(t, D, "-", color="tab:gray", lw=1.6, label="dissipated (all mechanisms)")
    for mech, y in traj.dissipated.items():
        if float(np.asarray(y)[-1]) > 0.02 * max(float(D[-1]), 1e-12):
            ax.plot(t, d0(y), ":", lw=1.0, label=f"  dissipated: {mech.replace('_', ' ')}")
    ax.plot(t, -np.asarray(traj.power_residual) * 1e3, "-", color="tab:cyan", lw=0.8,
            label="power-balance residual × 1000")
    ax.set_ylabel("energy since t = 0 (J)")
    ax.set_xlabel("time (s)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="upper left")
    ax.set_title("where the energy goes", fontsize=10)


def _summary_budget(ax, m) -> None:
    """The energy budget (J from t = 0) up to take-off and up to the apex as horizontal bars."""
    bud = m.get("budget") or {}
    wins = [(k, lab) for k, lab in (("take_off", "to take-off"), ("apex", "to apex")) if k in bud]
    if not wins:
        ax.axis("off")
        return
    y = np.arange(len(_BUDGET_ROWS))
    h = 0.8 / len(wins)
    for i, (k, lab) in enumerate(wins):
        vals = [get(bud[k]) for _, get in _BUDGET_ROWS]
        ax.barh(y + (i - (len(wins) - 1) / 2) * h, vals, height=h, label=f"{lab} ({bud[k]['t_s']:.3f} s)",
                color=("tab:blue", "tab:red")[i % 2], alpha=0.8)
    ax.set_yticks(y, [lab for lab, _ in _BUDGET_ROWS], fontsize=7)
    ax.invert_yaxis()
    ax.axvline(0, color="k", lw=0.6)
    ax.set_xlabel("J (from t = 0)")
    ax.legend(fontsize=7, loc="lower right")
    ax.grid(alpha=0.3, axis="x")


def _summary_title(m, pr) -> str:
    """The figure title: kind of jump, torque, legs, face and the headline metrics."""
    kind = {"standard": "standard jump", "release": "release jump", "profile": "torque-profile jump"}.get(
        pr.get("kind"), "jump")
    return (f"{kind}: τ = {pr.get('torque_Nm', float('nan')):.4g} N·m on legs "
            f"{', '.join(pr.get('jumping_leg_labels', []))}, face {{{', '.join(pr.get('face_labels', []))}}}"
            + (f" — apex rise {m['apex_rise_m'] * 100:.1f} cm, clearance {m['clearance_m'] * 100:.1f} cm, "
               f"flight {m['flight_time_s']:.3f} s" if m.get("took_off") and m.get("flight_time_s") else ""))


def plot_ocp_trajectories(runs: dict, path, title: str | None = None) -> None:
    """Baseline and optimised jumps overlaid (one colour per run, solid/dashed for the two motors of the
    jumping pair): torque, joint angle, joint speed, motor power and COM height over time, the release
    marked.  ``runs``: label → the dict of :func:`el_tensegrity.ocp.verify.traces`.  Written atomically."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    panels = (("torque_Nm", "torque τ (N·m)", 1.0), ("joint_angle_rad", "joint angle α (deg)", 180 / math.pi),
              ("joint_speed_rad_s", "joint speed α̇ (rad/s)", 1.0), ("motor_power_W", "motor power −τα̇ (W)", 1.0))
    fig, axes = plt.subplots(5, 1, figsize=(8, 11), sharex=True)
    colours = ("tab:gray", "tab:red", "tab:blue", "tab:green", "tab:purple")
    for j, (label, tr) in enumerate(runs.items()):
        c = colours[j % len(colours)]
        t = np.asarray(tr["t_s"])
        for ax, (key, ylabel, f) in zip(axes, panels):
            y = np.asarray(tr[key]) * f
            for k in range(y.shape[1]):
                ax.plot(t, y[:, k], color=c, ls="-" if k == 0 else "--", lw=1.4 if k == 0 else 1.0,
                        label=label if k == 0 else None)
            ax.set_ylabel(ylabel)
        com = np.asarray(tr["com_m"])
        rise = tr.get("apex_rise_m")
        axes[4].plot(t, (com[:, 2] - tr.get("rest_com_height_m", com[0, 2])) * 100, color=c,
                     label=f"{label}" + (f": apex rise {rise * 100:.1f} cm" if rise is not None else ""))
        if tr.get("release_s"):
            for ax in axes:
                ax.axvline(tr["release_s"], color=c, ls=":", lw=0.8)
    axes[4].set_ylabel("COM rise above rest (cm)")
    axes[4].set_xlabel("time (s)")
    for ax in axes:
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8, loc="best")
    axes[4].legend(fontsize=8, loc="best")
    if title:
        axes[0].set_title(title)
    fig.tight_layout()
    try:
        save_figure_atomic(fig, path, dpi=110)
    finally:
        plt.close(fig)


def plot_knot_convergence(rows, path, title: str | None = None) -> None:
    """Optimised apex rise (predicted and re-simulated) against the number of knots per phase.
    ``rows``: dicts with ``knots``, ``predicted_m``, ``verified_m`` and ``label`` (one line per label)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 4))
    labels = sorted({r["label"] for r in rows})
    for lab in labels:
        rr = sorted((r for r in rows if r["label"] == lab), key=lambda r: r["knots"])
        k = [r["knots"] for r in rr]
        ax.plot(k, [r["predicted_m"] * 100 for r in rr], "o-", label=f"{lab}: optimiser")
        ax.plot(k, [(r["verified_m"] or np.nan) * 100 for r in rr], "x--", label=f"{lab}: re-simulated")
    ax.set_xlabel("knots per phase")
    ax.set_ylabel("apex COM rise (cm)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    if title:
        ax.set_title(title)
    fig.tight_layout()
    try:
        save_figure_atomic(fig, path, dpi=110)
    finally:
        plt.close(fig)
