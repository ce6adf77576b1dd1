"""Simulation benchmarks: RHS cost (compiled / interpreted / NumPy), standard jump vs solve_ivp, settling.

Figures (JSON lines via ``benchmarks/run.py``):

* ``rhs_eval_us`` — µs per dynamics evaluation of the jointed robot with ground and member contact:
  compiled (baseline = the NumPy reference, ratio = NumPy / compiled), interpreted (ratio likewise), NumPy.
  Measured as one batched call over 200 states (``Function.map``) so the Python call overhead (~30 µs) is
  not what is timed; the NumPy figure is one call per state, as a researcher would write it.
* ``jump_wall_s`` — wall seconds of the standard jump (2.5 s of motion, rtol 1e-6) through compiled IDAS;
  and the push-off (release → take-off) through compiled IDAS vs ``scipy.integrate.solve_ivp`` (LSODA) on
  the NumPy model at the same tolerances from the same release state to just after take-off, with both
  apex heights (ballistic from the take-off state: exact once no node touches the ground).
* ``settle_wall_s`` — wall seconds of the rest-state settling (2 s of boosted-damping motion).
* ``push_off_sens_s`` — the OCP building block (:func:`el_tensegrity.sim.integrator`, compiled, rtol 1e-6):
  the ballistic apex after a 45 ms push-off from the static compressed state as a function of 10
  piecewise-linear torque knots on the jumping pair — the plain objective, its 10 forward sensitivities
  and its adjoint gradient (IDAS), each as a multiple of the plain objective (``baseline``; ``ratio`` =
  baseline ÷ value).  Gradient accuracy vs tolerance: docs/simulation.md, "Sensitivities".
"""

from __future__ import annotations

import time
import warnings

import numpy as np


def _median(fn, repeat):
    from run import median_time

    return median_time(fn, repeat=repeat)


def run(quick: bool) -> list[dict]:
    import el_tensegrity as et
    from el_tensegrity.model import build_model
    from el_tensegrity.numpy_reference import NumpyRobot
    from el_tensegrity.scenarios import jump_actuation, rest_state, standard_jump
    from el_tensegrity.scenarios.jumps import _REST_CACHE
    from el_tensegrity.sim import guard, model_functions_for, simulate

    warnings.simplefilter("ignore")
    rep = 3 if quick else 7
    par = et.preset("optimal")
    m = build_model(et.icosahedron(), "jointed", ground=True)
    pv = m.parameters(par)
    out = []

    # ------------------------------------------------------------------ rhs_eval_us
    x_rest = rest_state(m, pv)
    rng = np.random.default_rng(0)
    N = 200
    X = x_rest[:, None] + np.r_[rng.normal(scale=1e-3, size=(m.nq, N)), rng.normal(scale=0.2, size=(m.nq, N))]
    U = np.zeros((m.nu, N))
    P = np.repeat(pv[:, None], N, axis=1)
    f_c = model_functions_for(m, "compiled")["ode_power"].map(N)
    f_i = m["ode_power"].map(N)
    t_c = _median(lambda: f_c(X, U, P), rep) / N * 1e6
    t_i = _median(lambda: f_i(X, U, P), rep) / N * 1e6
    nr = NumpyRobot(m, pv)
    n_np = 10 if quick else 40
    t_np = _median(lambda: [nr.rhs(0.0, X[:, k], U[:, k]) for k in range(n_np)], max(2, rep // 2)) / n_np * 1e6
    out.append({"name": "rhs_eval_us[compiled]", "value": t_c, "unit": "us", "baseline": t_np, "ratio": t_np / t_c})
    out.append({"name": "rhs_eval_us[interpreted]", "value": t_i, "unit": "us", "baseline": t_np,
                "ratio": t_np / t_i})
    out.append({"name": "rhs_eval_us[numpy]", "value": t_np, "unit": "us"})

    # ------------------------------------------------------------------ settle_wall_s
    def settle_once():
        _REST_CACHE.clear()
        rest_state(m, pv)

    out.append({"name": "settle_wall_s", "value": _median(settle_once, 1 if quick else 3), "unit": "s"})

    # ------------------------------------------------------------------ jump_wall_s (full standard jump)
    res = {}

    def jump():
        res["r"], res["m"] = standard_jump(m, pv, x0=x_rest)

    t_jump = _median(jump, 1 if quick else 3)
    out.append({"name": "jump_wall_s[compiled idas, 2.5 s standard jump]", "value": t_jump, "unit": "s",
                "n_steps": res["m"]["n_steps"], "apex_com_height_m": res["m"]["apex_com_height_m"]})

    # ------------------------------------------------------------------ release -> take-off: ours vs solve_ivp
    # After take-off only gravity acts on the COM, so the apex is exactly z + vz²/(2g) of the take-off state:
    # both integrators run release → take-off + 5 ms from the same state and their apexes are compared.
    from scipy.integrate import solve_ivp

    r = res["r"]
    k_rel = int(np.searchsorted(r.t, 1.5))
    x_rel = r.x[k_rel]
    t_to = r.event("take-off")["t"]
    span = (float(r.t[k_rel]), float(t_to) + 0.005)
    rtol, atol = 1e-6, 1e-9
    ballistic = guard(m, "ballistic_apex")

    def apex_of(x):
        return float(ballistic(x[:m.nx], pv))

    def ours():
        res["ours"] = simulate(m, pv, x_rel, None, span, rtol=rtol, atol=atol, project=False, detect_events=False)

    t_ours = _median(ours, 1 if quick else 3)
    apex_ours = apex_of(res["ours"].x[-1])
    u0 = np.zeros(m.nu)
    span_np = (span[0], span[0] + 0.01) if quick else span
    t0 = time.perf_counter()
    sol = solve_ivp(nr.rhs, span_np, x_rel, method="LSODA", rtol=rtol, atol=atol, args=(u0,))
    t_np_ivp = time.perf_counter() - t0
    if not sol.success:
        raise RuntimeError(f"solve_ivp failed: {sol.message}")
    scale = (span[1] - span[0]) / (span_np[1] - span_np[0])
    row = {"name": "jump_wall_s[release->take-off, compiled idas vs solve_ivp LSODA numpy]",
           "value": t_ours, "unit": "s", "baseline": t_np_ivp * scale, "ratio": t_np_ivp * scale / t_ours,
           "apex_com_height_m": apex_ours, "apex_com_height_m_full_run": r.event("apex")["com_z"],
           "solve_ivp_nfev": int(sol.nfev), "window_s": span[1] - span[0]}
    if quick:
        row["note"] = "quick: solve_ivp timed over 10 ms and extrapolated linearly; apexes not compared"
    else:
        row["apex_com_height_m_solve_ivp"] = apex_of(sol.y[:, -1])
        row["apex_agree_m"] = abs(row["apex_com_height_m_solve_ivp"] - apex_ours)
    out.append(row)
    out.extend(_push_off_sensitivities(m, par, pv, rep))
    return out


def _push_off_sensitivities(m, par, pv, rep) -> list[dict]:
    import casadi as ca

    from el_tensegrity.sim import TorqueParameterisation, guard, integrator
    from el_tensegrity.statics import formfind
    from el_tensegrity.topology import DEFAULT_FACE

    x0 = np.r_[formfind(par, bc="contact").compressed.q, np.zeros(m.nq)]
    K = 10
    prof = TorqueParameterisation.uniform("linear", K)
    B = np.zeros((m.nu, 1))
    B[list(m.topology.jumping_pair(DEFAULT_FACE))] = 1.0
    F = integrator(m, prof, rtol=1e-6, atol=1e-9)
    w = ca.MX.sym("w", K)
    apex = guard(m, "ballistic_apex")(F(x0=x0, u=ca.DM(B) @ w.T, p=pv, T=0.045)["xf"], pv)
    J = ca.Function("apex", [w], [apex])
    G = ca.Function("apex_grad", [w], [apex, ca.gradient(apex, w)])
    Jf = J.forward(K)
    w0 = np.linspace(par.motor_torque_Nm, 0.0, K)
    a0 = J(w0)
    n = max(2, rep // 2)
    t_plain = _median(lambda: J(w0), n)
    t_fwd = _median(lambda: Jf(w0, a0, np.eye(K)), n)
    t_adj = _median(lambda: G(w0), n)
    base = {"unit": "s", "baseline": t_plain, "knots": K, "push_off_s": 0.045, "apex_m": float(a0)}
    return [{"name": "push_off_sens_s[plain objective]", "value": t_plain, "unit": "s"},
            {"name": f"push_off_sens_s[{K} forward sensitivities]", "value": t_fwd, **base,
             "ratio": t_plain / t_fwd, "multiple_of_plain": t_fwd / t_plain, "target_multiple": 5.0},
            {"name": "push_off_sens_s[adjoint gradient]", "value": t_adj, **base,
             "ratio": t_plain / t_adj, "multiple_of_plain": t_adj / t_plain, "target_multiple": 3.0}]
