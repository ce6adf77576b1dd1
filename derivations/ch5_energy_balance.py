"""Why the report's chapter-5 model could not balance energy: its dynamics integrated beside ours.

The same passive, undamped motion is integrated with the report's formulation and with ours.  All runs
start from the same state of the lumped icosahedron (table 2.2, no damping, gravity on): the rest shape
with the end nodes moved 0.5 % towards their centroid, random node velocities of 0.2 m/s RMS.  All use the
model's potential V (gravity, cables, torsion springs, the joint barrier), so they differ only in the
kinetic energy and the equations of motion.

* **Ours** — ``el_tensegrity.sim.integrate`` on the model's ODE (constant M, complete Euler–Lagrange).
* **The report as written** — T of eq 5.12 (with T_f), eq 5.4 without ``−∂T/∂q``, so
  ``M_q̈ q̈ = −∇V − Ṁq̇`` (eq 5.13–5.14).  M_q̈ is singular (the folding of each leg has no inertia), so q̈ is the
  minimum-norm solution ``M⁺(−∇V − Ṁq̇)`` (what a least-squares solve or a pseudo-inverse gives; the report's
  eq 5.15 needs its leg-length constraints to be solvable at all, and those forbid folding).
* **Eq 5.12's M alone** — the report's summed mass matrix ``M(q) = Σ m X̄ᵀX̄ + (I/d²)XᵀX`` without T_f (invertible,
  still configuration-dependent), once with eq 5.4 and once with the complete Euler–Lagrange equation
  ``M q̈ = −∇V − Ṁq̇ + ∂T/∂q``: this isolates the missing term.

The energy rate of a formulation ``M q̈ = P(−∇V − Ṁq̇)`` (P = M M⁺ the projector onto the range of M) is

    dE/dt = −½ q̇ᵀṀq̇  +  q̇ᵀ(I − P)(∇V + Ṁq̇)
            (eq 5.4's missing −∂T/∂q)   (forces along the folding directions, which M cannot take)

Both powers are integrated as quadrature states beside the motion, and their sum is checked against the
energy change — the explanation is itself a number that must match.  The first term is the one eq 5.4
drops; the second, which dominates, comes from eq 5.12's massless folding.  It is what the report saw in
section 6.1: the barrier "did not seem to have a great effect … the limit of 160° leg angle can still be
exceeded", and "the transfer of potential energy to kinetic energy is not going as it should" — the
barrier and the torsion springs push along exactly the directions its mass matrix cannot accelerate.
"""

from __future__ import annotations

import functools
import time

import casadi as ca
import numpy as np

from el_tensegrity.sim import integrate

from .ch5_kinetic import report_kinetics
from .common import Derivation, below, robot, shrunk_rest_shape, sig, undamped

__all__ = ["CHECKS", "energy_runs"]

T_OURS = 0.2  # s: our run
T_REPORT = (0.010, 0.020)  # s: the report's run (it leaves the joint limits within ~10 ms)
T_VARIABLE_M = 0.5  # s: the runs with eq 5.12's invertible M(q)
RTOL = 1e-11  # integrator tolerances: reltol, and abstol = reltol / 10


def _setup():
    model = robot("lumped")
    pv = model.parameters(undamped())
    q0 = shrunk_rest_shape(model, pv)
    v0 = np.random.default_rng(0).normal(scale=0.2, size=model.nq)
    V = model["potential"]
    return model, pv, q0, v0, V


def _run(rk, rhs_extra: bool, grid, x0, model, pv, V, rtol: float):
    """Integrate ``M q̈ = P(−∇V − Ṁq̇ [+ ∂T/∂q])`` with the two power quadratures; returns the samples."""
    q, v = rk.q, rk.v
    Vq, dVq = V(q, pv)
    Mp = rk.pseudo_inverse()
    rhs = -dVq - rk.Mdot_v + (rk.dT_dq if rhs_extra else 0)
    P = ca.mtimes(rk.M, Mp)
    p_missing = -0.5 * ca.dot(v, rk.Mdot_v) if not rhs_extra else ca.SX(0)
    p_null = ca.dot(v, ca.mtimes(ca.SX.eye(q.numel()) - P, -rhs))
    w = ca.SX.sym("w", 2)
    ode = {"x": ca.vertcat(q, v, w), "ode": ca.vertcat(v, ca.mtimes(Mp, rhs), p_missing, p_null)}
    F = ca.integrator("report_ch5", "cvodes", ode, 0.0, list(grid),
                      dict(linear_multistep_method="adams", nonlinear_solver_iteration="functional",
                           max_num_steps=10 ** 5, reltol=rtol, abstol=rtol / 10))
    t0 = time.perf_counter()
    X = F(x0=np.r_[x0, 0.0, 0.0])["xf"].full().T
    wall = time.perf_counter() - t0
    E = ca.Function("E", [q, v], [rk.T + Vq])
    n = q.numel()
    energy = np.array([float(E(x[:n], x[n:2 * n])) for x in X])
    alpha = np.array([model["joint_angles"](x[:n], pv).full().max() for x in X])
    return {"E": energy, "w": X[:, 2 * n:], "alpha_max_deg": np.degrees(alpha), "wall_s": wall}


@functools.lru_cache(maxsize=None)
def energy_runs(rtol: float = RTOL) -> dict:
    """The three experiments of the module docstring (numbers only; cached per process and tolerance)."""
    model, pv, q0, v0, V = _setup()
    x0 = np.r_[q0, v0]
    E_ours = model["energy"]
    E0_ours = float(E_ours(q0, v0, pv)[-1])
    # ours
    t = np.linspace(0.0, T_OURS, 401)
    t_wall = time.perf_counter()
    tr = integrate(model, x0, pv, t, method="adams", rtol=rtol, atol=rtol / 10)
    wall = time.perf_counter() - t_wall
    E = np.array([float(E_ours(x[:model.nq], x[model.nq:], pv)[-1]) for x in tr.x])
    alpha = np.array([model["joint_angles"](x[:model.nq], pv).full().max() for x in tr.x])
    ours = {"E0": E0_ours, "drift_rel": float(np.max(np.abs(E - E0_ours)) / abs(E0_ours)),
            "alpha_max_deg": float(np.degrees(alpha.max())), "wall_s": wall}
    # the report as written (singular M, min-norm q̈)
    rk = report_kinetics(True)
    grid = np.linspace(0.0, T_REPORT[-1], 21)[1:]
    r = _run(rk, False, grid, x0, model, pv, V, rtol)
    E0 = float(ca.Function("E", [rk.q, rk.v], [rk.T + V(rk.q, pv)[0]])(q0, v0))
    idx = [int(np.argmin(np.abs(grid - tt))) for tt in T_REPORT]
    dE = r["E"] - E0
    report = {"E0": E0, "t": list(T_REPORT), "dE_J": [float(dE[i]) for i in idx],
              "drift_rel": [float(abs(dE[i]) / abs(E0)) for i in idx],
              "alpha_max_deg": [float(r["alpha_max_deg"][: i + 1].max()) for i in idx],
              "W_missing_J": [float(r["w"][i, 0]) for i in idx], "W_null_J": [float(r["w"][i, 1]) for i in idx],
              "balance_rel": float(np.max(np.abs(dE - r["w"].sum(axis=1)) / np.maximum(np.abs(dE), 1e-3))),
              "wall_s": r["wall_s"]}
    # eq 5.12's invertible M(q): eq 5.4 vs the complete Euler–Lagrange equation
    rk2 = report_kinetics(False)
    grid = np.linspace(0.0, T_VARIABLE_M, 1001)[1:]  # 0.5 ms: resolves the ~6 ms folding vibration
    E0_2 = float(ca.Function("E", [rk2.q, rk2.v], [rk2.T + V(rk2.q, pv)[0]])(q0, v0))
    variable = {"E0": E0_2}
    for name, extra in (("eq_5_4", False), ("complete", True)):
        s = _run(rk2, extra, grid, x0, model, pv, V, rtol)
        dE = s["E"] - E0_2
        variable[name] = {"drift_rel": float(np.max(np.abs(dE)) / abs(E0_2)),
                          "balance_abs_J": float(np.max(np.abs(dE - s["w"].sum(axis=1)))),
                          "null_work_J": float(np.max(np.abs(s["w"][:, 1]))), "wall_s": s["wall_s"]}
    return {"ours": ours, "report": report, "variable_M": variable}


def check_energy_balance_as_written() -> Derivation:
    """The report's eq 5.12 + 5.4 + 5.15 against ours, from the same state (see the module docstring)."""
    n = energy_runs()
    o, r = n["ours"], n["report"]
    share_null = r["W_null_J"][0] / r["dE_J"][0]
    ok = (o["drift_rel"] < 1e-9 and r["drift_rel"][0] > 1e-4 and r["alpha_max_deg"][-1] > 160.0
          and r["balance_rel"] < 1e-6 and o["alpha_max_deg"] < 160.0)
    return Derivation(
        "5.12–5.15 (energy)", "the E-L model of eq 5.14–5.15 moves the robot (passive, undamped: E = const)",
        f"|ΔE|/E₀ {below(o['drift_rel'], 1e-9)} over {T_OURS:g} s; α ≤ {o['alpha_max_deg']:.1f}°",
        f"ΔE/E₀ = {sig(r['drift_rel'][0], 2)} after {r['t'][0] * 1e3:g} ms, {sig(r['drift_rel'][1], 2)} after "
        f"{r['t'][1] * 1e3:g} ms; α reaches {r['alpha_max_deg'][1]:.1f}° (limit 160°)",
        False if ok else None,
        f"{sig(100 * share_null, 5)} % of ΔE (at {r['t'][0] * 1e3:g} ms) is work of the forces along the massless "
        f"folding directions; eq 5.4's missing ½q̇ᵀṀq̇ adds {sig(r['W_missing_J'][0], 2)} J (sum = ΔE "
        f"{below(r['balance_rel'], 1e-6)})",
        values=n)


def check_energy_balance_variable_mass() -> Derivation:
    """Eq 5.4 with eq 5.12's invertible M(q): the missing −∂T/∂q alone breaks the energy balance."""
    n = energy_runs()
    v = n["variable_M"]
    ok = (v["eq_5_4"]["drift_rel"] > 100 * v["complete"]["drift_rel"] and v["complete"]["drift_rel"] < 1e-9
          and v["eq_5_4"]["balance_abs_J"] < 1e-6 * v["E0"] and v["eq_5_4"]["null_work_J"] < 1e-12)
    return Derivation(
        "5.4 with M(q)", "d/dt(∂T/∂q̇) + ∂V/∂q = 0 with eq 5.12's M(q) (T_f left out, M invertible)",
        f"with −∂T/∂q (complete E-L): |ΔE|/E₀ {below(v['complete']['drift_rel'], 1e-9)} over {T_VARIABLE_M:g} s",
        f"as eq 5.4: |ΔE|/E₀ = {sig(v['eq_5_4']['drift_rel'], 2)} over {T_VARIABLE_M:g} s",
        False if ok else None,
        "the drift is the integral of −½q̇ᵀṀq̇; small here because this M(q) varies only through r²/d²",
        values=n)


CHECKS = [check_energy_balance_as_written, check_energy_balance_variable_mass]
