r"""Dissipative generalised forces, one function per mechanism, and the damping parameters behind them.

Each function returns a :class:`Dissipation`: the generalised force ``Q`` (N, in q) that enters
``M q̈ = f + Jᵀλ`` and the power it dissipates, ``P = −Q·v ≥ 0`` (W).  :data:`DISSIPATION_TERMS` lists the
mechanisms in the order of the outputs of the ``dissipation`` Function.  To add one: write its function
here, add its name to :data:`DISSIPATION_TERMS` (and its damping coefficient to
:data:`DAMPING_PARAMETERS` if it has one) and one line to ``Model._dissipation``
(:mod:`el_tensegrity.model.assemble`).

Rayleigh dissipation (report sec. 3.1.2)
----------------------------------------
``D = ½ Σ_c c_c H(d_c − l₀_c) ḋ_c² + ½ Σ_k c_t,k α̇_k² + ½ Σ_k c_φ,k φ̇_k²`` with ``Q = −∂D/∂q̇`` and
``P = 2D`` (D is quadratic in q̇):

* ``cable_damping`` — along each cable while it is taut (report eq 3.1);
* ``joint_damping`` — on the joint angle (report eq 3.2, there as a force on the end nodes);
* ``roll_damping`` — on the roll angle of the bend plane (this project's addition, like the roll spring).

Contact (this project's contact laws, :mod:`el_tensegrity.model.contact`)
-------------------------------------------------------------------------
* ``ground_damping`` — the Hunt–Crossley damping ``F_n − k_g δⁿ`` along +z on every node in contact;
* ``friction`` — regularised Coulomb–Stribeck friction (report eq 3.3–3.6) on every node in contact:
  ``F_t = −μ(|v_T|) F_n v_T / sqrt(|v_T|² + v_reg²)``, ``μ = μ_k + (μ_s − μ_k) exp(−(|v_T|/v_S)^δσ)``,
  ``|v_T|`` regularised by ε_L;
* ``member_damping`` — the damped part of the member–member normal forces (not in the report).
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from . import symbolic as sym
from .cables import CableState
from .contact import GroundContact, MemberContact
from .kinematics import Kinematics, ParameterSymbols

__all__ = ["DISSIPATION_TERMS", "DAMPING_PARAMETERS", "STRUCTURAL_DAMPING", "Dissipation", "cable_damping",
           "joint_damping", "roll_damping", "ground_damping", "friction", "member_damping", "absent",
           "scale_damping"]

#: The dissipation mechanisms in the order of the ``dissipation`` Function's outputs.
DISSIPATION_TERMS = ("cable_damping", "joint_damping", "roll_damping", "ground_damping", "friction",
                     "member_damping")

#: Mechanism → the parameter-vector entry of its damping coefficient (zero it and the mechanism dissipates
#: nothing).  Friction has no damping coefficient (it scales with the normal force through μ_s, μ_k) and is
#: not listed.
DAMPING_PARAMETERS = {
    "cable_damping": "cable_damping",
    "joint_damping": "joint_damping",
    "roll_damping": "roll_damping",
    "ground_damping": "ground_damping",
    "member_damping": "member_contact_damping",
}

#: The structure's internal damping (cables and joints), as opposed to the contact laws' damping.
STRUCTURAL_DAMPING = ("cable_damping", "joint_damping", "roll_damping")


@dataclass
class Dissipation:
    """A dissipative generalised force ``force`` (SX, nq) and its dissipated power ``power`` (W, scalar);
    ``rayleigh`` is the Rayleigh function D (J/s) when the force is ``−∂D/∂q̇``, else None."""

    force: ca.SX
    power: ca.SX
    rayleigh: ca.SX | None = None


def _rayleigh(D, v) -> Dissipation:
    return Dissipation(-ca.gradient(D, v), 2 * D, D)


def _force(Q, v) -> Dissipation:
    return Dissipation(Q, -ca.dot(Q, v))


def absent(kin: Kinematics) -> Dissipation:
    """A mechanism absent from this model (no ground, no member pairs): zero force, zero power."""
    return _force(ca.SX.zeros(kin.nq), kin.v)


def cable_damping(kin: Kinematics, par: ParameterSymbols, cables: CableState) -> Dissipation:
    """Cable damping while taut (report eq 3.1): ``D = ½ Σ_c c_c H(d_c − l₀_c) ḋ_c²``."""
    return _rayleigh(0.5 * ca.dot(par("cable_damping") * cables.taut, cables.rate ** 2), kin.v)


def joint_damping(kin: Kinematics, par: ParameterSymbols) -> Dissipation:
    """Joint bending damping (report eq 3.2): ``D = ½ Σ_k c_t,k α̇_k²``."""
    return _rayleigh(0.5 * ca.dot(par("joint_damping"), kin.alpha_rate ** 2), kin.v)


def roll_damping(kin: Kinematics, par: ParameterSymbols) -> Dissipation:
    """Roll damping of the bend plane (``jointed`` only; this project's addition, not in the report):
    ``D = ½ Σ_k c_φ,k φ̇_k²``."""
    D = 0.5 * ca.dot(par("roll_damping"), kin.phi_rate ** 2) if kin.phi.numel() else ca.SX(0)
    return _rayleigh(D, kin.v)


def ground_damping(kin: Kinematics, ground: GroundContact) -> Dissipation:
    """Hunt–Crossley damping of the ground: ``Q_z,i = F_n,i − k_g δ_i^n`` on every node (see
    :mod:`~el_tensegrity.model.contact`)."""
    Q = ca.SX.zeros(kin.nq)
    for i in range(kin.n_nodes):
        Q[3 * i + 2] = ground.normal_force[i] - ground.elastic_force[i]
    return _force(Q, kin.v)


def friction(kin: Kinematics, par: ParameterSymbols, ground: GroundContact) -> Dissipation:
    """Regularised Coulomb–Stribeck friction (report eq 3.3–3.6, no viscous term) on every node:
    ``Q_xy,i = −μ(|v_T|) F_n,i v_T / sqrt(|v_T|² + v_reg²)`` with the Stribeck ``μ`` of the module
    docstring, ``|v_T| = sqrt(v_x² + v_y² + ε_L²)``."""
    v = kin.v
    Q = ca.SX.zeros(kin.nq)
    for i in range(kin.n_nodes):
        vx, vy = v[3 * i], v[3 * i + 1]
        fn = ground.normal_force[i]
        vt = ca.sqrt(vx * vx + vy * vy + sym.EPS_LENGTH ** 2)
        mu = par("mu_k") + (par("mu_s") - par("mu_k")) * ca.exp(
            -(vt / par("stribeck_velocity")) ** par("stribeck_exponent"))
        reg = ca.sqrt(vt * vt + par("friction_reg_velocity") ** 2)
        Q[3 * i] = -mu * fn * vx / reg
        Q[3 * i + 1] = -mu * fn * vy / reg
    return _force(Q, v)


def member_damping(kin: Kinematics, members: MemberContact) -> Dissipation:
    """Damping of member–member contact (not in the report): the damped part ``F_n − k_m δ`` of every pair's
    normal force, ``c_eff = c_m min(δ/(0.1 r), 1)``, applied at the closest points
    (:class:`~el_tensegrity.model.contact.MemberContact`)."""
    return _force(members.damping_force, kin.v)


# ------------------------------------------------------------------------------------------------ parameters
def scale_damping(layout, p, factor: float, mechanisms=None) -> np.ndarray:
    """Copy of the runtime parameter vector ``p`` with the damping coefficient of every mechanism in
    ``mechanisms`` (names of :data:`DAMPING_PARAMETERS`; default: all of them) multiplied by ``factor``
    (0 = undamped).  Unknown mechanisms raise a ``ValueError`` naming them."""
    mechanisms = tuple(DAMPING_PARAMETERS) if mechanisms is None else tuple(mechanisms)
    unknown = [m for m in mechanisms if m not in DAMPING_PARAMETERS]
    if unknown:
        raise ValueError(f"mechanisms = {unknown} is not allowed: choose from {list(DAMPING_PARAMETERS)} "
                         f"(friction has no damping coefficient)")
    factor = float(factor)
    if not np.isfinite(factor) or factor < 0:
        raise ValueError(f"factor = {factor!r} is not allowed: must be a finite number >= 0")
    vals = layout.unpack(p)
    for m in mechanisms:
        entry = DAMPING_PARAMETERS[m]
        vals[entry] = vals[entry] * factor
    return layout.pack(vals)
