r"""Dynamic studies (report ch. 3): the simulated jump as a sweep function, and damping as ratios.

* :class:`JumpSpec` — a picklable ``Params -> dict`` for :func:`~el_tensegrity.studies.sweep.sweep`: the
  rest state on ``face``, the standard protocol (torque 0 → τ on the jumping pair over ``ramp`` s, hold
  ``hold`` s, release, ``after_release`` s more) and the jump's figures (:func:`jump_record`, the
  one-flight metrics of ``el-tensegrity jump``): apex COM rise, clearance, flight time, horizontal COM
  distances at the apex and at landing, the energy stored before the release U (torsion + cables), the
  efficiency η = m g h_apex / U, the energy dissipated by each mechanism up to the take-off and the power
  balance.
* :func:`critical_damping` — the report gives damping as dimensionless ratios (sec. 3.2.5, 1 = critical,
  fig. 3.8).  Critical for a member is defined on the member's own coordinate — a cable's length ``ℓ``, a
  joint's angle ``α`` — as a single-degree-of-freedom oscillator: stiffness ``k`` (or ``κ``) and the
  effective mass (inertia) of that coordinate with every other degree of freedom free,

      1 / m_eff = ∇sᵀ P ∇s,   P = M⁻¹ − M⁻¹Jᵀ(J M⁻¹ Jᵀ)⁻¹ J M⁻¹,

  the mobility of the constrained system (``M`` the mass matrix, ``J`` the rigid half-bar constraint
  Jacobian, ``∇s`` the gradient of the coordinate), evaluated in the undeformed configuration.  Then
  ``c_crit = 2 √(k m_eff)`` (:func:`~el_tensegrity.params.damping_from_ratio` with ζ = 1).  This is the
  reduced mass of the cable's two end nodes when those are free point masses, and it accounts for how the
  legs' masses are really distributed otherwise.  The two leg models differ most in the joint: a
  ``lumped`` leg carries its mass on the line between its end nodes, so folding it moves little mass
  (small ``I_eff``), while a ``jointed`` leg swings its motor and battery, 2 cm from the joint, sideways.
* :func:`params_with_damping_ratios` — a :class:`~el_tensegrity.params.Params` with the cable and/or joint
  damping set from ratios (the mean critical value over the members; the spread is reported by
  :func:`critical_damping`).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import casadi as ca
import numpy as np

from ..model import FIDELITIES, check_option
from ..model.dissipation import DAMPING_PARAMETERS, STRUCTURAL_DAMPING
from ..params import Params, damping_from_ratio, preset
from ..scenarios.jumps import jump_actuation, jump_metrics, rest_state
from ..sim.simulate import simulate
from ..topology import DEFAULT_FACE

__all__ = ["JumpSpec", "jump_record", "critical_damping", "params_with_damping_ratios", "ground_model"]

_MODELS: dict = {}


def ground_model(fidelity: str):
    """The icosahedron's model with ground and member contact, built once per process (sweep and
    Monte-Carlo workers share it; a forked worker inherits the parent's)."""
    if fidelity not in _MODELS:
        from ..model import build_model
        from ..topology import icosahedron

        _MODELS[fidelity] = build_model(icosahedron(), fidelity, ground=True)
    return _MODELS[fidelity]


@dataclass(frozen=True)
class JumpSpec:
    """Picklable description of one simulated jump: ``spec(params) -> dict`` (module docstring).

    ``torque`` None means ``params.motor_torque_Nm``.  The default protocol is the standard jump (ramp
    0.5 s, hold 1 s, 1 s after the release)."""

    base: Params | None = None
    fidelity: str = "jointed"
    face: tuple = DEFAULT_FACE
    torque: float | None = None
    ramp: float = 0.5
    hold: float = 1.0
    after_release: float = 1.0
    rtol: float = 1e-6
    atol: float = 1e-9

    def __post_init__(self):
        check_option("fidelity", self.fidelity, FIDELITIES)
        for nm in ("ramp", "hold", "after_release", "rtol", "atol"):
            v = getattr(self, nm)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0 and (v > 0 or nm in ("hold",))):
                raise ValueError(f"{nm} = {v!r} is not allowed: must be a finite number > 0")
        object.__setattr__(self, "face", tuple(int(i) for i in self.face))

    def base_params(self) -> Params:
        return self.base if self.base is not None else preset("optimal")

    def warm(self) -> None:
        """Build the model in this process (forked workers inherit it)."""
        ground_model(self.fidelity)

    def __call__(self, params: Params) -> dict:
        t0 = time.perf_counter()
        model = ground_model(self.fidelity)
        p = model.parameters(params)
        tau = float(params.motor_torque_Nm if self.torque is None else self.torque)
        # the equilibrium does not depend on damping: settle with the preset's structural damping (the rest
        # state's settle multiplies it by 10; a heavily overdamped design would creep for many seconds)
        x0 = rest_state(model, _settle_vector(model, p), self.face)
        act, t_rel = jump_actuation(model, self.face, tau, self.ramp, self.hold)  # hold 0: report sec. 4.4
        res = simulate(model, p, x0, act, (0.0, t_rel + self.after_release), rtol=self.rtol, atol=self.atol)
        return jump_record(model, p, res, t_rel, {"torque_Nm": tau, "wall_time_s": time.perf_counter() - t0})

    def __repr__(self) -> str:
        return (f"JumpSpec(fidelity={self.fidelity!r}, face={self.face}, torque={self.torque!r}, ramp={self.ramp}, "
                f"hold={self.hold}, after_release={self.after_release})")


def _settle_vector(model, p):
    """``p`` with the structural damping (cables, joints, roll) of the default preset."""
    ref = model.parameters(preset("optimal"))
    p = p.copy()
    for mech in STRUCTURAL_DAMPING:
        sl = model.layout.slice(DAMPING_PARAMETERS[mech])
        p[sl] = ref[sl]
    return p


def jump_record(model, p, res, t_release: float, extra: dict | None = None) -> dict:
    """The figures of one jump (module docstring) from its :class:`~el_tensegrity.sim.SimulationResult`, as a
    flat record for sweep tables.

    Apex, clearance, flight, distances, take-off velocity, the stored energy ``U`` (torsion + cables, eq
    2.15–2.17) and the efficiency are those of :func:`el_tensegrity.scenarios.metrics.jump_metrics` — the
    definitions of ``el-tensegrity jump`` (the one-flight rule) — from the first sample (the robot at rest).
    Added for the energy analysis: ``potential_rise_J`` (the rise of every potential term up to the release:
    what the motors stored less what was dissipated, gravity and contact included), the kinetic energy at
    the take-off (total and the COM's) and what each mechanism dissipated from the release to the take-off.
    Unlanded flights and missing take-offs give NaN (not None) so the record stays numeric."""
    m = jump_metrics(model, p, res, None, t_release)
    k_rel = int(np.searchsorted(res.t, t_release))
    V = res.energy["total"] - res.energy["kinetic"]
    nan = lambda v: math.nan if v is None else float(v)  # noqa: E731
    rec = {"rest_com_height_m": m["rest_com_height_m"], "took_off": m["took_off"],
           "power_balance_relative": m["power_balance_relative"], "motor_work_J": m["motor_work_J"],
           "n_steps": m["n_steps"], "stored_energy_J": m["stored_energy_J"],
           "potential_rise_J": float(V[k_rel] - V[0]),
           "apex_com_height_m": m["apex_com_height_m"], "apex_rise_m": m["apex_rise_m"],
           "clearance_m": m["clearance_m"], "flight_time_s": nan(m["flight_time_s"]),
           "distance_apex_m": nan(m["distance_apex_m"]), "distance_landing_m": nan(m["distance_landing_m"]),
           "efficiency": nan(m["efficiency"]), "bounces": len(m["bounces"])}
    if m["took_off"]:
        t_to = m["take_off_time_s"]
        rec["take_off_time_s"] = t_to
        rec["take_off_speed_m_s"] = m["take_off_speed_m_s"]
        rec["take_off_angle_deg"] = m["take_off_angle_deg"]
        to = m["budget"]["take_off"]
        rec["kinetic_at_take_off_J"] = float(np.interp(t_to, res.t, res.energy["kinetic"]))
        rec["com_kinetic_at_take_off_J"] = 0.5 * m["mass_kg"] * m["take_off_speed_m_s"] ** 2
        rel = m["budget"].get("release")
        rec.update({f"dissipated_to_take_off_{k}_J": float(v - (rel["dissipated_J"][k] if rel else 0.0))
                    for k, v in to["dissipated_J"].items()})
    rec.update(extra or {})
    return rec


# ------------------------------------------------------------------------------------------------ damping
def critical_damping(model, params) -> dict:
    """Effective masses and critical damping of every cable and joint (module docstring).

    Returns ``{"cable_m_eff_kg", "cable_c_crit_Ns_per_m", "joint_I_eff_kgm2", "joint_c_crit_Nms_per_rad"}``
    (arrays, one entry per member) and the means ``cable_c_crit``, ``joint_c_crit``."""
    p = model.parameters(params) if isinstance(params, Params) else np.asarray(params, float).ravel()
    q0 = model.reference_configuration(p)
    M = np.asarray(model.functions["mass_matrix"](p).full())
    Minv = np.linalg.inv(M)
    J = np.asarray(model.functions["constraint_jacobian"](q0, p).full())
    if J.size:
        MJ = Minv @ J.T
        P = Minv - MJ @ np.linalg.solve(J @ MJ, MJ.T)
    else:
        P = Minv
    grads = ca.Function("member_coordinate_gradients", [model.q, model.p],
                        [ca.jacobian(model.cable_state.length, model.q), ca.jacobian(model.alpha, model.q)],
                        ["q", "p"], ["dl_dq", "dalpha_dq"])
    Gl, Ga = (np.asarray(a.full()) for a in grads(q0, p))
    m_eff = 1.0 / np.einsum("ij,jk,ik->i", Gl, P, Gl)
    I_eff = 1.0 / np.einsum("ij,jk,ik->i", Ga, P, Ga)
    k = p[model.layout.slice("cable_stiffness")]
    kappa = p[model.layout.slice("joint_stiffness")]
    c_cable = np.array([damping_from_ratio(1.0, float(kk), float(mm)) for kk, mm in zip(k, m_eff)])
    c_joint = np.array([damping_from_ratio(1.0, float(kk), float(ii)) for kk, ii in zip(kappa, I_eff)])
    return {"cable_m_eff_kg": m_eff, "cable_c_crit_Ns_per_m": c_cable, "joint_I_eff_kgm2": I_eff,
            "joint_c_crit_Nms_per_rad": c_joint, "cable_c_crit": float(c_cable.mean()),
            "joint_c_crit": float(c_joint.mean())}


def params_with_damping_ratios(model, params: Params, *, cable: float | None = None,
                               joint: float | None = None) -> Params:
    """``params`` with ``cable_damping_Ns_per_m = cable × c_crit`` and/or ``joint_damping_Nms_per_rad =
    joint × c_crit`` (mean critical values of :func:`critical_damping` for ``params``)."""
    for nm, z in (("cable", cable), ("joint", joint)):
        if z is not None and not (isinstance(z, (int, float)) and math.isfinite(z) and z >= 0):
            raise ValueError(f"{nm} = {z!r} is not allowed: a damping ratio must be a finite number >= 0")
    cd = critical_damping(model, params)
    ch = {}
    if cable is not None:
        ch["cable_damping_Ns_per_m"] = float(cable) * cd["cable_c_crit"]
    if joint is not None:
        ch["joint_damping_Nms_per_rad"] = float(joint) * cd["joint_c_crit"]
    return params.replace(**ch) if ch else params
