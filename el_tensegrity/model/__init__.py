"""Layer 3 — the symbolic model: one Lagrangian, equations of motion by automatic differentiation.

Owns the node-coordinate kinematics, the inertia (constant mass matrix), every energy, dissipation and
contact term, the constraint elimination and the named CasADi Functions of a built :class:`Model`
(:func:`build_model`).  Equations, conventions and the Function list: ``docs/model.md``.

Modules: ``kinematics`` (symbols q, v, u, p; α, φ, joint positions, cable lengths and rates) ·
``inertia`` (mass blocks, M, T, COM, momentum) · ``cables`` (the tension-only cable law) · ``contact``
(ground and member-contact laws, segment distance) · ``energies`` (one function per potential term) ·
``dissipation`` (one function per dissipation mechanism; damping parameters) · ``motors`` (virtual work of
the joint torques) · ``constraints`` (rigid members, Baumgarte, closed-form multipliers) · ``assemble``
(:class:`Model`, :func:`build_model`, the named Functions) · ``configuration`` (reference shape,
projection; NumPy) · ``symbolic`` (AD-safe scalar helpers) · ``options`` (fidelity, cable law).

May import: :mod:`el_tensegrity.topology`, :mod:`el_tensegrity.params`.  Never NumPy-only numerics of
higher layers, never plotting.
"""

from .assemble import (DAMPING_PARAMETERS, DISSIPATION_TERMS, ENERGY_TERMS, STRUCTURAL_DAMPING,  # noqa: F401
                       Model, build_model)
from .dissipation import scale_damping  # noqa: F401
from .options import CABLE_LAWS, FIDELITIES, check_option  # noqa: F401

__all__ = ["Model", "build_model", "ENERGY_TERMS", "DISSIPATION_TERMS", "DAMPING_PARAMETERS", "STRUCTURAL_DAMPING",
           "scale_damping", "FIDELITIES", "CABLE_LAWS", "check_option"]
