"""Layer 11 — co-design: the robot's design (springs, cables, mass placement, leg length, motors) optimised
together with its jump protocol, with the apex gradient w.r.t. the design from the IDAS sensitivities of the
integrator layer (every design variable is an entry of the runtime parameter vector ``p``).

Modules: :mod:`.design` (variables, bounds, mass model, d → Params → p), :mod:`.evaluate` (one design's
jump with exact gradients), :mod:`.constraints` (labelled groups), :mod:`.solve` (simultaneous, nested,
multi-start), :mod:`.design_profile` (the design and the OCP's torque knots in one NLP), :mod:`.verify` (tight re-simulation, contact robustness, rest-length Monte Carlo),
:mod:`.problem` (picklable factories).  May import :mod:`el_tensegrity.ocp`, :mod:`el_tensegrity.studies`
and below.  See docs/co_design.md.
"""

from . import constraints, design, design_profile, evaluate, problem, solve, verify  # noqa: F401
from .constraints import GROUPS, MotorEnvelope, check, gates, stack  # noqa: F401
from .design import *  # noqa: F401,F403
from .evaluate import *  # noqa: F401,F403
from .problem import make_evaluator, table22_starts  # noqa: F401
from .design_profile import design_and_profile  # noqa: F401
from .solve import CodesignResult, multistart, nested, simultaneous  # noqa: F401
from .verify import contact_robustness, resimulate, rest_length_montecarlo  # noqa: F401

__all__ = (list(design.__all__) + list(evaluate.__all__) +
           ["GROUPS", "MotorEnvelope", "check", "gates", "stack", "make_evaluator", "table22_starts",
            "CodesignResult", "multistart", "nested", "simultaneous", "design_and_profile", "contact_robustness",
            "resimulate", "rest_length_montecarlo"])
