"""Simulation benchmarks (issue 8): the standard and release jumps, the rest state, the push-off with its
sensitivities, the RHS and RHS+Jacobian cost.  What every figure compares and how accurate it is:
benchmarks/README.md.

Figures (JSON lines via ``benchmarks/run.py``; medians; ``ratio`` = baseline ÷ value; ``target`` bounds
``value`` from above, in its unit):

* ``rhs_eval_us`` — µs per ``ode_power`` evaluation (the IDAS right-hand side: ẋ and the power terms) of
  the jointed robot with ground and member contact, compiled, one batched call over 200 states
  (``Function.map``: the ~30 µs Python call overhead is not timed); baseline the NumPy oracle
  (``numpy_reference.NumpyRobot.rhs``, one call per state); target: ≥ 100× faster.
* ``rhs_interpreted_eval_us`` — the same, CasADi's SX virtual machine; baseline the NumPy oracle.
* ``rhs_jac_eval_us`` — the RHS plus its Jacobian w.r.t. x as IDAS requests them (``jac_ode_power`` with
  only the ∂/∂x outputs requested: the compiled wrapper skips the ∂/∂u, ∂/∂p groups); baseline the RHS
  alone (so ``ratio`` < 1: ``1/ratio`` is the Jacobian's cost in RHS evaluations).
* ``rest_state_s`` — :func:`~el_tensegrity.scenarios.rest_state` from an empty in-memory cache (default:
  contact form finding, the solver built once per process); baseline the former default, a 2 s settle
  simulation (``method="settle"``).
* ``jump_wall_s`` — the standard jump (ramp 0.5 s, hold 1 s, release, 1 s after; 2.5 s of motion) from the
  rest state, default path (accuracy "default", structured Jacobian, events "auto"); baseline the previous
  default path (accuracy "legacy": rtol 1e-6, atol 1e-9; events re-integrated; same library); target
  0.35 s.  ``apex_rel_err`` beside it: apex vs the reference run (accuracy "reference", rtol 1e-9, atol
  1e-12; full mode only).
* ``release_jump_wall_s`` — from rest with 50 N·m held (static, form finding), release at t = 0, to 0.5 s
  after touch-down; baseline the legacy path; target 0.15 s; apex error vs the reference likewise.
* ``jump_wall_s[sundials]``, ``release_jump_wall_s[sundials]`` — the same two jumps, default accuracy, on
  the optional C SUNDIALS IDAS backend (``use_backend("sundials")``; only when it is available); baseline
  the same on CasADi's IDAS (``use_backend("casadi")``); one of the two is the default path's run above
  (the default backend is ``"auto"``: the C one where available); the same targets; ``apex_rel_err`` (and
  clearance, flight time) vs the same reference run (full mode).  The legacy baseline of ``jump_wall_s``
  and ``release_jump_wall_s`` runs on CasADi's IDAS (the previous default path), and so does the
  reference.
* ``push_off_ivp_s`` — release → take-off + 5 ms (legacy tolerances) through compiled IDAS; baseline
  ``scipy.integrate.solve_ivp`` (LSODA) on the NumPy oracle at the same tolerances from the same state,
  timed over the first 10 ms and extrapolated (it is ~3000× slower); the largest state difference after
  those 10 ms beside it.
* ``push_off_sens_s[...]`` — the OCP building block (:func:`el_tensegrity.sim.integrator`, compiled, the
  default accuracy): the ballistic apex after a 45 ms push-off from the static compressed state as a
  function of 10 piecewise-linear torque knots on the jumping pair; ``[plain]`` the objective,
  ``[forward]`` with its 10 forward sensitivities, ``[adjoint]`` its adjoint gradient; baseline the plain
  objective (``ratio`` = plain ÷ value < 1), target 5× / 3× the plain objective.
* ``mujoco_jump_wall_s`` — only when the optional ``mujoco`` package is installed: see bench_mujoco (not
  part of this file).
"""

from __future__ import annotations

import time
import warnings

import numpy as np


def _median(fn, repeat):
    from run import median_time

    return median_time(fn, repeat=repeat)


def run(quick: bool) -> list[dict]:
    import casadi as ca

    import el_tensegrity as et
    from el_tensegrity.model import build_model
    from el_tensegrity.numpy_reference import NumpyRobot
    from el_tensegrity.scenarios import release_jump, rest_state, standard_jump
    from el_tensegrity.scenarios.jumps import _REST_CACHE
    from el_tensegrity.sim import guard, model_functions_for, simulate

    warnings.simplefilter("ignore")
    rep = 3 if quick else 7
    par = et.preset("optimal")
    m = build_model(et.icosahedron(), "jointed", ground=True)
    pv = m.parameters(par)
    out = []

    # ------------------------------------------------------------------ rhs_eval_us, rhs_jac_eval_us
    x_rest = rest_state(m, pv)
    rng = np.random.default_rng(0)
    N = 200
    X = x_rest[:, None] + np.r_[rng.normal(scale=1e-3, size=(m.nq, N)), rng.normal(scale=0.2, size=(m.nq, N))]
    U = np.zeros((m.nu, N))
    P = np.repeat(pv[:, None], N, axis=1)
    fc = model_functions_for(m, "compiled")["ode_power"]
    f_c, f_i = fc.map(N), m["ode_power"].map(N)
    t_c = _median(lambda: f_c(X, U, P), rep) / N * 1e6
    t_i = _median(lambda: f_i(X, U, P), rep) / N * 1e6
    nr = NumpyRobot(m, pv)
    n_np = 10 if quick else 40
    t_np = _median(lambda: [nr.rhs(0.0, X[:, k], U[:, k]) for k in range(n_np)], max(2, rep // 2)) / n_np * 1e6
    out.append({"name": "rhs_eval_us", "value": t_c, "unit": "us", "baseline": t_np, "ratio": t_np / t_c,
                "target": t_np / 100, "target_note": ">= 100x the NumPy oracle"})
    out.append({"name": "rhs_interpreted_eval_us", "value": t_i, "unit": "us", "baseline": t_np,
                "ratio": t_np / t_i})
    # the RHS and the x-Jacobian as IDAS asks for them (the u and p outputs not requested)
    J = fc.jacobian()
    xs, us, ps = ca.MX.sym("x", m.nx), ca.MX.sym("u", m.nu), ca.MX.sym("p", m.layout.size)
    xdot, pw = fc(xs, us, ps)
    jo = J(x=xs, u=us, p=ps, out_xdot=xdot, out_power=pw)
    fj = ca.Function("rhs_jac_x", [xs, us, ps], [xdot, pw, jo["jac_xdot_x"], jo["jac_power_x"]]).map(N)
    t_j = _median(lambda: fj(X, U, P), rep) / N * 1e6
    out.append({"name": "rhs_jac_eval_us", "value": t_j, "unit": "us", "baseline": t_c, "ratio": t_c / t_j,
                "jacobian_in_rhs_evaluations": (t_j - t_c) / t_c})

    # ------------------------------------------------------------------ rest_state_s
    def rest(method):
        _REST_CACHE.clear()
        rest_state(m, pv, method=method)

    t_ff = _median(lambda: rest("formfind"), rep)
    t_settle = _median(lambda: rest("settle"), 1 if quick else 3)
    out.append({"name": "rest_state_s", "value": t_ff, "unit": "s", "baseline": t_settle,
                "ratio": t_settle / t_ff, "method": "formfind (baseline: settle)"})

    # ------------------------------------------------------------------ jump_wall_s, release_jump_wall_s
    fast_kw = {}
    legacy_kw = {"accuracy": "legacy", "event_location": "reintegrate"}
    res = {}

    def jump(key, **kw):
        res[key] = standard_jump(m, pv, x0=x_rest, **kw)

    def rel(key, **kw):
        res[key] = release_jump(m, pv, stop_at="touch-down", stop_delay=0.5, **kw)

    rest_state(m, pv, torque=par.motor_torque_Nm)  # the held rest state: cached before the release timings
    from el_tensegrity.sim import sundials_backend
    from el_tensegrity.sim.integrators import IntegratorOptions, resolve_backend, use_backend

    c_ok = sundials_backend.available()[0]
    default_be = resolve_backend(IntegratorOptions())
    for name, fn, target in (("jump_wall_s", jump, 0.35), ("release_jump_wall_s", rel, 0.15)):
        t_fast = _median(lambda: fn("fast", **fast_kw), 1 if quick else 3)
        with use_backend("casadi"):  # the previous default path: legacy tolerances on CasADi's IDAS
            t_leg = _median(lambda: fn("legacy", **legacy_kw), 1 if quick else 3)
        mf, ml = res["fast"][1], res["legacy"][1]
        row = {"name": name, "value": t_fast, "unit": "s", "baseline": t_leg, "ratio": t_leg / t_fast,
               "target": target, "n_steps": mf["n_steps"], "baseline_n_steps": ml["n_steps"],
               "apex_com_height_m": mf["apex_com_height_m"], "baseline_apex_com_height_m": ml["apex_com_height_m"]}
        if not quick:
            with use_backend("casadi"):  # the reference on CasADi's IDAS (independent of the C backend)
                fn("ref", accuracy="reference")
            a_ref = res["ref"][1]["apex_com_height_m"]
            row.update({"reference_apex_com_height_m": a_ref, "reference_n_steps": res["ref"][1]["n_steps"],
                        "apex_rel_err": mf["apex_com_height_m"] / a_ref - 1,
                        "baseline_apex_rel_err": ml["apex_com_height_m"] / a_ref - 1})
            for k in ("clearance_m", "flight_time_s"):
                if mf.get(k) is not None and res["ref"][1].get(k):
                    row[f"{k[:-2]}_rel_err"] = mf[k] / res["ref"][1][k] - 1
        out.append(row)
        if c_ok:  # the default path on the C SUNDIALS backend against CasADi's IDAS (one of them just timed)
            other = "casadi" if default_be == "sundials" else "sundials"
            with use_backend(other):
                t_other = _median(lambda: fn(other, **fast_kw), 1 if quick else 3)
            runs = {default_be: (t_fast, mf), other: (t_other, res[other][1])}
            (t_c, mc), (t_cas, mcas) = runs["sundials"], runs["casadi"]
            crow = {"name": f"{name}[sundials]", "value": t_c, "unit": "s", "baseline": t_cas,
                    "ratio": t_cas / t_c, "target": target, "backend": "sundials", "baseline_backend": "casadi",
                    "n_steps": mc["n_steps"], "baseline_n_steps": mcas["n_steps"],
                    "apex_com_height_m": mc["apex_com_height_m"],
                    "baseline_apex_com_height_m": mcas["apex_com_height_m"]}
            if not quick:
                crow["apex_rel_err"] = mc["apex_com_height_m"] / a_ref - 1
                crow["reference_backend"] = "casadi"
                for k in ("clearance_m", "flight_time_s"):
                    if mc.get(k) is not None and res["ref"][1].get(k):
                        crow[f"{k[:-2]}_rel_err"] = mc[k] / res["ref"][1][k] - 1
            out.append(crow)

    # ------------------------------------------------------------------ push_off_ivp_s: ours vs solve_ivp
    # After take-off only gravity acts on the COM, so the apex is exactly z + vz²/(2g) of the take-off state:
    # both integrators run release → take-off + 5 ms from the same state and their apexes are compared.
    from scipy.integrate import solve_ivp

    rj = standard_jump(m, pv, x0=x_rest)[0]
    k_rel = int(np.searchsorted(rj.t, 1.5))
    x_rel = rj.x[k_rel]
    t_to = rj.event("take-off")["t"]
    span = (float(rj.t[k_rel]), float(t_to) + 0.005)
    rtol, atol = 1e-6, 1e-9
    ballistic = guard(m, "ballistic_apex")

    def ours():
        res["ours"] = simulate(m, pv, x_rel, None, span, rtol=rtol, atol=atol, project=False, detect_events=False)

    t_ours = _median(ours, 1 if quick else 3)
    apex_ours = float(ballistic(res["ours"].x[-1][:m.nx], pv))
    # solve_ivp on the NumPy oracle is ~3000x slower: timed over the first 10 ms and extrapolated linearly;
    # the accuracy figure is the largest state difference there against our run over the same window
    u0 = np.zeros(m.nu)
    span_np = (span[0], span[0] + 0.01)
    t0 = time.perf_counter()
    sol = solve_ivp(nr.rhs, span_np, x_rel, method="LSODA", rtol=rtol, atol=atol, args=(u0,))
    t_np_ivp = time.perf_counter() - t0
    if not sol.success:
        raise RuntimeError(f"solve_ivp failed: {sol.message}")
    short = simulate(m, pv, x_rel, None, span_np, rtol=rtol, atol=atol, project=False, detect_events=False)
    dq = np.abs(short.x[-1][:m.nq] - sol.y[:m.nq, -1]).max()
    dv = np.abs(short.x[-1][m.nq:m.nx] - sol.y[m.nq:m.nx, -1]).max()
    scale = (span[1] - span[0]) / (span_np[1] - span_np[0])
    row = {"name": "push_off_ivp_s", "value": t_ours, "unit": "s", "baseline": t_np_ivp * scale,
           "ratio": t_np_ivp * scale / t_ours, "rtol": rtol, "atol": atol, "apex_com_height_m": apex_ours,
           "solve_ivp_nfev": int(sol.nfev), "window_s": span[1] - span[0],
           "baseline_window_s": span_np[1] - span_np[0], "max_position_difference_m": float(dq),
           "max_velocity_difference_m_s": float(dv),
           "note": "solve_ivp timed over the first 10 ms of the window and extrapolated linearly"}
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
    F = integrator(m, prof)  # the default accuracy, as the OCP gets it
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
    base = {"unit": "s", "baseline": t_plain, "knots": K, "push_off_s": 0.045, "apex_m": float(a0),
            "accuracy": "default"}
    return [{"name": "push_off_sens_s[plain]", "value": t_plain, **{k: v for k, v in base.items()
                                                                    if k != "baseline"}},
            {"name": "push_off_sens_s[forward]", "value": t_fwd, **base, "ratio": t_plain / t_fwd,
             "multiple_of_plain": t_fwd / t_plain, "target": 5.0 * t_plain, "target_note": "<= 5x the plain"},
            {"name": "push_off_sens_s[adjoint]", "value": t_adj, **base, "ratio": t_plain / t_adj,
             "multiple_of_plain": t_adj / t_plain, "target": 3.0 * t_plain, "target_note": "<= 3x the plain"}]
