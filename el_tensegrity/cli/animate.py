"""``el-tensegrity animate RESULT``: render a saved jump (the ``.npz`` trajectory of ``el-tensegrity jump``,
or its ``.json``) or a whole multi-jump run (``multijump.npz`` of ``el-tensegrity roll --out``) as an
animation (GIF, or MP4 with ffmpeg) and/or a still strip of frames (PNG), without rebuilding the model.
At most 600 frames: a longer window plays faster (the speed used is printed)."""

from __future__ import annotations

from pathlib import Path

from ._common import check_output_file

NAME = "animate"
HELP = ("render a saved jump trajectory (.npz from el-tensegrity jump or roll, or its .json) as a GIF/MP4 or a "
        "PNG strip")


def _window(text):
    try:
        a, b = (float(s) for s in str(text).split(","))
    except ValueError:
        raise ValueError(f"--window = {text!r} is not allowed: give two times in s, e.g. 1.4,2.5") from None
    return a, b


def add_arguments(ap) -> None:
    ap.add_argument("result", metavar="RESULT", help="jump trajectory (.npz) or the jump's JSON naming it")
    ap.add_argument("--out", metavar="PATH", help="animation file, .gif or .mp4 (default: RESULT with .gif)")
    ap.add_argument("--still", metavar="PATH.png", help="also write a strip of frames (rest, release, take-off, "
                    "apex, touch-down) as PNG")
    ap.add_argument("--fps", type=float, default=20.0, help="frames per second (default 20)")
    ap.add_argument("--speed", type=float, default=0.25, help="playback speed, simulated s per video s "
                    "(default 0.25)")
    ap.add_argument("--window", metavar="T0,T1", help="simulated time span to render, s (default: 0.1 s before "
                    "the release to the end)")
    ap.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")


def run(args) -> int:
    from ..animation import animate, check_animation_path, frame_times, still_frames
    from ..scenarios.jump import load_trajectory

    src = Path(args.result)
    if not src.is_file():
        raise ValueError(f"RESULT {args.result!r} is not allowed: no such file")
    out = check_output_file(args.out or src.with_suffix(".gif"), "--out", (".gif", ".mp4"))
    check_animation_path(out)
    still = check_output_file(args.still, "--still", (".png",)) if args.still else None
    window = _window(args.window) if args.window else None
    traj = load_trajectory(src)
    frame_times(traj, args.fps, args.speed, window)  # refuse a bad window before rendering
    info = animate(traj, out, fps=args.fps, speed=args.speed, window=window, progress=not args.no_progress)
    print(f"el-tensegrity animate: {info['frames']} frames, {info['size_px'][0]}×{info['size_px'][1]} px, "
          f"{info['fps']:g} fps at {info['speed']:g}× real time, t = {info['window_s'][0]:.3f}–"
          f"{info['window_s'][1]:.3f} s")
    print(f"  wrote {out}")
    if still is not None:
        still_frames(traj, still)
        print(f"  wrote {still}")
    return 0
