"""Layer 8 — scenarios: what users run — rest on a face, the drop, the standard and release jumps.

Each scenario returns ``(SimulationResult, metrics)`` with JSON-ready metrics; :func:`jump` (``et.jump``)
returns a :class:`JumpResult` (simulation, figures, protocol).  Every jump figure is computed by
:mod:`el_tensegrity.scenarios.metrics` (the one-flight rule, energy budgets).  Controllers' multi-jump
runs join here.

May import: :mod:`el_tensegrity.sim`, :mod:`el_tensegrity.statics`, :mod:`el_tensegrity.control` and below.
"""

from . import metrics  # noqa: F401
from .jump import (JumpResult, JumpTrajectory, format_jump_table, jump, load_trajectory,  # noqa: F401
                   read_torque_profile, save_trajectory, static_estimate)
from .jumps import *  # noqa: F401,F403
from .jumps import __all__ as _jumps_all, check_torque  # noqa: F401
from .metrics import MIN_FLIGHT_S, airborne_phases  # noqa: F401

__all__ = list(_jumps_all) + ["jump", "JumpResult", "JumpTrajectory", "format_jump_table", "load_trajectory",
                              "read_torque_profile", "save_trajectory", "static_estimate", "metrics",
                              "MIN_FLIGHT_S", "airborne_phases"]
