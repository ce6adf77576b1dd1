"""Prototype: an x-only (and optionally partly cached) ``jac_ode_power`` behind CasADi's IDAS, measured.

CasADi builds IDAS's Newton matrix from ``jac:ode:x`` of the DAE; through an external call it uses the
library's ``jac_ode_power`` (full ``Function.jacobian()`` signature: blocks w.r.t. x, u and p) and passes
NULL for the outputs it does not need (measured on a toy library: only ``jac_xdot_x`` is ever requested by
IDAS).  A hand-written C wrapper with that signature that fills only the requested outputs therefore gives
CasADi an x-only Jacobian with no API change.  Variants written here:

* ``exact``  — ∂ẋ/∂x and ∂power/∂x from the x-only column blocks of ∂a/∂x (exact);
* ``cached`` — the ground-free part of ∂a/∂x (and ∂power/∂x) re-evaluated only every ``K``-th call, the
  ground part Π ∂f_ground/∂x every call (an approximate Newton matrix: IDAS's accuracy is unaffected,
  only its Newton convergence; NOT a valid Jacobian for sensitivities — measurement only).

The u/p outputs are not implemented in this prototype: the wrapper returns an error if CasADi asks for
them, so a run that completes proves they were never requested.

Run: ``python benchmarks/proto_xjac.py [--repeat 3]`` (JSON lines: variant, tolerances, steps, setups,
wall median, apex error against the rtol-1e-9 reference of diagnose_step.py).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import shutil
import subprocess
import sys
import time
import warnings
from pathlib import Path

import casadi as ca
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import _speedlab as L  # noqa: E402


def _csc(sp: ca.Sparsity):
    return list(sp.colind()), list(sp.row())


def _carr(name, vals, ctype="casadi_int"):
    return f"static const {ctype} {name}[{max(len(vals), 1)}] = {{{', '.join(map(str, vals)) or '0'}}};\n"


def wrapper_source(m, exact_specs, slow_specs=(), fresh_specs=(), every: int = 0) -> str:
    """C source of ``jac_ode_power`` filling jac_xdot_x (identity block + ∂a/∂x blocks) and jac_power_x
    (rows nx.. of the specs) from the named block functions; ``every`` > 0 caches the ``slow_specs``."""
    f = m.functions["ode_power"]
    J = f.jacobian()
    nx, nq = m.nx, m.nq
    sp_out = [J.sparsity_out(i) for i in range(J.n_out())]
    names_out = J.name_out()
    i_xx, i_px = names_out.index("jac_xdot_x"), names_out.index("jac_power_x")
    pos = {}
    for o in (i_xx, i_px):
        ci, ri = _csc(sp_out[o])
        for c in range(sp_out[o].size2()):
            for k in range(ci[c], ci[c + 1]):
                pos[(o, ri[k], c)] = k
    src = ["#include <string.h>\n#include <stdlib.h>\n#define casadi_int long long int\n",
           "typedef double casadi_real;\n"]
    # sparsities of the wrapper's inputs and outputs (compressed CasADi format)
    for i in range(J.n_in()):
        src.append(_carr(f"sp_in{i}", list(J.sparsity_in(i).compress())))
    for i in range(J.n_out()):
        src.append(_carr(f"sp_out{i}", list(sp_out[i].compress())))
    # identity entries of ∂q̇/∂v
    ident = [pos[(i_xx, r, nq + r)] for r in range(nq)]
    src.append(_carr("ident_pos", ident))
    blocks = []
    for kind, specs in (("exact", exact_specs), ("slow", slow_specs), ("fresh", fresh_specs)):
        for nm, rows, cols in specs:
            fb = m.functions[nm]
            sp = fb.sparsity_out(0)
            ci, ri = _csc(sp)
            tgt_out, tgt_pos = [], []
            for c in range(sp.size2()):
                for k in range(ci[c], ci[c + 1]):
                    gr, gc = rows[ri[k]], cols[c]
                    o, r = (i_xx, gr) if gr < nx else (i_px, gr - nx)
                    key = (o, r, gc)
                    if key not in pos:
                        raise RuntimeError(f"{nm}: entry ({gr}, {gc}) is outside the Jacobian's sparsity")
                    tgt_out.append(0 if o == i_xx else 1)
                    tgt_pos.append(pos[key])
            b = len(blocks)
            src.append(_carr(f"b{b}_out", tgt_out, "int"))
            src.append(_carr(f"b{b}_pos", tgt_pos, "int"))
            src.append(f"extern int {nm}(const casadi_real**, casadi_real**, casadi_int*, casadi_real*, int);\n")
            src.append(f"extern int {nm}_work(casadi_int*, casadi_int*, casadi_int*, casadi_int*);\n")
            blocks.append((nm, kind, sp.nnz()))
    nb = len(blocks)
    nnz_max = max(n for _, _, n in blocks)
    slow_total = sum(n for _, k, n in blocks if k == "slow")
    src.append(f"static casadi_real bval[{nnz_max}];\nstatic casadi_real slow_vals[{max(slow_total, 1)}];\n"
               f"static long n_calls = 0;\nlong jac_ode_power_n_calls = 0, jac_ode_power_n_slow = 0;\n")
    body = ["CASADI_EXPORT int jac_ode_power(const casadi_real** arg, casadi_real** res, casadi_int* iw, "
            "casadi_real* w, int mem) {\n"]
    for i in range(J.n_out()):
        if i not in (i_xx, i_px):
            body.append(f"  if (res[{i}]) return 1; /* u/p blocks: not implemented in the prototype */\n")
    body.append(f"  casadi_real* out[2] = {{res[{i_xx}], res[{i_px}]}};\n")
    body.append(f"  if (out[0]) memset(out[0], 0, {sp_out[i_xx].nnz()} * sizeof(casadi_real));\n")
    body.append(f"  if (out[1]) memset(out[1], 0, {sp_out[i_px].nnz()} * sizeof(casadi_real));\n")
    body.append(f"  if (out[0]) for (int k = 0; k < {nq}; k++) out[0][ident_pos[k]] = 1.0;\n")
    body.append(f"  int refresh = {every} <= 0 || (n_calls % {max(every, 1)}) == 0;\n"
                "  n_calls++; jac_ode_power_n_calls++; if (refresh) jac_ode_power_n_slow++;\n"
                "  const casadi_real* a3[3] = {arg[0], arg[1], arg[2]};\n  casadi_real* r1[1];\n"
                "  long soff = 0;\n")
    for b, (nm, kind, nnz) in enumerate(blocks):
        if kind == "slow":
            body.append(f"  if (refresh) {{ r1[0] = slow_vals + soff; if ({nm}(a3, r1, iw, w, 0)) return 1; }}\n"
                        f"  for (int k = 0; k < {nnz}; k++) if (out[b{b}_out[k]]) out[b{b}_out[k]][b{b}_pos[k]] += "
                        f"slow_vals[soff + k];\n  soff += {nnz};\n")
        else:
            body.append(f"  r1[0] = bval; if ({nm}(a3, r1, iw, w, 0)) return 1;\n"
                        f"  for (int k = 0; k < {nnz}; k++) if (out[b{b}_out[k]]) out[b{b}_out[k]][b{b}_pos[k]] += "
                        f"bval[k];\n")
    body.append("  return 0;\n}\n")
    src.append("#ifndef CASADI_EXPORT\n#define CASADI_EXPORT __attribute__((visibility(\"default\")))\n#endif\n")
    src.extend(body)
    # signature helpers
    src.append(f"CASADI_EXPORT casadi_int jac_ode_power_n_in(void) {{ return {J.n_in()}; }}\n")
    src.append(f"CASADI_EXPORT casadi_int jac_ode_power_n_out(void) {{ return {J.n_out()}; }}\n")
    src.append("CASADI_EXPORT const casadi_int* jac_ode_power_sparsity_in(casadi_int i) {\n  switch (i) {\n")
    for i in range(J.n_in()):
        src.append(f"    case {i}: return sp_in{i};\n")
    src.append("    default: return 0;\n  }\n}\n")
    src.append("CASADI_EXPORT const casadi_int* jac_ode_power_sparsity_out(casadi_int i) {\n  switch (i) {\n")
    for i in range(J.n_out()):
        src.append(f"    case {i}: return sp_out{i};\n")
    src.append("    default: return 0;\n  }\n}\n")
    src.append("CASADI_EXPORT const char* jac_ode_power_name_in(casadi_int i) {\n  switch (i) {\n")
    for i, n in enumerate(J.name_in()):
        src.append(f"    case {i}: return \"{n}\";\n")
    src.append("    default: return 0;\n  }\n}\n")
    src.append("CASADI_EXPORT const char* jac_ode_power_name_out(casadi_int i) {\n  switch (i) {\n")
    for i, n in enumerate(J.name_out()):
        src.append(f"    case {i}: return \"{n}\";\n")
    src.append("    default: return 0;\n  }\n}\n")
    src.append("CASADI_EXPORT int jac_ode_power_work(casadi_int *sz_arg, casadi_int* sz_res, casadi_int *sz_iw, "
               "casadi_int *sz_w) {\n  casadi_int a, r, i, ww;\n  *sz_arg = 5; *sz_res = 6; *sz_iw = 0; *sz_w = 0;\n")
    for nm, _, _ in blocks:
        src.append(f"  {nm}_work(&a, &r, &i, &ww); if (a > *sz_arg) *sz_arg = a; if (r > *sz_res) *sz_res = r; "
                   f"if (i > *sz_iw) *sz_iw = i; if (ww > *sz_w) *sz_w = ww;\n")
    src.append("  return 0;\n}\n")
    return "".join(src)


def build_wrapper(m, lib: str, source: str) -> str:
    """Compile the wrapper into a small .so that links against ``lib`` (the model's cached library, which
    holds ``ode_power`` and the block functions)."""
    L.DATA.mkdir(parents=True, exist_ok=True)
    h = hashlib.sha1((source + lib).encode()).hexdigest()[:12]
    out = L.DATA / f"xjac_{h}.so"
    if not out.is_file():
        c = L.DATA / f"xjac_{h}.c"
        c.write_text(source)
        d = str(Path(lib).parent)
        link = L.DATA / f"libdep_{h}.so"
        if not link.exists():
            os.symlink(lib, link)
        subprocess.run([shutil.which("gcc"), "-O2", "-fPIC", "-shared", str(c), "-o", str(out), str(link),
                        f"-Wl,-rpath,{d}", f"-Wl,-rpath,{L.DATA}"], check=True)
    return str(out)


def casadi_integrator(m, fn, n_out, rtol, atol, opts=None):
    """The IDAS integrator of :func:`el_tensegrity.sim.simulate` (chunk time τ ∈ [0, 1], torque linear in
    the chunk, power integrals as extra states), with a vector ``atol`` allowed (``abstolv``)."""
    nx, nu, npar = m.nx, m.nu, m.layout.size
    xa = ca.MX.sym("x", nx + 12)
    P = ca.MX.sym("P", npar + 2 * nu + 1)
    tau = ca.MX.sym("tau")
    pv, ua, ub, T = P[:npar], P[npar:npar + nu], P[npar + nu:npar + 2 * nu], P[-1]
    xdot, pw = fn(xa[:nx], ua + (ub - ua) * tau, pv)
    o = {"reltol": rtol, "max_num_steps": 400000, "linear_solver": "csparse", "show_eval_warnings": False}
    if np.ndim(atol):
        o["abstolv"] = list(map(float, atol))
        o["abstol"] = float(np.min(atol))
    else:
        o["abstol"] = float(atol)
    o.update(opts or {})
    return ca.integrator("F", "idas", {"x": xa, "p": P, "t": tau, "ode": T * ca.vertcat(xdot, pw)}, 0.0,
                         np.linspace(0, 1, n_out + 1)[1:], o)


_INTEGRATORS: dict = {}


def run_jump(m, pv, x0, fn, rtol, atol, dt_out=1e-3, opts=None):
    """The standard jump through CasADi IDAS chunk by chunk (integrators built once, outside the timing);
    returns (t, X, steps, setups, wall of the integrator calls)."""
    ch = L.standard_chunks(m)
    Fs = []
    for a, b, _, _ in ch:
        n = int(round((b - a) / dt_out))
        key = (id(fn), n, rtol, np.asarray(atol).tobytes(), json.dumps(opts or {}, sort_keys=True))
        if key not in _INTEGRATORS:
            _INTEGRATORS[key] = casadi_integrator(m, fn, n, rtol, atol, opts)
        Fs.append((_INTEGRATORS[key], n))
    t0 = time.perf_counter()
    xs, ts, steps, setups = [np.r_[x0, np.zeros(12)]], [0.0], 0, 0
    for (a, b, ua, ub), (F, n) in zip(ch, Fs):
        X = F(x0=xs[-1], p=np.r_[pv, ua, ub, b - a])["xf"].full().T
        st = F.stats()
        steps += st["nsteps"]
        setups += st["nlinsetups"]
        xs.extend(X)
        ts.extend(a + (b - a) * np.linspace(0, 1, n + 1)[1:])
    return np.array(ts), np.array(xs), steps, setups, time.perf_counter() - t0


def apex_of(m, pv, t, X):
    """Ballistic apex of the first flight from the dense output (exact in flight)."""
    g = float(m.layout.unpack(pv)["gravity"][0])
    mw = m.functions["mass_matrix"](pv).full()[::3, ::3].sum(axis=1)
    z = X[:, 2:m.nq:3]
    zmin = z.min(axis=1)
    k = int(np.argmax(zmin > 0))
    if zmin[k] <= 0:
        return float("nan")
    zc = z[k] @ mw / mw.sum()
    vz = X[k, m.nq + 2:2 * m.nq:3] @ mw / mw.sum()
    return float(zc + max(vz, 0) ** 2 / (2 * g))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args(argv)
    warnings.simplefilter("ignore")
    import el_tensegrity as et
    from el_tensegrity.model import build_model
    from el_tensegrity.sim.simulate import model_functions_for

    m, par, pv, x0, libe, se = L.standard_setup()
    m2 = build_model(et.icosahedron(), "jointed", ground=False, member_contact=True)
    f2, s2 = L.jacobian_functions(m, 4, power=True, prefix="ng", source=m2)
    fg, sg = L.ground_jacobian_function(m)
    libs, _ = L.library(m, {**f2, **fg}, progress=False)
    variants = {
        "full jac (today)": model_functions_for(m, "compiled")["ode_power"],
        "x-only exact": ca.external("ode_power", ca.Importer(build_wrapper(m, libe, wrapper_source(m, se)), "dll")),
        "x-only cached K=10": ca.external("ode_power", ca.Importer(build_wrapper(
            m, libs, wrapper_source(m, (), s2, sg, every=10)), "dll")),
    }
    nq = m.nq
    av = lambda p_, v_, q_: np.r_[np.full(nq, p_), np.full(nq, v_), np.full(12, q_)]  # noqa: E731
    tols = [("rtol 1e-6 atol 1e-9", 1e-6, 1e-9), ("rtol 1e-5 pos 1e-7 vel 1e-5 pow 1e-5", 1e-5, av(1e-7, 1e-5, 1e-5))]
    ref = float(os.environ.get("EL_APEX_REF", "0.3536612925080787"))
    for tname, rt, at in tols:
        for vname, fn in variants.items():
            walls, res = [], None
            for _ in range(args.repeat):
                res = run_jump(m, pv, x0, fn, rt, at)
                walls.append(res[4])
            t, X, steps, setups, _ = res
            apex = apex_of(m, pv, t, X)
            print(json.dumps({"variant": vname, "tol": tname, "steps": steps, "setups": setups,
                              "wall_s_median": float(np.median(walls)), "walls": [round(w, 3) for w in walls],
                              "apex_com_z": apex, "apex_err_rel": apex / ref - 1}), flush=True)


if __name__ == "__main__":
    main()
