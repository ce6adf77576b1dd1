"""Side-by-side timing of the standard and release jumps against another checkout (docs/performance.md,
section 8): ``python benchmarks/compare_sim.py [--src OTHER_CHECKOUT] [--rounds 3] [--repeat 5]``.

Each round runs one child process per checkout (this one, then ``--src`` via PYTHONPATH), alternating, so
both see the same load; a child warms up (first call: library loads), then times ``--repeat`` standard
jumps and ``--repeat`` release jumps (default path: accuracy "default", events "auto", the default
backend) and reports the medians: the whole call, the time inside the interval integrator's calls
(trajectory ``integration_s``, event refinement ``refine_s``), the rest (``python_s``: dense output, event
scan, bookkeeping), the process's first call (``first_s``); the IDAS steps, the events (time, COM height
and vertical velocity) and the load average.  The last line compares: median of the per-round
medians, ratio other ÷ this, and the largest event differences.
"""

from __future__ import annotations

import json
import os
import statistics
import subprocess
import sys
import time
import warnings
from pathlib import Path

HERE = Path(__file__).resolve().parent


def child(repeat: int) -> dict:
    warnings.simplefilter("ignore")
    import el_tensegrity as et
    from el_tensegrity.scenarios import release_jump, rest_state, standard_jump

    import importlib

    S = importlib.import_module("el_tensegrity.sim.simulate")
    spent = {"main": 0.0, "refine": 0.0}  # wall inside the interval integrator's calls, per run
    run0 = S._Stepper.run

    def timed_run(self, *a, **k):
        t0 = time.perf_counter()
        try:
            return run0(self, *a, **k)
        finally:
            refine = k.get("refine", a[5] if len(a) > 5 else False)
            spent["refine" if refine else "main"] += time.perf_counter() - t0

    S._Stepper.run = timed_run
    m = et.build_model(ground=True)
    par = et.preset("optimal")
    pv = m.parameters(par)
    x0 = rest_state(m, pv)
    rest_state(m, pv, torque=par.motor_torque_Nm)
    jobs = {"jump": lambda: standard_jump(m, pv, x0=x0),
            "release": lambda: release_jump(m, pv, stop_at="touch-down", stop_delay=0.5)}
    out = {"load": os.getloadavg()[0], "source": et.__file__}
    for name, fn in jobs.items():
        t0 = time.perf_counter()
        fn()  # the first call of the process (integrator objects, maps, libraries)
        first = time.perf_counter() - t0
        ts, main, refine = [], [], []
        for _ in range(repeat):
            spent.update(main=0.0, refine=0.0)
            t0 = time.perf_counter()
            res, mt = fn()
            ts.append(time.perf_counter() - t0)
            main.append(spent["main"])
            refine.append(spent["refine"])
        rest = [t - a - b for t, a, b in zip(ts, main, refine)]
        out[name] = {"median_s": statistics.median(ts), "first_s": first, "times_s": ts,
                     "integration_s": statistics.median(main), "refine_s": statistics.median(refine),
                     "python_s": statistics.median(rest), "apex_m": mt.get("apex_com_height_m"),
                     "n_steps": res.stats["n_steps"], "n_steps_refine": res.stats.get("n_steps_refine"),
                     "backend": res.stats.get("backend"),
                     "events": [(e["kind"], e["t"], e["com_z"], e["com_vz"]) for e in res.events],
                     "t_end": float(res.t[-1]), "x_end": [float(v) for v in res.x[-1]]}
    return out


def main(argv) -> None:
    src = argv[argv.index("--src") + 1] if "--src" in argv else None
    rounds = int(argv[argv.index("--rounds") + 1]) if "--rounds" in argv else 3
    repeat = int(argv[argv.index("--repeat") + 1]) if "--repeat" in argv else 5
    sides = {"this": None} | ({"other": src} if src else {})
    runs: dict = {k: [] for k in sides}
    for _ in range(rounds):
        for side, path in sides.items():
            env = dict(os.environ)
            if path:
                env["PYTHONPATH"] = str(path)
            r = subprocess.run([sys.executable, __file__, "--child", str(repeat)], env=env, capture_output=True,
                               text=True, check=True)
            res = json.loads(r.stdout.strip().splitlines()[-1])
            res["side"] = side
            runs[side].append(res)
            print(json.dumps({k: (v if not isinstance(v, dict) else {kk: vv for kk, vv in v.items()
                                                                     if kk not in ("x_end", "events")})
                              for k, v in res.items()}))
    summary = {"rounds": rounds, "repeat": repeat}
    for job in ("jump", "release"):
        med = {s: statistics.median(r[job]["median_s"] for r in runs[s]) for s in sides}
        summary[job] = {f"median_s[{s}]": v for s, v in med.items()}
        for part in ("first_s", "integration_s", "refine_s", "python_s"):
            summary[job].update({f"{part}[{s}]": statistics.median(r[job][part] for r in runs[s]) for s in sides})
        if src:
            a, b = runs["this"][-1][job], runs["other"][-1][job]
            summary[job]["ratio_other_over_this"] = med["other"] / med["this"]
            summary[job]["apex_diff_m"] = (a["apex_m"] - b["apex_m"]) if a["apex_m"] and b["apex_m"] else None
            if len(a["events"]) == len(b["events"]):
                summary[job]["event_max_dt_s"] = max(abs(e[1] - f[1]) for e, f in zip(a["events"], b["events"]))
                summary[job]["event_max_dz_m"] = max(abs(e[2] - f[2]) for e, f in zip(a["events"], b["events"]))
                summary[job]["event_max_dvz_m_s"] = max(abs(e[3] - f[3]) for e, f in zip(a["events"], b["events"]))
            else:
                summary[job]["event_counts"] = (len(a["events"]), len(b["events"]))
            summary[job]["steps"] = {s: (runs[s][-1][job]["n_steps"], runs[s][-1][job]["n_steps_refine"])
                                     for s in sides}
    summary["load"] = [r["load"] for s in sides for r in runs[s]]
    print(json.dumps(summary))


if __name__ == "__main__":
    if "--child" in sys.argv:
        print(json.dumps(child(int(sys.argv[sys.argv.index("--child") + 1]))))
    else:
        main(sys.argv[1:])
