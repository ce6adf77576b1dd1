"""The best jump: optimal control of the jumping pair's torque profile (issue 9), importable and runnable.

    python ocp/best_jump.py                       # winding actuator, DC-motor envelope, whole jump
    python ocp/best_jump.py --table --out ocp/results   # the docs/ocp.md table: three actuator models
    python ocp/best_jump.py --knots 3 5 7 --out ocp/results   # knot convergence
    python ocp/best_jump.py --phase release --starts 4 --workers 2 --out ocp/results   # seeded multi-start

:func:`build` returns the problem (a :class:`el_tensegrity.ocp.JumpOCP`) for tests and notebooks;
:func:`solve` runs :func:`el_tensegrity.ocp.best_jump` on it; :func:`table` the three actuator models of
docs/ocp.md; :func:`main` the command line (``el-tensegrity optimize`` is the packaged equivalent).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

import el_tensegrity as et
from el_tensegrity.control.profile_io import save_profile
from el_tensegrity.io import jsonable, write_json_atomic
from el_tensegrity.ocp import JumpOCP, best_jump
from el_tensegrity.ocp.verify import traces

#: (actuator, motor) of the docs/ocp.md table.
TABLE_CASES = (("winding", "ideal"), ("winding", "envelope"), ("bidirectional", "envelope"))


def build(params=None, *, phase="whole", actuator="winding", motor="envelope", knots=5, model=None, **kw) -> JumpOCP:
    """The jump OCP of ``params`` (default: the optimal preset) on the contact model."""
    model = et.build_model(ground=True) if model is None else model
    params = et.preset("optimal") if params is None else params
    return JumpOCP(model, params, phase=phase, actuator=actuator, motor=motor, knots=knots, **kw)


def solve(ocp: JumpOCP, **kw):
    """:func:`el_tensegrity.ocp.best_jump` on a built problem."""
    return best_jump(ocp.model, ocp.params, ocp=ocp, **kw)


def run_case(model, params, actuator, motor, knots, out: Path | None, max_iter=25, starts=1, phase="whole",
             progress=True, wind_up_max=2.0, **kw) -> dict:
    ocp = build(params, phase=phase, actuator=actuator, motor=motor, knots=knots, model=model,
                wind_up_bounds=(0.05, wind_up_max))
    res = solve(ocp, max_iter=max_iter, starts=starts, progress=progress, **kw)
    summ = res.summary()
    row = {"actuator": actuator, "motor": motor, "knots": knots, "phase": phase, "summary": summ,
           "optimised": traces(ocp, res.z), "baseline": traces(ocp, res.baseline["z"])}
    if out is not None:
        out.mkdir(parents=True, exist_ok=True)
        stem = f"{phase}_{actuator}_{motor}_k{knots}" + (f"_s{starts}" if starts > 1 else "")
        save_profile(out / f"{stem}.profile.json", res.profile)
        write_json_atomic(out / f"{stem}.json", jsonable(row))
    return row


def table(model=None, params=None, knots=5, out=None, **kw) -> list[dict]:
    model = et.build_model(ground=True) if model is None else model
    return [run_case(model, params or et.preset("optimal"), a, m, knots, out, **kw) for a, m in TABLE_CASES]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--table", action="store_true", help="the three actuator models of docs/ocp.md")
    ap.add_argument("--actuator", default="winding", choices=("winding", "bidirectional"))
    ap.add_argument("--motor", default="envelope", choices=("envelope", "ideal"))
    ap.add_argument("--phase", default="whole", choices=("whole", "release"))
    ap.add_argument("--knots", type=int, nargs="+", default=[5])
    ap.add_argument("--max-iter", type=int, default=25)
    ap.add_argument("--starts", type=int, default=1)
    ap.add_argument("--seed", type=int, default=0, help="seed of the random starts")
    ap.add_argument("--workers", type=int, default=0,
                    help="run the further starts in a spawn process pool of this many workers (0: serially)")
    ap.add_argument("--solver", default="scipy-slsqp", choices=("scipy-slsqp", "ipopt"))
    ap.add_argument("--wind-up-max", type=float, default=2.0, help="upper bound of the wind-up duration (s)")
    ap.add_argument("--out", type=Path, default=None)
    a = ap.parse_args(argv)
    model = et.build_model(ground=True)
    params = et.preset("optimal")
    t0 = time.perf_counter()
    rows = []
    executor = None
    if a.workers > 0 and a.starts > 1:
        import multiprocessing
        from concurrent.futures import ProcessPoolExecutor

        executor = ProcessPoolExecutor(a.workers, mp_context=multiprocessing.get_context("spawn"))
    for k in a.knots:
        cases = TABLE_CASES if a.table else ((a.actuator, a.motor),)
        for act, mot in cases:
            row = run_case(model, params, act, mot, k, a.out, a.max_iter, a.starts, a.phase,
                           wind_up_max=a.wind_up_max, solver=a.solver, seed=a.seed, executor=executor)
            s = row["summary"]
            rows.append(s)
            for i, st in enumerate(s["starts"]):
                print(json.dumps(jsonable({"start": i + 1, "objective_m": st.get("objective"),
                                           "feasible": st.get("feasible"), "iterations": st.get("iterations"),
                                           "status": st.get("status"), "error": st.get("error")})), flush=True)
            print(json.dumps(jsonable({"actuator": act, "motor": mot, "knots": k, "converged": s["converged"],
                                       "baseline_m": s["baseline"]["objective"], "predicted_m": s["objective"],
                                       "verified_m": (s["verified"] or {}).get("apex_rise_m"),
                                       "iterations": s["solver"]["iterations"], "status": s["solver"]["status"],
                                       "wall_time_s": s["wall_time_s"]})), flush=True)
    if executor is not None:
        executor.shutdown()
    print(json.dumps({"total_wall_time_s": time.perf_counter() - t0}))
    return 0 if all(r["converged"] for r in rows) else 1


if __name__ == "__main__":
    sys.exit(main())
