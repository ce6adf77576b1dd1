"""Prototype: CVODES (BDF, and Adams in flight) vs IDAS on the same compiled model inside CasADi.

Uses the x-only ``jac_ode_power`` of ``proto_xjac.py`` (identical trajectories to the full Jacobian, cheaper
setups) so that the integrators, not the Jacobian, are compared.  Standard jump, chunked as in
``simulate``; rtol 1e-5, atol positions 1e-7 m, velocities 1e-5 m/s, power integrals 1e-5 J.
Prints JSON lines (steps, setups, wall median of 3, apex error against the rtol-1e-9 reference).
"""

from __future__ import annotations

import json
import sys
import time
import warnings
from pathlib import Path

import casadi as ca
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import _speedlab as L  # noqa: E402
import proto_xjac as X  # noqa: E402

REF_APEX = 0.3536612925080787  # diagnose_step.py reference (rtol 1e-9, atol 1e-12)


def integrator(m, fn, plugin, n_out, rtol, atol, extra=None):
    nx, nu, npar = m.nx, m.nu, m.layout.size
    # CasADi's cvodes has no per-component atol (abstolv is IDAS only): scale the states instead, so that
    # one scalar atol on the scaled state is the per-component atol on the physical one
    s = np.asarray(atol, float) / float(np.min(atol)) if plugin == "cvodes" else np.ones(nx + 12)
    xs = ca.MX.sym("x", nx + 12)
    xa = xs * s
    P = ca.MX.sym("P", npar + 2 * nu + 1)
    tau = ca.MX.sym("tau")
    pv, ua, ub, T = P[:npar], P[npar:npar + nu], P[npar + nu:npar + 2 * nu], P[-1]
    xdot, pw = fn(xa[:nx], ua + (ub - ua) * tau, pv)
    o = {"reltol": rtol, "abstol": float(np.min(atol)), "max_num_steps": 400000,
         "linear_solver": "csparse", "show_eval_warnings": False, **(extra or {})}
    if plugin == "idas":
        o["abstolv"] = list(map(float, atol))
    F = ca.integrator("F", plugin, {"x": xs, "p": P, "t": tau, "ode": T * ca.vertcat(xdot, pw) / s}, 0.0,
                      np.linspace(0, 1, n_out + 1)[1:], o)
    return F, s


def main():
    warnings.simplefilter("ignore")
    m, par, pv, x0, libe, se = L.standard_setup()
    fn = ca.external("ode_power", ca.Importer(X.build_wrapper(m, libe, X.wrapper_source(m, se)), "dll"))
    at = np.r_[np.full(m.nq, 1e-7), np.full(m.nq, 1e-5), np.full(12, 1e-5)]
    ch = L.standard_chunks(m)
    for name, plugins in (("idas", ["idas"] * 3), ("cvodes bdf", ["cvodes"] * 3)):
        Fs = [integrator(m, fn, pl, int(round((b - a) / 1e-3)), 1e-5, at) for pl, (a, b, _, _) in zip(plugins, ch)]
        S = Fs[0][1]
        walls = []
        for _ in range(3):
            t0 = time.perf_counter()
            xs, ts, steps, setups = [np.r_[x0, np.zeros(12)]], [0.0], 0, 0
            for (F, _), (a, b, ua, ub) in zip(Fs, ch):
                Xc = F(x0=xs[-1] / S, p=np.r_[pv, ua, ub, b - a])["xf"].full().T * S
                st = F.stats()
                steps += st["nsteps"]
                setups += st["nlinsetups"]
                xs.extend(Xc)
                ts.extend(a + (b - a) * np.linspace(0, 1, Xc.shape[0] + 1)[1:])
            walls.append(time.perf_counter() - t0)
        apex = X.apex_of(m, pv, np.array(ts), np.array(xs))
        print(json.dumps({"integrator": name, "steps": steps, "setups": setups, "wall_s_median": float(np.median(walls)),
                          "apex_err_rel": apex / REF_APEX - 1}), flush=True)


if __name__ == "__main__":
    main()
