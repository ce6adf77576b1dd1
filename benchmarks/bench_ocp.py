"""OCP benchmarks: the cost of one objective and of one gradient (forward vs adjoint IDAS sensitivities), and
solve time and iterations per transcription, cold (problem built beforehand, build excluded) and warm-started
from the optimum of a nearby parameter set.

Figures (JSON lines via ``benchmarks/run.py``; medians; the machine is shared — the load average at the start
is recorded in every figure as ``load``):

* ``ocp_objective_s[release,k3]`` — one evaluation of objective + every constraint row (one integration);
* ``ocp_gradient_s[forward]`` / ``[adjoint]`` — the objective's gradient through IDAS forward sensitivities
  (n_z directions) and through one adjoint (reverse) sweep; ``ratio`` = forward ÷ adjoint;
* ``ocp_jacobian_s[forward]`` — objective and the whole constraint Jacobian (what IPOPT asks for each iterate);
* ``ocp_solve_s[release,single,cold]`` / ``[release,multiple,cold]`` (multiple not with ``--quick``) — the
  default solver (SLSQP) from the plain release, ``iterations`` beside; target 30 s;
* ``ocp_solve_s[release,single,warm]`` — after the torsion stiffness is changed by +2 %: the new start state
  and the previous optimum as the start; target 5 s;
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
    t = median_time(lambda: tr.nlp.fg(z, par), repeat=rep)
    out.append({"name": "ocp_objective_s[release,k3]", "value": t, "unit": "s", "load": _load()})
    zs, ps = ca.MX.sym("z", 3), ca.MX.sym("par", par.size)
    f = tr.nlp.fg(zs, ps)[0]
    g_fwd = ca.Function("g_fwd", [zs, ps], [ca.jacobian(f, zs)], {"ad_weight": 0, "ad_weight_sp": 0})
    g_adj = ca.Function("g_adj", [zs, ps], [ca.gradient(f, zs)], {"ad_weight": 1, "ad_weight_sp": 1})
    tf = median_time(lambda: g_fwd(z, par), repeat=rep)
    ta = median_time(lambda: g_adj(z, par), repeat=rep)
    out.append({"name": "ocp_gradient_s[forward]", "value": tf, "unit": "s", "load": _load()})
    out.append({"name": "ocp_gradient_s[adjoint]", "value": ta, "unit": "s", "baseline": tf, "ratio": tf / ta,
                "load": _load()})
    tj = median_time(lambda: tr.nlp.jac(z, par), repeat=rep)
    out.append({"name": "ocp_jacobian_s[forward]", "value": tj, "unit": "s", "rows": tr.nlp.ng + 1, "load": _load()})

    # cold solves (build excluded: the NLP Functions exist; the first call's setup is inside the timing)
    z0 = ocp.ramp_and_release(0.0)
    for kind in ("single",) if quick else ("single", "multiple"):
        r = best_jump(model, params, ocp=ocp, transcription=kind, max_iter=15, verify=False, progress=False)
        s = r.solver
        out.append({"name": f"ocp_solve_s[release,{kind},cold]", "value": s["wall_time_s"], "unit": "s",
                    "iterations": s["iterations"], "status": s["status"], "objective_m": r.objective,
                    "baseline_m": r.baseline["objective"], "target": 30.0, "load": _load()})
        if kind == "single":
            z_opt = r.z
    # warm: nearby parameters (torsion stiffness +2 %), start from the previous optimum
    vals = model.layout.unpack(ocp.p)
    vals = {k: v.copy() for k, v in vals.items()}
    vals["joint_stiffness"] = vals["joint_stiffness"] * 1.02
    ocp.set_parameters(model.layout.pack(vals))
    t0 = time.perf_counter()
    sol = solve_nlp(tr.nlp, ocp.par, z_opt, solver="scipy-slsqp", max_iter=15, progress=False)
    out.append({"name": "ocp_solve_s[release,single,warm]", "value": time.perf_counter() - t0, "unit": "s",
                "iterations": sol.iterations, "status": sol.status, "objective_m": -sol.f, "target": 5.0,
                "load": _load()})
    ocp.set_parameters(params)
    del z0
    if not quick:
        whole = JumpOCP(model, params, phase="whole", knots=5)
        r = best_jump(model, params, ocp=whole, max_iter=20, verify=False, progress=False)
        s = r.solver
        out.append({"name": "ocp_solve_s[whole,single,cold]", "value": s["wall_time_s"], "unit": "s",
                    "iterations": s["iterations"], "status": s["status"], "objective_m": r.objective,
                    "baseline_m": r.baseline["objective"], "target": 300.0, "load": _load()})
    return out
