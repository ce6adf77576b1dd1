r"""The joint motors: generalised force by virtual work, the power each motor delivers, and (optionally)
the DC gear-motor envelope written into the dynamics.

A torque ``τ_k`` (N·m) about leg k's joint, **positive closing the joint** (decreasing α_k), does the
virtual work ``δW = −τ_k δα_k``, so its generalised force is ``Q_u = −(∂α/∂q)ᵀ τ`` and the power it
delivers to the structure is ``P_k = −τ_k α̇_k`` (W; > 0 while the joint moves the way the torque turns
it, e.g. a positive torque on a closing joint).  Report eq 2.10 is the same torque written as a force on
the end nodes.

**Applied torque.**  By default (``build_model(motor_envelope=False)``) the applied torque *is* the input:
``τ = u``, an ideal torque source, and the model's graph is the one it always was.  With
``motor_envelope=True`` the input ``u`` is the *commanded* torque and the motor applies

    τ = min(max(u, τ_lo(s)), τ_hi(s)),       s = −α̇  (closing speed, rad/s),

    τ_hi(s) = min(τ_stall · [1 − [s]₊/ω₀]₊,  P_max/√(s² + ε²)),
    τ_lo(s) = −min(τ_stall · [1 − [−s]₊/ω₀]₊, P_max/√(s² + ε²)),

the commanded torque clipped to the DC gear-motor envelope at the present joint speed: the torque–speed line
in the driving quadrant (``τ s > 0``; the back-EMF leaves less current as the motor speeds up, none above the
no-load speed ω₀), ``|τ| ≤ τ_stall`` when braking, and the power bound ``|τ s| ≤ P_max`` in both quadrants
(``ε = 10⁻³ rad/s`` only keeps the power term finite at ``s = 0``; it makes the bound tighter by a relative
``ε²/2s²``, never looser).  The envelope values are the runtime parameters ``motor_stall_torque``,
``motor_no_load_speed`` and ``motor_power_limit``.  τ is continuous and piecewise smooth (Lipschitz) in ``u``
and ``x``; ``τ_lo ≤ 0 ≤ τ_hi``, so ``|τ| ≤ |u|`` with the sign of ``u``, and ``u = 0`` applies nothing.
The motor then *physically cannot* leave its envelope, at every instant of any integration — the
constraint holds at every integrator step by construction — and force, power and the power balance use the
applied τ, so the motor work is the work of the torque actually applied.
"""

from __future__ import annotations

import casadi as ca

from .kinematics import Kinematics, empty

__all__ = ["ENVELOPE_EPS", "applied_torque", "saturate", "motor_force", "motor_power"]

#: Regularisation (rad/s) of ``|s|`` in the power bound ``P_max/√(s² + ε²)``.
ENVELOPE_EPS = 1e-3


def saturate(u, s, tau_stall, omega0, p_max):
    """The applied torque ``τ`` (N·m) of a commanded torque ``u`` at closing speed ``s = −α̇`` (rad/s) for the
    envelope ``(τ_stall N·m, ω₀ rad/s, P_max W)`` — the equations of the module docstring.  CasADi or numeric
    arguments (elementwise; numeric ones give a ``casadi.DM``)."""
    pw = p_max / ca.sqrt(s ** 2 + ENVELOPE_EPS ** 2)
    hi = ca.fmin(tau_stall * ca.fmax(1 - ca.fmax(s, 0) / omega0, 0), pw)
    lo = -ca.fmin(tau_stall * ca.fmax(1 - ca.fmax(-s, 0) / omega0, 0), pw)
    return ca.fmin(ca.fmax(u, lo), hi)


def applied_torque(kin: Kinematics, envelope: bool = False) -> ca.SX:
    """The torque every motor applies (N·m, one per leg): ``u`` itself, or with ``envelope`` the commanded
    ``u`` clipped to the motor envelope at the joint's speed (:func:`saturate`)."""
    if not envelope or not kin.nu:
        return kin.u
    par = kin.par
    return saturate(kin.u, -kin.alpha_rate, par("motor_stall_torque"), par("motor_no_load_speed"),
                    par("motor_power_limit"))


def motor_force(kin: Kinematics, tau=None) -> ca.SX:
    """``Q_u = −(∂α/∂q)ᵀ τ`` (N) for the applied torques ``tau`` (default ``u``), zero without legs."""
    tau = kin.u if tau is None else tau
    return -ca.mtimes(ca.jacobian(kin.alpha, kin.q).T, tau) if kin.nu else ca.SX.zeros(kin.nq)


def motor_power(kin: Kinematics, tau=None) -> ca.SX:
    """``P_k = −τ_k α̇_k`` (W), one per leg, for the applied torques ``tau`` (default ``u``)."""
    tau = kin.u if tau is None else tau
    return -tau * kin.alpha_rate if kin.nu else empty()
