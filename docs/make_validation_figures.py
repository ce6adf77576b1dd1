"""Figures and numbers of docs/validation.md (``python docs/make_validation_figures.py [--quick] [--only NAME]``).

Each check computes its numbers from the public API, draws its figure and renders its table; the full run
writes ``docs/figures/validation_<name>.png``, ``docs/figures/validation_results.json`` and the tables
between the ``<!-- BEGIN validation:<name> -->`` / ``<!-- END … -->`` markers of ``docs/validation.md``.
``--quick`` runs every check that needs no compiled ground-contact model, on short spans, into ``--out``
(a temporary folder by default) and leaves the docs untouched: ``tests/test_docs.py`` runs it.
The same claims are asserted by the tests named on the page; this script shows them.

Checks (``--only``): energy, power, momentum, pendulum, flight, derivatives, oracle — quick and full; compiled,
convergence, solve_ivp, compiled_sim, c_export, mujoco — full only (they compile libraries, the
ground-contact robot's among them; ``mujoco`` is skipped when the package is not installed).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))
os.environ.setdefault("MPLBACKEND", "Agg")

import el_tensegrity as et  # noqa: E402
from el_tensegrity.fixtures import perturbed_state, single_bar, single_leg  # noqa: E402
from el_tensegrity.io import write_json_atomic, write_text_atomic  # noqa: E402
from el_tensegrity.plotting import save_figure_atomic  # noqa: E402
from el_tensegrity.sim import PiecewiseLinear, simulate  # noqa: E402
from el_tensegrity.sim.integrate import integrate  # noqa: E402

DOCS = Path(__file__).resolve().parent
PAGE = DOCS / "validation.md"
FIGURES = DOCS / "figures"


def undamped(params):
    return params.replace(cable_damping_Ns_per_m=0.0, joint_damping_Nms_per_rad=0.0, roll_damping_Nms_per_rad=0.0)


def _fig(ncols=2, height=3.0):
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, ncols, figsize=(5.0 * ncols, height), constrained_layout=True)
    return fig, np.atleast_1d(axes)


def _save(fig, out: Path, name: str) -> str:
    import matplotlib.pyplot as plt

    path = out / f"validation_{name}.png"
    save_figure_atomic(fig, path, dpi=110)
    plt.close(fig)
    return path.name


def _e(x: float, digits: int = 1) -> str:
    return f"{x:.{digits}e}"


# ---------------------------------------------------------------------------------------------- quick and full
def check_energy(out: Path, quick: bool) -> dict:
    """Passive, undamped motion of the robot in free flight (both fidelities): total energy and half-bar
    lengths along a CVODES Adams run at rtol 1e-11 from a random state near the rest shape."""
    params = et.preset("optimal")
    duration = 0.1 if quick else 2.0
    fig, (ax1, ax2) = _fig()
    rows = {}
    for fid in ("jointed", "lumped"):
        m = et.build_model(fidelity=fid)
        p = m.parameters(undamped(params))
        q, v = perturbed_state(m, p, seed=10, speed=0.3)
        t = np.linspace(0.0, duration, 41 if quick else 201)
        tr = integrate(m, np.r_[q, v], p, t, method="adams", rtol=1e-11, atol=1e-12)
        E = np.array([float(m["energy"](x[:m.nq], x[m.nq:], p)[-1]) for x in tr.x])
        T = np.array([float(m["energy"](x[:m.nq], x[m.nq:], p)[0]) for x in tr.x])
        drift = np.abs(E - E[0]) / abs(E[0])
        g = np.array([np.abs(m["constraints"](x[:m.nq], x[m.nq:], p)[0].full()).max() if m.n_constraints else 0.0
                      for x in tr.x])
        rows[fid] = {"duration_s": duration, "energy_J": float(E[0]), "kinetic_range_J": float(np.ptp(T)),
                     "drift_rel_max": float(drift.max()), "constraint_max_m": float(g.max())}
        ax1.semilogy(t, np.maximum(drift, 1e-17), label=fid)
        if fid == "jointed":
            ax2.semilogy(t, np.maximum(g, 1e-17), color="C0", label="jointed: max |g| (half-bar length error)")
    ax1.set(xlabel="t (s)", ylabel="|E(t) − E(0)| / E(0)", title="passive undamped robot: energy")
    ax2.set(xlabel="t (s)", ylabel="m", title="rigid half-bars: constraint error")
    for a in (ax1, ax2):
        a.axhline(1e-8 if a is ax1 else 1e-9, color="k", ls=":", lw=0.8, label="test bound")
        a.legend(fontsize=8)
    return {"rows": rows, "figure": _save(fig, out, "energy")}


def check_power(out: Path, quick: bool) -> dict:
    """Power balance E(t) − E(0) + D(t) − W(t) = 0 with every kind of loss: one leg with a motor, joint
    damping, ground contact (Hunt–Crossley damping) and Coulomb–Stribeck friction, landing while sliding."""
    params = et.preset("optimal").replace(attached_mass_kg=0.2)
    m = et.build_model(single_leg(0.25), "jointed", ground=True)
    p = m.parameters(params)
    q0 = m.reference_configuration(p, height=0.01)
    v0 = np.tile([0.3, 0.1, 0.0], m.n_nodes)
    act = PiecewiseLinear([0.0, 0.1, 0.2, 0.2], np.array([[0.0], [3.0], [3.0], [0.0]]))
    rows = {}
    fig, (ax1, ax2) = _fig()
    for rtol in ((1e-6,) if quick else (1e-6, 1e-8, 1e-10)):
        r = simulate(m, p, np.r_[q0, v0], act, (0.0, 0.3), mode="interpreted", rtol=rtol, atol=1e-3 * rtol)
        rows[f"{rtol:g}"] = {"relative": r.power_balance_relative, "scale_J": r.energy_scale,
                             **{f"D_{k}_J": float(v[-1]) for k, v in r.dissipated.items() if v[-1] > 0},
                             "motor_work_J": float(r.motor_work[-1].sum())}
        ax2.semilogy(r.t, np.maximum(np.abs(r.power_residual) / r.energy_scale, 1e-17), label=f"rtol {rtol:g}")
        if rtol == 1e-6:
            ax1.plot(r.t, r.energy["total"] - r.energy["total"][0], label="E(t) − E(0)")
            for k, v in r.dissipated.items():
                if v[-1] > 1e-6:
                    ax1.plot(r.t, v, label=f"D {k}")
            ax1.plot(r.t, r.motor_work.sum(axis=1), label="W motor")
    ax1.set(xlabel="t (s)", ylabel="J", title="one leg landing while sliding, motor on")
    ax2.set(xlabel="t (s)", ylabel="|residual| / energy scale", title="power balance residual")
    ax1.legend(fontsize=7)
    ax2.legend(fontsize=8)
    return {"rows": rows, "figure": _save(fig, out, "power")}


def check_momentum(out: Path, quick: bool) -> dict:
    """No gravity: linear and angular momentum stay constant with motors (5 N·m on every leg), damping and
    the constraint forces active."""
    params = et.preset("optimal").replace(gravity_m_s2=0.0)
    m = et.build_model()
    p = m.parameters(params)
    q, v = perturbed_state(m, p, seed=9, speed=0.5)
    t = np.linspace(0.0, 0.1 if quick else 0.3, 61)
    tr = integrate(m, np.r_[q, v], p, t, u=np.full(6, 5.0), rtol=1e-10, atol=1e-12)
    P0, L0 = (x.full().ravel() for x in m["momentum"](q, v, p))
    dP, dL = [], []
    for xk in tr.x:
        P, L = (x.full().ravel() for x in m["momentum"](xk[:m.nq], xk[m.nq:], p))
        dP.append(np.abs(P - P0).max())
        dL.append(np.abs(L - L0).max())
    fig, (ax,) = _fig(1)
    ax.semilogy(t, np.maximum(dP, 1e-17), label=f"|P − P₀| (|P₀| = {np.linalg.norm(P0):.3f} kg·m/s)")
    ax.semilogy(t, np.maximum(dL, 1e-17), label=f"|L − L₀| (|L₀| = {np.linalg.norm(L0):.4f} kg·m²/s)")
    ax.axhline(1e-8, color="k", ls=":", lw=0.8, label="test bound")
    ax.set(xlabel="t (s)", ylabel="max component", title="momentum without gravity, motors on")
    ax.legend(fontsize=8)
    return {"rows": {"P0_norm": float(np.linalg.norm(P0)), "L0_norm": float(np.linalg.norm(L0)),
                     "dP_max": float(max(dP)), "dL_max": float(max(dL)), "duration_s": float(t[-1])},
            "figure": _save(fig, out, "momentum")}


def check_pendulum(out: Path, quick: bool) -> dict:
    """A free leg, gravity off, joint spring about α_r = 120°, small opening: the period of its symmetric
    mode against the closed form (``tests/test_model.py::test_single_leg_spring_pendulum_period``)."""
    base = undamped(et.preset("optimal")).replace(gravity_m_s2=0.0, rest_angle_deg=120.0,
                                                  attached_mass_placement="uniform", joint_max_deg=175.0,
                                                  joint_min_deg=5.0)
    l = base.half_bar_length_m
    mh, kappa, psi0 = base.leg_mass_kg / 2, base.joint_stiffness_Nm_per_rad, math.radians(60.0)
    omega = {"jointed": math.sqrt(4 * kappa / (2 * mh * l ** 2 * (math.cos(psi0) ** 2 / 4 + 1 / 12))),
             "lumped": math.sqrt(12 * kappa / (2 * mh * l ** 2 * math.cos(psi0) ** 2))}
    rows = {}
    fig, (ax1, ax2) = _fig()
    for k, fid in enumerate(("jointed", "lumped")):
        m = et.build_model(single_leg(2 * l * math.sin(psi0)), fid)
        p = m.parameters(base)
        X = m.reference_configuration(p).reshape(-1, 3)
        X[1] = X[0] + (X[1] - X[0]) / np.linalg.norm(X[1] - X[0]) * 2 * l * math.sin(math.radians(60.1))
        if fid == "jointed":
            X[2] = m.joint_initial_positions(X[:2], p)[0]
        q, v = m.project(X.ravel(), np.zeros(m.nq), p)
        period = 2 * math.pi / omega[fid]
        t = np.linspace(0.0, (3 if quick else 6) * period, 3001)
        tr = integrate(m, np.r_[q, v], p, t, method="adams", rtol=1e-12, atol=1e-14)
        alpha = np.degrees([float(m["joint_angles"](x[:m.nq], p)[0]) for x in tr.x]) - 120.0
        s = np.sign(alpha)
        i = np.where((s[:-1] < 0) & (s[1:] >= 0))[0]
        tc = t[i] - alpha[i] * (t[i + 1] - t[i]) / (alpha[i + 1] - alpha[i])
        measured = float(np.diff(tc).mean())
        rows[fid] = {"analytic_s": period, "measured_s": measured, "rel_error": measured / period - 1}
        ax1.plot(t * 1e3, alpha, color=f"C{k}", label=f"{fid} (simulated)")
        ax1.plot(t * 1e3, alpha[0] * np.cos(omega[fid] * t), color="k", ls=":", lw=0.8)
        ax2.bar(k, abs(measured / period - 1), color=f"C{k}")
    ax1.set(xlabel="t (ms)", ylabel="α − α_r (deg)", title="leg spring pendulum (dotted: closed form)")
    ax1.legend(fontsize=8)
    ax2.set(xticks=[0, 1], xticklabels=["jointed", "lumped"], yscale="log", ylabel="|T_sim / T_analytic − 1|",
            title="period error (test bound 1e-4)")
    ax2.axhline(1e-4, color="k", ls=":", lw=0.8)
    return {"rows": rows, "figure": _save(fig, out, "pendulum")}


def check_flight(out: Path, quick: bool) -> dict:
    """A rigid bar with the ground model: thrown up from 2 cm (apex at t = v/g, z₀ + v²/2g, touch-down),
    dropped from 5 cm (touch-down at √(2h/g) with speed √(2gh)), sliding at 1.5 m/s (deceleration μ_k g);
    and the COM of the robot in free flight accelerating at g under random torques."""
    params = et.preset("optimal")
    g = params.gravity_m_s2
    m = et.build_model(single_bar(0.3), "jointed", ground=True)
    p = m.parameters(params)
    rows = {}
    fig, (ax1, ax2) = _fig()
    # thrown upward
    z0, vz = 0.02, 0.5
    r = simulate(m, p, np.r_[0.0, 0, z0, 0.3, 0, z0, 0, 0, vz, 0, 0, vz], None, (0.0, 0.3), mode="interpreted",
                 rtol=1e-10, atol=1e-12, stop_at="touch-down")
    ap, td = r.event("apex"), r.event("touch-down")
    t_td = (vz + math.sqrt(vz ** 2 + 2 * g * z0)) / g
    rows["apex time (s)"] = (vz / g, ap["t"])
    rows["apex height (m)"] = (z0 + vz ** 2 / (2 * g), ap["com_z"])
    rows["touch-down time (s)"] = (t_td, td["t"])
    ax1.plot(r.t, r.com[:, 2] * 100, label="simulated COM height")
    ax1.plot(r.t, (z0 + vz * r.t - g * r.t ** 2 / 2) * 100, "k:", lw=0.8, label="z₀ + v t − g t²/2")
    ax1.plot([ap["t"]], [ap["com_z"] * 100], "o", label="located apex")
    # dropped
    h = 0.05
    r = simulate(m, p, np.r_[0.0, 0, h, 0.3, 0, h, np.zeros(6)], None, (0.0, 0.12), mode="interpreted",
                 rtol=1e-9, atol=1e-12)
    td = r.event("touch-down")
    rows["drop: touch-down time (s)"] = (math.sqrt(2 * h / g), td["t"])
    rows["drop: impact speed (m/s)"] = (math.sqrt(2 * g * h), -td["com_vz"])
    # sliding
    mass = float(m["com"](np.zeros(6), np.zeros(6), p)[2])
    delta = (mass * g / 2 / params.ground_stiffness) ** (1 / params.ground_exponent)
    r = simulate(m, p, np.r_[0.0, 0, -delta, 0.3, 0, -delta, 1.5, 0, 0, 1.5, 0, 0], None, (0.0, 0.6),
                 mode="interpreted", rtol=1e-8, atol=1e-11, detect_events=False)
    vx = r.com_vel[:, 0]
    fast = vx > 0.8
    rows["sliding: deceleration (m/s²)"] = (params.friction_mu_k * g, -float(np.polyfit(r.t[fast], vx[fast], 1)[0]))
    rows["sliding: friction work (J)"] = (0.5 * mass * 1.5 ** 2, float(r.dissipated["friction"][-1]))
    ax2.plot(r.t, vx, label="simulated COM speed")
    ax2.plot(r.t, np.maximum(1.5 - params.friction_mu_k * g * r.t, 0), "k:", lw=0.8, label="1.5 − μ_k g t")
    # robot COM in free flight
    robot = et.build_model()
    pr = robot.parameters(params)
    w = robot["mass_matrix"](pr).full()[::3, ::3].sum(axis=1)
    rng = np.random.default_rng(7)
    worst = 0.0
    for seed in range(3 if quick else 10):
        q, v = perturbed_state(robot, pr, seed=seed, scale=3e-3, speed=1.0)
        a = robot["dynamics"](q, v, rng.uniform(-50, 50, 6), pr)[0].full().reshape(-1, 3)
        worst = max(worst, float(np.abs((w[:, None] * a).sum(axis=0) / w.sum() - [0, 0, -g]).max()
                                 / np.abs(a).max()))
    rows["robot COM acceleration − g, relative to max |q̈|"] = (0.0, worst)
    ax1.set(xlabel="t (s)", ylabel="cm", title="bar thrown upward from 2 cm")
    ax2.set(xlabel="t (s)", ylabel="m/s", title="bar sliding on the ground")
    ax1.legend(fontsize=8)
    ax2.legend(fontsize=8)
    return {"rows": {k: {"analytic": a, "simulated": b} for k, (a, b) in rows.items()},
            "figure": _save(fig, out, "flight")}


def check_oracle(out: Path, quick: bool) -> dict:
    """The independent NumPy model (:mod:`el_tensegrity.numpy_reference`, hand-written forces, complex-step
    angle gradients) against the CasADi model's accelerations, robot with ground and member contact."""
    from el_tensegrity.numpy_reference import NumpyRobot

    params = et.preset("optimal")
    m = et.build_model(ground=True)
    rows = {}
    cases = (("joints inside their range", None, 0.97),
             ("joints up to a few degrees past their stop", None, 0.995),
             ("bars of 4 cm radius (member contact active), joints inside their range", 0.04, 0.97))
    for label, radius, compress in cases:
        p = m.parameters(params, overrides=None if radius is None else {"bar_radius": radius})
        nr = NumpyRobot(m, p)
        worst, scale = 0.0, 0.0
        for seed in range(2 if quick else 8):
            q, v = perturbed_state(m, p, seed=seed, scale=2e-3, speed=0.4, compress=compress)
            q = q - np.array([0.0, 0.0, q[2::3].min() + 1e-3] * m.n_nodes)
            u = np.array([5.0, -3.0, 0.0, 2.0, 0.0, 1.0])
            a = m["dynamics"](q, v, u, p)[0].full().ravel()
            worst = max(worst, float(np.abs(a - nr.acceleration(q, v, u)).max()))
            scale = max(scale, float(np.abs(a).max()))
        rows[label] = {"max_abs_diff_m_s2": worst, "max_acc_m_s2": scale}
    return {"rows": rows}


def check_derivatives(out: Path, quick: bool) -> dict:
    """Automatic differentiation against central finite differences: the gradient of the potential energy
    (every term, ground and member contact included) and directional derivatives of the ODE's Jacobian,
    robot with ground, its lowest node 1 mm in the ground, both fidelities."""
    import casadi as ca

    params = et.preset("optimal")
    rows = {}
    for fid in ("jointed",) if quick else ("jointed", "lumped"):
        m = et.build_model(fidelity=fid, ground=True)
        p = m.parameters(params)
        q, v = perturbed_state(m, p, seed=3, scale=2e-3, compress=0.97)
        q = q - np.array([0.0, 0.0, q[2::3].min() + 1e-3] * m.n_nodes)   # the lowest node 1 mm in the ground
        V = m["potential"]
        dV = V(q, p)[1].full().ravel()
        h = 1e-7
        eye = np.eye(m.nq)
        fd = np.array([(float(V(q + h * e, p)[0]) - float(V(q - h * e, p)[0])) / (2 * h) for e in eye])
        x, u = np.r_[q, v], np.array([3.0, -2.0, 1.0, 0.5, 0.0, 4.0])
        J = ca.Function("J", [m.x, m.u, m.p], [ca.jacobian(m["ode"](m.x, m.u, m.p), m.x)])(x, u, p).full()
        rng = np.random.default_rng(0)
        worst_j = 0.0
        for _ in range(2 if quick else 8):
            d = rng.normal(size=x.size)
            fdj = (m["ode"](x + h * d, u, p).full() - m["ode"](x - h * d, u, p).full()).ravel() / (2 * h)
            worst_j = max(worst_j, float(np.linalg.norm(J @ d - fdj) / max(1.0, np.linalg.norm(fdj))))
        rows[fid] = {"grad_rel": float(np.abs(dV - fd).max() / max(1.0, np.abs(fd).max())),
                     "grad_scale_N": float(np.abs(fd).max()), "jac_rel": worst_j}
    return {"rows": rows}


def check_compiled(out: Path, quick: bool) -> dict:
    """Compiled C (the content-hash cache), interpreted SX and deserialised ``.casadi`` Functions of the
    3-bar prism with ground at a random state: every output of every Function."""
    import casadi as ca

    from el_tensegrity.codegen import model_functions

    params = et.preset("optimal").replace(cable_rest_length_m=0.1)
    m = et.build_model(et.prism(), ground=True)
    p = m.parameters(params)
    comp = model_functions(m, "compiled", progress=False)
    q, v = perturbed_state(m, p, seed=3, scale=2e-3, speed=0.3)
    u = np.linspace(-1, 1, m.nu)
    worst, worst_ser = {}, 0.0
    for name, f in m.functions.items():
        args = {"q": q, "v": v, "u": u, "p": p, "x": np.r_[q, v]}
        ins = [args[f.name_in(i)] for i in range(f.n_in())]
        a = f(*ins)
        b = comp[name](*ins)
        c = ca.Function.deserialize(f.serialize())(*ins)
        a, b, c = ([a] if not isinstance(a, (list, tuple)) else a for a in (a, b, c))
        d = max((float(np.abs((x - y).full()).max() / max(1.0, np.abs(x.full()).max())) if x.numel() else 0.0)
                for x, y in zip(a, b))
        worst[name] = d
        worst_ser = max(worst_ser, max((float(np.abs((x - y).full()).max()) if x.numel() else 0.0)
                                       for x, y in zip(a, c)))
    return {"rows": {"compiled_vs_interpreted_rel_max": max(worst.values()), "worst_function": max(worst, key=worst.get),
                     "n_functions": len(worst), "deserialized_vs_interpreted_abs_max": worst_ser}}


# ---------------------------------------------------------------------------------------------- full only
def _robot():
    return et.build_model(ground=True)


def check_convergence(out: Path, quick: bool) -> dict:
    """The standard jump's apex COM height as IDAS's rtol is tightened (atol = 1e-3 rtol), one rest state."""
    from el_tensegrity.scenarios import rest_state, standard_jump

    m = _robot()
    params = et.preset("optimal")
    p = m.parameters(params)
    x0 = rest_state(m, p)
    rows = {}
    for rtol in (1e-5, 1e-6, 1e-7, 1e-8, 1e-9):
        t0 = time.perf_counter()
        _, fig_ = standard_jump(m, p, rtol=rtol, atol=1e-3 * rtol, x0=x0)
        rows[f"{rtol:g}"] = {"apex_m": fig_["apex_com_height_m"], "steps": fig_["n_steps"],
                             "power_balance_rel": fig_["power_balance_relative"], "wall_s": time.perf_counter() - t0}
    ref = rows["1e-09"]["apex_m"]
    fig, (ax,) = _fig(1)
    tol = [float(k) for k in rows]
    err = [abs(r["apex_m"] - ref) / ref for r in rows.values()]
    ax.loglog(tol[:-1], err[:-1], "o-", label="|apex − apex(rtol 1e-9)| / apex")
    ax.loglog(tol, [r["power_balance_rel"] for r in rows.values()], "s--", label="power-balance residual")
    ax.loglog(tol, tol, "k:", lw=0.8, label="rtol")
    ax.invert_xaxis()
    ax.set(xlabel="IDAS rtol", ylabel="relative", title="standard jump: tolerance convergence")
    ax.legend(fontsize=8)
    return {"rows": rows, "figure": _save(fig, out, "convergence")}


def check_solve_ivp(out: Path, quick: bool) -> dict:
    """The first 4 ms of the push-off (release of 50 N·m from the static compressed state) through compiled
    IDAS on the CasADi model and through scipy's LSODA on the NumPy oracle, both at rtol 1e-8, atol 1e-11,
    against an IDAS rtol-1e-10 reference."""
    from scipy.integrate import solve_ivp

    from el_tensegrity.numpy_reference import NumpyRobot
    from el_tensegrity.statics import formfind

    m = _robot()
    params = et.preset("optimal")
    p = m.parameters(params)
    x0 = np.r_[formfind(params, bc="contact").compressed.q, np.zeros(m.nq)]
    t = np.linspace(0.0, 0.004, 41)
    kw = dict(detect_events=False, project=False, dt_out=1e-4)
    ours = simulate(m, p, x0, None, (0.0, 0.004), rtol=1e-8, atol=1e-11, **kw)
    ref = simulate(m, p, x0, None, (0.0, 0.004), rtol=1e-10, atol=1e-13, **kw)
    t0 = time.perf_counter()
    sol = solve_ivp(NumpyRobot(m, p).rhs, (0.0, 0.004), x0, method="LSODA", rtol=1e-8, atol=1e-11,
                    t_eval=ours.t, args=(np.zeros(m.nu),))
    wall = time.perf_counter() - t0
    nq = m.nq
    Xs = sol.y.T
    dq = np.abs(ours.x[:, :nq] - Xs[:, :nq]).max(axis=1)
    dv = np.abs(ours.x[:, nq:] - Xs[:, nq:]).max(axis=1)
    fig, (ax1, ax2) = _fig()
    ax1.plot(ours.t * 1e3, np.abs(ours.v).max(axis=1), label="max node speed (m/s)")
    ax1.set(xlabel="t (ms)", ylabel="m/s", title="push-off: the release is violent")
    ax2.semilogy(ours.t * 1e3, np.maximum(dq, 1e-17), label="|q_IDAS − q_LSODA| (m)")
    ax2.semilogy(ours.t * 1e3, np.maximum(dv, 1e-17), label="|v_IDAS − v_LSODA| (m/s)")
    ax2.set(xlabel="t (ms)", title="CasADi model + IDAS vs NumPy oracle + LSODA")
    for a in (ax1, ax2):
        a.legend(fontsize=8)
    err = lambda X: (float(np.abs(X[-1, :nq] - ref.x[-1, :nq]).max()),  # noqa: E731
                     float(np.abs(X[-1, nq:] - ref.x[-1, nq:]).max()))
    return {"rows": {"max_node_speed_m_s": float(np.abs(ours.v).max()), "dq_max_m": float(dq.max()),
                     "dv_max_m_s": float(dv.max()), "idas_vs_ref": err(ours.x), "lsoda_vs_ref": err(Xs),
                     "lsoda_wall_s": wall, "idas_wall_s": ours.wall_time_s},
            "figure": _save(fig, out, "solve_ivp")}


def check_compiled_sim(out: Path, quick: bool) -> dict:
    """0.1 s of the standard-jump ramp on the robot through the compiled library and the SX interpreter."""
    from el_tensegrity.scenarios import jump_actuation, rest_state

    m = _robot()
    p = m.parameters(et.preset("optimal"))
    x0 = rest_state(m, p)
    act, _ = jump_actuation(m, p=p)
    kw = dict(rtol=1e-10, atol=1e-12, detect_events=False)
    rc = simulate(m, p, x0, act, (0.0, 0.1), mode="compiled", **kw)
    ri = simulate(m, p, x0, act, (0.0, 0.1), mode="interpreted", **kw)
    return {"rows": {"max_state_diff": float(np.abs(rc.x - ri.x).max()), "max_state": float(np.abs(ri.x).max()),
                     "compiled_wall_s": rc.wall_time_s, "interpreted_wall_s": ri.wall_time_s,
                     "steps": rc.stats.get("n_steps")}}


def check_c_export(out: Path, quick: bool) -> dict:
    """The exported C library (``et.export``), loaded with ``casadi.external``, against the Python model:
    every exported Function of the free-flying robot at random states."""
    import casadi as ca

    m = et.build_model()
    params = et.preset("optimal")
    p = m.parameters(params)
    with tempfile.TemporaryDirectory() as tmp:
        man = et.export(m, Path(tmp) / "robot", params=params, progress=False)
        lib = str(Path(tmp) / "robot" / man["library"]["file"])
        worst = {}
        for seed in range(3):
            q, v = perturbed_state(m, p, seed=seed, scale=2e-3, speed=0.4)
            args = {"q": q, "v": v, "u": np.linspace(-5, 5, m.nu), "p": p, "x": np.r_[q, v]}
            for name in man["function_names"]:
                if name not in m.functions:
                    continue
                f = m.functions[name]
                ins = [args[f.name_in(i)] for i in range(f.n_in())]
                fc = ca.external(name, lib)
                for x, y in zip(f.call(ins), fc.call(ins)):
                    if x.numel():
                        d = float(np.abs((x - y).full()).max() / max(1.0, np.abs(x.full()).max()))
                        worst[name] = max(worst.get(name, 0.0), d)
    return {"rows": {"n_functions": len(worst), "max_rel_diff": max(worst.values()),
                     "worst_function": max(worst, key=worst.get)}}


def check_mujoco(out: Path, quick: bool) -> dict:
    """The MJCF export in MuJoCo against IDAS on the model: a 1 cm drop onto the rest face, 0.3 s (roll
    springs removed: MuJoCo cannot represent them; ``tests/test_mjcf.py``)."""
    try:
        import mujoco
    except ImportError:
        return {"skipped": "the mujoco package is not installed (pip install -e '.[mujoco]')"}
    from el_tensegrity.codegen import mjcf as X
    from el_tensegrity.statics.formfind import solve_equilibrium

    m = _robot()
    params = et.preset("optimal")
    zero = {k: np.zeros(6) for k in ("roll_stiffness", "roll_damping")}
    eq = solve_equilibrium(params, bc="contact", overrides=zero, model=m)
    p = m.parameters(params, overrides=zero)
    r = float(m.layout.unpack(p)["bar_radius"][0])
    q0 = (eq.q.reshape(-1, 3) + [0.0, 0.0, 0.01]).ravel()
    t = np.linspace(0.0, 0.3, 151)
    tr = integrate(m, np.r_[q0, np.zeros(m.nq)], p, t, rtol=1e-7, atol=1e-9, mode="compiled")
    xml, _ = X.mjcf_model(m, p, (q0.reshape(-1, 3) + [0.0, 0.0, r]).ravel(), torque_limit=50.0)
    mm = mujoco.MjModel.from_xml_string(xml)
    d = mujoco.MjData(mm)
    names = [mm.site(i).name for i in range(mm.nsite)]
    com = lambda q: float(m["com"](q, 0 * q, p)[0][2])  # noqa: E731
    z_mj, z_ours = [com(q0)], [com(q0)]
    worst = {"com_m": 0.0, "node_m": 0.0, "alpha_deg": 0.0}
    coarse = dict(worst)   # the same maxima on the test's 10 ms samples
    for k in range(1, t.size):
        while d.time < t[k] - 1e-12:
            mujoco.mj_step(mm, d)
        q = (X.q_from_sites(m, names, d.site_xpos).reshape(-1, 3) - [0.0, 0.0, r]).ravel()
        ours = tr.x[k, :m.nq]
        z_mj.append(com(q))
        z_ours.append(com(ours))
        worst["com_m"] = max(worst["com_m"], abs(z_mj[-1] - z_ours[-1]))
        worst["node_m"] = max(worst["node_m"], float(np.abs(q - ours).max()))
        da = m["joint_angles"](q, p).full().ravel() - m["joint_angles"](ours, p).full().ravel()
        worst["alpha_deg"] = max(worst["alpha_deg"], float(np.degrees(np.abs(da).max())))
        if k % 5 == 0:
            coarse["com_m"] = max(coarse["com_m"], abs(z_mj[-1] - z_ours[-1]))
            coarse["node_m"] = max(coarse["node_m"], float(np.abs(q - ours).max()))
            coarse["alpha_deg"] = max(coarse["alpha_deg"], float(np.degrees(np.abs(da).max())))
    fig, (ax,) = _fig(1)
    ax.plot(t, np.array(z_ours) * 100, label="this model (IDAS rtol 1e-7)")
    ax.plot(t, np.array(z_mj) * 100, "--", label=f"MuJoCo {mujoco.__version__} (MJCF export, default options)")
    ax.set(xlabel="t (s)", ylabel="COM height (cm)", title="1 cm drop onto the rest face")
    ax.legend(fontsize=8)
    return {"rows": {"every 2 ms": worst, "every 10 ms (the test's samples)": coarse,
                     "mujoco_version": mujoco.__version__}, "figure": _save(fig, out, "mujoco")}


QUICK = {"energy": check_energy, "power": check_power, "momentum": check_momentum, "pendulum": check_pendulum,
         "flight": check_flight, "derivatives": check_derivatives, "oracle": check_oracle}
FULL = {"compiled": check_compiled, "convergence": check_convergence, "solve_ivp": check_solve_ivp, "compiled_sim": check_compiled_sim,
        "c_export": check_c_export, "mujoco": check_mujoco}
CHECKS = {**QUICK, **FULL}


# ---------------------------------------------------------------------------------------------- tables
def _table(header, rows) -> str:
    lines = ["| " + " | ".join(h.replace("|", "\\|") for h in header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(str(c).replace("|", "\\|") for c in r) + " |" for r in rows]
    return "\n".join(lines)


def render(name: str, res: dict) -> str:
    """The Markdown table of one check's results."""
    if "skipped" in res:
        return f"Not run: {res['skipped']}."
    r = res["rows"]
    if name == "energy":
        return _table(["fidelity", "duration", "energy", "kinetic energy range", "max relative energy drift",
                       "max constraint error"],
                      [[f, f"{v['duration_s']:g} s", f"{v['energy_J']:.3f} J", f"{v['kinetic_range_J']:.3f} J",
                        _e(v["drift_rel_max"]), _e(v["constraint_max_m"]) + " m" if f == "jointed" else "—"]
                       for f, v in r.items()])
    if name == "power":
        return _table(["rtol (atol = 1e-3 rtol)", "max residual / energy scale", "energy scale",
                       "dissipated (J)", "motor work"],
                      [[k, _e(v["relative"]), f"{v['scale_J']:.4f} J",
                        ", ".join(f"{n[2:-2]} {x:.4f}" for n, x in v.items() if n.startswith("D_")),
                        f"{v['motor_work_J']:.4f} J"] for k, v in r.items()])
    if name == "momentum":
        return _table(["duration", "|P₀|", "max |P − P₀|", "|L₀|", "max |L − L₀|"],
                      [[f"{r['duration_s']:g} s", f"{r['P0_norm']:.3f} kg·m/s", _e(r["dP_max"]),
                        f"{r['L0_norm']:.4f} kg·m²/s", _e(r["dL_max"])]])
    if name == "pendulum":
        return _table(["fidelity", "closed-form period", "simulated period", "relative error"],
                      [[f, f"{v['analytic_s'] * 1e3:.5f} ms", f"{v['measured_s'] * 1e3:.5f} ms",
                        _e(v["rel_error"])] for f, v in r.items()])
    if name == "flight":
        return _table(["quantity", "analytic", "simulated", "relative error"],
                      [[k, f"{v['analytic']:.6g}", f"{v['simulated']:.6g}",
                        _e(abs(v["simulated"] / v["analytic"] - 1)) if v["analytic"] else "—"]
                       for k, v in r.items()])
    if name == "derivatives":
        return _table(["fidelity", "∂V/∂q: AD vs central FD (relative)", "largest force", "ODE Jacobian · d vs FD (relative)"],
                      [[f, _e(v["grad_rel"]), f"{v['grad_scale_N']:.1f} N", _e(v["jac_rel"])] for f, v in r.items()])
    if name == "oracle":
        return _table(["state", "max |a_CasADi − a_NumPy|", "max |a|", "relative"],
                      [[k, _e(v["max_abs_diff_m_s2"]) + " m/s²", f"{v['max_acc_m_s2']:.1f} m/s²",
                        _e(v["max_abs_diff_m_s2"] / v["max_acc_m_s2"])] for k, v in r.items()])
    if name == "compiled":
        return _table(["Functions compared", "compiled vs interpreted (max, relative)", "largest in",
                       "deserialised vs interpreted (max)"],
                      [[r["n_functions"], _e(r["compiled_vs_interpreted_rel_max"]), f"`{r['worst_function']}`",
                        _e(r["deserialized_vs_interpreted_abs_max"])]])
    if name == "convergence":
        ref = r["1e-09"]["apex_m"]
        return _table(["rtol", "apex COM height", "vs rtol 1e-9", "IDAS steps", "power-balance residual", "wall"],
                      [[k, f"{v['apex_m']:.10f} m", _e(abs(v["apex_m"] - ref) / ref) if k != "1e-09" else "—",
                        f"{v['steps']:,}".replace(",", " "), _e(v["power_balance_rel"]), f"{v['wall_s']:.1f} s"]
                       for k, v in r.items()])
    if name == "solve_ivp":
        return _table(["", "positions", "velocities"],
                      [["IDAS (CasADi) vs LSODA (NumPy), max over 4 ms", _e(r["dq_max_m"]) + " m",
                        _e(r["dv_max_m_s"]) + " m/s"],
                       ["IDAS rtol 1e-8 vs IDAS rtol 1e-10, at 4 ms", _e(r["idas_vs_ref"][0]) + " m",
                        _e(r["idas_vs_ref"][1]) + " m/s"],
                       ["LSODA rtol 1e-8 vs IDAS rtol 1e-10, at 4 ms", _e(r["lsoda_vs_ref"][0]) + " m",
                        _e(r["lsoda_vs_ref"][1]) + " m/s"]]) + \
            (f"\n\nNode speeds reach {r['max_node_speed_m_s']:.0f} m/s; LSODA on the NumPy model took "
             f"{r['lsoda_wall_s']:.0f} s for these 4 ms, compiled IDAS {r['idas_wall_s']:.2f} s.")
    if name == "compiled_sim":
        return _table(["max |x_compiled − x_interpreted|", "max |x|", "IDAS steps", "wall compiled / interpreted"],
                      [[_e(r["max_state_diff"]), f"{r['max_state']:.2f}", r["steps"],
                        f"{r['compiled_wall_s']:.1f} s / {r['interpreted_wall_s']:.1f} s"]])
    if name == "c_export":
        return _table(["exported Functions compared", "max |C − Python| (relative)", "largest in"],
                      [[r["n_functions"], _e(r["max_rel_diff"]), f"`{r['worst_function']}`"]])
    if name == "mujoco":
        return _table([f"max difference, MuJoCo {r['mujoco_version']} vs IDAS", "COM height", "node positions",
                       "joint angles"],
                      [[k, f"{v['com_m'] * 1e3:.2f} mm", f"{v['node_m'] * 1e3:.2f} mm", f"{v['alpha_deg']:.2f}°"]
                       for k, v in r.items() if isinstance(v, dict)])
    raise KeyError(name)


def update_page(page: Path, tables: dict) -> None:
    text = page.read_text()
    for name, table in tables.items():
        begin, end = f"<!-- BEGIN validation:{name} -->", f"<!-- END validation:{name} -->"
        if begin not in text:
            continue
        head, rest = text.split(begin, 1)
        _, tail = rest.split(end, 1)
        text = f"{head}{begin}\n{table}\n{end}{tail}"
    write_text_atomic(page, text)


def run(names, quick: bool, out: Path) -> dict:
    out.mkdir(parents=True, exist_ok=True)
    results = {}
    for name in names:
        t0 = time.perf_counter()
        results[name] = CHECKS[name](out, quick)
        results[name]["wall_s"] = time.perf_counter() - t0
        print(f"{name}: {time.perf_counter() - t0:.1f} s", file=sys.stderr)
    return results


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="short runs, no compiled ground model; docs untouched")
    ap.add_argument("--only", default=None, help=f"comma-separated checks: {', '.join(CHECKS)}")
    ap.add_argument("--out", default=None, help="output folder (default: docs/figures, or a temporary folder "
                    "with --quick)")
    args = ap.parse_args(argv)
    names = list(QUICK if args.quick else CHECKS) if args.only is None else args.only.split(",")
    bad = [n for n in names if n not in CHECKS or (args.quick and n not in QUICK)]
    if bad:
        ap.error(f"--only: {bad} not allowed; choose from {list(QUICK if args.quick else CHECKS)}")
    out = Path(args.out) if args.out else (Path(tempfile.mkdtemp(prefix="validation-")) if args.quick else FIGURES)
    results = run(names, args.quick, out)
    tables = {n: render(n, r) for n, r in results.items()}
    data_file = out / "validation_results.json"
    old = json.loads(data_file.read_text()) if data_file.exists() else {}
    old.update(results)
    write_json_atomic(data_file, old)
    if not args.quick and args.out is None:
        update_page(PAGE, tables)
        print(f"updated {PAGE} and {out}/validation_*.png")
    else:
        write_text_atomic(out / "validation_tables.md", "\n\n".join(f"## {n}\n\n{t}" for n, t in tables.items()))
        print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
