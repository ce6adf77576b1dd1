"""``el-tensegrity optimize``: the best jump — optimal control of the jumping pair's motor torque profile.

Builds the jump OCP (:func:`el_tensegrity.ocp.best_jump`: single or multiple shooting through the compiled
IDAS integrators, SLSQP or IPOPT), warm-started from the best ramp-and-release, solves it (``--starts`` seeded
starts), re-simulates the optimum at rtol 1e-9 (and with both contact stiffnesses ×0.5 and ×2) and prints
baseline, prediction and verification.  ``--json`` writes the torque profile in the replayable format of
:mod:`el_tensegrity.control.profile_io` (with the solver statistics and every metric);
``el-tensegrity simulate --torque-profile FILE.json`` replays it.  ``--plot`` draws torque, joint angle,
joint speed, motor power and COM height of the baseline and the optimum.

Exit code: 0 converged (the solver's success, every constraint group holds, re-simulated apex within 0.5 % of
the prediction); 1 not converged or infeasible (the failing constraint groups are printed); 2 bad input.
"""

from __future__ import annotations

from ._common import add_bounds_arguments, add_params_arguments, check_output_file, load_params, run_limits

NAME = "optimize"
HELP = "optimise the motor torque profile for the best jump (OCP): summary, --json profile, --plot PNG"


def add_arguments(ap) -> None:
    add_params_arguments(ap)
    ap.add_argument("--phase", default="whole", choices=["whole", "release"],
                    help="whole jump from rest (wind-up of free duration, release, push-off; default) or the "
                    "push-off from the static compressed state")
    ap.add_argument("--actuator", default=None, choices=["winding", "bidirectional"],
                    help="actuator model (default: the parameters' motor_actuator, winding)")
    ap.add_argument("--motor", default=None, choices=["envelope", "ideal"],
                    help="DC gear-motor envelope or ideal torque source (default: the parameters' motor_envelope)")
    ap.add_argument("--objective", default="height", choices=["height", "distance"],
                    help="apex COM rise above rest (default) or horizontal COM distance at landing")
    ap.add_argument("--knots", type=int, default=5, help="torque knots per phase (default 5)")
    ap.add_argument("--independent", action="store_true", help="one profile per motor of the pair "
                    "(default: one profile for both)")
    ap.add_argument("--transcription", default="single", choices=["single", "multiple"],
                    help="single shooting (default) or multiple shooting")
    ap.add_argument("--solver", default="scipy-slsqp", choices=["scipy-slsqp", "ipopt"],
                    help="NLP solver (default scipy-slsqp: SQP, monotone from the ramp-and-release start; ipopt: "
                    "interior point, limited-memory Hessian)")
    ap.add_argument("--starts", type=int, default=1, help="number of starts (the first is the best "
                    "ramp-and-release; the others seeded random; default 1)")
    ap.add_argument("--seed", type=int, default=0, help="seed of the random starts")
    ap.add_argument("--workers", type=int, default=1, help="processes for the further starts (default 1: serial)")
    ap.add_argument("--max-iter", type=int, default=40, help="IPOPT iterations per start (default 40)")
    ap.add_argument("--no-verify", action="store_true", help="skip the re-simulation of the optimum")
    ap.add_argument("--json", metavar="PATH", help="write the optimal torque profile (replayable JSON)")
    ap.add_argument("--plot", metavar="PNG", help="write the baseline and optimal trajectories as PNG")
    add_bounds_arguments(ap)


def _check(args) -> None:
    for name, val, lo in (("--knots", args.knots, 3), ("--starts", args.starts, 1), ("--max-iter", args.max_iter, 1),
                          ("--workers", args.workers, 1)):
        if val < lo:
            raise ValueError(f"{name} = {val} is not allowed: must be an integer >= {lo}")
    if args.json:
        check_output_file(args.json, "--json", (".json",))
    if args.plot:
        check_output_file(args.plot, "--plot", (".png",))


def run(args) -> int:
    from ..control.profile_io import save_profile
    from ..model import build_model
    from ..ocp import best_jump
    from ..topology import icosahedron

    _check(args)
    params = load_params(args)
    model = build_model(icosahedron(), args.fidelity, ground=True)
    executor = None
    if args.workers > 1 and args.starts > 1:
        from ..studies.sweep import _default_executor

        executor = _default_executor(args.workers)
    try:
        with run_limits(args):  # the simulations and IPOPT solves of every in-process start
            res = best_jump(model, params, phase=args.phase, actuator=args.actuator, motor=args.motor,
                            objective=args.objective, knots=args.knots, symmetric=not args.independent,
                            transcription=args.transcription, solver=args.solver, starts=args.starts,
                            seed=args.seed, executor=executor, max_iter=args.max_iter, verify=not args.no_verify,
                            progress=True)
    finally:
        if executor is not None:
            executor.shutdown(wait=True, cancel_futures=True)
    ocp, s = res.ocp, res.solver
    print(f"el-tensegrity optimize: {ocp.phase} jump, {ocp.actuator.label}, objective {ocp.objective}, "
          f"{ocp.profile.knots} knots/phase, {args.transcription} shooting, {s['starts']} start(s)")
    b, p = res.baseline, res.predicted
    if ocp.phase == "whole":
        print(f"  baseline (best ramp-and-release): {b['torque_Nm']:.1f} N·m over {b['ramp_s']:.3f} s -> "
              f"objective {b['objective']:.4f} m")
    else:
        print(f"  baseline (release of the {ocp.hold_torque:.1f} N·m compressed state): {b['objective']:.4f} m")
    print(f"  optimum: apex rise {p['apex_rise_m'] * 100:.2f} cm, distance {p['distance_m'] * 100:.2f} cm, "
          f"wind-up {p['wind_up_s']:.3f} s, stored energy {p['stored_energy_J']:.2f} J, motor work "
          f"{p['motor_work_J']:.2f} J")
    print(f"  {s['solver']}: {s['status']} after {s['iterations']} iterations, {s['wall_time_s']:.1f} s")
    if res.verified is not None:
        v = res.verified
        print(f"  re-simulated (rtol {v['rtol']:g}): apex rise {v['apex_rise_m'] * 100:.2f} cm "
              f"({v['apex_error_rel'] * 100:+.3f} % of the prediction), power balance {v['power_balance_relative']:.1e}")
        for row in v["contact_stiffness"]:
            print(f"    contact stiffnesses x{row['factor']:g}: apex rise {row['apex_rise_m'] * 100:.2f} cm "
                  f"({row['change_rel'] * 100:+.2f} %)")
        sm = v["samples"]
        print(f"    at {sm['samples']} output samples: torque bounds exceeded by {sm['torque_bounds_Nm']:.2g} N·m"
              + (f", speed line by {sm['speed_line_Nm']:.2g} N·m, power bound by {sm['power_W']:.2g} W"
                 if sm["envelope_applies"] else ""))
    failed = res.constraints.get("failed", [])
    if failed:
        for name in failed:
            g = res.constraints["groups"][name]
            print(f"  INFEASIBLE: constraint group {name!r} ({g['description']}) violated by "
                  f"{g['max_violation']:.3g} {g['unit']} at {g['violated_rows']} of {g['rows']} rows")
    print(f"  {'CONVERGED' if res.converged else 'NOT CONVERGED'} (wall {res.wall_time_s:.1f} s)")
    if args.json:
        save_profile(args.json, res.profile)
        print(f"  wrote {args.json}")
    if args.plot:
        from ..ocp.verify import traces
        from ..plotting import plot_ocp_trajectories

        runs = {"ramp-and-release": traces(ocp, res.baseline["z"]), "optimised": traces(ocp, res.z)}
        plot_ocp_trajectories(runs, args.plot, title=f"{ocp.phase} jump, {ocp.actuator.label}")
        print(f"  wrote {args.plot}")
    return 0 if res.converged else 1
