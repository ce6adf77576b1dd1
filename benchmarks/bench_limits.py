"""The cost of the run bounds (:mod:`el_tensegrity.sim.limits`) on the standard jump.

``python benchmarks/bench_limits.py [--repeat 3] [--baseline-tree /work/main]``

The standard jump (optimal preset, 50 N·m, compiled, rtol 1e-6, 2.5 s of motion) from a fixed rest state,
timed with the default bounds, with ``max_wall_s`` set (the SIGALRM armed), and — with ``--baseline-tree``
— by the same script run on another source tree without the bounds (a subprocess with that tree first on
``sys.path``).  Figures (JSON lines, medians of ``--repeat`` runs): ``limits_jump_wall_s[...]`` and
``limits_jump_steps[...]`` (IDAS steps of the trajectory, repeatable); ``ratio`` = baseline ÷ value.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time
import warnings


def measure(repeat: int, wall: bool) -> dict:
    import el_tensegrity as et
    from el_tensegrity.model import build_model
    from el_tensegrity.scenarios import jump_actuation, rest_state
    from el_tensegrity.sim import simulate
    from el_tensegrity.topology import icosahedron

    m = build_model(icosahedron(), "jointed", ground=True)
    pv = m.parameters(et.preset("optimal"))
    x0 = rest_state(m, pv)
    act, t_rel = jump_actuation(m, torque=50.0)
    kw = {"max_wall_s": 600.0} if wall else {}
    times, steps = [], []
    for _ in range(repeat):
        t = time.perf_counter()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            r = simulate(m, pv, x0, act, (0.0, t_rel + 1.0), rtol=1e-6, **kw)
        times.append(time.perf_counter() - t)
        steps.append(r.stats["n_steps"])
    return {"wall_s": statistics.median(times), "steps": statistics.median(steps), "tree": et.__file__,
            "apex_m": float(r.com[:, 2].max())}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--baseline-tree", default=None, help="a source tree without the bounds (e.g. main)")
    ap.add_argument("--_inner", choices=["plain", "wall"], help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args._inner:
        print(json.dumps(measure(args.repeat, args._inner == "wall")))
        return 0
    here = os.path.dirname(os.path.abspath(__file__))

    def inner(tree, kind):
        env = dict(os.environ, PYTHONPATH=tree + os.pathsep + os.environ.get("PYTHONPATH", ""))
        out = subprocess.run([sys.executable, os.path.join(here, "bench_limits.py"), "--_inner", kind, "--repeat",
                              str(args.repeat)], capture_output=True, text=True, env=env, check=True)
        return json.loads(out.stdout.strip().splitlines()[-1])

    tree = os.path.dirname(here)
    runs = {}
    for k in ("plain", "wall"):
        runs[k] = inner(tree, k)
    base = inner(args.baseline_tree, "plain") if args.baseline_tree else None
    for k, r in runs.items():
        name = "default bounds" if k == "plain" else "default bounds + max_wall_s"
        rec = {"bench": "limits", "name": f"limits_jump_wall_s[{name}]", "value": r["wall_s"]}
        srec = {"bench": "limits", "name": f"limits_jump_steps[{name}]", "value": r["steps"], "apex_m": r["apex_m"]}
        if base:
            rec.update(baseline=base["wall_s"], ratio=base["wall_s"] / r["wall_s"])
            srec.update(baseline=base["steps"], ratio=base["steps"] / r["steps"], baseline_apex_m=base["apex_m"])
        print(json.dumps(rec))
        print(json.dumps(srec))
    return 0


if __name__ == "__main__":
    sys.exit(main())
