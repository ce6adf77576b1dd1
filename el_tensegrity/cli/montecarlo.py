"""``el-tensegrity montecarlo N``: N jumps of imperfect robots (report sec. 4.2) in parallel."""

from __future__ import annotations

from ._common import add_params_arguments, check_output, load_params, number
from .simulate import RTOL_RANGE

NAME = "montecarlo"
HELP = ("Monte-Carlo of N jumps of imperfect robots (cable rest lengths ± amplitude, seeded): apex and "
        "distance statistics, open-face fraction; incremental JSON per run, summary JSON/CSV/PNG")


def add_arguments(ap) -> None:
    ap.add_argument("n", type=int, help="number of jumps (robots)")
    add_params_arguments(ap)
    ap.add_argument("--seed", type=int, default=0, help="study seed (run i uses SeedSequence(seed, (i,)))")
    ap.add_argument("--amplitude", type=float, default=0.003, help="rest-length error bound, m (default 0.003)")
    ap.add_argument("--torque", type=float, default=None, help="2-legged jump torque, N·m (default the "
                    "parameters' motor_torque_Nm)")
    ap.add_argument("--ramp", type=float, default=0.5, help="torque ramp, s (default 0.5)")
    ap.add_argument("--hold", type=float, default=0.0, help="hold before the release, s (default 0)")
    ap.add_argument("--release-delay", type=float, default=0.0, help="delay between the pair's releases, s")
    ap.add_argument("--after", type=float, default=6.0, help="longest time after the release waiting for rest, "
                    "s (default 6)")
    ap.add_argument("--rtol", type=number(*RTOL_RANGE), default=1e-6, help="IDAS relative tolerance (default "
                    f"1e-6, range {RTOL_RANGE[0]:g}..{RTOL_RANGE[1]:g})")
    ap.add_argument("--workers", type=int, default=2, help="local worker processes (default 2)")
    ap.add_argument("--scheduler", metavar="ADDRESS", default=None,
                    help="a Dask scheduler address (tcp://host:8786) to run on instead of local processes "
                         "(needs the optional extra: pip install 'el_tensegrity[dask]')")
    ap.add_argument("--out", metavar="DIR", default="montecarlo", help="output folder (default ./montecarlo); "
                    "finished runs there are reused")
    ap.add_argument("--no-plot", action="store_true", help="do not write the PNG")


def run(args) -> int:
    from ..studies.montecarlo import MonteCarloSpec, monte_carlo

    if args.n < 1:
        raise ValueError(f"n = {args.n} is not allowed: must be an integer >= 1")
    params = load_params(args)
    check_output(args.out, "--out", directory=True)
    spec = MonteCarloSpec(base=params, fidelity=args.fidelity, torque=args.torque, ramp=args.ramp, hold=args.hold,
                          release_delay=args.release_delay, amplitude_m=args.amplitude, after_release_s=args.after,
                          rtol=args.rtol, atol=args.rtol * 1e-3)
    executor, client = None, None
    if args.scheduler:
        try:
            from distributed import Client
        except ImportError:
            raise ValueError("--scheduler needs the Dask 'distributed' package: pip install 'el_tensegrity[dask]'") \
                from None
        client = Client(args.scheduler)
        executor = client.get_executor()
    try:
        res = monte_carlo(spec, args.n, seed=args.seed, executor=executor, max_workers=args.workers, progress=True,
                          out=args.out, plot=not args.no_plot)
    finally:
        if client is not None:
            client.close()
    s = res.summary()
    print(f"el-tensegrity montecarlo: {s['n_runs']} imperfect robots (±{args.amplitude * 100:g} cm, seed {args.seed}, "
          f"{args.fidelity}), {res.info['n_run_now']} run now, {res.info['n_reused']} reused, {s['n_errors']} failed")
    for key, label, scale, unit in (("apex_rise_m", "apex rise", 100, "cm"), ("distance_m", "distance to rest", 100, "cm"),
                                    ("flight_time_s", "flight time", 1, "s")):
        st = s[key]
        if st.get("n"):
            print(f"  {label:17s} median {st['median'] * scale:7.2f} {unit}   10–90 %: {st['p10'] * scale:.2f} – "
                  f"{st['p90'] * scale:.2f} {unit}   (n = {st['n']})")
    print(f"  at rest on an open face (can jump again): {s['n_open_face']}/{s['n_runs'] - s['n_errors']} = "
          f"{s['open_face_fraction']:.0%}; not at rest after {args.after:g} s: {s['n_not_at_rest']}")
    jpm = res.info.get("jumps_per_minute")
    print(f"  wall {res.info['wall_time_s']:.1f} s" + (f" ({jpm:.1f} jumps/min)" if jpm else ""))
    for k, f in res.info.get("files", {}).items():
        print(f"  wrote {f}")
    return 0 if s["n_errors"] == 0 else 1
