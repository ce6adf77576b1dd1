"""OCP benchmarks: the cost of one objective and of one gradient (forward vs adjoint IDAS sensitivities), and
solve time and iterations per transcription, cold (problem built beforehand, build excluded) and warm-started
from the optimum of a nearby parameter set.

Figures (JSON lines via ``benchmarks/run.py``; medians over 2 (``--quick``) or 3 runs, ``runs`` beside; the machine is shared — the load average at the start
is recorded in every figure as ``load``):

* ``ocp_objective_s[release,k3]`` — one evaluation of objective + every constraint row (one integration);
* ``ocp_gradient_s[forward]`` / ``[adjoint]`` — the gradient of a scalar objective Function of its own
  (objective only, no constraint rows) through IDAS forward sensitivities (n_z directions) and through one
  adjoint (reverse) sweep; ``ratio`` = forward ÷ adjoint, ``agreement_rel`` the largest difference of the two
  gradients relative to the largest component;
* ``ocp_jacobian_s[forward]`` — objective and the whole constraint Jacobian (what IPOPT asks for each iterate);
* ``ocp_solve_s[release,single,cold]`` / ``[release,multiple,cold]`` (multiple not with ``--quick``) — the
  default solver (SLSQP) from the plain release, ``iterations`` beside; target 30 s;
* ``ocp_solve_s[release,single,warm]`` — after the torsion stiffness is changed by +2 %: the new start state
  and the previous optimum as the start; target 5 s;
* ``ocp_jacobian_s[forward,rtol1e-5]``, ``ocp_solve_s[release,single,cold,rtol1e-5]`` / ``[...,warm,rtol1e-5]``
  — the same at the previous default integration tolerance (rtol 1e-5, atol 1e-7; the default is now rtol 1e-4,
  atol 1e-6, :data:`~el_tensegrity.ocp.DEFAULT_OCP_OPTIONS`), measured side by side: ``baseline`` the previous
  default's figure, ``ratio`` = previous ÷ default; every optimum's apex re-simulated at rtol 1e-9
  (``apex_error_rel``; a tolerance is admissible only within 0.5 %);
* every time figure carries ``cpu_s`` (``time.process_time`` of this process; of the solver alone for the
  solves) beside the wall time: on the shared 2 cores the wall time is mostly the wait for a core, the CPU
  time what the problem costs; the solves carry ``jacobians`` (Jacobian evaluations);
* ``ocp_solve_s[whole,single,cold]`` (not with ``--quick``) — the whole jump (wind-up + release), winding
  actuator with the envelope, 5 knots per phase, from the best ramp-and-release; target 300 s.
"""

from __future__ import annotations

import os
import time


def _load():
    try:
        return round(os.getloadavg()[0], 2)
    except OSError:
        return None


def _timed(fn):
    """``(result, wall s, CPU s)`` of ``fn()``."""
    c, w = time.process_time(), time.perf_counter()
    r = fn()
    return r, time.perf_counter() - w, time.process_time() - c


def _median(v):
    import statistics

    return statistics.median(v)


def run(quick: bool) -> list[dict]:
    import casadi as ca
    import numpy as np

    import el_tensegrity as et
    from el_tensegrity.ocp import JumpOCP, best_jump, single_shooting, solve_nlp
    from run import median_time

    rep = 2 if quick else 3
    out = []
    model = et.build_model(ground=True)
    params = et.preset("optimal")
    ocp = JumpOCP(model, params, phase="release", actuator="bidirectional", motor="ideal", knots=3)
    tr = single_shooting(ocp)
    z = np.array([0.4, -0.3, 0.2])
    par = ocp.par
    ts = [_timed(lambda: tr.nlp.fg(z, par))[1:] for _ in range(rep)]
    out.append({"name": "ocp_objective_s[release,k3]", "value": _median([w for w, _ in ts]), "unit": "s",
                "cpu_s": _median([c for _, c in ts]), "load": _load()})
    # the objective's gradient alone: a scalar objective Function of its own (one output, so reverse mode is one
    # adjoint sweep and forward mode n_z directions), differentiated with each mode forced by its AD weight
    gz, gpar, J, _, _ = ocp.single_shooting_graph()
    grads = {}
    for mode, w in (("forward", 0.0), ("adjoint", 1.0)):
        F = ca.Function(f"objective_{mode}", [gz, gpar], [-J], {"ad_weight": w, "ad_weight_sp": w})
        zs, ps = ca.MX.sym("z", gz.numel()), ca.MX.sym("par", par.size)
        G = ca.Function(f"gradient_{mode}", [zs, ps], [ca.jacobian(F(zs, ps), zs)])
        grads[mode] = G(z, par).full().ravel()
        t = median_time(lambda: G(z, par), repeat=rep)
        row = {"name": f"ocp_gradient_s[{mode}]", "value": t, "unit": "s", "directions": gz.numel() if w == 0 else 1,
               "load": _load()}
        if mode == "adjoint":
            row.update({"baseline": grads_t, "ratio": grads_t / t,
                        "agreement_rel": float(np.max(np.abs(grads["adjoint"] - grads["forward"]))
                                               / np.max(np.abs(grads["forward"])))})
        grads_t = t
        out.append(row)
    ts = [_timed(lambda: tr.nlp.jac(z, par))[1:] for _ in range(rep)]
    tj, cj = _median([w for w, _ in ts]), _median([c for _, c in ts])
    jac_row = {"name": "ocp_jacobian_s[forward]", "value": tj, "unit": "s", "cpu_s": cj, "rows": tr.nlp.ng + 1,
               "rtol": ocp.options.rtol, "load": _load()}
    out.append(jac_row)

    # cold solves (build excluded: the NLP Functions exist; the first call's setup is inside the timing)
    z0 = ocp.ramp_and_release(0.0)
    for kind in ("single",) if quick else ("single", "multiple"):
        runs = [best_jump(model, params, ocp=ocp, transcription=kind, max_iter=15, verify=False, progress=False)
                for _ in range(rep if kind == "single" else 1)]
        r = runs[-1]
        s = r.solver
        cold = {"name": f"ocp_solve_s[release,{kind},cold]", "value": _median([q.solver["wall_time_s"] for q in runs]),
                "unit": "s", "cpu_s": _median([q.solver["evaluations"]["cpu_time_s"] for q in runs]), "runs": len(runs),
                "jacobians": s["evaluations"]["n_jac"],
                "iterations": s["iterations"], "status": s["status"], "objective_m": r.objective,
                "baseline_m": r.baseline["objective"], "target": 30.0, "load": _load()}
        out.append(cold)
        if kind == "single":
            z_opt = r.z
    # warm: nearby parameters (torsion stiffness +2 %), start from the previous optimum
    vals = model.layout.unpack(ocp.p)
    vals = {k: v.copy() for k, v in vals.items()}
    vals["joint_stiffness"] = vals["joint_stiffness"] * 1.02
    ocp.set_parameters(model.layout.pack(vals))
    sols = [solve_nlp(tr.nlp, ocp.par, z_opt, solver="scipy-slsqp", max_iter=15, progress=False) for _ in range(rep)]
    sol = sols[-1]
    warm = {"name": "ocp_solve_s[release,single,warm]", "value": _median([q.wall_time_s for q in sols]),
            "unit": "s", "cpu_s": _median([q.stats["cpu_time_s"] for q in sols]), "runs": rep,
            "jacobians": sol.stats["n_jac"], "iterations": sol.iterations,
            "status": sol.status, "objective_m": -sol.f, "target": 5.0, "load": _load()}
    out.append(warm)
    ocp.set_parameters(params)
    del z0
    # the previous default tolerance (rtol 1e-5, atol 1e-7) side by side: the speed lever of the looser default
    # (rtol 1e-4, atol 1e-6), admissible only where the optimum re-simulated at rtol 1e-9 reproduces its
    # predicted apex within 0.5 % (``apex_error_rel``)
    from el_tensegrity.ocp.verify import resimulate
    from el_tensegrity.sim import IntegratorOptions

    _, m, _ = resimulate(ocp, z_opt, rtol=1e-9)
    cold["resimulated_m"], cold["apex_error_rel"] = m["apex_rise_m"], m["apex_rise_m"] / cold["objective_m"] - 1
    prev = JumpOCP(model, params, phase="release", actuator="bidirectional", motor="ideal", knots=3,
                   options=IntegratorOptions(rtol=1e-5, atol=1e-7))
    tl = single_shooting(prev)
    ts = [_timed(lambda: tl.nlp.jac(z, par))[1:] for _ in range(rep)]
    t, c = _median([w for w, _ in ts]), _median([c for _, c in ts])
    out.append({"name": "ocp_jacobian_s[forward,rtol1e-5]", "value": t, "unit": "s", "cpu_s": c, "load": _load()})
    # the default's rows get the previous default's figures as their baseline: ``ratio`` (wall) and
    # ``cpu_ratio`` = previous ÷ default, > 1 where the default is faster
    jac_row.update({"baseline": t, "ratio": t / tj, "cpu_baseline": c, "cpu_ratio": c / cj})
    r = best_jump(model, params, ocp=prev, max_iter=15, verify=False, progress=False)
    c = r.solver["evaluations"]["cpu_time_s"]
    _, m, _ = resimulate(prev, r.z, rtol=1e-9)
    out.append({"name": "ocp_solve_s[release,single,cold,rtol1e-5]", "value": r.solver["wall_time_s"], "unit": "s",
                "cpu_s": c, "jacobians": r.solver["evaluations"]["n_jac"], "iterations": r.solver["iterations"],
                "status": r.solver["status"],
                "objective_m": r.objective, "resimulated_m": m["apex_rise_m"],
                "apex_error_rel": m["apex_rise_m"] / r.objective - 1, "target": 30.0, "load": _load()})
    cold.update({"baseline": out[-1]["value"], "ratio": out[-1]["value"] / cold["value"], "cpu_baseline": c,
                 "cpu_ratio": c / cold["cpu_s"]})
    vals = model.layout.unpack(prev.p)
    vals = {k: v.copy() for k, v in vals.items()}
    vals["joint_stiffness"] = vals["joint_stiffness"] * 1.02
    prev.set_parameters(model.layout.pack(vals))
    sol = solve_nlp(tl.nlp, prev.par, r.z, solver="scipy-slsqp", max_iter=15, progress=False)
    c = sol.stats["cpu_time_s"]
    out.append({"name": "ocp_solve_s[release,single,warm,rtol1e-5]", "value": sol.wall_time_s, "unit": "s",
                "cpu_s": c, "jacobians": sol.stats["n_jac"], "iterations": sol.iterations, "status": sol.status, "objective_m": -sol.f, "target": 5.0,
                "load": _load()})
    warm.update({"baseline": sol.wall_time_s, "ratio": sol.wall_time_s / warm["value"], "cpu_baseline": c,
                 "cpu_ratio": c / warm["cpu_s"]})
    if not quick:
        whole = JumpOCP(model, params, phase="whole", knots=5)
        r = best_jump(model, params, ocp=whole, max_iter=20, verify=False, progress=False)
        s = r.solver
        out.append({"name": "ocp_solve_s[whole,single,cold]", "value": s["wall_time_s"], "unit": "s",
                    "cpu_s": s["evaluations"]["cpu_time_s"], "iterations": s["iterations"], "status": s["status"], "objective_m": r.objective,
                    "baseline_m": r.baseline["objective"], "target": 300.0, "load": _load()})
    return out
