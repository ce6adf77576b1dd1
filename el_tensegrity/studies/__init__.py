"""Layer 9 — studies: parameter sweeps and sensitivities over the scenarios and the statics, run through a
pluggable executor (any ``concurrent.futures.Executor``).

May import: :mod:`el_tensegrity.scenarios`, :mod:`el_tensegrity.statics` and below; never plotting at import
time (figures are written by :mod:`el_tensegrity.plotting`).
"""

from .sweep import *  # noqa: F401,F403
from .sweep import __all__  # noqa: F401
