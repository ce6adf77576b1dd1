"""Layer 11 — co-design: the robot's design (springs, cables, mass placement, leg length, motors) optimised
together with its jump protocol, with the apex gradient w.r.t. the design from the IDAS sensitivities of the
integrator layer (every design variable is an entry of the runtime parameter vector ``p``).

May import: :mod:`el_tensegrity.ocp`, :mod:`el_tensegrity.studies` and below.  See docs/co_design.md.
"""

from .design import *  # noqa: F401,F403
from .evaluate import *  # noqa: F401,F403
from . import design as _design, evaluate as _evaluate

__all__ = list(_design.__all__) + list(_evaluate.__all__)
