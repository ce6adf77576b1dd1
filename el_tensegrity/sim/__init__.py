"""Layer 6 — simulation: SUNDIALS integrators on the (compiled) model, events, power balance.

Owns :func:`~el_tensegrity.sim.simulate.simulate` (chunked IDAS with dense output, event location, stop at
an event, power-balance quadratures), the plain ODE integration used by model-level checks
(:mod:`~el_tensegrity.sim.integrate`) and, as the public layer an optimiser or a controller calls, the
integrator Functions and event guards.

May import: :mod:`el_tensegrity.model`, :mod:`el_tensegrity.codegen`, :mod:`el_tensegrity.control`
(torque profiles), :mod:`el_tensegrity.params`, :mod:`el_tensegrity.topology`.
"""

from ..control.actuation import PiecewiseLinear, piecewise_constant  # noqa: F401
from .integrate import IntegrationError, Trajectory, energy_check, integrate  # noqa: F401
from .simulate import (EVENT_KINDS, PowerBalanceWarning, SimulationError, SimulationResult,  # noqa: F401
                       model_functions_for, simulate)

__all__ = ["simulate", "SimulationResult", "SimulationError", "PowerBalanceWarning", "EVENT_KINDS",
           "PiecewiseLinear", "piecewise_constant", "model_functions_for", "integrate", "energy_check",
           "IntegrationError", "Trajectory"]
