r"""The joint motors: generalised force by virtual work and the power each motor delivers.

A torque ``u_k`` (N·m) about leg k's joint, **positive closing the joint** (decreasing α_k), does the
virtual work ``δW = −u_k δα_k``, so its generalised force is ``Q_u = −(∂α/∂q)ᵀ u`` and the power it
delivers to the structure is ``P_k = −u_k α̇_k`` (W; > 0 while the joint moves the way the torque turns
it, e.g. a positive torque on a closing joint).  Report eq 2.10 is the same torque written as a force on
the end nodes.
"""

from __future__ import annotations

import casadi as ca

from .kinematics import Kinematics, empty

__all__ = ["motor_force", "motor_power"]


def motor_force(kin: Kinematics) -> ca.SX:
    """``Q_u = −(∂α/∂q)ᵀ u`` (N), zero for a topology without legs."""
    return -ca.mtimes(ca.jacobian(kin.alpha, kin.q).T, kin.u) if kin.nu else ca.SX.zeros(kin.nq)


def motor_power(kin: Kinematics) -> ca.SX:
    """``P_k = −u_k α̇_k`` (W), one per leg."""
    return -kin.u * kin.alpha_rate if kin.nu else empty()
