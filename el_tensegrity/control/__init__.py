"""Layer 5 — control: torque profiles (:mod:`~el_tensegrity.control.actuation`) and controllers
(:mod:`~el_tensegrity.control.decision`: the report's decision-and-actuation controller).

A torque profile is data (knots and values) that integrators and optimisers read; a controller is a policy
``u = f(t, q, v)``.  Runs that execute them (jumps, multi-jump sequences) live in
:mod:`el_tensegrity.scenarios`.

May import: NumPy, :mod:`el_tensegrity.topology`, :mod:`el_tensegrity.model` (for state layouts).
"""

from .actuation import PARAMETERISATION_KINDS, PiecewiseLinear, TorqueParameterisation, piecewise_constant  # noqa: F401
from .decision import (MODES, ONE_LEG_RULES, Decision, DecisionController, StaticThresholds,  # noqa: F401
                       SupportFace, support_face)

__all__ = ["PiecewiseLinear", "piecewise_constant", "TorqueParameterisation", "PARAMETERISATION_KINDS",
           "DecisionController", "Decision", "StaticThresholds", "SupportFace", "support_face", "MODES",
           "ONE_LEG_RULES"]
