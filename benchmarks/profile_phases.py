"""Cost split of the standard jump per phase (docs/performance.md, section 5): ``python
benchmarks/profile_phases.py``.

Runs the standard jump (default path), then each phase — ramp, hold, push-off (release → take-off),
flight, landing (touch-down → end) — separately from the jump's state at its start, and prints one JSON
line per phase: wall, IDAS steps, RHS evaluations, Newton-matrix setups and the shares of the RHS and the
x-Jacobian (their per-call cost measured in the same process, batched over 200 states), the rest being
the linear algebra and IDAS itself.  A last line splits the whole jump into integration, event refinement
and the rest (dense-output assembly, event scan, Python).
"""

from __future__ import annotations

import importlib
import json
import statistics
import time
import warnings

import casadi as ca
import numpy as np

import el_tensegrity as et
from el_tensegrity.scenarios import jump_actuation, rest_state, standard_jump
from el_tensegrity.sim import model_functions_for, simulate
from el_tensegrity.sim.integrators import interval_integrator

S = importlib.import_module("el_tensegrity.sim.simulate")


def _per_call(f, args, n: int) -> float:
    ts = []
    for _ in range(5):
        t0 = time.perf_counter()
        f(*args)
        ts.append(time.perf_counter() - t0)
    return statistics.median(ts) / n


def main() -> None:
    warnings.simplefilter("ignore")
    m = et.build_model(ground=True)
    pv = m.parameters(et.preset("optimal"))
    x0 = rest_state(m, pv)
    calls = []  # (wall, IDAS stats, refine) of every IntervalIntegrator call
    run0 = S._Stepper.run

    def run(self, xa, ua, ub, T, n, refine=False):
        t0 = time.perf_counter()
        out = run0(self, xa, ua, ub, T, n, refine)
        calls.append((time.perf_counter() - t0, dict(interval_integrator(self.model, S._uniform(n), self.opts).stats),
                      refine))
        return out

    S._Stepper.run = run
    res, mt = standard_jump(m, pv, x0=x0)
    act, t_rel = jump_actuation(m, torque=float(mt["torque_Nm"]))
    N = 200
    fc = model_functions_for(m, "compiled")["ode_power"]
    X = np.repeat(x0[:, None], N, 1) + np.random.default_rng(0).normal(scale=1e-4, size=(m.nx, N))
    args = (X, np.zeros((m.nu, N)), np.repeat(pv[:, None], N, 1))
    xs, us, ps = ca.MX.sym("x", m.nx), ca.MX.sym("u", m.nu), ca.MX.sym("p", m.layout.size)
    xd, pw = fc(xs, us, ps)
    jo = fc.jacobian()(x=xs, u=us, p=ps, out_xdot=xd, out_power=pw)
    jac_x = ca.Function("jac_x", [xs, us, ps], [jo["jac_xdot_x"], jo["jac_power_x"]]).map(N)
    t_f, t_j = _per_call(fc.map(N), args, N), _per_call(jac_x, args, N)
    print(json.dumps({"rhs_us": t_f * 1e6, "jac_x_us": t_j * 1e6}))
    phases = [("ramp", 0.0, 0.5), ("hold", 0.5, t_rel), ("push-off", t_rel, mt["take_off_time_s"]),
              ("flight", mt["take_off_time_s"], mt["touch_down_time_s"]),
              ("landing", mt["touch_down_time_s"], float(res.t[-1]))]
    for name, a, b in phases:
        k = int(np.argmin(np.abs(res.t - a)))
        calls.clear()
        t0 = time.perf_counter()
        simulate(m, pv, res.x[k], act, (float(res.t[k]), b), project=False, detect_events=False)
        wall = time.perf_counter() - t0
        st = {key: sum(c[1].get(key, 0) for c in calls) for key in ("nsteps", "nfevals", "nlinsetups", "netfails")}
        integ = sum(c[0] for c in calls)
        print(json.dumps({"phase": name, "t0": float(res.t[k]), "t1": float(b), "wall_s": wall, "integrate_s": integ,
                          **st, "us_per_step": integ / max(st["nsteps"], 1) * 1e6,
                          "rhs_share": st["nfevals"] * t_f / integ, "jac_share": st["nlinsetups"] * t_j / integ}))
    calls.clear()
    t0 = time.perf_counter()
    standard_jump(m, pv, x0=x0)
    total = time.perf_counter() - t0
    integ = sum(c[0] for c in calls if not c[2])
    refine = sum(c[0] for c in calls if c[2])
    print(json.dumps({"jump_total_s": total, "integrate_s": integ, "refine_s": refine,
                      "other_s": total - integ - refine}))


if __name__ == "__main__":
    main()
