"""Layer 6 — simulation: SUNDIALS integrators on the (compiled) model, events, power balance.

Owns the public integrator layer (:mod:`~el_tensegrity.sim.integrators`: named, differentiable CasADi
Functions ``F(x0, u, p, T)`` over a torque parameterisation, and the knot-interval integrators they are
made of), the event guards (:mod:`~el_tensegrity.sim.events`: CasADi Functions of ``(x, p)`` and the
take-off / apex / touch-down table), :func:`~el_tensegrity.sim.simulate.simulate` (chunked IDAS with dense
output, event location, stop at an event, power-balance quadratures) and the plain constant-torque
integration used by model-level checks (:mod:`~el_tensegrity.sim.integrate`), and the run bounds every
simulation obeys (:mod:`~el_tensegrity.sim.limits`: a step budget per simulated second, a wall-clock limit).  Everything CasADi builds
for a model is cached in one place (:mod:`~el_tensegrity.sim._cache`), weakly keyed by the model.

May import: :mod:`el_tensegrity.model`, :mod:`el_tensegrity.codegen`, :mod:`el_tensegrity.control`
(torque profiles), :mod:`el_tensegrity.params`, :mod:`el_tensegrity.topology`.
"""

from ..control.actuation import PiecewiseLinear, TorqueParameterisation, piecewise_constant  # noqa: F401
from ._cache import cache_info, clear_cache  # noqa: F401
from .events import EVENTS, GUARDS, Event, guard, guard_functions  # noqa: F401
from .integrate import IntegrationError, Trajectory, energy_check, integrate  # noqa: F401
from .limits import (RunLimitExceeded, StepBudgetExceeded, WallClockExceeded, run_limits,  # noqa: F401
                     DEFAULT_MAX_STEPS_PER_SECOND)
from .integrators import (ACCURACY, IntegratorOptions, IntervalIntegrator, integrator,  # noqa: F401
                          interval_integrator, model_functions_for, output_fractions)
from .simulate import (EVENT_KINDS, EVENT_LOCATIONS, PowerBalanceWarning, SimulationError,  # noqa: F401
                       SimulationResult, simulate)

__all__ = ["simulate", "EVENT_LOCATIONS", "ACCURACY", "SimulationResult", "SimulationError", "PowerBalanceWarning", "EVENT_KINDS",
           "PiecewiseLinear", "piecewise_constant", "TorqueParameterisation", "model_functions_for", "integrate",
           "energy_check", "IntegrationError", "Trajectory", "integrator", "IntegratorOptions",
           "IntervalIntegrator", "interval_integrator", "output_fractions", "EVENTS", "GUARDS", "Event", "guard",
           "guard_functions", "cache_info", "clear_cache", "RunLimitExceeded", "StepBudgetExceeded",
           "WallClockExceeded", "run_limits", "DEFAULT_MAX_STEPS_PER_SECOND"]
