"""Layer 7 — statics: form finding, the stability certificate and the report's chapter-2 figures of merit.

Owns the equilibrium solver (IPOPT on the potential with the rigid-member constraints and a boundary
condition, KKT Newton polish), the certificate (prestress, reduced-Hessian eigenvalues) and the status
classification, and :func:`formfind` (relaxed and compressed states, U of eq 2.15–2.17, h of eq 2.19).

May import: :mod:`el_tensegrity.model`, :mod:`el_tensegrity.params`, :mod:`el_tensegrity.topology`.
"""

from .solver import *  # noqa: F401,F403
from .solver import (BCS, COLLAPSE_COM_FRACTION, STABILITY_REL_TOL, __all__)  # noqa: F401
