"""``el-tensegrity roll``: the decision-and-actuation controller jumping and rolling for N jumps or S seconds.

Prints one row per jump (its face, mode, legs, torque and the one-flight figures of ``el-tensegrity jump``);
``--out DIR`` writes the JSON summary, the trajectory NPZ (``el-tensegrity animate DIR/multijump.npz``
renders it) and the top-view PNG; ``--animation run.gif`` renders the whole run (at real time by default,
at most 600 frames: a longer run plays faster).  Output paths are checked before the run."""

from __future__ import annotations

import math

from ._checks import check, report, summary_line
from ._common import (add_bounds_arguments, add_params_arguments, check_output_dir, check_output_file, load_params,
                      number, run_limits)
from .simulate import POWER_TOL_RANGE, RTOL_RANGE

NAME = "roll"
HELP = ("multi-jump run with the report's decision-and-actuation controller (sec. 4.4): per-jump table, "
        "JSON, trajectory NPZ, top-view PNG, animation of the whole run")


def add_arguments(ap) -> None:
    add_params_arguments(ap)
    g = ap.add_mutually_exclusive_group()
    g.add_argument("--jumps", type=int, default=None, help="number of jumps (the run ends at rest after the last; "
                   "default 3 when --seconds is not given)")
    g.add_argument("--seconds", type=float, default=None, help="simulated duration (s), jumping whenever at rest")
    ap.add_argument("--max-seconds", type=float, default=None,
                    help="cap on the simulated time with --jumps (default 10 s per jump)")
    ap.add_argument("--torque", type=float, default=None,
                    help="2-legged jump torque, N·m (default the parameters' motor_torque_Nm)")
    ap.add_argument("--one-leg-torque", type=float, default=30.0,
                    help="re-orientation (1-legged) torque from a closed face, N·m (default 30)")
    ap.add_argument("--ramp", type=float, default=0.5, help="torque ramp 0 → τ, s (default 0.5, report 4.4)")
    ap.add_argument("--hold", type=float, default=0.0, help="hold at τ before the release, s (default 0)")
    ap.add_argument("--release-delay", type=float, default=0.0,
                    help="delay between the pair's releases, s (> 0: the lower-numbered leg first; steers)")
    ap.add_argument("--one-leg-rule", default="nearest-edge", choices=["nearest-edge", "heading"],
                    help="which leg a 1-legged jump uses (default nearest-edge: the edge nearest the COM)")
    ap.add_argument("--heading", type=float, default=None,
                    help="goal direction for --one-leg-rule heading, degrees from +x towards +y")
    ap.add_argument("--imperfect", type=int, default=None, metavar="SEED",
                    help="perturb every cable rest length by a uniform ±amplitude with this seed (report 4.2)")
    ap.add_argument("--amplitude", type=float, default=0.003, help="perturbation amplitude, m (default 0.003)")
    ap.add_argument("--face", default="0,2,5", help="start face, 0-based node indices (default 0,2,5 = report "
                    "nodes 1, 3, 6)")
    ap.add_argument("--rtol", type=number(*RTOL_RANGE), default=1e-6, help="IDAS relative tolerance (default "
                    f"1e-6, range {RTOL_RANGE[0]:g}..{RTOL_RANGE[1]:g})")
    ap.add_argument("--power-tol", type=number(*POWER_TOL_RANGE), default=1e-4,
                    help="relative power-balance tolerance of the whole run (default 1e-4, range "
                         f"{POWER_TOL_RANGE[0]:g}..{POWER_TOL_RANGE[1]:g})")
    ap.add_argument("--out", metavar="DIR", default=None, help="write multijump.json, multijump.npz (the "
                    "trajectory; el-tensegrity animate renders it) and multijump_path.png there")
    ap.add_argument("--no-plot", action="store_true", help="do not write the top-view PNG")
    ap.add_argument("--animation", metavar="PATH", help="animation of the whole run: .gif, or .mp4 when ffmpeg is "
                    "installed")
    ap.add_argument("--animation-speed", type=number(0, lo_open=True), default=1.0,
                    help="playback speed, simulated s per video s (default 1 = real time; raised to keep a long "
                    "run within 600 frames)")
    add_bounds_arguments(ap)


def _fmt(v, scale=1.0, spec=".1f", none="–"):
    return none if v is None else format(v * scale, spec)


def print_table(summary, out=print) -> None:
    """The per-jump table of a multi-jump summary."""
    out(f"{'#':>2} {'t [s]':>6} {'face':>10} {'kind':>6} {'mode':>7} {'legs':>10} {'τ [N·m]':>7} "
        f"{'apex [cm]':>9} {'flight [s]':>10} {'dist [cm]':>9} {'rest face':>10} {'next':>6}")
    for j in summary["jumps"]:
        face = "{" + ",".join(j["face_labels"]) + "}"
        land = "{" + ",".join(j["landing_face_labels"]) + "}" if j.get("landing_face_labels") else "–"
        out(f"{j['jump']:>2} {j['t_s']:>6.2f} {face:>10} {j['face_kind']:>6} {j['mode']:>7} "
            f"{' '.join(j['leg_labels']):>10} {j['torque_Nm']:>7.1f} {_fmt(j['apex_rise_m'], 100):>9} "
            f"{_fmt(j['flight_time_s'], 1, '.3f'):>10} {_fmt(j['distance_m'], 100):>9} {land:>10} "
            f"{(j.get('landing_face_kind') or '–'):>6}")


def run(args) -> int:
    from ..animation import MAX_FRAMES, animate, check_animation_path
    from ..model import build_model
    from ..scenarios.imperfect import imperfect_parameters
    from ..scenarios.multijump import multi_jump
    from ..topology import icosahedron

    out_dir = check_output_dir(args.out, "--out") if args.out else None
    anim = None
    if args.animation:
        anim = check_output_file(args.animation, "--animation", (".gif", ".mp4"))
        check_animation_path(anim)
    jumps, seconds = args.jumps, args.seconds
    if jumps is None and seconds is None:
        jumps = 3
    if seconds is None:
        seconds = args.max_seconds
    try:
        face = tuple(int(s) for s in args.face.split(","))
    except ValueError:
        raise ValueError(f"--face = {args.face!r} is not allowed: give three node indices like 0,2,5") from None
    topo = icosahedron()
    if len(face) != 3 or frozenset(face) not in {frozenset(f) for f in topo.faces()}:
        raise ValueError(f"--face = {args.face!r} is not allowed: must be a hull face of the icosahedron, e.g. "
                         f"{', '.join(','.join(map(str, sorted(f))) for f in topo.open_faces()[:3])}")
    params = load_params(args)
    model = build_model(topo, args.fidelity, ground=True)
    p = model.parameters(params) if args.imperfect is None else \
        imperfect_parameters(model, params, args.imperfect, args.amplitude)
    torque = params.motor_torque_Nm if args.torque is None else args.torque
    heading = None if args.heading is None else math.radians(args.heading)
    with run_limits(args):
        run_ = multi_jump(model, p, jumps=jumps, duration=seconds, face=face, torque=torque,
                          one_leg_torque=args.one_leg_torque, ramp=args.ramp, hold=args.hold,
                          release_delay=args.release_delay, one_leg_rule=args.one_leg_rule, heading=heading,
                          rtol=args.rtol, power_tol=args.power_tol, progress=True)
    s = run_.summary()
    robot = "perfect robot" if args.imperfect is None else f"imperfect robot (seed {args.imperfect}, ±{args.amplitude * 100:g} cm)"
    print(f"el-tensegrity roll: {s['n_jumps']} jumps in {s['duration_s']:.2f} s simulated ({args.fidelity}, {robot})")
    print_table(s)
    fin = s["final"]
    where = ("at rest on {" + ",".join(fin["face_labels"]) + f"}} ({fin['face_kind']})") if fin["at_rest"] \
        else "not at rest"
    print(f"  end: {where}, {fin['stop_reason']}; travel (rest to rest) {s['travel_m'] * 100:.1f} cm, net "
          f"{s['net_displacement_m'] * 100:.1f} cm")
    rel = s["power_balance_relative"]
    s["checks"] = {"power_balance_relative": check(rel, args.power_tol)}
    print(f"  power balance {s['power_balance_residual_J']:.2e} J ({rel:.1e} of the energy scale); "
          f"{s['n_steps']} steps in {s['n_segments']} segments; wall {s['wall_time_s']:.1f} s")
    print(summary_line(s["checks"]))
    if out_dir is not None:
        files = run_.save(out_dir, plot=not args.no_plot, extra={"checks": s["checks"]})
        for f in files.values():
            print(f"  wrote {f}")
    if anim is not None:
        info = animate(run_.trajectory(), anim, speed=args.animation_speed, max_frames=MAX_FRAMES, progress=True)
        print(f"  wrote {anim} ({info['frames']} frames, {info['size_px'][0]}×{info['size_px'][1]} px, "
              f"{info['speed']:.3g}× real time)")
    return report(NAME, s["checks"])
