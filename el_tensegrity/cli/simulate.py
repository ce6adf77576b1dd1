"""``el-tensegrity simulate``: run a scenario (settle, standard jump, release jump), print, JSON, PNG.

Exit code 1 when the run's power balance ``max |E(t) − E(0) + D(t) − W(t)|`` relative to its energy scale
exceeds ``--power-tol`` (the JSON's ``checks`` records value, tolerance and verdict), when the integration
fails, the rest state is not reached, or the run reaches a bound (``--max-wall``, ``--max-steps-per-second``).
"""

from __future__ import annotations

import time

from ._checks import check, report, summary_line
from ._common import (PLOT_SUFFIXES, PhysicsError, add_bounds_arguments, add_params_arguments, check_output,
                      describe_params, load_params, number, params_source, run_limits, write_json_atomic)

#: Default power-balance tolerance (relative to the energy scale) = :func:`~el_tensegrity.sim.simulate`'s;
#: the standard jump at rtol 1e-6 stays at ~4e-7.
POWER_TOL = 1e-4
#: Allowed IDAS relative tolerances: below 1e-12 round-off dominates the error estimate; above 1e-3 the
#: stiff contact phases are not resolved (rtol 0.9 gave an apex 22 % low and a 35 % power-balance error).
RTOL_RANGE = (1e-12, 1e-3)
#: Allowed power-balance tolerances (relative to the energy scale): above 10 % the check checks nothing.
POWER_TOL_RANGE = (1e-12, 1e-1)

NAME = "simulate"
HELP = "simulate a scenario (settle, standard-jump, release-jump): summary, --json figures, --plot PNG"


def add_arguments(ap) -> None:
    add_params_arguments(ap)
    ap.add_argument("--scenario", default="standard-jump", choices=["settle", "standard-jump", "release-jump"],
                    help="scenario (default standard-jump)")
    ap.add_argument("--torque", type=float, default=None, help="jump torque on the grounded parallel pair, N·m "
                    "(default: the parameters' motor_torque_Nm, 50; at most motor_torque_limit_Nm)")
    ap.add_argument("--torque-profile", metavar="FILE.json", help="replay a torque profile "
                    "(el_tensegrity.control.profile_io format, e.g. from 'el-tensegrity optimize --json') from "
                    "the state it starts from (its x0, else the rest or compressed state on its face); "
                    "replaces --scenario and --torque")
    ap.add_argument("--accuracy", default=None, choices=["default", "reference", "legacy"],
                    help="tolerance preset (default: 'default' for the jumps — rtol 1e-5, atol 1e-7 m / 1e-5 m/s / "
                         "1e-5 J, the apex within 1e-4 of the tight reference —, 'legacy' for settle — rtol 1e-6, "
                         "atol 1e-9: its power balance needs it —; reference: rtol 1e-9)")
    ap.add_argument("--rtol", type=number(*RTOL_RANGE), default=None, help="IDAS relative tolerance overriding the "
                    f"preset's (range {RTOL_RANGE[0]:g}..{RTOL_RANGE[1]:g})")
    ap.add_argument("--power-tol", type=number(*POWER_TOL_RANGE), default=POWER_TOL, help="relative power-balance "
                    f"residual allowed (default {POWER_TOL:g}, range {POWER_TOL_RANGE[0]:g}..{POWER_TOL_RANGE[1]:g}); "
                    "above it the exit code is 1")
    ap.add_argument("--json", metavar="PATH", help="write the scenario figures as JSON (a failed run writes its "
                    "failure record there)")
    ap.add_argument("--plot", metavar="PNG", help="write COM height (events marked) and joint angles as a figure "
                    "(format by suffix: " + ", ".join(PLOT_SUFFIXES) + ")")
    ap.add_argument("--interpreted", action="store_true", help="use the interpreted CasADi functions instead "
                    "of the compiled (cached) library")
    add_bounds_arguments(ap)


def plot_result(res, metrics, path) -> None:
    """COM height vs time with events, and the joint angles, as a PNG (see :func:`plotting.plot_jump`)."""
    from ..plotting import plot_jump

    plot_jump(res, metrics, path)


def run(args) -> int:
    from ..model import build_model
    from ..scenarios import SCENARIOS, check_torque
    from ..sim import IntegratorOptions
    from ..topology import icosahedron

    from ..sim.integrators import model_functions_for
    from ..sim.observables import observables

    if getattr(args, "torque_profile", None):
        return _run_profile(args)
    params = load_params(args)
    torque = params.motor_torque_Nm if args.torque is None else args.torque
    check_torque(torque, params.motor_torque_limit_Nm, "--torque")
    if args.json:
        check_output(args.json, "--json")
    if args.plot:
        check_output(args.plot, "--plot", suffixes=PLOT_SUFFIXES)
    t0 = time.perf_counter()
    model = build_model(icosahedron(), args.fidelity, ground=True)
    p = model.parameters(params)
    mode = "interpreted" if args.interpreted else "compiled"
    model_functions_for(model, mode, progress=True)  # a first compile is not part of the run's wall limit
    observables(model, mode, progress=True)  # nor that of the dense-output energies (sim.observables)
    fn = SCENARIOS[args.scenario]
    accuracy = args.accuracy or ("legacy" if args.scenario == "settle" else "default")  # the scenario's own
    kw = {"mode": mode, "accuracy": accuracy, "rtol": args.rtol, "progress": True, "power_tol": args.power_tol}
    if args.scenario != "settle":
        kw["torque"] = torque
    try:
        with run_limits(args):
            res, m = fn(model, p, **kw)
    except RuntimeError as exc:
        if str(exc).startswith("rest_state: not at rest"):
            raise PhysicsError(str(exc), "not at rest") from exc
        raise
    m["wall_time_s"] = time.perf_counter() - t0
    rtol = IntegratorOptions(accuracy=accuracy, rtol=args.rtol).tolerances[0]
    m.update({"fidelity": args.fidelity, "mode": mode, "accuracy": accuracy, "rtol": rtol,
              "params_source": params_source(args),
              "checks": {"power_balance_relative": check(m["power_balance_relative"], args.power_tol)}})
    print(f"el-tensegrity simulate: {args.scenario} ({args.fidelity}, {mode}, accuracy {accuracy}, "
          f"rtol {rtol:g})")
    print(f"  {describe_params(args)}")
    print(f"  rest COM height {m['rest_com_height_m'] * 100:.2f} cm")
    if args.scenario == "settle":
        print(f"  final kinetic energy {m['final_kinetic_energy_J']:.3g} J, contact nodes "
              f"{[i + 1 for i in m['contact_nodes']]} (report labels), cables taut {m['cables_taut']}/{m['n_cables']}")
    else:
        flight = "still airborne" if m["flight_time_s"] is None else f"{m['flight_time_s']:.3f} s"
        print(f"  apex rise {m['apex_rise_m'] * 100:.2f} cm, clearance {m['clearance_m'] * 100:.2f} cm, "
              f"flight {flight}, motor work {m['motor_work_J']:.2f} J")
    return _finish(args, res, m)


def _finish(args, res, m) -> int:
    """Events, power balance and checks to the terminal; the JSON and the plot; the exit code."""
    print("  events: " + (", ".join(f"{e['kind']} @ {e['t_s']:.4f} s" for e in m["events"]) or "none"))
    print(f"  power balance residual {m['power_balance_residual_J']:.2e} J "
          f"({m['power_balance_relative']:.1e} of the energy scale); {m['n_steps']} steps; "
          f"wall {m['wall_time_s']:.2f} s")
    print(summary_line(m["checks"]))
    if args.json:
        write_json_atomic(args.json, m)
        print(f"  wrote {args.json}")
    if args.plot:
        plot_result(res, m, args.plot)
        print(f"  wrote {args.plot}")
    return report(NAME, m["checks"])


def _run_profile(args) -> int:
    """``--torque-profile``: replay a saved profile (its own parameters unless --params is given)."""
    import numpy as np

    from ..control.profile_io import load_profile
    from ..model import build_model
    from ..params import Params
    from ..scenarios import rest_state
    from ..scenarios.jumps import jump_metrics
    from ..sim import simulate
    from ..topology import icosahedron

    prof = load_profile(args.torque_profile)
    params = Params.from_dict(prof.params) if (prof.params and not args.params) else load_params(args)
    if args.json:
        check_output(args.json, "--json")
    if args.plot:
        check_output(args.plot, "--plot", suffixes=PLOT_SUFFIXES)
    # an optimum of the envelope motor is a command the motor clips to its envelope: replay it on that model
    model = build_model(icosahedron(), prof.model.get("fidelity", args.fidelity), ground=True,
                        motor_envelope=bool(prof.model.get("motor_envelope", False)))
    prof.check_motors(model.nu)
    p = model.parameters(params)
    face = tuple(prof.start.get("face") or (0, 2, 5))
    x0 = np.asarray(prof.start.get("x0") or [], float)
    mode = "interpreted" if args.interpreted else "compiled"
    accuracy = args.accuracy or "default"
    t0 = time.perf_counter()
    with run_limits(args):
        x_rest = rest_state(model, p, face, 0.0)
        if x0.size != model.nx:
            hold = float(prof.start.get("torque_Nm") or 0.0) if prof.start["state"] == "compressed" else 0.0
            x0 = rest_state(model, p, face, hold) if hold else x_rest
        t_end = float(prof.t_s[-1]) + 1.0
        res = simulate(model, p, x0, prof.table(), (0.0, t_end), mode=mode, accuracy=accuracy, rtol=args.rtol,
                       power_tol=args.power_tol, progress=True)
    t_rel = prof.t_release_s if prof.t_release_s is not None else 0.0
    rest_z = prof.start.get("rest_com_height_m")  # the producer's rest state (form found), else the settled one
    rest_z = float(model["com"](x_rest[:model.nq], x_rest[model.nq:], p)[0][2]) if rest_z is None else float(rest_z)
    m = jump_metrics(model, p, res, rest_z, t_rel, x_rest=x_rest)
    m.update({"scenario": "torque-profile", "torque_profile": str(args.torque_profile), "fidelity": args.fidelity,
              "mode": mode, "accuracy": accuracy, "rtol": args.rtol, "wall_time_s": time.perf_counter() - t0,
              "profile_metrics": prof.metrics,
              "checks": {"power_balance_relative": check(m["power_balance_relative"], args.power_tol)}})
    print(f"el-tensegrity simulate: torque profile {args.torque_profile} ({len(prof.t_s)} knots, "
          f"{prof.duration_s:.3f} s, start {prof.start['state']}; accuracy {accuracy}"
          + (f", rtol {args.rtol:g})" if args.rtol is not None else ")"))
    pred = (prof.metrics.get("predicted") or {}).get("apex_rise_m")
    print(f"  apex rise {m['apex_rise_m'] * 100:.2f} cm" + (f" (the profile's prediction {pred * 100:.2f} cm)"
                                                           if pred is not None else "")
          + f", clearance {m['clearance_m'] * 100:.2f} cm, motor work {m['motor_work_J']:.2f} J")
    return _finish(args, res, m)
