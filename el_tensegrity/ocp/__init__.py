"""Layer 10 — optimal control of the motor torque profile: the best jump.

The problem (:mod:`~el_tensegrity.ocp.problem`), its torque parameterisation (:mod:`~el_tensegrity.ocp.profile`),
the actuator models and the DC gear-motor envelope (:mod:`~el_tensegrity.ocp.actuators`), labelled constraint
groups (:mod:`~el_tensegrity.ocp.constraints`), the transcriptions (:mod:`~el_tensegrity.ocp.transcription`:
single and multiple shooting through the compiled IDAS integrators of :mod:`el_tensegrity.sim`), the NLP
solvers (:mod:`~el_tensegrity.ocp.nlp`), the ramp-and-release baseline (:mod:`~el_tensegrity.ocp.baseline`),
multi-start (in :mod:`~el_tensegrity.ocp.jump`), verification by re-simulation
(:mod:`~el_tensegrity.ocp.verify`) and the one-call driver :func:`best_jump` (:mod:`~el_tensegrity.ocp.jump`).
Results and figures: ``docs/ocp.md``.

May import: every layer below it (``sim``, ``statics``, ``scenarios``, ``studies``, ``control``, ``params``, ...).
"""

from .actuators import ACTUATORS, MOTOR_MODELS, Actuator  # noqa: F401
from .constraints import ConstraintGroup, violation_report  # noqa: F401
from .nlp import NLP, NLPSolution, solve_nlp  # noqa: F401
from .problem import APEX_MODES, DEFAULT_OCP_OPTIONS, OBJECTIVES, JumpOCP  # noqa: F401
from .profile import JumpProfile  # noqa: F401
from .transcription import TRANSCRIPTIONS, multiple_shooting, single_shooting  # noqa: F401
from .baseline import best_ramp_and_release  # noqa: F401
from .verify import resimulate, verify  # noqa: F401
from .jump import BestJump, ProblemSpec, best_jump, predicted_metrics, random_starts  # noqa: F401

__all__ = ["JumpOCP", "JumpProfile", "Actuator", "ACTUATORS", "MOTOR_MODELS", "OBJECTIVES", "APEX_MODES",
           "DEFAULT_OCP_OPTIONS", "ConstraintGroup", "violation_report", "NLP", "NLPSolution", "solve_nlp",
           "single_shooting", "multiple_shooting", "TRANSCRIPTIONS", "best_ramp_and_release", "resimulate", "verify",
           "BestJump", "ProblemSpec", "best_jump", "predicted_metrics", "random_starts"]
