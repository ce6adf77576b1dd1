"""Layer 5 — control: torque profiles (:mod:`~el_tensegrity.control.actuation`) and controllers.

A torque profile is data (knots and values) that integrators and optimisers read; a controller is a policy
``u = f(t, q, v)``.  Runs that execute them (jumps, multi-jump sequences) live in
:mod:`el_tensegrity.scenarios`.

May import: NumPy, :mod:`el_tensegrity.topology`, :mod:`el_tensegrity.model` (for state layouts).
"""

from .actuation import PARAMETERISATION_KINDS, PiecewiseLinear, TorqueParameterisation, piecewise_constant  # noqa: F401

__all__ = ["PiecewiseLinear", "piecewise_constant", "TorqueParameterisation", "PARAMETERISATION_KINDS"]
