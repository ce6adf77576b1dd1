"""``el-tensegrity simulate``: run a scenario (settle, standard jump, release jump), print, JSON, PNG."""

from __future__ import annotations

import os
import tempfile
import time
from pathlib import Path

from ._common import add_params_arguments, load_params, write_json_atomic

NAME = "simulate"
HELP = "simulate a scenario (settle, standard-jump, release-jump): summary, --json figures, --plot PNG"


def add_arguments(ap) -> None:
    add_params_arguments(ap)
    ap.add_argument("--scenario", default="standard-jump", choices=["settle", "standard-jump", "release-jump"],
                    help="scenario (default standard-jump)")
    ap.add_argument("--torque", type=float, default=50.0, help="jump torque on the grounded parallel pair, N·m "
                    "(default 50)")
    ap.add_argument("--rtol", type=float, default=1e-6, help="IDAS relative tolerance (default 1e-6)")
    ap.add_argument("--json", metavar="PATH", help="write the scenario figures as JSON")
    ap.add_argument("--plot", metavar="PNG", help="write COM height (events marked) and joint angles as PNG")
    ap.add_argument("--interpreted", action="store_true", help="use the interpreted CasADi functions instead "
                    "of the compiled (cached) library")


def plot_result(res, metrics, path) -> None:
    """COM height vs time with events, and the joint angles, as a PNG (written atomically)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    fig, (a1, a2) = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    a1.plot(res.t, res.com[:, 2] * 100, "k-", lw=1.2, label="COM height")
    a1.plot(res.t, res.q[:, 2::3].min(axis=1) * 100, "b-", lw=0.8, alpha=0.7, label="lowest node")
    colors = {"take-off": "tab:green", "apex": "tab:red", "touch-down": "tab:orange"}
    seen = set()
    for e in res.events:
        a1.axvline(e["t"], color=colors[e["kind"]], ls="--", lw=0.8,
                   label=e["kind"] if e["kind"] not in seen else None)
        seen.add(e["kind"])
    a1.set_ylabel("height (cm)")
    a1.set_title(f"{metrics.get('scenario', '')}: apex rise {metrics.get('apex_rise_m', 0) * 100:.1f} cm, "
                 f"flight {metrics.get('flight_time_s', 0):.3f} s")
    a1.legend(fontsize=8, loc="upper right")
    a1.grid(alpha=0.3)
    for k in range(res.joint_angles.shape[1]):
        a2.plot(res.t, np.degrees(res.joint_angles[:, k]), lw=1, label=f"leg {k + 1}")
    a2.set_ylabel("joint angle α (deg)")
    a2.set_xlabel("time (s)")
    a2.legend(fontsize=7, ncol=6, loc="lower right")
    a2.grid(alpha=0.3)
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".png", dir=path.parent)
    os.close(fd)
    try:
        fig.savefig(tmp, dpi=120)
        os.replace(tmp, path)
    finally:
        plt.close(fig)
        if os.path.exists(tmp):
            os.unlink(tmp)


def run(args) -> int:
    import math

    from ..model import build_model
    from ..scenarios import SCENARIOS
    from ..topology import icosahedron

    if not math.isfinite(args.torque):
        raise ValueError(f"--torque = {args.torque} is not allowed: must be finite (N·m)")
    if not (0 < args.rtol < 1):
        raise ValueError(f"--rtol = {args.rtol} is not allowed: must be in (0, 1)")
    params = load_params(args)
    t0 = time.perf_counter()
    model = build_model(icosahedron(), args.fidelity, ground=True)
    pv = model.parameters(params)
    mode = "interpreted" if args.interpreted else "compiled"
    fn = SCENARIOS[args.scenario]
    kw = {"mode": mode, "rtol": args.rtol, "progress": True}
    if args.scenario != "settle":
        kw["torque"] = args.torque
    res, m = fn(model, pv, **kw)
    m["wall_time_s"] = time.perf_counter() - t0
    m.update({"fidelity": args.fidelity, "mode": mode, "rtol": args.rtol})
    print(f"el-tensegrity simulate: {args.scenario} ({args.fidelity}, {mode}, rtol {args.rtol:g})")
    print(f"  rest COM height {m['rest_com_height_m'] * 100:.2f} cm")
    if args.scenario == "settle":
        print(f"  final kinetic energy {m['final_kinetic_energy_J']:.3g} J, contact nodes "
              f"{[i + 1 for i in m['contact_nodes']]} (report labels), cables taut {m['cables_taut']}/{m['n_cables']}")
    else:
        print(f"  apex rise {m['apex_rise_m'] * 100:.2f} cm, clearance {m['clearance_m'] * 100:.2f} cm, "
              f"flight {m['flight_time_s']:.3f} s, motor work {m['motor_work_J']:.2f} J")
    print("  events: " + (", ".join(f"{e['kind']} @ {e['t_s']:.4f} s" for e in m["events"]) or "none"))
    print(f"  power balance residual {m['power_balance_residual_J']:.2e} J "
          f"({m['power_balance_relative']:.1e} of the energy scale); {m['n_steps']} steps; "
          f"wall {m['wall_time_s']:.2f} s")
    if args.json:
        write_json_atomic(args.json, m)
        print(f"  wrote {args.json}")
    if args.plot:
        plot_result(res, m, args.plot)
        print(f"  wrote {args.plot}")
    return 0
