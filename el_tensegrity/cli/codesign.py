"""``el-tensegrity codesign``: optimise the robot's design together with its ramp-and-release jump.

The design variables (``--vars``, default all: kappa_pair, kappa_other, cable_stiffness, prestrain,
mass_position, leg_length, other_motor_fraction; docs/co_design.md lists their bounds) start from the
parameter set (default table 2.2) and the peak torque from its limit.  The optimum is re-simulated with the
whole protocol at ``--verify-rtol`` (default 1e-9), with each contact stiffness ×0.5 and ×2 unless
``--no-robustness``, and over ``--robust N`` robots with cable rest lengths perturbed by ±0.3 cm.
Writes ``DIR/design.toml`` (accepted by ``el-tensegrity simulate --params``) and ``DIR/codesign.json``.

Exit codes: 0 = converged, every constraint and check holds; 1 = a check failed (not converged, a constraint
violated, power balance above ``--power-tol``, an apex change above 5 % in the robustness table, no rest on
a face after landing); 2 = bad input.
"""

from __future__ import annotations

import pathlib
import sys

from ._checks import check, report, summary_line
from ._common import (add_bounds_arguments, add_params_arguments, check_output_dir, check_output_file, load_params,
                      number, run_limits, write_json_atomic)
from .simulate import POWER_TOL_RANGE, RTOL_RANGE

NAME = "codesign"
HELP = "co-design: robot design + ramp-and-release jump optimised together, verified; writes TOML + JSON"


def add_arguments(ap) -> None:
    add_params_arguments(ap)
    ap.add_argument("--vars", default=None, metavar="a,b,...",
                    help="design variables (default all; see docs/co_design.md)")
    ap.add_argument("--method", default="simultaneous", choices=["simultaneous", "nested"],
                    help="simultaneous (design + peak torque in one NLP, default) or nested")
    ap.add_argument("--max-iter", type=int, default=15, help="optimiser iterations (default 15)")
    ap.add_argument("--starts", type=int, default=1, help="starts: table 2.2 plus N−1 seeded designs")
    ap.add_argument("--workers", type=int, default=1, help="worker processes for starts and --robust")
    ap.add_argument("--robust", type=int, default=0, metavar="N",
                    help="Monte Carlo over N robots with cable rest lengths ±0.3 cm (report 4.2)")
    ap.add_argument("--verify-rtol", type=number(*RTOL_RANGE), default=1e-9, help="rtol of the re-simulation "
                    f"(1e-9, range {RTOL_RANGE[0]:g}..{RTOL_RANGE[1]:g})")
    ap.add_argument("--no-robustness", action="store_true", help="skip the contact-stiffness table")
    ap.add_argument("--power-tol", type=number(*POWER_TOL_RANGE), default=1e-4, help="power-balance tolerance "
                    f"(relative, range {POWER_TOL_RANGE[0]:g}..{POWER_TOL_RANGE[1]:g})")
    ap.add_argument("--out", default="codesign", metavar="DIR", help="output folder (default codesign)")
    ap.add_argument("--json", default=None, metavar="FILE", help="also write the summary JSON here")
    ap.add_argument("--no-progress", action="store_true", help="no progress on stderr")
    add_bounds_arguments(ap)


def run(args) -> int:
    import concurrent.futures as cf
    import functools

    from ..codesign import (DEFAULT_VARIABLES, contact_robustness, make_evaluator, multistart, resimulate,
                            rest_length_montecarlo, table22_starts)
    from ..codesign.solve import METHODS
    from ..io import jsonable
    from ..progress import activity

    base = load_params(args)
    names = tuple(args.vars.split(",")) if args.vars else DEFAULT_VARIABLES
    for k in ("max_iter", "starts", "workers"):
        if getattr(args, k) < 1:
            raise ValueError(f"--{k.replace('_', '-')} = {getattr(args, k)} is not allowed: must be >= 1")
    if args.robust < 0:
        raise ValueError(f"--robust = {args.robust} is not allowed: must be >= 0")
    check_output_dir(args.out, "--out")
    if args.json:
        check_output_file(args.json, "--json", (".json",))
    prog = not args.no_progress
    factory = functools.partial(make_evaluator, names, base, fidelity=args.fidelity)
    ev = factory()
    sp = ev.space
    out = pathlib.Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    with run_limits(args):  # the in-process solves and simulations
        pool = cf.ProcessPoolExecutor(args.workers) if args.workers > 1 else None
        try:
            if args.starts == 1:
                r = METHODS[args.method](ev, max_iter=args.max_iter, progress=prog)
                best = r.summary()
                all_starts = [best]
            else:
                all_starts = multistart(factory, table22_starts(sp, args.starts - 1), method=args.method,
                                        executor=pool, max_iter=args.max_iter)
                best = all_starts[0]
            d = [best["design"][n] for n in names]
            tau = best["tau_peak_Nm"]
            P = sp.save_toml(d, out / "design.toml")
            p = sp.to_p(d)
            with activity(f"re-simulation at rtol {args.verify_rtol:g}", enabled=prog):
                verified = resimulate(sp.model, p, tau, rtol=args.verify_rtol)
            robust = None
            if not args.no_robustness:
                with activity("contact-stiffness robustness (6 runs)", enabled=prog):
                    robust = contact_robustness(sp.model, p, tau)
            mc = None
            if args.robust:
                with activity(f"Monte Carlo over {args.robust} robots", enabled=prog):
                    mc = rest_length_montecarlo(factory, d, tau, n=args.robust, executor=pool)
        finally:
            if pool is not None:
                pool.shutdown()
    checks = {
        "optimizer_not_converged": check(0.0 if best["success"] else 1.0, 0.5),
        "constraint_violated": check(sum(not g["ok"] for g in best["constraints"].values()), 0.5),
        "power_balance_relative": check(verified["power_balance_relative"], args.power_tol),
        "no_rest_on_a_face_after_landing": check(0.0 if verified["rests_on_face"]["ok"] else 1.0, 0.5),
    }
    if robust is not None:
        checks["contact_robustness_max_change"] = check(robust["max_change"], 0.05)
    summary = {"names": list(names), "method": args.method, "best": best, "starts": all_starts,
               "verified": verified, "contact_robustness": robust, "montecarlo": mc, "checks": checks,
               "params": P.to_dict(), "design_toml": str(out / "design.toml")}
    write_json_atomic(out / "codesign.json", jsonable(summary))
    if args.json:
        write_json_atomic(args.json, jsonable(summary))
    print(f"co-design ({args.method}, {len(names)} variables): apex rise {best['rise_m']:.4f} m predicted, "
          f"{verified['apex_rise_m']:.4f} m re-simulated at rtol {args.verify_rtol:g} (start "
          f"{best['start_rise_m']:.4f} m); peak torque {tau:.2f} N·m; mass {best['mass_kg']:.3f} kg")
    for n in names:
        print(f"  {n} = {best['design'][n]:.6g}")
    if robust is not None:
        print(f"  contact robustness: max apex change {100 * robust['max_change']:.2f} %")
    if mc is not None:
        print(f"  Monte Carlo ({mc['n']} robots, ±{100 * mc['tol_m']:.1f} cm): median {mc['median_rise_m']:.4f} m, "
              f"10th percentile {mc['p10_rise_m']:.4f} m, {mc['n_failed']} failed")
    print(summary_line(checks))
    print(f"  wrote {out / 'design.toml'}, {out / 'codesign.json'}")
    sys.stdout.flush()
    return report(NAME, checks)
