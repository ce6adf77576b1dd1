"""Layer 7 — statics: form finding, the stability certificate and the report's chapter-2 figures of merit,
for the icosahedron or any topology.

Modules (each step callable on its own):

* :mod:`.faces` — rest face, jumping pair, boundary conditions (:data:`BCS`), :class:`StaticsError`;
* :mod:`.solver` — :class:`EquilibriumSolver`: IPOPT on the potential with the rigid-member constraints
  and a boundary condition, KKT Newton polish (``find`` → :class:`KKTPoint`), and the evaluation of a point
  (``certify``, ``status_inputs``, ``evaluate``; ``solve`` = all of them);
* :mod:`.certificate` — prestress, reduced-Hessian eigenvalues, stiffness modes (pure NumPy);
* :mod:`.status` — the flags and status rules (:func:`classify`, pure functions of :class:`StatusInputs`);
* :mod:`.results` — :class:`Equilibrium`, :class:`FormFindResult`;
* :mod:`.cache` — :func:`get_solver` / :func:`get_model`, cached per thread by the model's content;
* :mod:`.formfind` — :func:`formfind` (relaxed and compressed states, U of eq 2.15–2.17, h of eq 2.19) and
  :func:`solve_equilibrium`.

May import: :mod:`el_tensegrity.model`, :mod:`el_tensegrity.params`, :mod:`el_tensegrity.topology`.
"""

from ..topology import DEFAULT_FACE, jumping_angle
from .cache import clear_cache, get_model, get_solver, model_key
from .certificate import STABILITY_REL_TOL, certify, reduced_hessian, stiffness_modes
from .faces import BCS, StaticsError, check_bc, check_face, face_nodes, resolve_face
from .formfind import formfind, solve_equilibrium, stored_energy
from .results import Equilibrium, FormFindResult
from .solver import EquilibriumSolver, KKTPoint
from .status import (COLLAPSE_COM_FRACTION, INVALID_STATUSES, RESIDUAL_TOL_N, STATUSES, Classification,
                     StatusInputs, classify)

__all__ = [
    "StaticsError", "EquilibriumSolver", "KKTPoint", "Equilibrium", "FormFindResult", "get_solver", "get_model",
    "model_key", "clear_cache", "solve_equilibrium", "formfind", "stored_energy", "jumping_angle", "face_nodes",
    "check_face", "resolve_face", "check_bc", "STATUSES", "INVALID_STATUSES", "BCS", "DEFAULT_FACE",
    "STABILITY_REL_TOL", "COLLAPSE_COM_FRACTION", "RESIDUAL_TOL_N", "certify", "reduced_hessian",
    "stiffness_modes", "StatusInputs", "Classification", "classify",
]
