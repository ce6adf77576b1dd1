"""``el-tensegrity jump``: simulate a jump of the robot and report how high and how far it goes.

The standard jump by default (rest on the open face {1, 3, 6}, torque 0 → τ on legs 1–7 and 6–12 over
``--ramp`` s, hold ``--hold`` s, release, ``--after`` s more), ``--release`` for the release jump from the
held compressed state, ``--torque-profile FILE.json`` to replay a torque table.  Prints the table of
:func:`el_tensegrity.scenarios.format_jump_table`; writes JSON, the trajectory (NPZ/CSV), a PNG summary and
an animation (GIF, or MP4 with ffmpeg) on request — ``--out DIR`` writes all of them.  Every output path is
checked before the simulation starts.

Exit codes: 0 = done and the power balance ``max |E(t) − E(0) + D(t) − W(t)|`` is within ``--power-tol`` of
the energy scale; 1 = that check failed (the figures are still printed and written, the JSON's ``checks``
says why), the integration failed or a run bound (``--max-wall``, ``--max-steps-per-second``) was reached;
2 = bad input; 3 = internal error (the table of ``el_tensegrity.cli._common.EXIT_CODES``).
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

from ._checks import check, report, summary_line
from ._common import add_bounds_arguments, add_params_arguments, load_params, number, run_limits
from ._common import check_output_dir, check_output_file
from .simulate import POWER_TOL_RANGE, RTOL_RANGE

#: Default power-balance tolerance, relative to the run's energy scale (the standard jump: ~4e-7).
POWER_TOL = 1e-4

NAME = "jump"
HELP = ("simulate a jump (standard, --release, or --torque-profile): apex, clearance, distance, flight time, "
        "take-off velocity, stored energy, efficiency, energy budget; --out DIR for JSON, trajectory, plots, "
        "animation")


def add_arguments(ap) -> None:
    add_params_arguments(ap)
    g = ap.add_argument_group("protocol")
    g.add_argument("--release", action="store_true", help="release jump: start from the static compressed "
                   "state with the torque held, release at t = 0")
    g.add_argument("--torque", type=float, default=None, metavar="N·m", help="torque on each leg of the "
                   "jumping pair (default: the parameters' motor_torque_Nm, 50; at most motor_torque_limit_Nm)")
    g.add_argument("--face", default=None, metavar="i,j,k", help="open rest face, 0-based node indices "
                   "(default 0,2,5 = report nodes 1,3,6)")
    g.add_argument("--ramp", type=float, default=None, metavar="S", help="torque ramp 0 → τ, s (default 0.5)")
    g.add_argument("--hold", type=float, default=None, metavar="S", help="hold at τ before the release, s "
                   "(default 1.0)")
    g.add_argument("--after", type=float, default=None, metavar="S", help="simulated time after the release "
                   "(after the profile's last knot with --torque-profile), s (default 1.0)")
    g.add_argument("--torque-profile", metavar="FILE.json", help="replay a torque profile (t_s, torque_Nm per "
                   "motor) from rest instead of the ramp-and-hold")
    g.add_argument("--min-flight", type=float, default=None, metavar="S", help="minimum airborne time of the "
                   "flight; shorter airborne phases are bounces (default 0.005 s)")
    n = ap.add_argument_group("numerics")
    n.add_argument("--rtol", type=number(*RTOL_RANGE), default=1e-6, help="IDAS relative tolerance (default "
                   f"1e-6, range {RTOL_RANGE[0]:g}..{RTOL_RANGE[1]:g})")
    n.add_argument("--power-tol", type=number(*POWER_TOL_RANGE), default=POWER_TOL, help="relative power-balance "
                   f"residual allowed (default {POWER_TOL:g}, range {POWER_TOL_RANGE[0]:g}..{POWER_TOL_RANGE[1]:g}); "
                   "above it the exit code is 1")
    add_bounds_arguments(n)
    n.add_argument("--interpreted", action="store_true", help="interpreted CasADi functions instead of the "
                   "compiled (cached) library")
    n.add_argument("--no-static", action="store_true", help="skip the static estimate of eq 2.19 (form finding)")
    o = ap.add_argument_group("outputs (checked before the simulation starts)")
    o.add_argument("--out", metavar="DIR", help="write everything to DIR: jump.json, jump.npz, jump.csv, jump.png, "
                   "jump.gif (created if missing)")
    o.add_argument("--json", metavar="PATH.json", help="the figures, protocol, parameters and checks as JSON")
    o.add_argument("--trajectory", metavar="PATH", help="the trajectory: .npz (with the geometry, for "
                   "el-tensegrity animate) or .csv (time, q, v, u, COM, energies, dissipation, motor work)")
    o.add_argument("--plot", metavar="PATH.png", help="PNG: heights, joint angles and torques of every leg, "
                   "energies and the energy budget")
    o.add_argument("--animation", metavar="PATH", help="animation: .gif, or .mp4 when ffmpeg is installed")
    o.add_argument("--no-animation", action="store_true", help="with --out: no animation (it takes the longest)")
    o.add_argument("--fps", type=float, default=20.0, help="animation frames per second (default 20)")
    o.add_argument("--speed", type=float, default=0.25, help="animation playback speed, simulated s per video "
                   "s (default 0.25: four times slower than real time)")
    o.add_argument("--no-progress", action="store_true", help="no progress lines on stderr")


def output_plan(args) -> dict:
    """``{kind: Path}`` of every requested output, each checked (suffix, folder, permission) now."""
    from ..animation import check_animation_path
    from ..scenarios.jump import TRAJECTORY_SUFFIXES

    plan = {}
    if args.out:
        d = check_output_dir(args.out, "--out")
        plan.update({"json": d / "jump.json", "trajectory_npz": d / "jump.npz", "trajectory_csv": d / "jump.csv",
                     "plot": d / "jump.png"})
        if not args.no_animation:
            plan["animation"] = d / "jump.gif"
    if args.json:
        plan["json"] = check_output_file(args.json, "--json", (".json",))
    if args.trajectory:
        p = check_output_file(args.trajectory, "--trajectory", TRAJECTORY_SUFFIXES)
        plan["trajectory_" + p.suffix.lower()[1:]] = p
    if args.plot:
        plan["plot"] = check_output_file(args.plot, "--plot", (".png",))
    if args.animation:
        p = check_output_file(args.animation, "--animation", (".gif", ".mp4"))
        check_animation_path(p)
        plan["animation"] = p
    return plan


def _check_inputs(args):
    for name in ("fps", "speed"):
        v = getattr(args, name)
        if not (v > 0 and v < float("inf")):
            raise ValueError(f"--{name} = {v} is not allowed: must be a finite number > 0")
    if args.torque_profile and not Path(args.torque_profile).is_file():
        raise ValueError(f"--torque-profile {args.torque_profile!r} is not allowed: no such file")
    for flag, val in (("--ramp", args.ramp), ("--hold", args.hold)):
        if val is not None and (args.release or args.torque_profile):
            raise ValueError(f"{flag} is not allowed with {'--release' if args.release else '--torque-profile'}: "
                             f"it belongs to the standard jump's protocol")


def run(args) -> int:
    from ..scenarios import check_torque
    from ..scenarios.jump import jump
    from ..scenarios.metrics import MIN_FLIGHT_S, check_min_flight
    from .formfind import parse_face

    _check_inputs(args)
    min_flight = MIN_FLIGHT_S if args.min_flight is None else check_min_flight(args.min_flight)
    face = None if args.face is None else parse_face(args.face)
    params = load_params(args)
    if args.torque is not None:
        if args.torque_profile:
            raise ValueError("--torque is not allowed with --torque-profile: the profile gives the torques")
        check_torque(args.torque, params.motor_torque_limit_Nm, "--torque")
    plan = output_plan(args)
    progress = not args.no_progress
    t0 = time.perf_counter()
    from ..model import build_model
    from ..progress import activity
    from ..topology import icosahedron

    with activity(f"loading the {args.fidelity} model with ground contact", enabled=progress):
        model = build_model(icosahedron(), args.fidelity, ground=True)
    with run_limits(args):
        res = jump(params, release=args.release, torque=args.torque, face=face, ramp=args.ramp, hold=args.hold,
                   after=args.after, torque_profile=args.torque_profile, model=model,
                   mode="interpreted" if args.interpreted else "compiled", rtol=args.rtol, atol=1e-3 * args.rtol,
                   min_flight=min_flight, static=not args.no_static, progress=progress, power_tol=args.power_tol)
    checks = {"power_balance_relative": check(res.sim.power_balance_relative, args.power_tol)}
    print(res.table())
    print(summary_line(checks))
    written = write_outputs(res, plan, fps=args.fps, speed=args.speed, progress=progress,
                            extra={"checks": checks, "command": "el-tensegrity " + " ".join(sys.argv[1:])})
    for kind, p in written.items():
        print(f"  wrote {p}")
    if not plan:
        print("  (--out DIR writes the JSON, the trajectory, the plots and the animation)")
    print(f"  total wall {time.perf_counter() - t0:.1f} s")
    return report(NAME, checks)


def write_outputs(res, plan: dict, *, fps=20.0, speed=0.25, progress=True, extra=None) -> dict:
    """Write the planned outputs of a :class:`~el_tensegrity.scenarios.JumpResult` (JSON last, listing the
    others); returns ``{kind: path}``."""
    from ..progress import activity

    written = {}
    traj = res.trajectory() if set(plan) - {"json"} else None
    for kind in ("trajectory_npz", "trajectory_csv"):
        if kind in plan:
            with activity(f"writing {plan[kind]}", enabled=progress):
                res.save_trajectory(plan[kind])
            written[kind] = plan[kind]
    if "plot" in plan:
        from ..plotting import plot_jump_summary

        with activity(f"plotting {plan['plot']}", enabled=progress):
            plot_jump_summary(traj, plan["plot"])
        written["plot"] = plan["plot"]
    info = None
    if "animation" in plan:
        from ..animation import animate

        info = animate(traj, plan["animation"], fps=fps, speed=speed, progress=progress)
        written["animation"] = plan["animation"]
    if "json" in plan:
        files = {k: str(v) for k, v in written.items()}
        res.save_json(plan["json"], {**(extra or {}), "files": files, "animation": info})
        written["json"] = plan["json"]
    return written
