"""Co-design benchmarks: the cost of one design evaluation (value; value + exact gradient w.r.t. the design
and the peak torque) and the solve time and iterations of each method on the same small problem.

Figures (JSON lines via ``benchmarks/run.py --only codesign``; medians; the machine is shared):

* ``codesign_eval_s[value]`` — one ramp-and-release evaluation of table 2.2 at 50 N·m: relaxed and
  compressed equilibria, the push-off (compiled IDAS, rtol 1e-6) and every constraint output, no gradient
  (``robust_checks=False``).
* ``codesign_eval_s[value+robustness]`` — the same with the robustness checks of the default evaluator
  (six release jumps with a contact stiffness ×0.5 / ×2, the held robot's least-damped modes).
* ``codesign_eval_s[gradient]`` — the same with the Jacobian of every output w.r.t. the 7 design variables
  and τ_p (IDAS forward sensitivities, 8 directions, + the implicit-function theorem on the statics);
  ``ratio`` = value ÷ gradient cost.
* ``codesign_solve_s[simultaneous]`` / ``[nested]`` — the 3-variable problem (kappa_pair, prestrain,
  mass_position; plus τ_p) from table 2.2, ``max_iter`` 4 (quick: 2): wall time, SLSQP iterations,
  evaluations, gradients and the rise reached.
"""

from __future__ import annotations

import time
import warnings


def run(quick: bool) -> list[dict]:
    import numpy as np

    import el_tensegrity as et
    from el_tensegrity.codesign import DesignSpace, JumpEvaluator, nested, simultaneous
    from run import median_time

    warnings.simplefilter("ignore")
    rep = 1 if quick else 3
    m = et.build_model(fidelity="jointed", ground=True)
    out = []
    ev = JumpEvaluator(DesignSpace(m), robust_checks=False)
    d0 = ev.space.x0
    ev.evaluate(d0, 50.0, gradient=False)  # warm: libraries, solvers, the push-off duration
    t_val = median_time(lambda: ev.evaluate(d0, 50.0, gradient=False), repeat=rep)
    t_grad = median_time(lambda: ev.evaluate(d0, 50.0, gradient=True), repeat=rep)
    out.append({"name": "codesign_eval_s[value]", "value": t_val, "unit": "s"})
    evr = JumpEvaluator(DesignSpace(m), robust_checks=True)
    evr.evaluate(d0, 50.0, gradient=False)  # warm: the linearisation Function of the settling modes
    t_rob = median_time(lambda: evr.evaluate(d0, 50.0, gradient=False), repeat=rep)
    out.append({"name": "codesign_eval_s[value+robustness]", "value": t_rob, "unit": "s", "baseline": t_val,
                "ratio": t_val / t_rob})
    out.append({"name": "codesign_eval_s[gradient]", "value": t_grad, "unit": "s", "baseline": t_val,
                "ratio": t_val / t_grad, "n_directions": ev.space.n + 1})
    names = ("kappa_pair", "prestrain", "mass_position")
    for method, fn in (("simultaneous", simultaneous), ("nested", nested)):
        e = JumpEvaluator(DesignSpace(m, names), robust_checks=False)  # comparable with earlier records
        t0 = time.perf_counter()
        r = fn(e, max_iter=2 if quick else 4, progress=False)
        out.append({"name": f"codesign_solve_s[{method}]", "value": time.perf_counter() - t0, "unit": "s",
                    "iterations": r.n_iter, "evaluations": r.n_evaluations, "gradients": r.n_gradients,
                    "rise_m": r.rise_m, "start_rise_m": r.start_rise_m, "success": r.success,
                    "design": {k: float(np.round(v, 5)) for k, v in r.design.items()}})
    return out
