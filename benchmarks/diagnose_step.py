"""What limits the IDAS step on the standard jump, and what each numerical lever changes (docs/performance.md).

Uses the C/SUNDIALS driver ``benchmarks/c/idas_diag.c`` (the same BDF/IDAS algorithm as CasADi's
``idas`` plugin, the same compiled ``ode_power``; needs Debian's ``libsundials-dev`` and
``libsuitesparse-dev``) so that per-step quantities CasADi does not expose are reachable: the weighted
local-error components ``ele_i·ewt_i`` (IDAGetEstLocalErrors × IDAGetErrWeights; the step passes the error
test when their RMS is ≤ 1), the counters and a wall-time split (residual, Jacobian, linear-solver setup
and solve, IDAS itself).

Subcommands (each prints JSON lines):

* ``phases [--rtol R --atol-pos A --atol-vel V]`` — per phase (ramp, hold, push-off, flight, landing):
  steps, median step, BDF orders, setups, error-test and Newton failures, and which state groups carry
  the weighted local error (share of Σ (ele·ewt)²) and which components are most often the largest;
* ``tolerances`` — scalar and per-component (positions / velocities / power integrals) tolerances:
  steps, setups, wall, apex / clearance / flight-time error against the rtol-1e-9 reference, power balance;
* ``jacobians`` — Newton-matrix variants: exact, without member contact, ground-free part frozen for K
  setups with the ground part fresh; KLU vs dense vs Schur-complement LU;
* ``newton`` — IDAS options: maximum order, Newton iterations, convergence coefficient, ΔCj for setups.

The reference is the same driver at rtol 1e-9, atol 1e-12 (its apex agrees with CasADi's rtol-1e-6 run to
2e-7); every figure states its tolerances.
"""

from __future__ import annotations

import argparse
import json
import sys
import warnings
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import _speedlab as L  # noqa: E402

PHASES = ("ramp", "hold", "push-off", "flight", "landing")


def _setup():
    warnings.simplefilter("ignore")
    m, _, pv, x0, lib, se = L.standard_setup(progress=True)
    return m, pv, x0, lib, se


def atol_vector(m, pos, vel, power):
    return np.r_[np.full(m.nq, pos), np.full(m.nq, vel), np.full(12, power)]


def _group(m, i):
    if i >= m.nx:
        return "power integrals"
    kind = "pos" if i < m.nq else "vel"
    j = i % m.nq
    node, c = j // 3, j % 3
    return f"{'end' if node < m.n_end else 'joint'}-node {kind} {'z' if c == 2 else 'xy'}"


def phases(m, pv, x0, lib, specs, rtol, atol, label, ls="klu"):
    rec = str(L.DATA / f"rec_{label}.bin")
    r = L.run_driver(m, pv, x0, L.standard_chunks(m), lib, specs, rtol=rtol, atol=atol, ls=ls, record=rec)
    R = L.read_record(rec, m)
    t = R["t"]
    w2 = R["werr"] ** 2
    share = w2 / np.maximum(w2.sum(axis=1, keepdims=True), 1e-300)
    groups = sorted({_group(m, i) for i in range(w2.shape[1])})
    G = np.array([[_group(m, i) == g for g in groups] for i in range(w2.shape[1])], float)
    z = R["x"][:, 2:m.nq:3]
    to, td = r["t_takeoff"], r["t_touchdown"]
    bounds = {"ramp": (0, 0.5), "hold": (0.5, 1.5), "push-off": (1.5, to), "flight": (to, td), "landing": (td, 2.5)}
    total_wall = r["wall_s"]
    for ph in PHASES:
        a, b = bounds[ph]
        s = (t > a) & (t <= b)
        n = int(s.sum())
        if n == 0:
            continue
        first, last = np.argmax(s), len(s) - 1 - np.argmax(s[::-1])
        prev = first - 1
        d = {k: float(R[k][last] - (R[k][prev] if prev >= 0 else 0)) for k in ("nsetups", "netf", "nncf", "nre")}
        gs = share[s] @ G
        top = np.bincount(np.argmax(share[s], axis=1), minlength=w2.shape[1])
        topi = np.argsort(top)[::-1][:4]
        print(json.dumps({
            "tolerances": label, "phase": ph, "t0_s": a, "t1_s": b, "steps": n, "h_median_s": float(np.median(R["h"][s])),
            "order_hist_1to5": np.bincount(R["order"][s].astype(int), minlength=6)[1:].tolist(),
            "setups": d["nsetups"], "err_test_fails": d["netf"], "newton_fails": d["nncf"],
            "res_evals_per_step": d["nre"] / n,
            "error_share": {g: round(float(v), 3) for g, v in zip(groups, gs.mean(axis=0)) if v.mean() > 0.01},
            "most_often_largest": [{"component": _group(m, int(i)),
                                    "node": int(i % m.nq // 3) if i < m.nx else int(i - m.nx),
                                    "fraction_of_steps": round(float(top[i]) / n, 3)} for i in topi],
            "median_nodes_in_contact": float(np.median((z[s] <= 0).sum(axis=1))),
        }), flush=True)
    cost = {k: r[k] for k in ("t_rhs_s", "t_jac_s", "t_lsetup_s", "t_lsolve_s")}
    cost["idas_rest_s"] = total_wall - sum(cost.values())
    print(json.dumps({"tolerances": label, "phase": "total", "steps": r["nsteps"], "setups": r["nsetups"],
                      "res_evals": r["nre"], "wall_s": total_wall, "cost_split_s": cost,
                      "us_per_step": 1e6 * total_wall / r["nsteps"],
                      "us_per_call": {"rhs": 1e6 * r["t_rhs_s"] / max(r["n_rhs"], 1),
                                      "jacobian": 1e6 * r["t_jac_s"] / max(r["n_jac"], 1),
                                      "lu_setup": 1e6 * r["t_lsetup_s"] / max(r["n_lsetup"], 1),
                                      "lu_solve": 1e6 * r["t_lsolve_s"] / max(r["n_lsolve"], 1)},
                      "apex_com_z_m": r["apex_com_z"], "t_takeoff_s": to, "t_touchdown_s": td}), flush=True)


def _row(name, r, ref, m=None, pv=None, x0=None):
    row = {"run": name, "ok": r["ok"], "steps": r["nsteps"], "setups": r["nsetups"], "res_evals": r["nre"] + r["nreQ"],
           "err_test_fails": r["netf"], "newton_fails": r["nncf"], "wall_s": r["wall_s"],
           "apex_com_z_m": r["apex_com_z"]}
    if r.get("n_slow_evals"):
        row["slow_block_evals"] = r["n_slow_evals"]
    if ref is not None:
        row["apex_err_rel"] = r["apex_com_z"] / ref["apex_com_z"] - 1
        row["clearance_err_rel"] = r["clearance"] / ref["clearance"] - 1
        row["flight_time_err_rel"] = (r["t_touchdown"] - r["t_takeoff"]) / (ref["t_touchdown"] - ref["t_takeoff"]) - 1
    if m is not None:
        row["power_residual_final_J"] = L.power_residual(m, pv, x0, r["x_final"], r["e_final"])
    return row


def reference(m, pv, x0, lib, specs):
    return L.run_driver(m, pv, x0, L.standard_chunks(m), lib, specs, rtol=1e-9, atol=1e-12, ls="klu")


def tolerances(m, pv, x0, lib, specs):
    ch = L.standard_chunks(m)
    ref = reference(m, pv, x0, lib, specs)
    print(json.dumps(_row("reference rtol 1e-9 atol 1e-12", ref, ref, m, pv, x0)), flush=True)
    av = lambda p_, v_, q_: atol_vector(m, p_, v_, q_)  # noqa: E731
    runs = [("rtol 1e-6 atol 1e-9 (today)", 1e-6, av(1e-9, 1e-9, 1e-9), 0),
            ("  power integrals outside the error test", 1e-6, av(1e-9, 1e-9, 1e-9), 1),
            ("rtol 1e-6 pos 1e-9 vel 1e-6", 1e-6, av(1e-9, 1e-6, 1e-9), 0),
            ("rtol 1e-6 pos 1e-7 vel 1e-5 pow 1e-6", 1e-6, av(1e-7, 1e-5, 1e-6), 0),
            ("rtol 1e-5 pos 1e-7 vel 1e-5 pow 1e-5", 1e-5, av(1e-7, 1e-5, 1e-5), 0),
            ("rtol 3e-5 pos 3e-7 vel 3e-5 pow 3e-5", 3e-5, av(3e-7, 3e-5, 3e-5), 0),
            ("rtol 1e-4 pos 1e-6 vel 1e-4 pow 1e-4", 1e-4, av(1e-6, 1e-4, 1e-4), 0),
            ("rtol 1e-3 pos 1e-5 vel 1e-3 pow 1e-3", 1e-3, av(1e-5, 1e-3, 1e-3), 0)]
    for nm, rt, a, qm in runs:
        r = L.run_driver(m, pv, x0, ch, lib, specs, rtol=rt, atol=a, quad_mode=qm)
        print(json.dumps(_row(nm, r, ref, m, pv, x0)), flush=True)


def jacobians(m, pv, x0, lib, specs):
    import el_tensegrity as et
    from el_tensegrity.model import build_model

    ch = L.standard_chunks(m)
    ref = reference(m, pv, x0, lib, specs)
    m2 = build_model(et.icosahedron(), "jointed", ground=False, member_contact=True)
    m3 = build_model(et.icosahedron(), "jointed", ground=True, member_contact=False)
    fg, sg = L.ground_jacobian_function(m)
    f2, s2 = L.jacobian_functions(m, 4, power=True, prefix="ng", source=m2)
    libs, _ = L.library(m, {**f2, **fg})
    f3, s3 = L.jacobian_functions(m, 3, power=False, prefix="nm", source=m3)
    libn, _ = L.library(m, {**f3})
    slow = [b + (True,) for b in s2]
    for tname, rt, a in (("rtol 1e-6 atol 1e-9", 1e-6, 1e-9),
                         ("rtol 1e-5 pos 1e-7 vel 1e-5 pow 1e-5", 1e-5, atol_vector(m, 1e-7, 1e-5, 1e-5))):
        for nm, lb, sp, kw in [("exact, KLU", lib, specs, {"ls": "klu"}), ("exact, dense LU 120", lib, specs, {"ls": "dense"}),
                               ("exact, Schur LU 54", lib, specs, {"ls": "schur"}),
                               ("exact without the power rows, Schur", lib, specs[:4], {"ls": "schur"}),
                               ("without member contact, Schur", libn, s3, {"ls": "schur"}),
                               ("ground-free part + ground part, both fresh, Schur", libs, s2 + sg, {"ls": "schur"}),
                               ("ground-free part frozen K=5, ground fresh, Schur", libs, slow + sg, {"ls": "schur", "slow_every": 5}),
                               ("ground-free part frozen K=20, ground fresh, Schur", libs, slow + sg, {"ls": "schur", "slow_every": 20}),
                               ("ground-free part frozen per chunk, ground fresh, Schur", libs, slow + sg,
                                {"ls": "schur", "slow_every": 10 ** 6})]:
            r = L.run_driver(m, pv, x0, ch, lb, sp, rtol=rt, atol=a, **kw)
            row = _row(f"{tname}: {nm}", r, ref)
            row["us_per_call"] = {"jacobian": 1e6 * r["t_jac_s"] / max(r["n_jac"], 1),
                                  "lu_setup": 1e6 * r["t_lsetup_s"] / max(r["n_lsetup"], 1),
                                  "lu_solve": 1e6 * r["t_lsolve_s"] / max(r["n_lsolve"], 1)}
            print(json.dumps(row), flush=True)


def newton(m, pv, x0, lib, specs):
    ch = L.standard_chunks(m)
    ref = reference(m, pv, x0, lib, specs)
    for tname, rt, a in (("rtol 1e-5 pos 1e-7 vel 1e-5 pow 1e-5", 1e-5, atol_vector(m, 1e-7, 1e-5, 1e-5)),
                         ("rtol 1e-4 pos 1e-6 vel 1e-4 pow 1e-4", 1e-4, atol_vector(m, 1e-6, 1e-4, 1e-4))):
        for nm, kw in [("defaults", {}), ("max order 4", {"maxord": 4}), ("max order 3", {"maxord": 3}),
                       ("max order 2", {"maxord": 2}), ("Newton iterations 10", {"maxcor": 10}),
                       ("convergence coefficient 0.1", {"nlconv": 0.1}), ("convergence coefficient 1.0", {"nlconv": 1.0}),
                       ("dcj 0.5", {"dcj": 0.5}), ("dcj 0.9", {"dcj": 0.9})]:
            r = L.run_driver(m, pv, x0, ch, lib, specs[:4], rtol=rt, atol=a, ls="schur", **kw)
            print(json.dumps(_row(f"{tname}: {nm}", r, ref)), flush=True)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("what", choices=("phases", "tolerances", "jacobians", "newton"))
    ap.add_argument("--rtol", type=float, default=1e-6)
    ap.add_argument("--atol-pos", type=float, default=1e-9)
    ap.add_argument("--atol-vel", type=float, default=1e-9)
    ap.add_argument("--atol-pow", type=float, default=1e-9)
    args = ap.parse_args(argv)
    m, pv, x0, lib, specs = _setup()
    if args.what == "phases":
        label = f"rtol {args.rtol:g} pos {args.atol_pos:g} vel {args.atol_vel:g} pow {args.atol_pow:g}"
        phases(m, pv, x0, lib, specs, args.rtol, atol_vector(m, args.atol_pos, args.atol_vel, args.atol_pow),
               label.replace(" ", "_"))
    else:
        globals()[args.what](m, pv, x0, lib, specs)


if __name__ == "__main__":
    main()
