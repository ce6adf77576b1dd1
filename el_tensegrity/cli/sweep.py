"""``el-tensegrity sweep``: form-finding sweep over one or two parameters (CSV + JSON + PNG)."""

from __future__ import annotations

from ..statics.faces import BCS
from ._common import add_params_arguments, load_params

NAME = "sweep"
HELP = "form-finding sweep over 1 or 2 Params fields in parallel; writes CSV, JSON and PNG plots"


def add_arguments(ap) -> None:
    add_params_arguments(ap)
    ap.add_argument("--param", required=True, metavar="NAME", help="Params field to sweep, e.g. "
                    "joint_stiffness_Nm_per_rad, cable_stiffness_N_per_m, cable_prestrain, leg_length_m")
    ap.add_argument("--values", required=True, metavar="a:b:n", help="values: start:stop:n or v1,v2,...")
    ap.add_argument("--param2", metavar="NAME", help="optional second Params field (2-D sweep)")
    ap.add_argument("--values2", metavar="a:b:n", help="values of --param2")
    ap.add_argument("--out", default=None, metavar="DIR", help="output folder (default sweep_<param>[_<param2>])")
    ap.add_argument("--torque", type=float, default=None, metavar="N·m",
                    help="torque on the jumping pair (default: motor_torque_Nm of the parameter set)")
    ap.add_argument("--face", default=None, metavar="i,j,k",
                    help="rest face, 0-based node indices (default: the structure's rest face, 0,2,5)")
    ap.add_argument("--bc", default="support", choices=list(BCS), help="boundary condition")
    ap.add_argument("--workers", type=int, default=2, help="local worker processes (default 2)")
    ap.add_argument("--metrics", default=None, help="comma-separated record keys to plot (default: angles, "
                    "theta, clearances, U, h)")
    ap.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")


def run(args) -> int:
    from ..studies.sweep import FormFindSpec, parse_values, sweep
    from .formfind import parse_face

    params = load_params(args)
    grid = {args.param: parse_values(args.values)}
    if (args.param2 is None) != (args.values2 is None):
        raise ValueError("--param2 and --values2 must be given together")
    if args.param2:
        if args.param2 == args.param:
            raise ValueError(f"--param2 = {args.param2!r} is not allowed: must differ from --param")
        grid[args.param2] = parse_values(args.values2)
    if args.workers < 1:
        raise ValueError(f"--workers = {args.workers} is not allowed: must be >= 1")
    spec = FormFindSpec(base=params, fidelity=args.fidelity, bc=args.bc,
                        face=None if args.face is None else parse_face(args.face), torque=args.torque)
    out = args.out or ("sweep_" + "_".join(grid))
    res = sweep(spec, grid, max_workers=args.workers, progress=not args.no_progress)
    metrics = args.metrics.split(",") if args.metrics else None
    files = res.save(out, "sweep", metrics)
    st = res.statuses()
    counts = {s: st.count(s) for s in dict.fromkeys(st)}
    print(f"sweep over {' x '.join(res.names)}: {len(st)} points in {res.info['wall_time_s']:.2f} s; statuses "
          + ", ".join(f"{k}: {v}" for k, v in counts.items()))
    for k, v in files.items():
        print(f"  wrote {v}")
    return 0 if res.n_errors == 0 else 1
