"""Layer 3 — the symbolic model: one Lagrangian, equations of motion by automatic differentiation.

Owns the node-coordinate kinematics, the inertia (constant mass matrix), every energy, dissipation and
contact term, the constraint elimination and the named CasADi Functions of a built :class:`Model`
(:func:`build_model`).  Equations, conventions and the Function list: ``docs/model.md``.

May import: :mod:`el_tensegrity.topology`, :mod:`el_tensegrity.params`.  Never NumPy-only numerics of
higher layers, never plotting.
"""

from .assemble import DISSIPATION_TERMS, ENERGY_TERMS, Model, build_model  # noqa: F401
from .options import CABLE_LAWS, FIDELITIES, check_option  # noqa: F401

__all__ = ["Model", "build_model", "ENERGY_TERMS", "DISSIPATION_TERMS", "FIDELITIES", "CABLE_LAWS", "check_option"]
