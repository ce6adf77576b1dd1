"""Layer 8 — scenarios: what users run — rest on a face, the drop, the standard and release jumps.

Each scenario returns ``(SimulationResult, metrics)`` with JSON-ready metrics.  Controllers' multi-jump
runs join here.

May import: :mod:`el_tensegrity.sim`, :mod:`el_tensegrity.statics`, :mod:`el_tensegrity.control` and below.
"""

from .jumps import *  # noqa: F401,F403
from .jumps import __all__, check_torque  # noqa: F401
