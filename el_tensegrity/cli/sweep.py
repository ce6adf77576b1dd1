"""``el-tensegrity sweep``: form-finding sweep over one or two parameters (CSV + JSON + PNG).

Exit code 0 when at least one point converged and no point raised; 1 when no point converged (every point
collapsed, tipped or failed to converge: the figures are still written, the PNG only if it has something
to show) or ``--max-wall`` was reached (the unfinished points are recorded as "not run"); 2 for bad input (checked before any point runs: values, torque against every point's motor limit,
metric names, the output folder); 3 when a point raised an error (a bug: the first message is printed).
"""

from __future__ import annotations

from ..statics.faces import BCS
from ._common import (EXIT_INTERNAL, EXIT_OK, EXIT_PHYSICS, InputError, add_bounds_arguments, add_params_arguments,
                      allow_leading_dash, check_output, describe_params, load_params, number, run_limits)

NAME = "sweep"
HELP = "form-finding sweep over 1 or 2 Params fields in parallel; writes CSV, JSON and PNG plots"


def add_arguments(ap) -> None:
    add_params_arguments(ap)
    ap.add_argument("--param", required=True, metavar="NAME", help="Params field to sweep, e.g. "
                    "joint_stiffness_Nm_per_rad, cable_stiffness_N_per_m, cable_prestrain, leg_length_m")
    ap.add_argument("--values", required=True, metavar="a:b:n", help="values: start:stop:n or v1,v2,... "
                    "(may start with a minus sign: --values -5,30)")
    ap.add_argument("--param2", metavar="NAME", help="optional second Params field (2-D sweep)")
    ap.add_argument("--values2", metavar="a:b:n", help="values of --param2")
    ap.add_argument("--out", default=None, metavar="DIR", help="output folder (default sweep_<param>[_<param2>])")
    ap.add_argument("--torque", type=number(unit="N·m"), default=None, metavar="N·m",
                    help="torque on the jumping pair (default: motor_torque_Nm of the parameter set; at most "
                         "motor_torque_limit_Nm at every point)")
    ap.add_argument("--face", default=None, metavar="i,j,k",
                    help="rest face, 0-based node indices (default: the structure's rest face, 0,2,5)")
    ap.add_argument("--bc", default="support", choices=list(BCS), help="boundary condition")
    ap.add_argument("--workers", type=number(1, integer=True), default=2, help="local worker processes (default 2)")
    ap.add_argument("--metrics", default=None, help="comma-separated record keys to plot (default: angles, "
                    "theta, clearances, U, h); an unknown name is refused with the list of known ones")
    ap.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")
    add_bounds_arguments(ap, steps=False)
    allow_leading_dash("--values", "--values2")


def _metrics(text, known) -> list | None:
    if text is None:
        return None
    names = [m.strip() for m in text.split(",")]
    if any(not m for m in names):
        raise InputError(f"--metrics = {text!r} is not allowed: an item is empty")
    unknown = [m for m in names if m not in known]
    if unknown:
        raise InputError(f"--metrics: unknown name(s) {', '.join(map(repr, unknown))}; known record keys: "
                         + ", ".join(sorted(known)))
    return names


def run(args) -> int:
    import sys

    from ..studies.sweep import FormFindSpec, parse_values, sweep
    from .formfind import parse_face

    params = load_params(args)
    grid = {args.param: parse_values(args.values, "--values")}
    if (args.param2 is None) != (args.values2 is None):
        raise InputError("--param2 and --values2 must be given together")
    if args.param2:
        if args.param2 == args.param:
            raise InputError(f"--param2 = {args.param2!r} is not allowed: must differ from --param")
        grid[args.param2] = parse_values(args.values2, "--values2")
    spec = FormFindSpec(base=params, fidelity=args.fidelity, bc=args.bc,
                        face=None if args.face is None else parse_face(args.face), torque=args.torque)
    out = args.out or ("sweep_" + "_".join(grid))
    check_output(out, "--out", directory=True)
    metrics = None
    if args.metrics is not None:
        # the record keys of this spec, from one evaluation at the base point (a few ms once the solver
        # is built, which the sweep needs anyway)
        spec.warm()
        metrics = _metrics(args.metrics, set(spec(params)) | set(grid))
    with run_limits(args):
        res = sweep(spec, grid, max_workers=args.workers, progress=not args.no_progress)
    files = res.save(out, "sweep", metrics)
    st = res.statuses()
    counts = {s: st.count(s) for s in dict.fromkeys(st)}
    print(f"sweep over {' x '.join(res.names)}: {len(st)} points in {res.info['wall_time_s']:.2f} s; statuses "
          + ", ".join(f"{k}: {v}" for k, v in counts.items()))
    print(f"  {describe_params(args)}")
    for k, v in files.items():
        print(f"  wrote {v}")
    if "png" not in files:
        print("  no figure written: no metric has a value at a converged point")
    if res.n_errors:
        first = next(r["error"] for r in res.records if r.get("error"))
        print(f"el-tensegrity sweep: internal error: {res.n_errors} of {len(st)} points raised; first: {first}",
              file=sys.stderr)
        return EXIT_INTERNAL
    if res.info.get("n_not_run"):
        print(f"el-tensegrity sweep: failed (wall-clock limit): {res.info['n_not_run']} of {len(st)} points not "
              f"run, --max-wall = {args.max_wall:g} s reached", file=sys.stderr)
        return EXIT_PHYSICS
    if "converged" not in counts:
        print("el-tensegrity sweep: failed (not converged): no point of the sweep converged", file=sys.stderr)
        return EXIT_PHYSICS
    return EXIT_OK
