"""The OCP's integration tolerance as a speed lever (docs/ocp.md, "Benchmarks"): old (rtol 1e-5, atol 1e-7) vs
new (rtol 1e-4, atol 1e-6) side by side in one process, with the checks that decide whether the looser one may be
the default.

``python benchmarks/ocp_tolerance.py jacobian [--rounds 5]`` — release benchmark problem (release phase,
bidirectional, ideal motor, 3 knots): one objective and one whole Jacobian at each tolerance, interleaved, CPU
(``process_time``) and wall medians; the objective's gradient against central differences along the direction of
``tests/test_ocp.py::test_gradient_matches_central_differences`` (h = 1e-3, the test's bound 2 %).

``python benchmarks/ocp_tolerance.py release`` — the default test run's small problem (2 SLSQP iterations,
verified), the cold SLSQP solve from the plain release (15 iterations at most)
and the warm one (torsion stiffness +2 %, from the cold optimum) at each tolerance, every optimum re-simulated at
rtol 1e-9 (``verify``), evaluation counts beside.

``python benchmarks/ocp_tolerance.py whole [--max-iter 5]`` — the whole jump (winding, envelope, 3 knots per
phase, wind-up ≤ 1 s) at each tolerance, verified at rtol 1e-9 (contact stiffnesses ×0.5 / ×2 too).

One JSON line per figure on stdout (the load average beside every one); the committed record is
``benchmarks/results/ocp_tolerance.jsonl``.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import time

import numpy as np

TOLERANCES = {"old": (1e-5, 1e-7), "new": (1e-4, 1e-6)}


def _load():
    return round(os.getloadavg()[0], 2)


def _emit(row):
    row["load"] = _load()
    print(json.dumps(row), flush=True)


def _problem(model, params, tol, **kw):
    from el_tensegrity.ocp import JumpOCP
    from el_tensegrity.sim import IntegratorOptions

    rtol, atol = TOLERANCES[tol]
    base = dict(phase="release", actuator="bidirectional", motor="ideal", knots=3)
    base.update(kw)
    return JumpOCP(model, params, options=IntegratorOptions(rtol=rtol, atol=atol), **base)


def jacobian(model, params, rounds: int):
    from el_tensegrity.ocp import single_shooting

    probs = {}
    for tol in TOLERANCES:
        ocp = _problem(model, params, tol)
        tr = single_shooting(ocp)
        z = np.array([0.4, -0.3, 0.2])
        f = lambda v, tr=tr, ocp=ocp: float(tr.nlp.fg(v, ocp.par).full()[0, 0])  # noqa: E731
        g = tr.nlp.jac(z, ocp.par)[1].full()[0]
        d = np.array([-0.1, 0.7, 0.6])
        d /= np.linalg.norm(d)
        fd = (f(z + 1e-3 * d) - f(z - 1e-3 * d)) / 2e-3
        _emit({"name": f"gradient_vs_central_differences[{tol}]", "rtol": TOLERANCES[tol][0],
               "atol": TOLERANCES[tol][1], "analytic": float(g @ d), "central_difference": fd,
               "error_rel": float(abs(g @ d - fd) / abs(fd)), "bound_rel": 0.02})
        probs[tol] = (tr, ocp, {"jac_cpu": [], "jac_wall": [], "fg_cpu": [], "fg_wall": []})
    zs = [np.array([0.4, -0.3, 0.2]), np.array([0.856, -0.176, -0.098])]  # a start and the optimum
    for _ in range(rounds):
        for tol, (tr, ocp, t) in probs.items():
            for z in zs:
                for kind, fn in (("jac", tr.nlp.jac), ("fg", tr.nlp.fg)):
                    c, w = time.process_time(), time.perf_counter()
                    fn(z, ocp.par)
                    t[f"{kind}_cpu"].append(time.process_time() - c)
                    t[f"{kind}_wall"].append(time.perf_counter() - w)
    med = {tol: {k: statistics.median(v) for k, v in t.items()} for tol, (_, _, t) in probs.items()}
    for tol in TOLERANCES:
        row = {"name": f"ocp_jacobian_s[{tol}]", "rtol": TOLERANCES[tol][0], "samples": 2 * rounds,
               **{f"{k}_s": v for k, v in med[tol].items()}}
        if tol == "new":
            row["jac_cpu_ratio_old_over_new"] = med["old"]["jac_cpu"] / med["new"]["jac_cpu"]
            row["jac_wall_ratio_old_over_new"] = med["old"]["jac_wall"] / med["new"]["jac_wall"]
        _emit(row)


def release(model, params):
    from el_tensegrity.ocp import best_jump, single_shooting, solve_nlp
    from el_tensegrity.ocp.verify import resimulate

    for tol in TOLERANCES:
        ocp = _problem(model, params, tol)
        tr = single_shooting(ocp)
        # the default run's small problem (tests/test_ocp.py::test_small_problem_beats_its_baseline_and_is_reproduced)
        r = best_jump(model, params, ocp=ocp, max_iter=2, stiffness_factors=(), progress=False)
        v = r.verified
        _emit({"name": f"small_problem[{tol}]", "baseline_m": r.baseline["objective"], "objective_m": r.objective,
               "gain_m": r.objective - r.baseline["objective"], "resimulated_m": v["apex_rise_m"],
               "apex_error_rel": v["apex_error_rel"], "torque_bounds_Nm": v["samples"]["torque_bounds_Nm"],
               "power_balance_relative": v["power_balance_relative"], "failed": r.constraints["failed"]})
        c = time.process_time()
        r = best_jump(model, params, ocp=ocp, max_iter=15, verify=False, progress=False)
        cpu = time.process_time() - c
        _, m, _ = resimulate(ocp, r.z, rtol=1e-9)
        s = r.solver
        _emit({"name": f"ocp_solve_s[release,cold,{tol}]", "wall_s": s["wall_time_s"], "cpu_s_whole_call": cpu,
               "solver_cpu_s": s["evaluations"]["cpu_time_s"], "iterations": s["iterations"], "status": s["status"],
               "n_jac": s["evaluations"]["n_jac"], "n_fg": s["evaluations"]["n_fg"],
               "jac_each_s": s["evaluations"]["jac_each_s"], "objective_m": r.objective, "resimulated_m": m["apex_rise_m"],
               "apex_error_rel": m["apex_rise_m"] / r.objective - 1, "z": list(map(float, r.z))})
        vals = {k: v.copy() for k, v in model.layout.unpack(ocp.p).items()}
        vals["joint_stiffness"] = vals["joint_stiffness"] * 1.02
        ocp.set_parameters(model.layout.pack(vals))
        c = time.process_time()
        sol = solve_nlp(tr.nlp, ocp.par, r.z, solver="scipy-slsqp", max_iter=15, progress=False)
        cpu = time.process_time() - c
        _, m, _ = resimulate(ocp, sol.x, rtol=1e-9)
        _emit({"name": f"ocp_solve_s[release,warm,{tol}]", "wall_s": sol.wall_time_s, "cpu_s": cpu,
               "solver_cpu_s": sol.stats["cpu_time_s"], "iterations": sol.iterations, "status": sol.status,
               "n_jac": sol.stats.get("n_jac"),
               "n_fg": sol.stats.get("n_fg"), "objective_m": -sol.f, "resimulated_m": m["apex_rise_m"],
               "apex_error_rel": m["apex_rise_m"] / -sol.f - 1})


def whole(model, params, max_iter: int):
    from el_tensegrity.ocp import best_jump

    for tol in TOLERANCES:
        ocp = _problem(model, params, tol, phase="whole", actuator="winding", motor="envelope",
                       wind_up_bounds=(0.05, 1.0))
        c = time.process_time()
        r = best_jump(model, params, ocp=ocp, max_iter=max_iter, progress=False)
        cpu = time.process_time() - c
        v, s = r.verified, r.solver
        _emit({"name": f"ocp_solve_s[whole,cold,{tol}]", "solver_wall_s": s["wall_time_s"],
               "call_wall_s": r.wall_time_s, "cpu_s_whole_call": cpu,
               "solver_cpu_s": s["evaluations"]["cpu_time_s"], "iterations": s["iterations"], "status": s["status"],
               "n_jac": s["evaluations"]["n_jac"], "n_fg": s["evaluations"]["n_fg"],
               "jac_each_s": s["evaluations"]["jac_each_s"], "baseline_m": r.baseline["objective"], "objective_m": r.objective,
               "resimulated_m": v["apex_rise_m"], "apex_error_rel": v["apex_error_rel"],
               "contact_stiffness_change_rel": [row["change_rel"] for row in v["contact_stiffness"]],
               "envelope_excess": {k: v["samples"][k] for k in ("speed_line_Nm", "power_W", "torque_bounds_Nm")},
               "power_balance_relative": v["power_balance_relative"], "converged": r.converged,
               "z": list(map(float, r.z))})


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("what", choices=("jacobian", "release", "whole"))
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--max-iter", type=int, default=5)
    a = ap.parse_args(argv)
    import el_tensegrity as et

    model, params = et.build_model(ground=True), et.preset("optimal")
    if a.what == "jacobian":
        jacobian(model, params, a.rounds)
    elif a.what == "release":
        release(model, params)
    else:
        whole(model, params, a.max_iter)
    return 0


if __name__ == "__main__":
    sys.exit(main())
