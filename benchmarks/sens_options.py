"""Forward / adjoint sensitivities of the push-off (issue 8, ``push_off_sens_s``) under IDAS options: wall
times (median of ``--repeat``), IDAS step counts, and the gradient's accuracy against central differences
of the objective at the reference accuracy (rtol 1e-9; docs/performance.md section 6).

``python benchmarks/sens_options.py [--repeat 3] [--variants NAME,...]``: one JSON line per variant.  The
options are passed to CasADi's ``idas`` plugin on top of :meth:`IntegratorOptions.casadi_options` (the
experiment patches that method; the library is unchanged).
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from pathlib import Path

import numpy as np

VARIANTS = {
    "defaults": {},
    "fsens_err_con_off": {"fsens_err_con": False},
    "staggered": {"sensitivity_method": "staggered"},
    "staggered_fsens_off": {"sensitivity_method": "staggered", "fsens_err_con": False},
}
K = 10
CD_FILE = Path("/tmp/speed_sens_cd.json")


def setup():
    import el_tensegrity as et
    from el_tensegrity.statics import formfind

    par = et.preset("optimal")
    m = et.build_model(et.icosahedron(), "jointed", ground=True)
    pv = m.parameters(par)
    x0 = np.r_[formfind(par, bc="contact").compressed.q, np.zeros(m.nq)]
    B = np.zeros((m.nu, 1))
    B[list(m.topology.jumping_pair((0, 2, 5)))] = 1.0
    return par, m, pv, x0, B


def objective(m, pv, x0, B, accuracy="default"):
    import casadi as ca

    from el_tensegrity.sim import TorqueParameterisation, guard, integrator

    F = integrator(m, TorqueParameterisation.uniform("linear", K), accuracy=accuracy)
    w = ca.MX.sym("w", K)
    apex = guard(m, "ballistic_apex")(F(x0=x0, u=ca.DM(B) @ w.T, p=pv, T=0.045)["xf"], pv)
    return ca.Function("apex", [w], [apex]), ca.Function("apex_grad", [w], [apex, ca.gradient(apex, w)]), w, apex


def central_differences(m, pv, x0, B, w0, h=1e-2):
    import hashlib

    ph = hashlib.sha256(np.asarray(pv, float).tobytes()).hexdigest()
    if CD_FILE.is_file():
        d = json.loads(CD_FILE.read_text())
        if d["w0"] == list(w0) and d["h"] == h and d.get("p") == ph:
            return np.array(d["grad"])
    J, *_ = objective(m, pv, x0, B, "reference")
    g = np.zeros(K)
    for k in range(K):
        e = np.zeros(K)
        e[k] = h
        g[k] = (float(J(w0 + e)) - float(J(w0 - e))) / (2 * h)
    CD_FILE.write_text(json.dumps({"w0": list(w0), "h": h, "p": ph, "grad": list(g)}))
    return g


def main(argv=None):
    import casadi as ca

    from el_tensegrity.sim import clear_cache
    from el_tensegrity.sim import integrators as I

    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--variants", default=",".join(VARIANTS))
    args = ap.parse_args(argv)
    par, m, pv, x0, B = setup()
    w0 = np.linspace(par.motor_torque_Nm, 0.0, K)
    g_cd = central_differences(m, pv, x0, B, w0)
    orig = I.IntegratorOptions.casadi_options
    for name in args.variants.split(","):
        extra = VARIANTS[name]

        def patched(self, _extra=extra):
            plugin, opts = orig(self)
            return plugin, {**opts, **_extra}

        I.IntegratorOptions.casadi_options = patched
        clear_cache(m)
        J, G, w, apex = objective(m, pv, x0, B)
        Jf = J.forward(K)
        a0 = J(w0)
        Jf(w0, a0, np.eye(K))
        G(w0)

        def med(fn):
            ts = []
            for _ in range(args.repeat):
                t0 = time.process_time()  # CPU time of this process: far less sensitive to the machine's load
                fn()
                ts.append(time.process_time() - t0)
            return statistics.median(ts)

        t_plain = med(lambda: J(w0))
        t_fwd = med(lambda: Jf(w0, a0, np.eye(K)))
        t_adj = med(lambda: G(w0))
        g_fwd = np.array(Jf(w0, a0, np.eye(K))).ravel()
        g_adj = np.array(G(w0)[1]).ravel()
        scale = np.max(np.abs(g_cd))
        print(json.dumps({"variant": name, "options": extra, "plain_s": t_plain, "forward_s": t_fwd,
                          "adjoint_s": t_adj, "forward_multiple": t_fwd / t_plain, "adjoint_multiple": t_adj / t_plain,
                          "forward_err_rel": float(np.max(np.abs(g_fwd - g_cd)) / scale),
                          "adjoint_err_rel": float(np.max(np.abs(g_adj - g_cd)) / scale),
                          "apex_m": float(a0), "grad_cd_max": float(scale)}), flush=True)
    I.IntegratorOptions.casadi_options = orig


if __name__ == "__main__":
    sys.exit(main())
