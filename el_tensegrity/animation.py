"""Animations and still frames of a jump (plotting layer: matplotlib, imported only inside functions).

Input is a :class:`~el_tensegrity.scenarios.JumpTrajectory` — from :meth:`JumpResult.trajectory()
<el_tensegrity.scenarios.JumpResult.trajectory>` or a saved NPZ (:func:`~el_tensegrity.scenarios.load_trajectory`) —
so a saved jump renders without rebuilding the model (``el-tensegrity animate RESULT``).

What a frame shows: the legs (two half-bars through the joint, one colour per leg, labelled with the
report's leg numbers), rigid bars, the cables coloured by tension (colour bar in N) with slack cables
dashed grey, the end-node numbers, the ground plane z = 0 with the robot's shadow, the COM and its path,
and below the 3-D view the motor torques of every leg against time with a cursor (the torque shown at the
frame's time).  The 3-D axes have equal scales (the box aspect equals the data ranges), fixed for the
whole animation, so heights and distances can be compared between frames.

Frames are rendered off-screen (a :class:`matplotlib.figure.Figure` on the Agg canvas: no display needed)
and written as a GIF by Pillow (the default; Pillow comes with matplotlib) with one palette for all frames,
or as an MP4 by matplotlib's ffmpeg writer (when ``ffmpeg`` is on the PATH), atomically.  Playback: ``fps`` frames per second at
``speed`` × real time (default a quarter: the 35 ms push-off of the standard jump then spans 3 frames, under
one at real time).

A **multi-jump run** (:meth:`~el_tensegrity.scenarios.multijump.MultiJumpResult.trajectory`, its saved
NPZ, ``protocol.kind == "multi-jump"``) renders the same way over the whole run by default, with
the jump number and mode at each frame; its torque panel shows every leg that was actuated in any jump.
``max_frames`` caps the frame count of a long run by raising the playback speed (the effective speed is
returned and shown on the clock line): 60 s of rolling at real time and 20 fps would be 1200 frames.
"""

from __future__ import annotations

import math
import shutil
from pathlib import Path

import numpy as np

from .plotting import LEG_STYLES

__all__ = ["ANIMATION_SUFFIXES", "animate", "still_frames", "frame_times", "check_animation_path",
           "ffmpeg_available", "is_multi_jump", "MAX_FRAMES"]

#: Animation formats by suffix.
ANIMATION_SUFFIXES = (".gif", ".mp4")

#: Default cap on the frames of one animation (30 s of video at 20 fps; a standard jump needs 89).
MAX_FRAMES = 600

def ffmpeg_available() -> bool:
    """True when matplotlib can write MP4 (an ``ffmpeg`` executable on the PATH)."""
    return shutil.which("ffmpeg") is not None


def check_animation_path(path) -> str:
    """The writer for ``path`` by its suffix (``"pillow"`` for .gif, ``"ffmpeg"`` for .mp4); a clear error
    naming the path for any other suffix or for .mp4 without ffmpeg."""
    suf = Path(path).suffix.lower()
    if suf not in ANIMATION_SUFFIXES:
        raise ValueError(f"animation file {str(path)!r} is not allowed: the suffix must be .gif or .mp4 (.mp4 "
                         f"needs ffmpeg)")
    if suf == ".mp4" and not ffmpeg_available():
        raise ValueError(f"animation file {str(path)!r} is not allowed: MP4 needs ffmpeg on the PATH (not found); "
                         f"write a .gif instead")
    return "pillow" if suf == ".gif" else "ffmpeg"


def is_multi_jump(traj) -> bool:
    """True for the trajectory of a whole multi-jump run."""
    return traj.meta.get("protocol", {}).get("kind") == "multi-jump"


def frame_times(traj, fps: float = 20.0, speed: float = 0.25, window=None, max_frames: int | None = None) -> np.ndarray:
    """Simulated times (s) of the frames: every ``speed / fps`` s over ``window`` = ``(t_a, t_b)``
    (default: from 0.1 s before the release to the end of the run; the whole run when it starts at the
    release or is a multi-jump run).  With ``max_frames``, a window that would need more frames is covered
    by ``max_frames`` equally spaced ones (a faster playback: ``speed = (t_b − t_a) fps / (max_frames − 1)``)."""
    for name, v in (("fps", fps), ("speed", speed)):
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v <= 0:
            raise ValueError(f"{name} = {v!r} is not allowed: must be a finite number > 0")
    if max_frames is not None and (isinstance(max_frames, bool) or not isinstance(max_frames, (int, np.integer))
                                   or max_frames < 2):
        raise ValueError(f"max_frames = {max_frames!r} is not allowed: must be an integer >= 2 (or None)")
    t = np.asarray(traj.t, float)
    if window is None:
        t_rel = float(traj.meta.get("protocol", {}).get("release_time_s", t[0]) or t[0])
        window = (max(t[0], t_rel - 0.1), t[-1])
    ta, tb = (float(w) for w in window)
    if not (math.isfinite(ta) and math.isfinite(tb) and t[0] <= ta < tb <= t[-1] + 1e-12):
        raise ValueError(f"window = {window!r} is not allowed: need t_a < t_b inside the run [{t[0]:g}, {t[-1]:g}] s")
    n = int(math.floor((tb - ta) / (speed / fps) + 1e-9)) + 1
    if max_frames is not None and n > max_frames:
        return np.linspace(ta, tb, int(max_frames))
    return ta + np.arange(n) * (speed / fps)


def _lerp(t, Y, at):
    """Rows of ``Y`` (N × …) linearly interpolated at the times ``at``."""
    k = np.clip(np.searchsorted(t, at, side="right") - 1, 0, len(t) - 2)
    s = np.clip((at - t[k]) / (t[k + 1] - t[k]), 0.0, 1.0)
    s = s.reshape((-1,) + (1,) * (Y.ndim - 1))
    return (1 - s) * Y[k] + s * Y[k + 1]


class _Scene:
    """The artists of one 3-D view of the robot, updated in place frame by frame."""

    def __init__(self, fig, ax, traj, t_frames, *, labels=True, colorbar=True, title=True, zoom=1.0):
        import matplotlib as mpl

        self.ax, self.traj = ax, traj
        t = np.asarray(traj.t, float)
        self.t = t
        self.ends = traj.end_nodes
        self.joints = np.asarray(traj.joints, float)
        sel = (t >= t_frames[0] - 1e-12) & (t <= t_frames[-1] + 1e-12)
        pts = np.concatenate([self.ends[sel].reshape(-1, 3), self.joints[sel].reshape(-1, 3)]) \
            if self.joints.size else self.ends[sel].reshape(-1, 3)
        lo, hi = pts.min(axis=0), pts.max(axis=0)
        pad = 0.06 * max(hi - lo)
        lo, hi = lo - pad, hi + pad
        lo[2] = min(lo[2] + pad, 0.0)  # the ground plane z = 0 is always in view
        ax.set_xlim(lo[0], hi[0])
        ax.set_ylim(lo[1], hi[1])
        ax.set_zlim(lo[2], hi[2])
        ax.set_box_aspect(tuple(hi - lo), zoom=zoom)  # equal scales: 1 m is as long along x, y and z
        ax.set_xlabel("x (m)", fontsize=8, labelpad=-2)
        ax.set_ylabel("y (m)", fontsize=8, labelpad=-2)
        ax.set_zlabel("z (m)", fontsize=8, labelpad=-2)
        ax.tick_params(labelsize=7, pad=-1)
        ax.view_init(elev=16, azim=-62)
        # ground plane z = 0 with a light grid
        from mpl_toolkits.mplot3d.art3d import Poly3DCollection

        gx = [lo[0], hi[0], hi[0], lo[0]]
        gy = [lo[1], lo[1], hi[1], hi[1]]
        ax.add_collection3d(Poly3DCollection([list(zip(gx, gy, [0.0] * 4))], facecolor="0.88", edgecolor="0.6",
                                             alpha=0.6, zorder=0))
        for xg in np.linspace(lo[0], hi[0], 7):
            ax.plot([xg, xg], [lo[1], hi[1]], [0, 0], color="0.75", lw=0.4)
        for yg in np.linspace(lo[1], hi[1], 7):
            ax.plot([lo[0], hi[0]], [yg, yg], [0, 0], color="0.75", lw=0.4)
        tens = np.asarray(traj.cable_tension, float)[sel]
        tmax = float(np.max(tens)) if tens.size and np.max(tens) > 0 else 1.0
        self.norm = mpl.colors.Normalize(vmin=0.0, vmax=tmax)
        self.cmap = mpl.colormaps["viridis"]
        self.cables = [ax.plot([], [], [], lw=1.1)[0] for _ in traj.cables]
        self.legs = []
        self.shadows = []
        for k in range(len(traj.legs)):
            c, _, _ = LEG_STYLES[k % len(LEG_STYLES)]
            self.legs.append(ax.plot([], [], [], color=c, lw=3.2, solid_capstyle="round",
                                     label=f"leg {traj.leg_labels[k]}")[0])
            self.shadows.append(ax.plot([], [], [], color="0.55", lw=2.0, alpha=0.5)[0])
        self.bars = [ax.plot([], [], [], color="k", lw=3.0)[0] for _ in traj.bars]
        self.joint_dots = ax.scatter([], [], [], s=[], c=[], cmap="Reds", vmin=0, vmax=1, depthshade=False,
                                     edgecolors="k", linewidths=0.4)
        self.com_dot = ax.plot([], [], [], "o", color="k", ms=5, mfc="yellow", label="COM")[0]
        self.com_path = ax.plot([], [], [], color="k", lw=0.8, ls=":")[0]
        self.node_text = [ax.text(0, 0, 0, lab, fontsize=6.5, color="0.25") for lab in traj.node_labels] \
            if labels else []
        self.title = ax.set_title("", fontsize=9) if title else None
        u = np.asarray(traj.u, float)
        self.umax = float(np.max(np.abs(u))) if u.size and np.max(np.abs(u)) > 0 else 1.0
        self.clock, self.speed, self.caption = None, None, None
        if colorbar:
            self.add_colorbar(fig, None, ax=ax)
            ax.legend(loc="upper left", fontsize=6.5, ncol=2, frameon=False)

    def add_colorbar(self, fig, cax, ax=None):
        import matplotlib as mpl

        sm = mpl.cm.ScalarMappable(norm=self.norm, cmap=self.cmap)
        cb = fig.colorbar(sm, cax=cax, ax=ax, shrink=0.55, pad=0.02, fraction=0.035) if cax is None else \
            fig.colorbar(sm, cax=cax)
        cb.set_label("cable tension (N); slack: dashed grey", fontsize=7)
        cb.ax.tick_params(labelsize=7)

    def draw(self, tf: float):
        t, traj = self.t, self.traj
        X = _lerp(t, self.ends, np.array([tf]))[0]
        J = _lerp(t, self.joints, np.array([tf]))[0] if self.joints.size else np.zeros((0, 3))
        k = int(np.clip(np.searchsorted(t, tf), 0, len(t) - 1))
        tens = np.asarray(traj.cable_tension)[k]
        taut = np.asarray(traj.cable_taut)[k] > 0.5
        for c, (i, j) in enumerate(traj.cables):
            ln = self.cables[c]
            ln.set_data_3d(*np.c_[X[i], X[j]])
            if taut[c]:
                ln.set_color(self.cmap(self.norm(tens[c])))
                ln.set_linestyle("-")
                ln.set_linewidth(1.3)
            else:
                ln.set_color("0.55")
                ln.set_linestyle((0, (3, 2)))
                ln.set_linewidth(0.9)
        for kk, (i, j) in enumerate(traj.legs):
            P = np.c_[X[i], J[kk], X[j]] if J.size else np.c_[X[i], X[j]]
            self.legs[kk].set_data_3d(*P)
            self.shadows[kk].set_data_3d(P[0], P[1], np.zeros(P.shape[1]))
        for b, (i, j) in enumerate(traj.bars):
            self.bars[b].set_data_3d(*np.c_[X[i], X[j]])
        u = _lerp(t, np.asarray(traj.u, float), np.array([tf]))[0]
        if J.size:
            self.joint_dots._offsets3d = (J[:, 0], J[:, 1], J[:, 2])
            mag = np.abs(u[:len(J)]) / self.umax
            self.joint_dots.set_sizes(18 + 70 * mag)
            self.joint_dots.set_array(mag)
        G = _lerp(t, np.asarray(traj.com, float), np.array([tf]))[0]
        self.com_dot.set_data_3d([G[0]], [G[1]], [G[2]])
        past = t <= tf
        C = np.asarray(traj.com)[past]
        if len(C) > 2000:  # a long run: thin the drawn path (sub-millimetre detail at this scale), keep its end
            C = np.concatenate([C[::len(C) // 1000], C[-1:]])
        self.com_path.set_data_3d(C[:, 0], C[:, 1], C[:, 2])
        for i, txt in enumerate(self.node_text):
            txt.set_position_3d(X[i] + 0.012)
        if self.title is not None or self.clock is not None:
            zmin = min(X[:, 2].min(), J[:, 2].min() if J.size else np.inf)
            phase = "flight" if zmin > 0 else "stance"
            text = f"t = {tf:.3f} s · {phase} · COM height {G[2] * 100:.1f} cm"
            if self.caption is not None:
                text += self.caption(tf)
            if self.clock is not None:
                self.clock.set_text(text + f" · playback {self.speed:.3g}× real time")
            else:
                self.title.set_text(text)


class _TorquePanel:
    """Torque of every motor against time (leg labels, the leg styles) with a cursor at the frame time."""

    def __init__(self, ax, traj, t_frames):
        t = np.asarray(traj.t, float)
        u = np.asarray(traj.u, float)
        sel = (t >= t_frames[0] - 0.05) & (t <= max(t_frames[-1], t_frames[0] + 0.05) + 1e-12)
        self.ax = ax
        active = [k for k in range(u.shape[1]) if np.any(u[:, k] != 0)] or list(range(u.shape[1]))
        for k in active:
            c, ls, lw = LEG_STYLES[k % len(LEG_STYLES)]
            ax.plot(t[sel], u[sel, k], color=c, ls=ls, lw=min(lw, 2.0), label=f"leg {traj.leg_labels[k]}")
        idle = [k for k in range(u.shape[1]) if k not in active]
        if idle:
            ax.plot([], [], color="0.5", lw=0.8, label="legs " + ", ".join(traj.leg_labels[k] for k in idle) + ": 0")
        ax.set_xlim(t[sel][0], t[sel][-1])
        ax.set_ylabel("torque (N·m)", fontsize=7)
        ax.set_xlabel("time (s)", fontsize=7)
        ax.tick_params(labelsize=7)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=6, loc="upper right", ncol=3, frameon=False)
        self.cursor = ax.axvline(t_frames[0], color="k", lw=0.9)
        self.text = ax.text(0.01, 0.85, "", transform=ax.transAxes, fontsize=7)
        self.t, self.u, self.active = t, u, active

    def draw(self, tf):
        self.cursor.set_xdata([tf, tf])
        uk = _lerp(self.t, self.u, np.array([tf]))[0]
        self.text.set_text("τ = " + ", ".join(f"{uk[k]:.1f}" for k in self.active) + " N·m")


def _figure(size, dpi):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=size, dpi=dpi)
    FigureCanvasAgg(fig)
    return fig


def _grab(fig):
    """The figure as an RGB image (rendered on its Agg canvas)."""
    from PIL import Image

    fig.canvas.draw()
    w, h = fig.canvas.get_width_height()
    return Image.frombuffer("RGBA", (w, h), fig.canvas.buffer_rgba(), "raw", "RGBA", 0, 1).convert("RGB")


def _write_gif(fig, draw, times, path, fps, bar):
    """Render every frame and write an animated GIF (Pillow) with one 255-colour palette for all frames,
    taken from the first, middle and last frames: no colour flicker between frames, and about a third less
    time than matplotlib's Pillow writer (which re-renders through ``savefig`` and quantises each frame on
    its own)."""
    from PIL import Image

    probe = []
    for tf in (times[0], times[len(times) // 2], times[-1]):
        draw(tf)
        probe.append(_grab(fig))
    w, h = probe[0].size
    montage = Image.new("RGB", (w, h * len(probe)))
    for i, im in enumerate(probe):
        montage.paste(im, (0, i * h))
    palette = montage.quantize(colors=255, method=Image.Quantize.MEDIANCUT)
    frames = []
    for tf in times:
        draw(tf)
        frames.append(_grab(fig).quantize(palette=palette, dither=Image.Dither.NONE))
        bar.update(1)
    frames[0].save(path, format="GIF", save_all=True, append_images=frames[1:], duration=round(1000 / fps),
                   loop=0)


def animate(traj, path, *, fps: float = 20.0, speed: float = 0.25, window=None, size=(8.0, 6.4),
            dpi: int = 100, progress: bool = True, labels: bool = True, max_frames: int | None = MAX_FRAMES) -> dict:
    """Render the jump or multi-jump run ``traj`` to ``path`` (.gif, or .mp4 with ffmpeg), atomically.

    ``fps`` frames per second of video, ``speed`` simulated seconds per video second, ``window`` the
    simulated time span, ``max_frames`` the cap on the frame count (see :func:`frame_times`), ``size``
    (inches) × ``dpi`` the frame size in pixels.  Returns ``{"path", "frames", "size_px", "writer", "fps",
    "speed", "window_s"}`` with the effective ``speed``."""
    import matplotlib.animation as manim

    from .io import atomic_path
    from .progress import progress_bar

    writer_name = check_animation_path(path)
    times = frame_times(traj, fps, speed, window, max_frames)
    if len(times) > 1:
        speed = float((times[1] - times[0]) * fps)
    fig = _figure(size, dpi)
    ax = fig.add_axes((0.02, 0.27, 0.84, 0.70), projection="3d")
    scene = _Scene(fig, ax, traj, times, labels=labels, colorbar=False, title=False, zoom=1.08)
    scene.add_colorbar(fig, fig.add_axes((0.86, 0.36, 0.018, 0.5)))
    fig.legend(handles=scene.legs + [scene.com_dot], loc="upper left", bbox_to_anchor=(0.005, 0.93), fontsize=7,
               frameon=False)
    panel = _TorquePanel(fig.add_axes((0.09, 0.065, 0.88, 0.17)), traj, times)
    if is_multi_jump(traj):
        head, scene.caption = _multi_jump_header(traj.meta)
    else:
        m = traj.metrics
        head = "el_tensegrity jump"
        if m.get("took_off"):
            head += (f" · apex rise {m['apex_rise_m'] * 100:.1f} cm · clearance {m['clearance_m'] * 100:.1f} cm"
                     + (f" · flight {m['flight_time_s']:.3f} s" if m.get("flight_time_s") else ""))
    fig.text(0.01, 0.985, head, fontsize=8.5, va="top", weight="bold")
    clock = fig.text(0.01, 0.955, "", fontsize=8.5, va="top")
    scene.clock = clock
    scene.speed = speed
    def draw(tf):
        scene.draw(tf)
        panel.draw(tf)

    with atomic_path(path) as tmp, progress_bar(len(times), f"rendering {Path(path).name}", enabled=progress,
                                                unit="frame") as bar:
        if writer_name == "pillow":
            _write_gif(fig, draw, times, tmp, fps, bar)
        else:
            writer = manim.FFMpegWriter(fps=fps, codec="libx264", extra_args=["-pix_fmt", "yuv420p"])
            with writer.saving(fig, str(tmp), dpi):
                for tf in times:
                    draw(tf)
                    writer.grab_frame()
                    bar.update(1)
    w, h = fig.canvas.get_width_height()
    return {"path": str(path), "frames": int(len(times)), "size_px": [int(w), int(h)], "writer": writer_name,
            "fps": float(fps), "speed": float(speed), "window_s": [float(times[0]), float(times[-1])]}


def _multi_jump_header(meta):
    """Title of a multi-jump animation and the per-frame caption (the jump under way, its mode and legs)."""
    jumps = meta.get("jumps") or []
    modes = meta.get("modes") or {}
    n = meta.get("n_jumps", len(jumps))
    head = (f"el_tensegrity multi-jump run · {n} jump{'' if n == 1 else 's'} "
            f"({modes.get('two-leg', 0)} two-legged, {modes.get('one-leg', 0)} one-legged)")
    if meta.get("travel_m") is not None:
        head += f" · travel {meta['travel_m'] * 100:.0f} cm rest to rest"
    starts = np.array([j["t_s"] for j in jumps], float)

    def caption(tf):
        k = int(np.searchsorted(starts, tf + 1e-12, side="right"))  # jumps decided by tf
        if k == 0:
            return " · at rest, before jump 1"
        j = jumps[k - 1]
        legs = " ".join(j.get("leg_labels") or [])
        return f" · jump {k}: {j['mode']} (legs {legs})"

    return head, caption


def still_frames(traj, path, times=None, *, n: int = 5, size_per_frame=(3.2, 3.6), dpi: int = 110,
                 labels: bool = False) -> Path:
    """A PNG strip of ``n`` frames side by side at ``times`` (default: rest, release, take-off, apex,
    touch-down when the run has them, else equally spaced), with the same fixed equal-scale axes."""
    from .plotting import save_figure_atomic

    t = np.asarray(traj.t, float)
    if times is None:
        m, pr = traj.metrics, traj.meta.get("protocol", {})
        cand = [t[0], pr.get("release_time_s"), m.get("take_off_time_s"),
                m.get("apex_time_s") if m.get("apex_reached") else None, m.get("touch_down_time_s")]
        times = [c for c in cand if c is not None]
        times = sorted(set(float(c) for c in times))
        if len(times) < 2:
            times = list(np.linspace(t[0], t[-1], n))
    times = np.asarray(times, float)
    if np.any(times < t[0]) or np.any(times > t[-1]):
        raise ValueError(f"times = {times.tolist()} is not allowed: must lie inside the run [{t[0]:g}, {t[-1]:g}] s")
    names = {}
    m, pr = traj.metrics, traj.meta.get("protocol", {})
    for key, lab in (("release_time_s", "release"),):
        if pr.get(key) is not None:
            names[round(pr[key], 9)] = lab
    for key, lab in (("take_off_time_s", "take-off"), ("apex_time_s", "apex"), ("touch_down_time_s", "touch-down")):
        if m.get(key) is not None:
            names[round(m[key], 9)] = lab
    names.setdefault(round(float(t[0]), 9), "rest")
    k = len(times)
    fig = _figure((size_per_frame[0] * k, size_per_frame[1]), dpi)
    span = np.array([times.min(), times.max()])
    for i, tf in enumerate(times):
        ax = fig.add_subplot(1, k, i + 1, projection="3d")
        sc = _Scene(fig, ax, traj, span, labels=labels, colorbar=False, title=False)
        sc.draw(tf)
        ax.set_title(f"{names.get(round(float(tf), 9), '')}  t = {tf:.3f} s".strip(), fontsize=9)
    fig.subplots_adjust(left=0.0, right=1.0, bottom=0.02, top=0.92, wspace=0.0)
    save_figure_atomic(fig, path, dpi=dpi, bbox_inches=None)
    return Path(path)
