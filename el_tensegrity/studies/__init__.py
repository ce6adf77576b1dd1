"""Layer 9 — studies: parameter sweeps (:mod:`~el_tensegrity.studies.sweep`) and Monte-Carlo studies of
imperfect robots (:mod:`~el_tensegrity.studies.montecarlo`) over the scenarios and the statics, run through
a pluggable executor (any ``concurrent.futures.Executor``).

May import: :mod:`el_tensegrity.scenarios`, :mod:`el_tensegrity.statics` and below; never plotting at import
time (figures are written by :mod:`el_tensegrity.plotting` and :mod:`el_tensegrity.plotting_runs`).
"""

from .montecarlo import MonteCarloResult, MonteCarloSpec, SerialExecutor, monte_carlo  # noqa: F401
from .sweep import *  # noqa: F401,F403
from .sweep import __all__ as _sweep_all

__all__ = list(_sweep_all) + ["MonteCarloSpec", "MonteCarloResult", "monte_carlo", "SerialExecutor"]
