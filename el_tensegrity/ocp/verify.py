r"""Verification of an optimised profile by re-simulation with the full simulator.

An optimum found through the OCP's integrators (rtol 1e-4, path constraints at a few samples per knot
interval) is only trusted once :func:`el_tensegrity.sim.simulate` — a different code path: adaptive chunks,
dense output, event location — reproduces it at a tight tolerance (default rtol 1e-9):

* the **apex**: the re-simulated apex rise (located apex event, :func:`el_tensegrity.scenarios.jumps.jump_metrics`)
  against the optimiser's prediction (ballistic apex of the push-off's final state, or the integrated apex);
* the **bounds and the envelope at every output sample** of the dense output (``dt_out``, default 0.1 ms):
  the piecewise-linear command is evaluated exactly at each sample, the applied torque from it (clipped to the
  envelope when the model has it in its dynamics), and both are checked against the actuator's torque bounds,
  the applied one against the DC-motor torque–speed line and power bound at the joint speed ``α̇`` of that
  sample (:func:`~el_tensegrity.ocp.actuators.envelope_violation`);
* the **motor work** recomputed from the applied torque on the samples against the simulator's integral of
  the model's motor power (the work is that of the torque actually applied);
* the **power balance** ``E(t) − E(0) + Σ D(t) − W(t) = 0`` of the re-simulation (relative residual);
* optionally the **contact stiffnesses**: the apex re-simulated with the ground and member-contact stiffnesses
  both scaled by each factor (default ×0.5 and ×2), from the start state form-found for those parameters —
  an optimum that lives on a contact artefact moves by much more than the 2 % the issue allows.
"""

from __future__ import annotations

import numpy as np

from ..scenarios.jumps import jump_metrics
from ..sim import simulate
from .actuators import applied_torque, envelope_violation, torque_bound_violation

__all__ = ["resimulate", "verify", "traces", "applied", "CONTACT_STIFFNESSES"]

#: The contact stiffnesses scaled together by the robustness check.
CONTACT_STIFFNESSES = ("ground_stiffness", "member_contact_stiffness")


def _scaled(ocp, factor: float) -> np.ndarray:
    vals = ocp.model.layout.unpack(ocp.p)
    vals = {k: v.copy() for k, v in vals.items()}
    for k in CONTACT_STIFFNESSES:
        vals[k] = vals[k] * factor
    return ocp.model.layout.pack(vals)


def resimulate(ocp, z, p=None, *, rtol: float = 1e-9, atol: float = 1e-10, dt_out: float = 1e-4,
               after: float = 1.5, progress: bool = False) -> tuple:
    """Simulate the profile ``z`` of ``ocp`` with :func:`~el_tensegrity.sim.simulate` from the start state of
    ``p`` (default the problem's parameters) up to the apex.  Returns ``(result, metrics, start)`` with the
    scenario metrics of :func:`~el_tensegrity.scenarios.jumps.jump_metrics` (release at the end of the
    wind-up) and the start state dict of :meth:`JumpOCP.start_state`."""
    st = {"p": ocp.p, "x0": ocp.x0, "q_rest": ocp.q_rest, "com_rest": ocp.com_rest} if p is None \
        else ocp.start_state(p)
    table = ocp.table(z)
    T_end = ocp.end_time(z)
    t_rel = ocp.profile.wind_up_time(z, ocp.T_max)
    res = simulate(ocp.model, st["p"], st["x0"], table, (0.0, T_end + after), rtol=rtol, atol=atol, dt_out=dt_out,
                   stop_at="apex", progress=progress)
    x_rest = np.r_[st["q_rest"], np.zeros(ocp.model.nq)]
    m = jump_metrics(ocp.model, st["p"], res, float(st["com_rest"][2]), t_rel, x_rest=x_rest)
    return res, m, st


def applied(ocp, res, p=None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(commanded, applied, α̇)`` of every motor at every output sample of a re-simulation (N × nu): the
    table's torque, the torque the motor applies (the commanded one clipped to the envelope when the model has
    it in its dynamics, :func:`~el_tensegrity.ocp.actuators.applied_torque`) and the joint speed (rad/s)."""
    p = ocp.p if p is None else p
    cmd = np.asarray(res.u, float)
    rate = ocp._probe.map(res.x.shape[0])(res.x.T, p)[1].full().T
    if not getattr(ocp.model, "motor_envelope", False):
        return cmd, cmd, rate
    vals = ocp.model.layout.unpack(p)
    tau = applied_torque(cmd, rate, float(vals["motor_stall_torque"][0]), float(vals["motor_no_load_speed"][0]),
                         float(vals["motor_power_limit"][0]))
    return cmd, tau, rate


def _sample_checks(ocp, res) -> dict:
    """Torque bounds (of the commanded and of the applied torque) and the envelope of the applied torque at every
    output sample of a re-simulation (exact for piecewise-linear torque: the table is evaluated at each
    sample), and the motor work recomputed from the applied torque (trapezoidal rule on the samples) against the
    simulator's integral of the model's motor power."""
    pair = list(ocp.pair)
    cmd, tau_all, rate_all = applied(ocp, res)
    tau, rate = tau_all[:, pair], rate_all[:, pair]
    vals = ocp.model.layout.unpack(ocp.p)
    out = {"torque_bounds_Nm": max(torque_bound_violation(cmd[:, pair], ocp.actuator, ocp.tau_max),
                                   torque_bound_violation(tau, ocp.actuator, ocp.tau_max)),
           "samples": int(tau.shape[0]), "envelope_in_dynamics": bool(getattr(ocp.model, "motor_envelope", False)),
           "max_command_excess_Nm": float(np.max(np.abs(cmd[:, pair] - tau), initial=0.0))}
    P = -tau_all * rate_all
    w_trap = np.sum(0.5 * (P[1:] + P[:-1]) * np.diff(res.t)[:, None], axis=0)
    w_sim = np.asarray(res.motor_work, float)[-1] - np.asarray(res.motor_work, float)[0]
    out["motor_work_J"] = float(np.sum(w_sim))
    out["motor_work_from_applied_torque_J"] = float(np.sum(w_trap))
    ev = envelope_violation(tau, rate, float(vals["motor_stall_torque"][0]), float(vals["motor_no_load_speed"][0]),
                            float(vals["motor_power_limit"][0]))
    out.update({"speed_line_Nm": ev["speed_line_Nm"], "power_W": ev["power_W"],
                "max_driving_power_W": ev["max_driving_power_W"], "max_braking_power_W": ev["max_braking_power_W"],
                "max_joint_speed_rad_s": float(np.max(np.abs(rate))), "envelope_applies": ocp.actuator.envelope})
    return out


def verify(ocp, z, predicted_apex: float, *, rtol: float = 1e-9, stiffness_factors=(0.5, 2.0),
           progress: bool = False) -> dict:
    """Re-simulate ``z`` (see the module docstring); returns a JSON-ready dict: ``metrics`` (the re-simulated
    jump), ``apex_rise_m``, ``apex_error_rel`` against ``predicted_apex``, ``samples`` (bounds and envelope at
    every output sample), ``power_balance_relative`` and ``contact_stiffness`` (one row per factor)."""
    res, m, _ = resimulate(ocp, z, rtol=rtol, progress=progress)
    h = float(m["apex_rise_m"])
    out = {"rtol": rtol, "apex_rise_m": h, "apex_error_rel": (h - predicted_apex) / abs(predicted_apex)
           if predicted_apex else None, "apex_reached": bool(m.get("apex_reached")),
           "power_balance_relative": float(res.power_balance_relative),
           "power_balance_residual_J": float(res.power_balance_residual_J),
           "samples": _sample_checks(ocp, res), "metrics": m}
    rows = []
    for f in stiffness_factors or ():
        _, mf, _ = resimulate(ocp, z, _scaled(ocp, f), rtol=max(rtol, 1e-8), progress=progress)
        rows.append({"factor": float(f), "parameters": list(CONTACT_STIFFNESSES), "apex_rise_m": mf["apex_rise_m"],
                     "change_rel": mf["apex_rise_m"] / h - 1 if h else None})
    out["contact_stiffness"] = rows
    return out


def traces(ocp, z, *, rtol: float = 1e-8, dt_out: float = 5e-4) -> dict:
    """Re-simulated trajectories of the jumping pair for figures (up to the apex): ``t_s``, ``torque_Nm`` (applied),
    ``commanded_torque_Nm``,
    ``joint_angle_rad``, ``joint_speed_rad_s`` (α̇), ``motor_power_W`` (``−τ α̇``, > 0 driving), ``com_m``
    and ``release_s``."""
    r, m, _ = resimulate(ocp, z, rtol=rtol, dt_out=dt_out)
    pair = list(ocp.pair)
    cmd, tau, rate = (a[:, pair] for a in applied(ocp, r))
    return {"t_s": r.t, "torque_Nm": tau, "commanded_torque_Nm": cmd, "joint_angle_rad": r.joint_angles[:, pair],
            "joint_speed_rad_s": rate, "motor_power_W": -tau * rate, "com_m": r.com,
            "release_s": ocp.profile.wind_up_time(z, ocp.T_max), "apex_rise_m": m["apex_rise_m"],
            "rest_com_height_m": float(ocp.com_rest[2])}
