r"""The potential energy, one function per term: ``V = Σ_term V_term`` (J).

Each function takes the model's :class:`~el_tensegrity.model.kinematics.Kinematics` (or the state of the
members it acts on) and the parameter accessor ``par`` and returns a scalar SX expression in ``q`` and
``p``.  :data:`POTENTIAL_TERMS` lists them in the order of the outputs of the ``energy`` Function (after
``kinetic``).  To add a term: write its function here (docstring: equation, units, source), add its name
to :data:`POTENTIAL_TERMS` and one line to ``Model._potentials`` (:mod:`el_tensegrity.model.assemble`).
A term that is 0 for a model (no roll angle in ``lumped``, no ground) is ``SX(0)`` there.

Terms and sources
-----------------
==================  ======================================================  ================================
term                energy                                                  source
==================  ======================================================  ================================
``gravity``         ``g Σ_i m_i z_i`` (m_i: row sums of M̃)                  report eq 5.5
``cable``           ``½ Σ k [d − l₀]₊²`` (tension only)                     report eq 2.2, 5.6–5.7
``torsion``         ``½ Σ κ (α_r − α)²``                                    report eq 2.9, 5.8
``barrier``         ``E₀ Σ [exp(p(α − α_max)) + exp(p(α_min − α))]``        report eq 6.1, written in α
``roll``            ``½ Σ k_φ φ²`` (``jointed`` only)                       this project (not in the report)
``ground``          ``Σ_i k_g δ_i^{n+1}/(n+1)``, δ = max(−z, 0)             this project's contact law
``member_contact``  ``½ k_m Σ_pairs [2r − d]₊²``                            this project (not in the report)
==================  ======================================================  ================================
"""

from __future__ import annotations

import casadi as ca

from . import symbolic as sym
from .cables import CableState
from .contact import GroundContact, MemberContact, contact_power
from .kinematics import Kinematics, ParameterSymbols

__all__ = ["POTENTIAL_TERMS", "gravity", "cable", "torsion", "barrier", "roll", "ground", "member_contact"]

#: The potential terms in the order of the ``energy`` Function's outputs (after ``kinetic``).
POTENTIAL_TERMS = ("gravity", "cable", "torsion", "barrier", "roll", "ground", "member_contact")


def gravity(kin: Kinematics, par: ParameterSymbols, mass_weights: ca.SX) -> ca.SX:
    """Gravity along −z (report eq 5.5, ``V_g = −gᵀ G q``): ``V = g Σ_i m_i z_i`` (J).

    ``m_i`` are the row sums of the node-level mass matrix M̃ (:class:`~el_tensegrity.model.inertia.Inertia`),
    exact for rods and point masses; ``g = gravity`` (m/s², a magnitude ≥ 0).
    """
    return par("gravity") * ca.dot(mass_weights, kin.heights)


def cable(cables: CableState, par: ParameterSymbols) -> ca.SX:
    """Elastic energy of the tension-only cables (report eq 2.2; eq 5.6–5.7 in node coordinates):
    ``V = ½ Σ_c k_c [d_c − l₀_c]₊²`` (J), ``[·]₊`` exact or softplus (:mod:`el_tensegrity.model.cables`)."""
    return 0.5 * ca.dot(par("cable_stiffness"), cables.stretch ** 2)


def torsion(kin: Kinematics, par: ParameterSymbols) -> ca.SX:
    """Torsion springs at the joints (report eq 2.9, 5.8): ``V = ½ Σ_k κ_k (α_r,k − α_k)²`` (J), α the
    interior joint angle (rad)."""
    return 0.5 * ca.dot(par("joint_stiffness"), (par("rest_angle") - kin.alpha) ** 2)


def barrier(kin: Kinematics, par: ParameterSymbols):
    """Joint-limit barrier (report eq 6.1, there in the squared end-node distance; here in the joint
    angle): ``V = E₀ Σ_k [exp(p(α_k − α_max)) + exp(p(α_min − α_k))]`` (J), exponents capped at 600
    (:func:`~el_tensegrity.model.symbolic.exp_clamped`).  0 for a topology without legs."""
    if not kin.nu:
        return 0
    steep, scale = par("limit_steepness"), par("limit_energy")
    return scale * ca.sum1(sym.exp_clamped(steep * (kin.alpha - par("joint_max")))
                           + sym.exp_clamped(steep * (par("joint_min") - kin.alpha)))


def roll(kin: Kinematics, par: ParameterSymbols) -> ca.SX:
    """Roll spring of the bend plane (``jointed`` only): ``V = ½ Σ_k k_φ,k φ_k²`` (J), φ the roll angle of
    :mod:`~el_tensegrity.model.kinematics`.

    Not in the report: its Simulink models hold the joint in the plane of the leg and its parallel partner,
    its Simscape legs roll freely about their axis, resisted only by the cable attachment offsets (report
    sec. 4.3).  This spring is this project's model of that resistance (``roll_stiffness`` 0 = free roll).
    """
    if kin.fidelity != "jointed" or not kin.nu:
        return ca.SX(0)
    return 0.5 * ca.dot(par("roll_stiffness"), kin.phi ** 2)


def ground(contact: GroundContact, par: ParameterSymbols) -> ca.SX:
    """Elastic energy of the ground contact: ``V = k_g/(n+1) Σ_i δ_i^{n+1}`` (J), δ = max(−z, 0), whose
    force is the elastic part ``k_g δⁿ`` of the Hunt–Crossley normal force (:mod:`~el_tensegrity.model.contact`).

    This project's contact law: the report bounds z ≥ 0 by integrator limits (sec. 3.1.3) and uses
    Simscape's plane contact (sec. 4.1); it states no normal-force law.
    """
    n = par("ground_exponent")
    return par("ground_stiffness") / (n + 1) * ca.sum1(contact_power(contact.depth, n + 1))


def member_contact(members: MemberContact, par: ParameterSymbols) -> ca.SX:
    """Penalty energy of member–member contact: ``V = ½ k_m Σ_pairs [2r − d]₊²`` (J), d the closest-point
    distance of two solid segments of radius r (:mod:`~el_tensegrity.model.contact`).

    Not in the report (it has no contact between members); this project's addition.
    """
    if not members.pairs:
        return ca.SX(0)
    return 0.5 * par("member_contact_stiffness") * ca.sumsqr(members.penetration)
