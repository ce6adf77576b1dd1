"""What the standard jump's power-balance residual is made of (docs/performance.md section 6): at a few
output times, the residual r, the linearised split ∇E·δx per state group and the errors of the power
integrals against an rtol-1e-9 run on the same grid, and the constraint-drift energy λᵀg of the run.

``python benchmarks/power_residual_split.py [--beta 20]``: one JSON line per time (≈ 1 min: the reference).
"""

from __future__ import annotations

import argparse
import json
import warnings

import casadi as ca
import numpy as np


def main(argv=None):
    import el_tensegrity as et
    from el_tensegrity.scenarios import rest_state, standard_jump

    ap = argparse.ArgumentParser()
    ap.add_argument("--beta", type=float, default=None, help="Baumgarte rate (1/s; default: the preset's)")
    args = ap.parse_args(argv)
    warnings.simplefilter("ignore")
    m = et.build_model(et.icosahedron(), "jointed", ground=True)
    par = et.preset("optimal")
    p = m.parameters(par if args.beta is None else par.replace(stabilisation_rate_per_s=args.beta))
    x0 = rest_state(m, p)
    ref, res = (standard_jump(m, p, x0=x0, accuracy=a)[0] for a in ("reference", "default"))
    x = ca.SX.sym("x", m.nx)
    pp = ca.SX.sym("p", m.layout.size)
    gE = ca.Function("gE", [x, pp], [ca.gradient(m.functions["energy"](x[:m.nq], x[m.nq:], pp)[-1], x)])
    ne3, nq = 3 * m.n_end, m.nq
    groups = {"end pos": slice(0, ne3), "joint pos": slice(ne3, nq), "end vel": slice(nq, nq + ne3),
              "joint vel": slice(nq + ne3, 2 * nq)}
    for t in (0.05, 0.1, 0.13, 0.15, 0.177, 0.3, 0.5, 1.5, 1.53, 2.1):
        k = int(np.searchsorted(res.t, t))
        dx = res.x[k] - ref.x[k]
        g = gE(res.x[k], p).full().ravel()
        q, v = res.x[k, :nq], res.x[k, nq:]
        gc = m.functions["constraints"](q, v, p)[0].full().ravel()
        lam = m.functions["dynamics"](q, v, res.u[k], p)[1].full().ravel()
        print(json.dumps({
            "t": round(float(res.t[k]), 4), "r_J": float(res.power_residual[k]),
            "grad_dx_J": {nm: float(g[sl] @ dx[sl]) for nm, sl in groups.items()},
            "d_dissipated_J": float(sum(res.dissipated[n][k] - ref.dissipated[n][k] for n in res.dissipated)),
            "d_motor_work_J": float(res.motor_work[k].sum() - ref.motor_work[k].sum()),
            "max_abs_g_m": float(np.abs(gc).max()), "max_abs_lambda_N": float(np.abs(lam).max()),
            "lambda_dot_g_J": float(lam @ gc)}), flush=True)


if __name__ == "__main__":
    main()
